"""Constant disturbance ``d(t) = value``."""

from __future__ import annotations

from dataclasses import dataclass

from eeso._jit import jitable
from eeso._types import ArrayLike, override


@jitable
def constant(t, value):  # type: ignore[no-untyped-def]
    """``d(t) = value``, broadcast to the shape of ``t``.

    Parameters
    ----------
    t : float or ndarray
        Time [s].
    value : float or ndarray
        The constant [m/s^2 on ``d_v``, rad/s^2 on ``d_w``].

    Returns
    -------
    float or ndarray
        ``value`` for every ``t``.

    Examples
    --------
    >>> import numpy as np
    >>> constant(np.zeros(3), 2.5)
    array([2.5, 2.5, 2.5])
    """
    return value + 0.0 * t


@dataclass(frozen=True)
class Constant:
    """``d(t) = value``.

    Parameters
    ----------
    value : float or ndarray, default 0.0
        The constant [m/s^2 on ``d_v``, rad/s^2 on ``d_w``]; an array gives one per robot.

    Examples
    --------
    >>> float(Constant(0.3).evaluate(10.0))
    0.3
    """

    value: ArrayLike = 0.0

    @override
    def evaluate(self, t: ArrayLike) -> ArrayLike:
        """The disturbance at time(s) ``t`` [s] (:meth:`~eeso.disturbances.base.Disturbance.evaluate`)."""
        return constant(t, self.value)
