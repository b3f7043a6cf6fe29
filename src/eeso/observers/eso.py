"""Conventional ESO (eq. 16): measures the heading point, ``z3`` estimates ``D``."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ESO:
    """Linear ESO on ``y = p``; ``z1 -> p``, ``z2 -> p'``, ``z3 -> D``."""

    name: str = "eso"

    reference_weight: float = 0.0  # y = p - reference_weight * r
