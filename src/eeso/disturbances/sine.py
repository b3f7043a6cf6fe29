"""Sinusoidal disturbance (the paper's, §4)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from eeso._jit import jitable
from eeso._types import ArrayLike


@jitable
def sine(t, amplitude, omega, phase):  # type: ignore[no-untyped-def]
    """``d(t) = amplitude sin(omega t + phase)``."""
    return amplitude * np.sin(omega * t + phase)


@dataclass(frozen=True)
class Sine:
    """``d(t) = amplitude sin(omega t + phase)``.

    Examples
    --------
    >>> round(float(Sine(1.5, 1.0).evaluate(np.pi / 2)), 12)
    1.5
    """

    amplitude: ArrayLike = 0.0
    omega: ArrayLike = 1.0
    phase: ArrayLike = 0.0

    def evaluate(self, t: ArrayLike) -> ArrayLike:
        return sine(t, self.amplitude, self.omega, self.phase)
