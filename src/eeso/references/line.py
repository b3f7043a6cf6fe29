"""Straight-line reference at constant speed."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from eeso._jit import jitable
from eeso._types import ArrayLike, override
from eeso.references.base import RefSample


@jitable
def line(t, x0, y0, heading, speed):  # type: ignore[no-untyped-def]
    """``r = r0 + speed t (cos heading, sin heading)``; ``r'' = 0``.

    Parameters
    ----------
    t : float or ndarray
        Time [s].
    x0, y0 : float or ndarray
        Start ``r0`` [m].
    heading : float or ndarray
        Direction [rad].
    speed : float or ndarray
        Speed [m/s].

    Returns
    -------
    tuple of float or ndarray
        ``(r_x, r_y, r_x', r_y', r_x'', r_y'')`` [m, m/s, m/s^2].
    """
    vx = speed * np.cos(heading)
    vy = speed * np.sin(heading)
    zero = 0.0 * t
    return x0 + vx * t, y0 + vy * t, vx + zero, vy + zero, zero, zero


@dataclass(frozen=True)
class Line:
    """Straight line from ``(x0, y0)`` along ``heading`` [rad] at ``speed`` [m/s].

    Parameters
    ----------
    x0, y0 : float or ndarray, default 0.0
        Start [m].
    heading : float or ndarray, default 0.0
        Direction [rad].
    speed : float or ndarray, default 1.0
        Speed [m/s].

    Examples
    --------
    >>> float(Line(speed=2.0).evaluate(1.5).x)
    3.0
    """

    x0: ArrayLike = 0.0
    y0: ArrayLike = 0.0
    heading: ArrayLike = 0.0
    speed: ArrayLike = 1.0

    @override
    def evaluate(self, t: ArrayLike) -> RefSample:
        """``r``, ``r'``, ``r''`` at time(s) ``t`` [s] (:meth:`~eeso.references.base.Reference.evaluate`)."""
        return RefSample(*line(t, self.x0, self.y0, self.heading, self.speed))
