"""Validation errors said as a user reads them: the first error's dotted path, its line in the
file, a "did you mean" for a misspelt key, and how many more there are."""

from __future__ import annotations

import difflib
from typing import Any, get_args

import yaml
from pydantic import BaseModel, ValidationError

from ..errors import ScenarioError
from .schema import Scenario


def _describe(err: dict[str, Any], data: Any) -> tuple[str, list[str]]:
    """Message and dotted path for one validation error.

    pydantic's ``loc`` also names union members (``sinusoid``, ``list[float]``); only the
    elements found in the data, and the last one (a missing or unknown key), are kept.
    """
    path: list[str] = []
    node = data
    loc = list(err["loc"])
    for i, key in enumerate(loc):
        if isinstance(node, dict) and key in node:
            node = node[key]
        elif isinstance(node, list) and isinstance(key, int) and key < len(node):
            node = node[key]
        elif i < len(loc) - 1 or not isinstance(node, dict):
            continue  # a union member's name, not a key of the file
        path.append(str(key))
    msg = err["msg"]
    if err["type"] == "union_tag_invalid":
        ctx = err["ctx"]
        path.append(ctx["discriminator"].strip("'"))
        msg = f"unknown {path[-1]} {ctx['tag']!r}; expected one of {ctx['expected_tags']}"
    elif err["type"] == "extra_forbidden":
        msg = "unknown key"
    elif err["type"] == "missing":
        msg = "required field is missing"
    elif msg.startswith("Value error, "):
        msg = msg[len("Value error, ") :]
    shown = ("extra_forbidden", "missing", "value_error", "union_tag_invalid")
    if err["type"] not in shown and not isinstance(err.get("input"), (dict, list, type(None))):
        msg += f" (got {err['input']!r})"
    return msg, path


def _suggest(path: list[str], data: Any) -> str:
    """'did you mean' for an unknown key, from the fields of the model it sits in (for a tagged
    union such as ``trajectory``, the member that the data's ``type`` names)."""
    models: list[Any] = [Scenario]
    node = data
    for key in path[:-1]:
        fields = [m.model_fields[key] for m in models if key in m.model_fields]
        args = [a for f in fields for a in getattr(f.annotation, "__args__", (f.annotation,))]
        models = [a for a in args if isinstance(a, type) and issubclass(a, BaseModel)]
        node = node.get(key) if isinstance(node, dict) else None
        tag = node.get("type") if isinstance(node, dict) else None
        tagged = [m for m in models if "type" in m.model_fields and tag in get_args(m.model_fields["type"].annotation)]
        models = tagged or models
        if not models:
            return ""
    names = sorted({n for m in models for n in m.model_fields})
    close = difflib.get_close_matches(path[-1], names, n=1)
    if close and close[0] != path[-1]:
        return f"; did you mean '{close[0]}'?"
    if len(path) > 1 and isinstance(node, dict) and "type" in node:
        return f"; a {path[-2]} of type '{node['type']}' takes: {', '.join(names)}"
    return f"; expected one of: {', '.join(names)}"


def _line_of(root: yaml.Node | None, path: list[str]) -> int | None:
    """1-based line of the deepest YAML node on ``path``."""
    node, line = root, None
    for key in path:
        if isinstance(node, yaml.MappingNode):
            for k, v in node.value:
                if k.value == key:
                    line, node = k.start_mark.line + 1, v
                    break
            else:
                return line
        elif isinstance(node, yaml.SequenceNode) and key.isdigit() and int(key) < len(node.value):
            node = node.value[int(key)]
            line = node.start_mark.line + 1
        else:
            return line
    return line


def validate_data(data: Any, source: str | None = None, root: yaml.Node | None = None) -> Scenario:
    """Validate parsed scenario data; raise :class:`ScenarioError` with the first error."""
    if not isinstance(data, dict):
        raise ScenarioError(
            "is empty" if data is None else f"must be a mapping of scenario fields, not {type(data).__name__}", source
        )
    try:
        return Scenario.model_validate(data)
    except ValidationError as e:
        # A misspelt key also makes the real one "missing": report the unknown key first.
        errors = sorted(e.errors(), key=lambda x: x["type"] != "extra_forbidden")
        err = errors[0]
        msg, path = _describe(dict(err), data)
        if err["type"] == "extra_forbidden":
            msg += _suggest(path, data)
        more = len({tuple(_describe(dict(x), data)[1]) for x in errors} - {tuple(path)})
        if more:
            msg += f" (and {more} more error{'s' if more > 1 else ''})"
        raise ScenarioError(msg, source, ".".join(path) or None, _line_of(root, path)) from None
