"""Value types and documented limits of the scenario schema.

Every number a scenario holds has a finite, documented range, so that nothing a user
writes can overflow the engine's arithmetic (``1e308`` squared) or ask for an absurd
amount of work; the limits are far beyond any wheeled robot's needs.
"""

from __future__ import annotations

import typing
from typing import Annotated, Any, ClassVar

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field

MAX_MAGNITUDE = 1e6
"""Largest magnitude of a physical value: positions [m], speeds, frequencies, masses, amplitudes."""
MAX_DURATION = 1e12
"""Longest time value [s] (``simulation.duration``, periods, disturbance times); the step
limit ``MAX_STEPS`` bounds a run's length long before."""
MAX_GAIN = 1e12
"""Largest controller gain, actuator limit or error threshold."""
MAX_OBSERVER_GAIN = 1e20
"""Largest observer gain entry (``bandwidth = 1e6`` gives ``beta3 = 1e18``)."""
MAX_SEED = 2**53
"""Largest seed. Seeds are integers; every one up to ``2**53`` is exact in a float64, so
no two distinct seeds can ever share a random stream."""
MAX_STEPS = 10**8
"""Largest number of plant integration steps of one run (``duration / dt * substeps``)."""
TRACE_BYTES_PER_STEP = 580
"""Memory a recorded time series needs per step (state, measurement, reference, observer, ...)."""
MAX_TERMS = 100
"""Most disturbance terms on one channel (``disturbance.v`` or ``disturbance.w``)."""
MAX_POINTS = 10**6
"""Most waypoints of a ``waypoints`` reference."""


class ScenarioError(ValueError):
    """A scenario (file, override or ``vary`` value) was refused; the message names the key."""


class Section(BaseModel):
    """Base of every scenario section: unknown keys, coercions and NaN/inf refused.

    ``cross_field`` names the fields that a validator of the section reads together with
    another field (dotted paths for :class:`Scenario`'s own rules). Every other field is
    valid exactly when its annotation accepts it, which lets a batch validate a column of
    values in one call (:func:`eeso.sim.fast_plan.vary_plan`): a new rule that reads a field
    must list it here.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)
    cross_field: ClassVar[frozenset[str]] = frozenset()


def _tuples(value: Any) -> Any:
    """TOML has arrays, not tuples: accept lists where a fixed-length tuple is expected."""
    if isinstance(value, list):
        return tuple(_tuples(v) for v in value)
    return value


T = typing.TypeVar("T")
Fixed = Annotated[T, BeforeValidator(_tuples)]
Real = Annotated[float, Field(ge=-MAX_MAGNITUDE, le=MAX_MAGNITUDE)]
Positive = Annotated[float, Field(gt=0.0, le=MAX_MAGNITUDE)]
NonNegative = Annotated[float, Field(ge=0.0, le=MAX_MAGNITUDE)]
Time = Annotated[float, Field(ge=0.0, le=MAX_DURATION)]
Period = Annotated[float, Field(gt=0.0, le=MAX_DURATION)]
Gain = Annotated[float, Field(gt=0.0, le=MAX_GAIN)]
ObserverGain = Annotated[float, Field(ge=-MAX_OBSERVER_GAIN, le=MAX_OBSERVER_GAIN)]
Seed = Annotated[int, Field(ge=0, le=MAX_SEED)]


def human_bytes(n: float) -> str:
    """``1.5e12 -> '1.4 TiB'``: a byte count for people.

    Examples
    --------
    >>> human_bytes(580 * 10**12)
    '527.5 TiB'
    """
    for unit in ("B", "KiB", "MiB", "GiB", "TiB"):
        if abs(n) < 1024 or unit == "TiB":
            return (
                f"{int(n)} B"
                if unit == "B"
                else f"{n:.1f} {unit}"
                if n < 1e4
                else f"{n:.3g} {unit}"
            )
        n /= 1024
    raise AssertionError("unreachable")  # pragma: no cover


__all__ = [
    "MAX_DURATION",
    "MAX_GAIN",
    "MAX_MAGNITUDE",
    "MAX_OBSERVER_GAIN",
    "MAX_POINTS",
    "MAX_SEED",
    "MAX_STEPS",
    "MAX_TERMS",
    "TRACE_BYTES_PER_STEP",
    "Fixed",
    "Gain",
    "NonNegative",
    "ObserverGain",
    "Period",
    "Positive",
    "Real",
    "ScenarioError",
    "Section",
    "Seed",
    "Time",
    "human_bytes",
]
