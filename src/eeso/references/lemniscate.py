"""Figure-eight reference: the lemniscate of Gerono."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from eeso._jit import jitable
from eeso._types import ArrayLike, override
from eeso.references.base import RefSample


@jitable
def lemniscate(t, amplitude, omega, cx, cy):  # type: ignore[no-untyped-def]
    """``r = c + a (sin(omega t), sin(2 omega t) / 2)`` and derivatives.

    Parameters
    ----------
    t : float or ndarray
        Time [s].
    amplitude : float or ndarray
        Half-width ``a`` [m].
    omega : float or ndarray
        Angular rate [rad/s]; the period is ``2 pi / omega``.
    cx, cy : float or ndarray
        Centre [m].

    Returns
    -------
    tuple of float or ndarray
        ``(r_x, r_y, r_x', r_y', r_x'', r_y'')`` [m, m/s, m/s^2].
    """
    a1 = omega * t
    s1 = np.sin(a1)
    c1 = np.cos(a1)
    s2 = 2.0 * s1 * c1
    c2 = c1 * c1 - s1 * s1
    ao = amplitude * omega
    ao2 = ao * omega
    return (
        cx + amplitude * s1,
        cy + 0.5 * amplitude * s2,
        ao * c1,
        ao * c2,
        -ao2 * s1,
        -2.0 * ao2 * s2,
    )


@dataclass(frozen=True)
class Lemniscate:
    """Figure eight of half-width ``amplitude`` about ``(cx, cy)``, period ``2 pi / omega``.

    Parameters
    ----------
    amplitude : float or ndarray, default 5.0
        Half-width [m].
    omega : float or ndarray, default 0.5
        Angular rate [rad/s].
    cx, cy : float or ndarray, default 0.0
        Centre [m].

    Examples
    --------
    >>> float(Lemniscate(amplitude=4.0).evaluate(0.0).dx)
    2.0
    """

    amplitude: ArrayLike = 5.0
    omega: ArrayLike = 0.5
    cx: ArrayLike = 0.0
    cy: ArrayLike = 0.0

    @override
    def evaluate(self, t: ArrayLike) -> RefSample:
        """``r``, ``r'``, ``r''`` at time(s) ``t`` [s] (:meth:`~eeso.references.base.Reference.evaluate`)."""
        return RefSample(*lemniscate(t, self.amplitude, self.omega, self.cx, self.cy))
