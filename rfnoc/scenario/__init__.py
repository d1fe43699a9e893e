"""Scenario files: YAML -> validated, frozen :class:`Scenario` -> the core's objects.

:mod:`.schema` (the fields, units, defaults and checks), :mod:`.loading` (a file's size, its YAML
with the traps closed, shipped scenarios by name), :mod:`.errors` (where and why, "did you
mean"), :mod:`.overrides` (dotted paths), :mod:`.convert` (to the core's objects). Errors are
:class:`~rfnoc.errors.ScenarioError`, carrying the file, the field's dotted path and, where YAML
gives it, the line.
"""

from ..errors import ScenarioError
from .errors import validate_data
from .fields import MAX_SENSORS, MAX_STEPS
from .loading import MAX_FILE_BYTES, YamlLoader, load_scenario, read_bytes, read_scenario, resolve, shipped, yaml_load
from .overrides import override, set_path
from .schema import Scenario, _spd
from .sensing import OffsetsConfig, SensingConfig

__all__ = [
    "MAX_FILE_BYTES", "MAX_SENSORS", "MAX_STEPS", "OffsetsConfig", "Scenario", "ScenarioError", "SensingConfig",
    "YamlLoader", "_spd", "load_scenario", "override", "read_bytes", "read_scenario", "resolve", "set_path",
    "shipped", "validate_data", "yaml_load",
]  # fmt: skip
