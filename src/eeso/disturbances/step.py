"""Step disturbance."""

from __future__ import annotations

from dataclasses import dataclass

from eeso._jit import jitable
from eeso._types import ArrayLike, override


@jitable
def step(t, amplitude, time):  # type: ignore[no-untyped-def]
    """``d(t) = amplitude`` for ``t >= time``, else 0.

    Parameters
    ----------
    t : float or ndarray
        Time [s].
    amplitude : float or ndarray
        Value after the step [m/s^2 on ``d_v``, rad/s^2 on ``d_w``].
    time : float or ndarray
        Step time [s].

    Returns
    -------
    float or ndarray
        ``d(t)``.
    """
    return amplitude * (t >= time)


@dataclass(frozen=True)
class Step:
    """``d(t) = amplitude`` for ``t >= time``, 0 before.

    Parameters
    ----------
    amplitude : float or ndarray, default 0.0
        Value after the step [m/s^2 on ``d_v``, rad/s^2 on ``d_w``].
    time : float or ndarray, default 0.0
        Step time [s].

    Examples
    --------
    >>> float(Step(2.0, 1.0).evaluate(1.5))
    2.0
    """

    amplitude: ArrayLike = 0.0
    time: ArrayLike = 0.0

    @override
    def evaluate(self, t: ArrayLike) -> ArrayLike:
        """The disturbance at time(s) ``t`` [s]; see :func:`step`."""
        return step(t, self.amplitude, self.time)
