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
    """``1 - fraction`` inside ``[start, stop)``, 1 outside.

    Parameters
    ----------
    t : float or ndarray
        Time [s].
    start, stop : float or ndarray
        The slip window [s].
    fraction : float or ndarray
        Share of the torque lost, in ``[0, 1]``.

    Returns
    -------
    float or ndarray
        The factor the slipping wheel's torque is multiplied by.

    Examples
    --------
    >>> import numpy as np
    >>> slip_factor(np.array([0.5, 1.0, 1.5, 2.0]), 1.0, 2.0, 0.8)
    array([1. , 0.2, 0.2, 1. ])
    """
    return 1.0 - fraction * (t >= start) * (t < stop)


@dataclass(frozen=True)
class Slip:
    """Torque loss ``fraction`` on ``wheel`` (0 = right, 1 = left) for ``start <= t < stop``.

    Parameters
    ----------
    wheel : int, default 1
        0 for the right wheel, 1 for the left.
    start, stop : float or ndarray, default 0.0
        The slip window [s].
    fraction : float or ndarray, default 0.0
        Share of the torque lost, in ``[0, 1]``.

    Examples
    --------
    >>> round(float(Slip(wheel=1, start=2.0, stop=3.0, fraction=0.8).factor(2.5)), 12)
    0.2
    """

    wheel: int = 1
    start: ArrayLike = 0.0
    stop: ArrayLike = 0.0
    fraction: ArrayLike = 0.0

    def factor(self, t: ArrayLike) -> ArrayLike:
        """Factor on the slipping wheel's torque at ``t``; see :func:`slip_factor`."""
        return slip_factor(t, self.start, self.stop, self.fraction)
