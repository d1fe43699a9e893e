"""What every section of the scenario's schema is made of: a strict, frozen pydantic model (unknown
keys, wrong types and non-finite numbers are errors) and the shapes of its values."""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

Pos = Annotated[float, Field(gt=0)]
Pair = Annotated[list[float], Field(min_length=2, max_length=2)]
Pose = Annotated[list[float], Field(min_length=3, max_length=3, description="x (m), y (m), theta (rad)")]
Matrix = list[float] | list[list[float]]
Count = Annotated[int, Field(ge=1)]


MAX_SENSORS = 100_000  # every sensor is examined at every step of every run
MAX_STEPS = 10**8  # horizon / dt beyond this cannot be held in memory on any machine (23 floats per step)


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, frozen=True)
