"""Reference trajectories for the heading point: the protocol every member follows."""

from __future__ import annotations

from typing import NamedTuple, Protocol

import numpy as np

from eeso._types import ArrayLike


class RefSample(NamedTuple):
    """Reference ``r`` and its analytic derivatives, component by component.

    Attributes
    ----------
    x, y : float or ndarray
        Position ``r`` [m].
    dx, dy : float or ndarray
        Velocity ``r'`` [m/s].
    ddx, ddy : float or ndarray
        Acceleration ``r''`` [m/s^2].

    Examples
    --------
    >>> RefSample(0.0, 0.0, 0.0, 2.0, 0.0, 0.0).heading
    np.float64(1.5707963267948966)
    """

    x: ArrayLike
    y: ArrayLike
    dx: ArrayLike
    dy: ArrayLike
    ddx: ArrayLike
    ddy: ArrayLike

    @property
    def heading(self) -> ArrayLike:
        """Orientation reference ``phi_r = atan2(r_y', r_x')`` (docs/reference/contracts.md)."""
        return np.arctan2(self.dy, self.dx)


class Reference(Protocol):
    """A reference: ``evaluate(t)`` returns ``r(t), r'(t), r''(t)`` analytically.

    Any object with this method can be used where eeso takes a reference. Members
    (:class:`~eeso.references.circle.Circle`, :class:`~eeso.references.line.Line`, ...)
    implement :meth:`evaluate` and inherit its documentation.
    """

    def evaluate(self, t: ArrayLike) -> RefSample:
        """``r``, ``r'``, ``r''`` at time(s) ``t`` [s].

        Parameters
        ----------
        t : float or ndarray
            Time [s]; an array evaluates every time at once (the batch broadcasts).

        Returns
        -------
        RefSample
            Position, velocity and acceleration of the reference, each shaped as ``t``
            broadcast against the member's parameters.
        """
        ...
