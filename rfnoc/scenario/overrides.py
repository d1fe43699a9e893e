"""Dotted-path overrides (``{"sensing.range": 3.0}``) of a resolved scenario, re-validated."""

from __future__ import annotations

import difflib
from typing import Any

from ..errors import ScenarioError
from .errors import validate_data
from .schema import Scenario


def set_path(data: dict[str, Any], path: str, value: Any) -> None:
    """Set a dotted path in a resolved scenario dict; the path must already exist."""
    node: Any = data
    keys = path.split(".")
    for i, key in enumerate(keys):
        if not isinstance(node, dict) or key not in node:
            where = ".".join(keys[:i]) or "the scenario"
            options = list(node) if isinstance(node, dict) else []
            close = difflib.get_close_matches(key, options, n=1)
            hint = f"; did you mean '{'.'.join(keys[:i] + [close[0]])}'?" if close else ""
            raise ScenarioError(f"no field '{path}' in the scenario ('{key}' is not in {where}){hint}")
        if i == len(keys) - 1:
            node[key] = value
        else:
            node = node[key]


def override(scenario: Scenario, changes: dict[str, Any]) -> Scenario:
    """A re-validated variant of ``scenario`` with dotted-path fields changed (``{"sensing.range": 3.0}``)."""
    data = scenario.model_dump(mode="json")
    for path, value in changes.items():
        set_path(data, path, value)
    try:
        return validate_data(data)
    except ScenarioError as e:
        given = ", ".join(f"{p}={v}" for p, v in changes.items())
        raise ScenarioError(f"{e.message} (with {given})", None, e.field) from None
