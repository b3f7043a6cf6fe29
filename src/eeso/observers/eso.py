"""Conventional ESO (eq. 16): measures the heading point, ``z3`` estimates ``D``."""

from __future__ import annotations

from dataclasses import dataclass

from eeso._types import ArrayLike
from eeso.references.base import RefSample


@dataclass(frozen=True)
class ESO:
    """Linear ESO on ``y = p``; ``z1 -> p``, ``z2 -> p'``, ``z3 -> D``."""

    name: str = "eso"

    def output(self, px: ArrayLike, py: ArrayLike, ref: RefSample) -> tuple[ArrayLike, ArrayLike]:
        return px, py

    def target(self, dx: ArrayLike, dy: ArrayLike, ref: RefSample) -> tuple[ArrayLike, ArrayLike]:
        return dx, dy
