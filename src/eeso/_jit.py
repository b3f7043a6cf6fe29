"""``jitable``: mark an elementwise kernel as compilable by the compiled backend.

A ``jitable`` function stays an ordinary Python function: the NumPy engine calls it with
arrays, and the compiled engine (:mod:`eeso.sim.numba_engine`) compiles a copy of the very
same source inside its loop, so every backend runs one implementation. Marking costs
nothing at import (Numba is imported only by the compiled engine); call
:func:`register_all` before compiling your own ``numba.njit`` code that calls eeso kernels.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])

KERNELS: list[Callable[..., Any]] = []
_registered: set[Callable[..., Any]] = set()


def jitable(fn: F) -> F:
    """Mark ``fn`` as a shared kernel and return it unchanged.

    Parameters
    ----------
    fn : callable
        An elementwise function of floats or arrays.

    Returns
    -------
    callable
        ``fn`` itself, listed in :data:`KERNELS`.

    Examples
    --------
    >>> @jitable
    ... def twice(x):
    ...     return 2.0 * x
    >>> twice(1.5), twice in KERNELS
    (3.0, True)
    """
    KERNELS.append(fn)
    return fn


def register_all() -> None:
    """Register every marked kernel with ``numba.extending.register_jitable``.

    Needed only to call eeso kernels from your own jitted functions.

    Examples
    --------
    >>> import numba
    >>> from eeso.model import heading_point
    >>> register_all()
    >>> numba.njit(lambda x, phi: heading_point(x, 0.0, phi, 1.0))(1.0, 0.0)
    (2.0, 0.0)
    """
    from numba.extending import register_jitable

    for fn in KERNELS:
        if fn not in _registered:
            register_jitable(fn)
            _registered.add(fn)
