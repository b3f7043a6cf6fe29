"""Step disturbance."""

from __future__ import annotations

from dataclasses import dataclass

from eeso._jit import jitable
from eeso._types import ArrayLike


@jitable
def step(t, amplitude, time):  # type: ignore[no-untyped-def]
    """``d(t) = amplitude`` for ``t >= time``, else 0."""
    return amplitude * (t >= time)


@dataclass(frozen=True)
class Step:
    """``d(t) = amplitude`` for ``t >= time``, 0 before.

    Examples
    --------
    >>> float(Step(2.0, 1.0).evaluate(1.5))
    2.0
    """

    amplitude: ArrayLike = 0.0
    time: ArrayLike = 0.0

    def evaluate(self, t: ArrayLike) -> ArrayLike:
        return step(t, self.amplitude, self.time)
