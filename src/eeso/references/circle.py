"""Circle reference (the paper's, §4)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from eeso._jit import jitable
from eeso._types import ArrayLike, override
from eeso.references.base import RefSample


@jitable
def circle(t, radius, omega, cx, cy, phase):  # type: ignore[no-untyped-def]
    """``r = c + radius (cos(omega t + phase), sin(omega t + phase))`` and derivatives.

    Parameters
    ----------
    t : float or ndarray
        Time [s].
    radius : float or ndarray
        Radius [m].
    omega : float or ndarray
        Angular rate [rad/s] (positive: counter-clockwise).
    cx, cy : float or ndarray
        Centre [m].
    phase : float or ndarray
        Angle at ``t = 0`` [rad].

    Returns
    -------
    tuple of float or ndarray
        ``(r_x, r_y, r_x', r_y', r_x'', r_y'')`` [m, m/s, m/s^2].
    """
    a = omega * t + phase
    c = np.cos(a)
    s = np.sin(a)
    ro = radius * omega
    ro2 = ro * omega
    return cx + radius * c, cy + radius * s, -ro * s, ro * c, -ro2 * c, -ro2 * s


@dataclass(frozen=True)
class Circle:
    """Circle of ``radius`` about ``(cx, cy)`` run at angular rate ``omega`` [rad/s].

    Parameters
    ----------
    radius : float or ndarray, default 5.0
        Radius [m] (the paper's).
    omega : float or ndarray, default 1.0
        Angular rate [rad/s].
    cx, cy : float or ndarray, default 0.0
        Centre [m].
    phase : float or ndarray, default 0.0
        Angle at ``t = 0`` [rad].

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

    @override
    def evaluate(self, t: ArrayLike) -> RefSample:
        """``r``, ``r'``, ``r''`` at time(s) ``t`` [s] (:meth:`~eeso.references.base.Reference.evaluate`)."""
        return RefSample(*circle(t, self.radius, self.omega, self.cx, self.cy, self.phase))
