"""The shared kernels compiled by Numba: their ``np`` namespace and the compile options.

:func:`scalar` returns the compiled-engine copy of a ``jitable`` kernel: the same source,
re-bound (:func:`eeso._jit.rebind`) to :func:`jit_namespace`, where ``sin``/``cos``/``mod``
are the branch-free kernels of :mod:`eeso.sim.trig` and ``where`` is a scalar select, and
registered with Numba to be inlined into its caller. Importing this module imports Numba.
"""

from __future__ import annotations

import functools
import types
from typing import Any

import numpy as np
from numba.extending import register_jitable

from eeso._jit import rebind, register_primitives
from eeso.sim import trig

# No FMA contraction or reciprocal rewrites: every robot rounds alike, whatever its batch
# position (a vectorised body and its scalar remainder loop may contract differently).
FASTMATH = {"nsz"}
JIT_OPTIONS = {"forceinline": True, "fastmath": FASTMATH, "error_model": "numpy"}

_CACHE: dict[Any, Any] = {}
register_primitives()  # the column primitives the kernels index through (eeso._jit.take)


def _inline(fn: Any) -> Any:
    register_jitable(**JIT_OPTIONS)(fn)
    return fn


@_inline
def select(cond, a, b):  # type: ignore[no-untyped-def]
    """Scalar ``np.where``: ``a`` where ``cond`` else ``b`` (LLVM emits a select)."""
    return a if cond else b


@functools.cache
def jit_namespace() -> types.ModuleType:
    """The ``np`` the compiled engine runs the shared kernels against."""
    ns = types.ModuleType("eeso_compiled_engine_np")
    for name in trig.PLAIN_NAMES:
        setattr(ns, name, getattr(np, name))
    ns.where = select  # type: ignore[attr-defined]
    ns.sin = rebind(trig.fast_sin, ns, _CACHE, _inline)  # type: ignore[attr-defined]
    ns.cos = rebind(trig.fast_cos, ns, _CACHE, _inline)  # type: ignore[attr-defined]
    ns.mod = rebind(trig.fast_mod, ns, _CACHE, _inline)  # type: ignore[attr-defined]
    return ns


def scalar(fn: Any) -> Any:
    """The compiled-engine copy of the ``jitable`` kernel ``fn`` (inlined where called)."""
    return rebind(fn, jit_namespace(), _CACHE, _inline)


def rebound() -> list[Any]:
    """Every kernel source compiled so far (for the engine's cache stamp)."""
    return sorted(_CACHE, key=lambda f: f.__module__ + f.__qualname__)


__all__ = ["FASTMATH", "JIT_OPTIONS", "jit_namespace", "rebound", "scalar", "select"]
