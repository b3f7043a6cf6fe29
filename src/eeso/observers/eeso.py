"""Enhanced ESO (eq. 20): measures the tracking error, ``z3`` estimates ``D - r''``."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class EESO:
    """Linear ESO on ``y = p - r``; ``z1 -> p - r``, ``z2 -> p' - r'``, ``z3 -> D - r''``.

    ``D - r''`` is the paper's *negative* disturbance (total minus the favourable
    ``D_r = r''`` of the reference system, eq. 17); no derivative of ``r`` is needed.
    """

    name: str = "eeso"

    reference_weight: float = 1.0  # y = p - reference_weight * r
