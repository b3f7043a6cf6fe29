"""Acceleration-level disturbances ``d_v(t)``, ``d_w(t)``: protocol and sums."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from eeso._types import ArrayLike, override


class Disturbance(Protocol):
    """A disturbance signal: ``evaluate(t)`` returns its value (broadcast over the batch).

    Members (:class:`~eeso.disturbances.constant.Constant`,
    :class:`~eeso.disturbances.sine.Sine`, :class:`~eeso.disturbances.step.Step`, :class:`Sum`)
    implement :meth:`evaluate` and inherit its documentation.
    """

    def evaluate(self, t: ArrayLike) -> ArrayLike:
        """The disturbance at time(s) ``t`` [s].

        Parameters
        ----------
        t : float or ndarray
            Time [s]; an array evaluates every time at once.

        Returns
        -------
        float or ndarray
            ``d(t)`` [m/s^2 on ``d_v``, rad/s^2 on ``d_w``], ``t`` broadcast against the
            member's parameters (an array parameter gives one value per robot).
        """
        ...


@dataclass(frozen=True)
class Sum:
    """Sum of disturbance terms; the empty sum is no disturbance.

    Examples
    --------
    >>> from eeso.disturbances import Constant
    >>> float(Sum((Constant(1.0), Constant(2.0))).evaluate(0.0))
    3.0
    """

    terms: tuple[Disturbance, ...] = ()

    @override
    def evaluate(self, t: ArrayLike) -> ArrayLike:
        """The sum of the terms at time(s) ``t`` [s] (:meth:`Disturbance.evaluate`)."""
        total: ArrayLike = 0.0 * np.asarray(t, dtype=float)
        for term in self.terms:
            total = total + term.evaluate(t)
        return total


@dataclass(frozen=True)
class DisturbanceSet:
    """Everything that disturbs the plant, split by how it enters.

    ``v``, ``w``: deterministic additive accelerations ``d_v(t)``, ``d_w(t)``;
    ``ou_v``, ``ou_w``: seeded random (OU) terms added to them; ``slip``: wheel-torque losses.
    """

    v: Sum = Sum()
    w: Sum = Sum()
    ou_v: Sum = Sum()
    ou_w: Sum = Sum()
    slip: Sum = Sum()
