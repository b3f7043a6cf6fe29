"""``jitable``: mark an elementwise kernel as compilable by the compiled backend.

A ``jitable`` function stays an ordinary Python function (the NumPy engine calls it with
arrays) and is compiled by Numba when a jitted function calls it, so every backend runs
the same source. Without Numba installed the decorator does nothing.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])

_register: Any
try:
    from numba.extending import register_jitable as _register
except ImportError:  # pragma: no cover - numba is a dependency; this keeps the import optional
    _register = None


def jitable(fn: F) -> F:
    """Register ``fn`` with Numba (if available) and return it unchanged."""
    if _register is None:
        return fn
    _register(fn)
    return fn
