"""Disturbance sections of the scenario schema: the terms of ``[disturbance]`` and their registry.

``disturbance.v`` and ``disturbance.w`` are one term or a list of terms (summed), each chosen by
its ``type`` (constant, sine, step, ou, slip; docs/reference/contracts.md). The union
:data:`TermSpec` is the registry: the error messages and the batch planner's fast route
(:mod:`eeso.sim.fast_plan`) read its members (:data:`TERMS`, by ``type``). A term's ``group``
says how it enters the plant (added to ``d_v``/``d_w``, an Ornstein-Uhlenbeck path, a wheel's
slip); its ``fast_fields`` are the numeric keys no other key constrains, each the same-named
field of the term it builds.
"""

from __future__ import annotations

from typing import Annotated, Any, ClassVar, Literal

from pydantic import Field, field_validator, model_validator

import eeso.disturbances as dist
from eeso.scenario.reference_specs import members
from eeso.scenario.types import MAX_TERMS, NonNegative, Positive, Real, Section, Seed, Time

_Section = Section


class ConstantDist(_Section):
    """``{type = "constant", value}``: ``d(t) = value``."""

    type: Literal["constant"]
    value: Real = 0.0
    group: ClassVar[str] = "additive"  # how the term enters (DisturbanceSet: v/w, ou, slip)
    fast_fields: ClassVar[tuple[str, ...]] = ("value",)

    def build(self) -> dist.Constant:
        """The :class:`~eeso.disturbances.Constant` this section describes."""
        return dist.Constant(self.value)


class SineDist(_Section):
    """``{type = "sine", amplitude, omega, phase}``: ``d(t) = amplitude sin(omega t + phase)``."""

    type: Literal["sine"]
    amplitude: Real = 0.0
    omega: Real = 1.0
    phase: Real = 0.0
    group: ClassVar[str] = "additive"
    fast_fields: ClassVar[tuple[str, ...]] = ("amplitude", "omega", "phase")

    def build(self) -> dist.Sine:
        """The :class:`~eeso.disturbances.Sine` this section describes."""
        return dist.Sine(self.amplitude, self.omega, self.phase)


class StepDist(_Section):
    """``{type = "step", amplitude, time}``: ``d(t) = amplitude`` from ``time`` on, 0 before."""

    type: Literal["step"]
    amplitude: Real = 0.0
    time: Time = 0.0
    group: ClassVar[str] = "additive"
    fast_fields: ClassVar[tuple[str, ...]] = ("amplitude", "time")

    def build(self) -> dist.Step:
        """The :class:`~eeso.disturbances.Step` this section describes."""
        return dist.Step(self.amplitude, self.time)


class OUDist(_Section):
    """Seeded Ornstein-Uhlenbeck process: stationary ``std``, correlation time ``tau`` [s]."""

    type: Literal["ou"]
    std: NonNegative = 0.0
    tau: Positive = 1.0
    seed: Seed = 0
    group: ClassVar[str] = "ou"
    fast_fields: ClassVar[tuple[str, ...]] = ("std", "tau", "seed")

    def build(self) -> dist.OU:
        """The :class:`~eeso.disturbances.OU` this section describes."""
        return dist.OU(self.std, self.tau, self.seed)


class SlipDist(_Section):
    """Torque loss ``fraction`` (0..1) on one ``wheel`` for ``start <= t < stop``."""

    type: Literal["slip"]
    wheel: Literal["left", "right"] = "left"
    start: Time = 0.0
    stop: Time = 0.0
    fraction: Annotated[float, Field(ge=0.0, le=1.0)] = 0.0
    cross_field: ClassVar[frozenset[str]] = frozenset({"start", "stop"})
    group: ClassVar[str] = "slip"
    fast_fields: ClassVar[tuple[str, ...]] = ("fraction",)

    @model_validator(mode="after")
    def _window(self) -> SlipDist:
        if self.stop <= self.start:
            raise ValueError(f"slip stop ({self.stop}) must be after start ({self.start})")
        return self

    def build(self) -> dist.Slip:
        """The :class:`~eeso.disturbances.Slip` this section describes."""
        return dist.Slip(0 if self.wheel == "right" else 1, self.start, self.stop, self.fraction)


TermSpec = Annotated[
    ConstantDist | SineDist | StepDist | OUDist | SlipDist, Field(discriminator="type")
]
TERMS: dict[str, type[_Section]] = members(TermSpec)
"""The disturbance term sections by ``type``; ``group`` says how each enters the plant."""


class Disturbance(_Section):
    """``[disturbance]``: ``v`` and ``w`` are one term or a list of terms (summed); ``[]`` is none."""

    v: Annotated[list[TermSpec], Field(max_length=MAX_TERMS)] = [
        SineDist(type="sine", amplitude=1.5, omega=1.0)
    ]
    w: Annotated[list[TermSpec], Field(max_length=MAX_TERMS)] = [
        SineDist(type="sine", amplitude=-1.5, omega=1.0)
    ]

    @field_validator("v", "w", mode="before")
    @classmethod
    def _one_or_many(cls, value: Any) -> Any:
        return [value] if isinstance(value, dict) else value

    def build(self) -> dist.DisturbanceSet:
        """The disturbances of the section, sorted by how they enter (:class:`~eeso.disturbances.DisturbanceSet`)."""

        def pick(terms: list[Any], group: str) -> dist.Sum:
            return dist.Sum(tuple(t.build() for t in terms if t.group == group))

        return dist.DisturbanceSet(
            v=pick(self.v, "additive"),
            w=pick(self.w, "additive"),
            ou_v=pick(self.v, "ou"),
            ou_w=pick(self.w, "ou"),
            slip=pick([*self.v, *self.w], "slip"),
        )


__all__ = [
    "TERMS",
    "ConstantDist",
    "Disturbance",
    "OUDist",
    "SineDist",
    "SlipDist",
    "StepDist",
    "TermSpec",
]
