"""``jitable``: mark an elementwise kernel as compilable by the compiled backend.

A ``jitable`` function stays an ordinary Python function: the NumPy engine calls it with
arrays, and the compiled engine (:mod:`eeso.sim.numba_engine`) compiles a copy of the very
same source inside its loop, so every backend runs one implementation. Marking costs
nothing at import (Numba is imported only by the compiled engine); call
:func:`register_all` before compiling your own ``numba.njit`` code that calls eeso kernels.

The column primitives (:func:`take`, :func:`put`, :func:`add`, :func:`add_row`) are the
indexing a kernel does through its robot column ``i``: an integer (one robot), a NumPy
index (the NumPy engine's robots at once), or, compiled, a block ``(nb, i0)``: robots
``i0 .. i0 + nb - 1``, held in columns ``0 .. nb - 1`` of the block's work array, one loop
over them per row (LLVM vectorises it). A kernel written with them (the input load,
:func:`eeso.sim.schedule.load`) is one source for all three.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])

KERNELS: list[Callable[..., Any]] = []
_registered: set[Callable[..., Any]] = set()
PRIMITIVES: list[Callable[..., Any]] = []  # compiled by their own overloads, never rebound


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

    register_primitives()
    for fn in KERNELS:
        if fn not in _registered:
            register_jitable(fn)
            _registered.add(fn)


def is_kernel(fn: Callable[..., Any]) -> bool:
    """Whether ``fn`` is a kernel the engines rebind.

    That is eeso's own or a user's ``jitable`` kernel (e.g. an observer registered from
    outside the package).
    """
    if any(fn is p for p in PRIMITIVES):  # no ``np``: its compiled forms are registered
        return False
    module = getattr(fn, "__module__", None)  # None for code run with exec()
    return (isinstance(module, str) and module.startswith("eeso.")) or any(fn is k for k in KERNELS)


def rebind(
    fn: Callable[..., Any],
    namespace: Any,
    cache: dict[Callable[..., Any], Callable[..., Any]],
    wrap: Callable[[Callable[..., Any]], Any] = lambda f: f,
) -> Callable[..., Any]:
    """A copy of the kernel ``fn`` whose ``np`` is ``namespace``.

    The eeso kernels it calls are rebound the same way (recursively, memoised in ``cache``),
    then passed to ``wrap``.

    This is how one source serves every engine: the NumPy engine and the compiled engine
    each run the kernels against a namespace that supplies their trigonometry and selects
    (:mod:`eeso.sim.trig`), so both evaluate the very same arithmetic.
    """
    import types

    if fn in cache:
        return cache[fn]
    glb = dict(fn.__globals__)
    glb["np"] = namespace
    for name in fn.__code__.co_names:
        obj = glb.get(name)
        if isinstance(obj, types.FunctionType) and is_kernel(obj):
            glb[name] = rebind(obj, namespace, cache, wrap)
    new = types.FunctionType(fn.__code__, glb, fn.__name__, fn.__defaults__, fn.__closure__)
    new.__qualname__ = fn.__qualname__
    new.__module__ = fn.__module__
    cache[fn] = wrap(new)
    return new


def _primitive(fn: F) -> F:
    PRIMITIVES.append(fn)
    return fn


@_primitive
def take(W, row, i, a, c, col, j):  # type: ignore[no-untyped-def]
    """``W[row, i] = a[c, col, j]``: a table's entry into a work row (``a[c, col]`` if shared)."""
    W[row, i] = a[c, col, j]


@_primitive
def put(a, s, q, g, W, row, i):  # type: ignore[no-untyped-def]
    """``a[s, q, g] = W[row, i]``: a work row into a table (a delay line's slot)."""
    a[s, q, g] = W[row, i]


@_primitive
def add(W, row, i, a, s, q, g):  # type: ignore[no-untyped-def]
    """``W[row, i] += a[s, q, g]``."""
    W[row, i] += a[s, q, g]


@_primitive
def add_row(W, row, i, src):  # type: ignore[no-untyped-def]
    """``W[row, i] += W[src, i]``."""
    W[row, i] += W[src, i]


@functools.cache
def register_primitives() -> None:
    """Register the compiled forms of the column primitives with Numba (once).

    An integer column compiles the plain body; a block ``(nb, i0)`` one loop over its robots
    (the table and delay-line columns ``i0 + t``, the work array's ``t``); a 2-D table is one
    the block's robots share (no robot axis).
    """
    from numba import types
    from numba.extending import overload

    def block(i: Any) -> bool:
        return isinstance(i, types.BaseTuple)

    @overload(take, inline="always")
    def _take(W, row, i, a, c, col, j):  # type: ignore[no-untyped-def]
        if not block(i):
            return take
        return _take_block_shared if a.ndim == 2 else _take_block

    @overload(put, inline="always")
    def _put(a, s, q, g, W, row, i):  # type: ignore[no-untyped-def]
        return _put_block if block(i) else put

    @overload(add, inline="always")
    def _add(W, row, i, a, s, q, g):  # type: ignore[no-untyped-def]
        return _add_block if block(i) else add

    @overload(add_row, inline="always")
    def _add_row(W, row, i, src):  # type: ignore[no-untyped-def]
        return _add_row_block if block(i) else add_row


def _take_block(W, row, i, a, c, col, j):  # type: ignore[no-untyped-def]
    for t in range(i[0]):
        W[row, t] = a[c, col, j[1] + t]


def _take_block_shared(W, row, i, a, c, col, j):  # type: ignore[no-untyped-def]
    value = a[c, col]
    for t in range(i[0]):
        W[row, t] = value


def _put_block(a, s, q, g, W, row, i):  # type: ignore[no-untyped-def]
    for t in range(i[0]):
        a[s, q, g[1] + t] = W[row, t]


def _add_block(W, row, i, a, s, q, g):  # type: ignore[no-untyped-def]
    for t in range(i[0]):
        W[row, t] += a[s, q, g[1] + t]


def _add_row_block(W, row, i, src):  # type: ignore[no-untyped-def]
    for t in range(i[0]):
        W[row, t] += W[src, t]
