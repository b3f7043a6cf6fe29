"""Wheel slip: one wheel transmits only part of its torque over a time window.

This is not an additive acceleration: the plant receives ``(1 - fraction) tau`` on the
slipping wheel for ``start <= t < stop``; the controller does not know it, so the loss
appears in the disturbance the observer estimates. The factor is evaluated once per
controller sample (the torque is held over the sample).
"""

from __future__ import annotations

from dataclasses import dataclass

from eeso._jit import jitable
from eeso._types import ArrayLike


@jitable
def slip_factor(t, start, stop, fraction):  # type: ignore[no-untyped-def]
    """``1 - fraction`` inside ``[start, stop)``, 1 outside."""
    return 1.0 - fraction * (t >= start) * (t < stop)


@dataclass(frozen=True)
class Slip:
    """Torque loss ``fraction`` on ``wheel`` (0 = right, 1 = left) for ``start <= t < stop``."""

    wheel: int = 1
    start: ArrayLike = 0.0
    stop: ArrayLike = 0.0
    fraction: ArrayLike = 0.0

    def factor(self, t: ArrayLike) -> ArrayLike:
        return slip_factor(t, self.start, self.stop, self.fraction)
