"""Constant disturbance."""

from __future__ import annotations

from dataclasses import dataclass

from eeso._jit import jitable
from eeso._types import ArrayLike


@jitable
def constant(t, value):  # type: ignore[no-untyped-def]
    """``d(t) = value``."""
    return value + 0.0 * t


@dataclass(frozen=True)
class Constant:
    """``d(t) = value``."""

    value: ArrayLike = 0.0

    def evaluate(self, t: ArrayLike) -> ArrayLike:
        return constant(t, self.value)
