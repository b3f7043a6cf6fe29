"""Enhanced ESO (eq. 20): measures the tracking error, ``z3`` estimates ``D - r''``."""

from __future__ import annotations

from dataclasses import dataclass

from eeso._types import ArrayLike
from eeso.references.base import RefSample


@dataclass(frozen=True)
class EESO:
    """Linear ESO on ``y = p - r``; ``z1 -> p - r``, ``z2 -> p' - r'``, ``z3 -> D - r''``.

    ``D - r''`` is the paper's *negative* disturbance (total minus the favourable
    ``D_r = r''`` of the reference system, eq. 17); no derivative of ``r`` is needed.
    """

    name: str = "eeso"

    def output(self, px: ArrayLike, py: ArrayLike, ref: RefSample) -> tuple[ArrayLike, ArrayLike]:
        return px - ref.x, py - ref.y

    def target(self, dx: ArrayLike, dy: ArrayLike, ref: RefSample) -> tuple[ArrayLike, ArrayLike]:
        return dx - ref.ddx, dy - ref.ddy
