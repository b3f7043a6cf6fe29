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


def is_kernel(fn: Callable[..., Any]) -> bool:
    """Whether ``fn`` is a kernel the engines rebind.

    That is eeso's own or a user's ``jitable`` kernel (e.g. an observer registered from
    outside the package).
    """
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
