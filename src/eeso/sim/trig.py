"""The engines' trigonometry and selects: one sine, one cosine, one ``where`` for every engine.

The shared kernels (:mod:`eeso.model`, :mod:`eeso.sim.kernels`, :mod:`eeso.sim.loop`) call
``np.sin``, ``np.cos``, ``np.mod`` and ``np.where``. Each engine runs them against a
namespace (:func:`eeso._jit.rebind`) in which those names are the branch-free fdlibm
kernels below, so the NumPy engine and the compiled engine evaluate the same arithmetic
(Numba from PyPI has no SVML, so a library ``sin`` would keep LLVM from vectorising the
compiled loop across robots; the polynomial is within 1 ulp of ``np.sin`` on ``|x| < 1e5``).

- :func:`eeso.sim.numpy_engine.numpy_namespace`: for the NumPy engine; ``sin``/``cos`` map :func:`fast_sin`/
  :func:`fast_cos` over arrays (compiled by Numba when it is installed, otherwise the same
  polynomial in NumPy), ``where`` is ``np.where``.
- :func:`eeso.sim.jit.jit_namespace`: for the compiled engine; the same functions inlined,
  ``where`` a scalar select.
"""

from __future__ import annotations

import numpy as np

from eeso._jit import jitable

# fdlibm's kernels on [-pi/4, pi/4], Cody-Waite reduction by pi/2
_PIO2_1 = 1.57079632673412561417e00
_PIO2_2 = 6.07710050630396597660e-11
_PIO2_3 = 2.02226624871116645580e-21
_2_PI = 6.36619772367581382433e-01
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11

# the names the shared kernels take from their ``np`` namespace, besides sin, cos, mod, where
PLAIN_NAMES = (
    "pi", "inf", "nan", "abs", "minimum", "maximum", "sqrt", "floor", "hypot", "arctan2",
    "logical_and", "logical_or", "logical_not", "isfinite", "sign", "power",
)  # fmt: skip


@jitable
def _reduce(x):  # type: ignore[no-untyped-def]
    """``x = n pi/2 + r``, ``|r| <= pi/4``; returns ``(sin r, cos r, n mod 4)``."""
    n = np.floor(x * _2_PI + 0.5)
    r = ((x - n * _PIO2_1) - n * _PIO2_2) - n * _PIO2_3
    z = r * r
    s = r + z * r * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))))
    hz = 0.5 * z
    w = 1.0 - hz
    c = w + (
        ((1.0 - w) - hz) + z * z * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * _C6)))))
    )
    q = n - 4.0 * np.floor(0.25 * n)  # 0, 1, 2, 3
    return s, c, q


@jitable
def fast_sin(x):  # type: ignore[no-untyped-def]
    """``sin x`` without library calls; within 1 ulp of ``np.sin`` for ``|x| < 1e5``.

    Examples
    --------
    >>> abs(float(fast_sin(1.0)) - float(np.sin(1.0))) < 2.3e-16
    True
    """
    s, c, q = _reduce(x)
    v = np.where((q == 0.0) | (q == 2.0), s, c)
    return np.where(q >= 2.0, -v, v)


@jitable
def fast_cos(x):  # type: ignore[no-untyped-def]
    """``cos x`` without library calls; within 1 ulp of ``np.cos`` for ``|x| < 1e5``.

    Examples
    --------
    >>> abs(float(fast_cos(1.0)) - float(np.cos(1.0))) < 2.3e-16
    True
    """
    s, c, q = _reduce(x)
    v = np.where((q == 0.0) | (q == 2.0), c, s)
    return np.where((q == 1.0) | (q == 2.0), -v, v)


@jitable
def fast_mod(a, b):  # type: ignore[no-untyped-def]
    """``np.mod`` for floats via ``floor`` (branch-free)."""
    return a - b * np.floor(a / b)


__all__ = ["PLAIN_NAMES", "fast_cos", "fast_mod", "fast_sin"]
