"""``rfnoc scenarios``, ``init``, ``validate`` and ``schema``: scenario files."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer
from rich.table import Table

from ..errors import RiccatiFailure
from .app import err, out, warn
from .errors import command, said
from .options import single_values


@command("scenarios")
def scenarios_command() -> None:
    """List the scenarios shipped with rfnoc: run one by its name (rfnoc run paper), copy one to edit
    with rfnoc init NAME."""
    from .. import api

    table = Table("name", "description", title="scenarios shipped with rfnoc", title_justify="left")
    for name, description in api.scenarios().items():
        table.add_row(name, description)
    out.print(table)


@command("init")
def init_command(
    name: Annotated[str, typer.Argument(help="a shipped scenario (rfnoc scenarios lists them)")],
    directory: Annotated[Path, typer.Argument(help="where to write NAME.yaml")] = Path("."),
    force: Annotated[bool, typer.Option(help="overwrite an existing NAME.yaml")] = False,
) -> None:
    """Copy the shipped scenario NAME into DIRECTORY as NAME.yaml, to edit (then: rfnoc run NAME.yaml)."""
    from .. import api

    with said(writing="the scenario"):
        path = api.init(name, directory, force)
    out.print(str(path), highlight=False)


@command("validate")
def validate_command(
    scenario: Annotated[Path, typer.Argument(help="scenario YAML file, or a shipped scenario's name")],
    set_: Annotated[
        list[str] | None, typer.Option("--set", help="change a field: dotted.path=value (repeatable)")
    ] = None,
) -> None:
    """Check SCENARIO (schema, wheel limits, Riccati) and print it resolved, every default filled in."""
    from .. import api

    with said(scenario):
        try:
            checked = api.validate(scenario, single_values(set_))
        except RiccatiFailure as e:
            raise RiccatiFailure(f"valid, but the Riccati solve fails: {e}") from None
    print(checked.scenario.to_yaml(), end="")
    if checked.unchecked is not None:
        warn(f"{scenario}: the schema holds, but {checked.unchecked}: the wheel limits and the Riccati solve were "
             "not checked, and rfnoc run refuses it unless given --allow-large")  # fmt: skip
    err.print(f"{scenario}: valid", highlight=False)


@command("schema")
def schema_command() -> None:
    """Print the scenario file's JSON Schema (for editor completion and validation)."""
    from .. import api

    print(json.dumps(api.schema(), indent=2))
