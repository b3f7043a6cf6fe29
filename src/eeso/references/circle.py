"""Circle reference (the paper's, §4)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from eeso._jit import jitable
from eeso._types import ArrayLike
from eeso.references.base import RefSample


@jitable
def circle(t, radius, omega, cx, cy, phase):  # type: ignore[no-untyped-def]
    """``r = c + radius (cos(omega t + phase), sin(omega t + phase))`` and derivatives."""
    a = omega * t + phase
    c = np.cos(a)
    s = np.sin(a)
    ro = radius * omega
    ro2 = ro * omega
    return cx + radius * c, cy + radius * s, -ro * s, ro * c, -ro2 * c, -ro2 * s


@dataclass(frozen=True)
class Circle:
    """Circle of ``radius`` about ``(cx, cy)`` run at angular rate ``omega`` [rad/s].

    Examples
    --------
    >>> float(Circle().evaluate(0.0).x)
    5.0
    """

    radius: ArrayLike = 5.0
    omega: ArrayLike = 1.0
    cx: ArrayLike = 0.0
    cy: ArrayLike = 0.0
    phase: ArrayLike = 0.0

    def evaluate(self, t: ArrayLike) -> RefSample:
        return RefSample(*circle(t, self.radius, self.omega, self.cx, self.cy, self.phase))
