"""Shared pieces of the specs: the strict base model, finite-number types, uniform ranges."""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field, model_validator

Vec3 = tuple[float, float, float]
PositiveFloat = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegFloat = Annotated[float, Field(ge=0, allow_inf_nan=False)]
FiniteFloat = Annotated[float, Field(allow_inf_nan=False)]
FiniteVec3 = tuple[FiniteFloat, FiniteFloat, FiniteFloat]


class _Spec(BaseModel):
    """Base of every spec: unknown keys are errors, instances are immutable."""

    model_config = ConfigDict(extra="forbid", frozen=True)


def as_range(value: object) -> object:
    """A scalar ``v`` means the fixed range ``[v, v]``."""
    return (value, value) if isinstance(value, int | float) and not isinstance(value, bool) else value


class _Range(_Spec):
    """Base of specs whose fields are uniform ranges ``[low, high]`` (a scalar fixes the value)."""

    @model_validator(mode="before")
    @classmethod
    def _scalars(cls, data: object) -> object:
        if isinstance(data, dict):
            return {k: as_range(v) for k, v in data.items()}
        return data

    @model_validator(mode="after")
    def _ordered(self) -> _Range:
        for name, value in self:
            if isinstance(value, tuple) and len(value) == 2 and value[0] > value[1]:
                raise ValueError(f"{name}: low {value[0]} exceeds high {value[1]}")
        return self


NonNegRange = tuple[NonNegFloat, NonNegFloat]
