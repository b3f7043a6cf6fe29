"""Sinusoidal disturbance (the paper's, §4)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from eeso._jit import jitable
from eeso._types import ArrayLike, override


@jitable
def sine(t, amplitude, omega, phase):  # type: ignore[no-untyped-def]
    """``d(t) = amplitude sin(omega t + phase)``.

    Parameters
    ----------
    t : float or ndarray
        Time [s].
    amplitude : float or ndarray
        Peak value [m/s^2 on ``d_v``, rad/s^2 on ``d_w``].
    omega : float or ndarray
        Angular frequency [rad/s].
    phase : float or ndarray
        Phase [rad].

    Returns
    -------
    float or ndarray
        ``d(t)``.
    """
    return amplitude * np.sin(omega * t + phase)


@dataclass(frozen=True)
class Sine:
    """``d(t) = amplitude sin(omega t + phase)`` (the paper's §4 disturbance is ``Sine(1.5)``).

    Parameters
    ----------
    amplitude : float or ndarray, default 0.0
        Peak value [m/s^2 on ``d_v``, rad/s^2 on ``d_w``].
    omega : float or ndarray, default 1.0
        Angular frequency [rad/s].
    phase : float or ndarray, default 0.0
        Phase [rad].

    Examples
    --------
    >>> round(float(Sine(1.5, 1.0).evaluate(np.pi / 2)), 12)
    1.5
    """

    amplitude: ArrayLike = 0.0
    omega: ArrayLike = 1.0
    phase: ArrayLike = 0.0

    @override
    def evaluate(self, t: ArrayLike) -> ArrayLike:
        """The disturbance at time(s) ``t`` [s]; see :func:`sine`."""
        return sine(t, self.amplitude, self.omega, self.phase)
