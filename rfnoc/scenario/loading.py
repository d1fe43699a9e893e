"""Reading a scenario file: its size, its bytes, YAML with the traps closed (decimal numbers only,
no key twice, no alias bomb), then validation; a bare name such as ``paper`` is a scenario shipped
with rfnoc (:func:`shipped`) when no file of that name exists."""

from __future__ import annotations

import re
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from ..errors import ScenarioError
from .errors import validate_data
from .schema import Scenario

MAX_FILE_BYTES = 1 << 20  # a scenario is a page of YAML; more is a wrong path (/dev/zero, a log)
_INT, _FLOAT = "tag:yaml.org,2002:int", "tag:yaml.org,2002:float"


class YamlLoader(yaml.SafeLoader):
    """PyYAML's safe loader with the YAML 1.1 traps closed: numbers are decimal as a reader reads them
    (``010`` is 10, not octal 8; ``0x10``, ``0b1``, ``1_0`` are refused, not 16, 1 and 10), ``1e-3`` is
    a float (as in YAML 1.2), ``1:00`` is not the sexagesimal number 60 but a string, a key given twice
    is an error, and aliases may not expand a document beyond :data:`MAX_NODES` nodes."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        first: dict[Any, int] = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            if not isinstance(key, (str, int, float, bool)):
                continue  # unhashable keys are refused by construct_mapping itself
            line = key_node.start_mark.line + 1
            if key in first:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key '{key}' on lines {first[key]} and {line}", key_node.start_mark
                )
            first[key] = line
        return super().construct_mapping(node, deep)


def _not_decimal(loader: yaml.SafeLoader, node: yaml.ScalarNode) -> Any:
    raise yaml.constructor.ConstructorError(
        None, None, f"{node.value!r} is not a decimal number (hexadecimal, octal, binary and digits grouped with _ "
        "are not read as numbers); write it in decimal, or quote it if it is text", node.start_mark)  # fmt: skip


# The resolvers of SafeLoader, with int and float replaced by decimal forms only.
YamlLoader.yaml_implicit_resolvers = {
    first: [(tag, rx) for tag, rx in resolvers if tag not in (_INT, _FLOAT)]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
YamlLoader.add_implicit_resolver(_INT, re.compile(r"^[-+]?[0-9]+$"), list("-+0123456789"))
YamlLoader.add_constructor(_INT, lambda loader, node: int(str(node.value), 10))  # 010 is 10, not octal 8
YamlLoader.add_implicit_resolver(
    _FLOAT,
    re.compile(
        r"""^(?:[-+]?[0-9]+\.[0-9]*(?:[eE][-+]?[0-9]+)?
        |[-+]?[0-9]+(?:[eE][-+]?[0-9]+)
        |[-+]?\.[0-9]+(?:[eE][-+]?[0-9]+)?
        |[-+]?\.(?:inf|Inf|INF)
        |\.(?:nan|NaN|NAN))$""",
        re.X,
    ),
    list("-+0123456789."),
)
_NOT_DECIMAL = "tag:rfnoc,2026:not-decimal"
YamlLoader.add_implicit_resolver(
    _NOT_DECIMAL, re.compile(r"^[-+]?(?:0[xXoObB][0-9a-fA-F_]*|[0-9._]*_[0-9._]*(?:[eE][-+]?[0-9_]+)?)$"),
    list("-+0123456789."),
)  # fmt: skip
YamlLoader.add_constructor(_NOT_DECIMAL, _not_decimal)
MAX_NODES = 2_000_000  # a 1 MiB file holds fewer; beyond, aliases are expanding it (a "billion laughs")


def _expanded_size(root: yaml.Node) -> int:
    """The number of nodes of the document with every alias expanded, counted without expanding it."""
    sizes: dict[int, int] = {}

    def size(node: yaml.Node) -> int:
        if id(node) in sizes:
            return sizes[id(node)]
        children: list[yaml.Node] = []
        if isinstance(node, yaml.SequenceNode):
            children = node.value
        elif isinstance(node, yaml.MappingNode):
            children = [n for pair in node.value for n in pair]
        sizes[id(node)] = n = 1 + sum(size(c) for c in children)
        return n

    return size(root)


def yaml_load(text: str) -> Any:
    """Parse YAML text (see :class:`YamlLoader`); every failure is a ``yaml.YAMLError``."""
    return _parse(text)[0]


def _parse(text: str) -> tuple[Any, yaml.Node | None]:
    """The data and the node tree (for line numbers) of a YAML document, from one parse."""
    loader = YamlLoader(text)
    try:
        root = loader.get_single_node()
        if root is not None and _expanded_size(root) > MAX_NODES:
            raise yaml.YAMLError(f"aliases expand the document beyond {MAX_NODES:,} values: refused")
        return (loader.construct_document(root) if root is not None else None), root
    except RecursionError:
        raise yaml.YAMLError("nested too deeply") from None
    except ValueError as e:  # e.g. an integer of more than 4300 digits
        raise yaml.YAMLError(str(e).split(";")[0]) from None
    finally:
        loader.dispose()


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file."""
    return read_scenario(path)[0]


def read_scenario(path: str | Path) -> tuple[Scenario, bytes]:
    """Read a scenario file once (or a shipped scenario by its name, :func:`resolve`): the validated
    scenario and the very bytes it came from (a pipe or FIFO can be read only once, and the log
    attaches what was parsed)."""
    p = resolve(path)
    data = read_bytes(p)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ScenarioError(f"cannot be read: not UTF-8 text ({e.reason} at byte {e.start})", str(p)) from None
    try:
        parsed, root = _parse(text)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        problem = getattr(e, "problem", None) or str(e).splitlines()[0]
        raise ScenarioError(f"invalid YAML: {problem}", str(p), None, mark.line + 1 if mark else None) from None
    return validate_data(parsed, str(p), root), data


def read_bytes(p: Path) -> bytes:
    """A scenario file's bytes (at most :data:`MAX_FILE_BYTES`), or a ScenarioError saying why not."""
    try:
        with open(p, "rb") as f:
            data = f.read(MAX_FILE_BYTES + 1)
    except FileNotFoundError:
        names = ", ".join(shipped()) if len(p.parts) == 1 else ""
        hint = f" (nor a scenario shipped with rfnoc: {names}; rfnoc scenarios lists them)" if names else ""
        raise ScenarioError(f"no such file{hint}", str(p)) from None
    except IsADirectoryError:
        raise ScenarioError("is a directory, not a scenario file", str(p)) from None
    except OSError as e:
        raise ScenarioError(f"cannot be read: {e.strerror or e}", str(p)) from None
    if len(data) > MAX_FILE_BYTES:
        raise ScenarioError(f"is larger than {MAX_FILE_BYTES >> 20} MiB: not a scenario file", str(p))
    return data


def shipped() -> dict[str, Path]:
    """The scenarios shipped with rfnoc (package data): name -> file, in name order."""
    root = resources.files("rfnoc") / "scenarios"
    return {Path(str(f)).stem: Path(str(f)) for f in sorted(root.iterdir(), key=lambda f: f.name)
            if f.name.endswith(".yaml")}  # fmt: skip


def resolve(path: str | Path) -> Path:
    """``path`` itself, or, when no such file exists and it is a bare name (no directory, no suffix
    or ``.yaml``), the shipped scenario of that name."""
    p = Path(path)
    if p.exists() or p.is_symlink() or len(p.parts) != 1 or p.suffix not in ("", ".yaml"):
        return p
    return shipped().get(p.name.removesuffix(".yaml"), p)
