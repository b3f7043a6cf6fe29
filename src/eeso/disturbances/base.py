"""Acceleration-level disturbances ``d_v(t)``, ``d_w(t)``: protocol and sums."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from eeso._types import ArrayLike


class Disturbance(Protocol):
    """A disturbance signal: ``evaluate(t)`` returns its value (broadcast over the batch)."""

    def evaluate(self, t: ArrayLike) -> ArrayLike: ...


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

    def evaluate(self, t: ArrayLike) -> ArrayLike:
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
