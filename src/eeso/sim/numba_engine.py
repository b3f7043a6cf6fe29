"""The compiled engine: the NumPy engine's loop, compiled by Numba and batched over robots.

The loop calls the same ``jitable`` kernels as :mod:`eeso.sim.numpy_engine`
(:mod:`eeso.sim.kernels`, :mod:`eeso.model`, :mod:`eeso.controllers.base`); only the
transcendental functions differ: the compiled copies of those kernels see a
``numpy`` namespace whose ``sin``, ``cos`` and ``mod`` are branch-free polynomial /
``floor`` versions (:func:`fast_sin`, :func:`fast_cos`, within 1 ulp of NumPy's on
``|x| < 1e5``), so that LLVM can vectorise the loop across robots (Numba from PyPI has
no SVML). Trigonometry of one angle used by several kernels is computed once (the
kernels are inlined and common subexpressions merged).

Layout: structure of arrays, robots on the last (contiguous) axis; the batch is cut in
blocks of :data:`BLOCK` robots, run in parallel (``prange``) over the cores. Each block is
copied into one local work array ``W`` (``W_ROWS x BLOCK``, rows ``W_*``) whose row stride
is a compile-time constant, so LLVM can prove that the branch-free loops over the robots
of a block (gather the inputs, one controller sample, the RK4 steps) carry no memory
dependence and vectorises them (packed ``*pd`` instructions); with the state in argument
arrays of runtime stride it could not, and emitted scalar code. A batch of one robot runs
the same bodies without the loops (:func:`_advance_one_py`). The controller kind is
uniform over the batch: one copy of the sample loop per kind, no per-robot branch.

Inputs: a shared circle / lemniscate / line reference and shared constant / sine / step
disturbances (the paper's case) are evaluated in compiled code by the same ``jitable``
functions :class:`~eeso.sim.inputs.InputStream` uses (:func:`_analytic_inputs`, in
chunks of :data:`STREAM_CHUNK` samples); anything else (splines, OU, slip, sensor noise or
bias, per-robot reference or disturbance parameters) comes from ``InputStream`` as for the
NumPy engine. Inputs that the whole batch shares are passed without a robot axis (one
compiled variant per combination).

Outputs: the full record (every ``every``-th sample) and, always, the streaming
metric accumulators of :mod:`eeso.sim.streaming`, whose memory does not depend on the
number of steps. Compiled code is cached on disk (``cache=True``); :func:`warmup`
compiles (or loads) it and returns the seconds it took.
"""

from __future__ import annotations

import hashlib
import inspect
import math
import time
import types
from pathlib import Path
from typing import Any

import numba
import numpy as np
from numba import njit, prange
from numba.extending import overload, register_jitable

from eeso import model as _model
from eeso._types import FloatArray
from eeso.disturbances.constant import constant as _constant
from eeso.disturbances.sine import sine as _sine
from eeso.disturbances.step import step as _step
from eeso.references.circle import circle as _circle
from eeso.references.lemniscate import lemniscate as _lemniscate
from eeso.references.line import line as _line
from eeso.sim import kernels as _kernels
from eeso.sim import streaming as ST
from eeso.sim.inputs import InputStream
from eeso.sim.numpy_engine import N_ROWS, finish_trace
from eeso.sim.plan import Plan, per_robot
from eeso.sim.trace import Trace

BLOCK = 32  # robots per parallel work item (one work array W of W_ROWS x BLOCK floats)
FASTMATH = {
    "nsz"
}  # no FMA contraction or reciprocal rewrites: every robot rounds alike, whatever its batch

JIT_OPTIONS = {"forceinline": True, "fastmath": FASTMATH, "error_model": "numpy"}


def _inlined(fn: Any) -> Any:
    """Register ``fn`` for the compiled engine: inlined into its caller (LLVM
    ``alwaysinline``), fast-math flags as :data:`FASTMATH`, no division-by-zero checks."""
    register_jitable(**JIT_OPTIONS)(fn)
    return fn


# ---------------------------------------------------------------------------------------
# vectorisable trigonometry (fdlibm's kernels on [-pi/4, pi/4], Cody-Waite reduction)
_PIO2_1 = 1.57079632673412561417e00
_PIO2_2 = 6.07710050630396597660e-11
_PIO2_3 = 2.02226624871116645580e-21
_2_PI = 6.36619772367581382433e-01
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11


@_inlined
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


@_inlined
def fast_sin(x):  # type: ignore[no-untyped-def]
    """``sin x`` without library calls (vectorises); within 1 ulp of ``np.sin`` for ``|x| < 1e5``."""
    s, c, q = _reduce(x)
    v = s if (q == 0.0) | (q == 2.0) else c
    return -v if q >= 2.0 else v


@_inlined
def fast_cos(x):  # type: ignore[no-untyped-def]
    """``cos x`` without library calls (vectorises); within 1 ulp of ``np.cos`` for ``|x| < 1e5``."""
    s, c, q = _reduce(x)
    v = c if (q == 0.0) | (q == 2.0) else s
    return -v if (q == 1.0) | (q == 2.0) else v


@_inlined
def fast_mod(a, b):  # type: ignore[no-untyped-def]
    """``np.mod`` for floats via ``floor`` (vectorises)."""
    return a - b * np.floor(a / b)


# ---------------------------------------------------------------------------------------
# the shared kernels, compiled against that namespace (same source, same arithmetic)
_FAST_NP = types.ModuleType("eeso_fast_numpy")
for _name in ("pi", "inf", "nan", "abs", "minimum", "maximum", "sqrt", "floor", "hypot", "arctan2"):
    setattr(_FAST_NP, _name, getattr(np, _name))
_FAST_NP.sin = fast_sin  # type: ignore[attr-defined]
_FAST_NP.cos = fast_cos  # type: ignore[attr-defined]
_FAST_NP.mod = fast_mod  # type: ignore[attr-defined]
_REBOUND: dict[Any, Any] = {}


def _rebind(fn: Any) -> Any:
    """A copy of the ``jitable`` kernel ``fn`` (and of the eeso kernels it calls) whose
    ``np`` is the vectorisable namespace; registered with Numba."""
    if fn in _REBOUND:
        return _REBOUND[fn]
    glb = dict(fn.__globals__)
    glb["np"] = _FAST_NP
    for name in fn.__code__.co_names:
        obj = glb.get(name)
        if isinstance(obj, types.FunctionType) and obj.__module__.startswith("eeso."):
            glb[name] = _rebind(obj)
    new = types.FunctionType(fn.__code__, glb, fn.__name__, fn.__defaults__, fn.__closure__)
    new.__qualname__ = fn.__qualname__
    _REBOUND[fn] = _inlined(new)
    return new


rk4_step = _rebind(_kernels.rk4_step)
observer_control = _rebind(_kernels.observer_control)
ideal_control = _rebind(_kernels.ideal_control)
actuate = _rebind(_kernels.actuate)
observer_input = _rebind(_kernels.observer_input)
estimate_target = _rebind(_kernels.estimate_target)
heading_point = _rebind(_model.heading_point)
wrap_angle = _rebind(_model.wrap_angle)
accumulate = _rebind(ST.accumulate)
circle = _rebind(_circle)
lemniscate = _rebind(_lemniscate)
line = _rebind(_line)
constant = _rebind(_constant)
sine = _rebind(_sine)
step = _rebind(_step)


def _source_stamp() -> str:
    """Hash of every kernel the compiled code inlines (Numba's cache only watches this file)."""
    h = hashlib.sha256(numba.__version__.encode())
    for fn in sorted(_REBOUND, key=lambda f: f.__module__ + f.__qualname__):
        h.update(inspect.getsource(fn).encode())
    for mod in (ST,):
        h.update(inspect.getsource(mod).encode())
    return h.hexdigest()[:16]


def _guard_cache() -> None:
    """Drop this module's cached machine code when a kernel it inlines has changed."""
    cache_dir = Path(__file__).parent / "__pycache__"
    stamp_file = cache_dir / "numba_engine.stamp"
    stamp = _source_stamp()
    try:
        if stamp_file.exists() and stamp_file.read_text() == stamp:
            return
        for f in cache_dir.glob("numba_engine.*.nb[ic]"):
            f.unlink()
        cache_dir.mkdir(exist_ok=True)
        stamp_file.write_text(stamp)
    except OSError:  # pragma: no cover - read-only install: Numba falls back to its own dir
        pass


_guard_cache()


# ---------------------------------------------------------------------------------------
# input access: shared inputs have no robot axis (one compiled variant per combination)
def _at(a, c, j, i):  # type: ignore[no-untyped-def]
    return a[c, j] if a.ndim == 2 else a[c, j, i]


@overload(_at, inline="always")
def _at_ol(a, c, j, i):  # type: ignore[no-untyped-def]
    if a.ndim == 2:
        return lambda a, c, j, i: a[c, j]
    return lambda a, c, j, i: a[c, j, i]


def _at1(a, c, i):  # type: ignore[no-untyped-def]
    return a[c] if a.ndim == 1 else a[c, i]


@overload(_at1, inline="always")
def _at1_ol(a, c, i):  # type: ignore[no-untyped-def]
    if a.ndim == 1:
        return lambda a, c, i: a[c]
    return lambda a, c, i: a[c, i]


def _fill(W, row, nb, a, c, q, i0):  # type: ignore[no-untyped-def]
    """``W[row, :nb] = a[c, q]`` (shared input) or ``a[c, q, i0 : i0 + nb]`` (per robot)."""


@overload(_fill, inline="always")
def _fill_ol(W, row, nb, a, c, q, i0):  # type: ignore[no-untyped-def]
    if a.ndim == 2:

        def shared(W, row, nb, a, c, q, i0):  # type: ignore[no-untyped-def]
            value = a[c, q]
            for i in range(nb):
                W[row, i] = value

        return shared

    def per_robot(W, row, nb, a, c, q, i0):  # type: ignore[no-untyped-def]
        for i in range(nb):
            W[row, i] = a[c, q, i0 + i]

    return per_robot


def _fill1(W, row, nb, a, c, i0):  # type: ignore[no-untyped-def]
    """:func:`_fill` for an input without a component axis (``(C,)`` or ``(C, n)``)."""


@overload(_fill1, inline="always")
def _fill1_ol(W, row, nb, a, c, i0):  # type: ignore[no-untyped-def]
    if a.ndim == 1:

        def shared(W, row, nb, a, c, i0):  # type: ignore[no-untyped-def]
            value = a[c]
            for i in range(nb):
                W[row, i] = value

        return shared

    def per_robot(W, row, nb, a, c, i0):  # type: ignore[no-untyped-def]
        for i in range(nb):
            W[row, i] = a[c, i0 + i]

    return per_robot


@_inlined
def _nanif(bad, value):  # type: ignore[no-untyped-def]
    return np.nan if bad else value


# parameter rows of P (one column per robot)
P_ROBOT, P_MODEL, P_KP, P_KD, P_STEP, P_LIMIT, P_SPEED, P_AD, P_BD = (
    0,
    5,
    10,
    11,
    12,
    13,
    14,
    15,
    51,
)
N_PARAMS = 75
# state rows of S
S_Z, S_TAU, S_TP = 5, 11, 13
N_STATE = 15

# Rows of a block's work array W, ``(W_ROWS, BLOCK)``: everything the per-robot loops
# touch lives in this one array of compile-time row stride, so LLVM can prove that the
# loops over robots carry no memory dependence and vectorises them (packed ``*pd`` code).
W_ACC = 0  # the N_ACC streaming accumulators (rows 0 .. 15, as in eeso.sim.streaming)
W_DIV = ST.N_ACC  # divergence step (-1: not diverged)
W_S = W_DIV + 1  # the N_STATE state rows
W_P = W_S + N_STATE  # the N_PARAMS parameter rows
W_M = W_P + N_PARAMS  # measured pose (3)
W_REF = W_M + 3  # reference sample (6)
W_PHIR = W_REF + 6  # orientation reference
W_SLIP = W_PHIR + 1  # slip factors (2)
W_D = W_SLIP + 2  # d_v at the 3 stage times of one RK4 step, then d_w (6)
W_OUT = W_D + 6  # the N_ROWS record values of the sample
W_ROWS = W_OUT + N_ROWS


@_inlined
def _obs_row(W, r, i, z0, z1, z2, z3, z4, z5, u0, u1, u2, u3):  # type: ignore[no-untyped-def]
    """Row ``r`` of ``Ad z + Bd [U; y]`` (``Ad``, ``Bd`` row-major in the parameter rows)."""
    a = W_P + P_AD + 6 * r
    b = W_P + P_BD + 4 * r
    return (
        W[a, i] * z0 + W[a + 1, i] * z1 + W[a + 2, i] * z2 + W[a + 3, i] * z3
        + W[a + 4, i] * z4 + W[a + 5, i] * z5
        + W[b, i] * u0 + W[b + 1, i] * u1 + W[b + 2, i] * u2 + W[b + 3, i] * u3
    )  # fmt: skip


@_inlined
def _sample(W, i, k, tk, init, steady_k, thr2, w_out, w_vel, w_ff, applied, ideal):  # type: ignore[no-untyped-def]
    """One controller sample of robot ``i`` of the block: control, actuation, record values,
    divergence check, streaming metrics, observer update and held torques, all in ``W``.
    ``ideal`` is uniform over the batch (a constant in each compiled copy of this body)."""
    x, y, phi, v, w = W[W_S, i], W[W_S + 1, i], W[W_S + 2, i], W[W_S + 3, i], W[W_S + 4, i]
    m, j, r, R = W[W_P, i], W[W_P + 1, i], W[W_P + 2, i], W[W_P + 3, i]
    nm, nj, nr, nR, nl = (
        W[W_P + P_MODEL, i], W[W_P + P_MODEL + 1, i], W[W_P + P_MODEL + 2, i],
        W[W_P + P_MODEL + 3, i], W[W_P + P_MODEL + 4, i],
    )  # fmt: skip
    kp, kd = W[W_P + P_KP, i], W[W_P + P_KD, i]
    mx, my, mphi = W[W_M, i], W[W_M + 1, i], W[W_M + 2, i]
    rx, ry = W[W_REF, i], W[W_REF + 1, i]
    rdx, rdy = W[W_REF + 2, i], W[W_REF + 3, i]
    rddx, rddy = W[W_REF + 4, i], W[W_REF + 5, i]
    dv0, dw0 = W[W_D, i], W[W_D + 3, i]
    zs = W_S + S_Z
    z0, z1, z2, z3, z4, z5 = (
        W[zs, i],
        W[zs + 1, i],
        W[zs + 2, i],
        W[zs + 3, i],
        W[zs + 4, i],
        W[zs + 5, i],
    )
    if ideal:
        ux, uy, tr, tl = ideal_control(
            x, y, phi, v, w, dv0, dw0, rx, ry, rdx, rdy, rddx, rddy, kp, kd, m, j, r, R, nl
        )
        yx = yy = 0.0
    else:
        pmx, pmy = heading_point(mx, my, mphi, nl)
        z0 = pmx - w_out * rx if init else z0
        z1 = pmy - w_out * ry if init else z1
        ux, uy, tr, tl, yx, yy = observer_control(
            mx, my, mphi, rx, ry, rdx, rdy, rddx, rddy, z2, z3, z4, z5,
            kp, kd, w_out, w_vel, w_ff, nm, nj, nr, nR, nl,
        )  # fmt: skip
    tr, tl = actuate(
        tr, tl, W[W_S + S_TAU, i], W[W_S + S_TAU + 1, i], v, w, W[W_P + P_STEP, i],
        W[W_P + P_LIMIT, i], W[W_P + P_SPEED, i], r, R,
    )  # fmt: skip
    if ideal:
        uox = uoy = np.nan
    else:
        uox, uoy = observer_input(mphi, tr, tl, ux, uy, applied, nm, nj, nr, nR, nl)
    px, py = heading_point(x, y, phi, nl)  # the tracked point: controller's l
    ex, ey = px - rx, py - ry
    e2 = ex * ex + ey * ey
    d_old = W[W_DIV, i]
    bad = (not (e2 < thr2)) and d_old < 0
    W[W_DIV, i] = k if bad else d_old
    valid = d_old < 0 and not bad
    s0, s1 = W[W_SLIP, i], W[W_SLIP + 1, i]
    tr_p, tl_p = tr * s0, tl * s1
    o = W_OUT
    W[o, i] = _nanif(bad, x)
    W[o + 1, i] = _nanif(bad, y)
    W[o + 2, i] = _nanif(bad, phi)
    W[o + 3, i] = _nanif(bad, v)
    W[o + 4, i] = _nanif(bad, w)
    W[o + 5, i] = _nanif(bad, mx)
    W[o + 6, i] = _nanif(bad, my)
    W[o + 7, i] = _nanif(bad, mphi)
    W[o + 8, i] = _nanif(bad, ux)
    W[o + 9, i] = _nanif(bad, uy)
    W[o + 10, i] = _nanif(bad, uox)
    W[o + 11, i] = _nanif(bad, uoy)
    W[o + 12, i] = _nanif(bad, tr)
    W[o + 13, i] = _nanif(bad, tl)
    W[o + 14, i] = _nanif(bad, np.nan if ideal else z0)
    W[o + 15, i] = _nanif(bad, np.nan if ideal else z1)
    W[o + 16, i] = _nanif(bad, z2)
    W[o + 17, i] = _nanif(bad, z3)
    W[o + 18, i] = _nanif(bad, z4)
    W[o + 19, i] = _nanif(bad, z5)
    W[o + 20, i] = _nanif(bad, s0)
    W[o + 21, i] = _nanif(bad, s1)
    W[o + 22, i] = _nanif(bad, dv0)
    W[o + 23, i] = _nanif(bad, dw0)
    tx, ty = estimate_target(
        phi, v, w, tr_p, tl_p, dv0, dw0, uox, uoy, rddx, rddy, w_out, m, j, r, R, nl
    )
    accumulate(
        W, i, k, tk, valid, bad, steady_k, e2, tr, tl, z4 - tx, z5 - ty,
        wrap_angle(phi - W[W_PHIR, i]),
    )  # fmt: skip
    if ideal:
        n0 = n1 = n2 = n3 = n4 = n5 = np.nan
    else:
        n0 = _obs_row(W, 0, i, z0, z1, z2, z3, z4, z5, uox, uoy, yx, yy)
        n1 = _obs_row(W, 1, i, z0, z1, z2, z3, z4, z5, uox, uoy, yx, yy)
        n2 = _obs_row(W, 2, i, z0, z1, z2, z3, z4, z5, uox, uoy, yx, yy)
        n3 = _obs_row(W, 3, i, z0, z1, z2, z3, z4, z5, uox, uoy, yx, yy)
        n4 = _obs_row(W, 4, i, z0, z1, z2, z3, z4, z5, uox, uoy, yx, yy)
        n5 = _obs_row(W, 5, i, z0, z1, z2, z3, z4, z5, uox, uoy, yx, yy)
    W[W_S, i] = _nanif(bad, x)
    W[W_S + 1, i] = _nanif(bad, y)
    W[W_S + 2, i] = _nanif(bad, phi)
    W[W_S + 3, i] = _nanif(bad, v)
    W[W_S + 4, i] = _nanif(bad, w)
    W[zs, i] = _nanif(bad, n0)
    W[zs + 1, i] = _nanif(bad, n1)
    W[zs + 2, i] = _nanif(bad, n2)
    W[zs + 3, i] = _nanif(bad, n3)
    W[zs + 4, i] = _nanif(bad, n4)
    W[zs + 5, i] = _nanif(bad, n5)
    W[W_S + S_TAU, i] = tr
    W[W_S + S_TAU + 1, i] = tl
    W[W_S + S_TP, i] = tr_p
    W[W_S + S_TP + 1, i] = tl_p


@_inlined
def _plant(W, i, h):  # type: ignore[no-untyped-def]
    """One RK4 step of robot ``i`` of the block (torque held, ``d`` in the stage rows)."""
    x, y, phi, v, w = rk4_step(
        W[W_S, i], W[W_S + 1, i], W[W_S + 2, i], W[W_S + 3, i], W[W_S + 4, i],
        W[W_S + S_TP, i], W[W_S + S_TP + 1, i],
        W[W_D, i], W[W_D + 1, i], W[W_D + 2, i], W[W_D + 3, i], W[W_D + 4, i], W[W_D + 5, i],
        h, W[W_P, i], W[W_P + 1, i], W[W_P + 2, i], W[W_P + 3, i],
    )  # fmt: skip
    W[W_S, i] = x
    W[W_S + 1, i] = y
    W[W_S + 2, i] = phi
    W[W_S + 3, i] = v
    W[W_S + 4, i] = w


def _advance_py(  # type: ignore[no-untyped-def]
    k0, size, S, ring, div, A, rec, rows, P, ref, dv, dw, noise, slip, phir, flags, n_steps, ts, h,
    plant_steps, delay, thr2, steady_from,
):  # fmt: skip
    """Advance every robot over samples ``k0 .. k0 + size - 1`` (one chunk of inputs).

    ``rows[c]`` is the record row of sample ``c`` (the last row of ``rec`` is scratch:
    not copied); ``flags = (ideal, z1_from_measurement, w_out, w_vel, w_ff, applied)``.
    Each block of robots is copied into its work array ``W``, stepped there (per sample:
    a gather loop for the inputs, the sample loop, the record copy, the RK4 loops) and
    copied back.
    """
    ideal = flags[0] > 0.5
    z1_meas = flags[1] > 0.5
    w_out, w_vel, w_ff, applied = flags[2], flags[3], flags[4], flags[5]
    n = S.shape[1]
    nblocks = (n + BLOCK - 1) // BLOCK
    d1 = delay + 1
    scratch = rec.shape[0] - 1
    for b in prange(nblocks):
        i0 = b * BLOCK
        nb = min(n, i0 + BLOCK) - i0
        W = np.empty((W_ROWS, BLOCK + 8))  # padded: rows spread over the cache sets
        alive = 0
        for i in range(nb):
            for q in range(ST.N_ACC):
                W[W_ACC + q, i] = A[q, i0 + i]
            W[W_DIV, i] = div[i0 + i]
            alive += div[i0 + i] < 0
            for q in range(N_STATE):
                W[W_S + q, i] = S[q, i0 + i]
            for q in range(N_PARAMS):
                W[W_P + q, i] = P[q, i0 + i]
        for c in range(size if alive > 0 else 0):
            k = k0 + c
            slot = k % d1
            ms = (k - delay) % d1 if k >= delay else 0
            init = z1_meas and (k == 0) and not ideal
            tk = k * ts
            steady_k = tk >= steady_from - 1e-12
            # gather this sample's inputs into W (loops that touch W and one input only)
            if delay == 0:
                for q in range(3):
                    _fill(W, W_M + q, nb, noise, c, q, i0)
                for i in range(nb):
                    W[W_M, i] += W[W_S, i]
                    W[W_M + 1, i] += W[W_S + 1, i]
                    W[W_M + 2, i] += W[W_S + 2, i]
            else:
                for i in range(nb):
                    g = i0 + i
                    ring[slot, 0, g] = W[W_S, i]
                    ring[slot, 1, g] = W[W_S + 1, i]
                    ring[slot, 2, g] = W[W_S + 2, i]
                    W[W_M, i] = ring[ms, 0, g] + _at(noise, c, 0, g)
                    W[W_M + 1, i] = ring[ms, 1, g] + _at(noise, c, 1, g)
                    W[W_M + 2, i] = ring[ms, 2, g] + _at(noise, c, 2, g)
            for q in range(6):
                _fill(W, W_REF + q, nb, ref, c, q, i0)
            _fill1(W, W_PHIR, nb, phir, c, i0)
            _fill(W, W_SLIP, nb, slip, c, 0, i0)
            _fill(W, W_SLIP + 1, nb, slip, c, 1, i0)
            for q in range(3):
                _fill(W, W_D + q, nb, dv, c, q, i0)
                _fill(W, W_D + 3 + q, nb, dw, c, q, i0)
            for i in range(nb):  # IDEAL: a compile-time constant of this variant
                _sample(W, i, k, tk, init, steady_k, thr2, w_out, w_vel, w_ff, applied, IDEAL)
            row = rows[c]
            if row != scratch:
                for q in range(N_ROWS):
                    for i in range(nb):
                        rec[row, q, i0 + i] = W[W_OUT + q, i]
            if k == n_steps:
                break
            for p in range(plant_steps):
                if p > 0:
                    for q in range(3):
                        _fill(W, W_D + q, nb, dv, c, 2 * p + q, i0)
                        _fill(W, W_D + 3 + q, nb, dw, c, 2 * p + q, i0)
                for i in range(nb):
                    _plant(W, i, h)
            alive = 0
            for i in range(nb):
                alive += W[W_DIV, i] < 0
            if alive == 0:
                break  # every robot of the block diverged: the rest of its record stays NaN
        for i in range(nb):
            for q in range(ST.N_ACC):
                A[q, i0 + i] = W[W_ACC + q, i]
            div[i0 + i] = np.int64(W[W_DIV, i])
            for q in range(N_STATE):
                S[q, i0 + i] = W[W_S + q, i]


def _advance_one_py(  # type: ignore[no-untyped-def]
    k0, size, S, ring, div, A, rec, rows, P, ref, dv, dw, noise, slip, phir, flags, n_steps, ts, h,
    plant_steps, delay, thr2, steady_from,
):  # fmt: skip
    """:func:`_advance_py` for one robot (``n = 1``, every input shared): the same sample and
    RK4 bodies without the loops over robots, whose set-up costs more than one robot's work."""
    ideal = flags[0] > 0.5
    z1_meas = flags[1] > 0.5
    w_out, w_vel, w_ff, applied = flags[2], flags[3], flags[4], flags[5]
    d1 = delay + 1
    scratch = rec.shape[0] - 1
    W = np.empty((W_ROWS, 1))
    for q in range(ST.N_ACC):
        W[W_ACC + q, 0] = A[q, 0]
    W[W_DIV, 0] = div[0]
    for q in range(N_STATE):
        W[W_S + q, 0] = S[q, 0]
    for q in range(N_PARAMS):
        W[W_P + q, 0] = P[q, 0]
    for c in range(size if div[0] < 0 else 0):
        k = k0 + c
        init = z1_meas and (k == 0) and not ideal
        tk = k * ts
        steady_k = tk >= steady_from - 1e-12
        slot = k % d1
        ms = (k - delay) % d1 if k >= delay else 0
        for q in range(3):
            ring[slot, q, 0] = W[W_S + q, 0]
        for q in range(3):
            W[W_M + q, 0] = ring[ms, q, 0] + noise[c, q]
        for q in range(6):
            W[W_REF + q, 0] = ref[c, q]
        W[W_PHIR, 0] = phir[c]
        W[W_SLIP, 0] = slip[c, 0]
        W[W_SLIP + 1, 0] = slip[c, 1]
        for q in range(3):
            W[W_D + q, 0] = dv[c, q]
            W[W_D + 3 + q, 0] = dw[c, q]
        _sample(W, 0, k, tk, init, steady_k, thr2, w_out, w_vel, w_ff, applied, IDEAL)
        row = rows[c]
        if row != scratch:
            for q in range(N_ROWS):
                rec[row, q, 0] = W[W_OUT + q, 0]
        if k == n_steps:
            break
        for p in range(plant_steps):
            if p > 0:
                for q in range(3):
                    W[W_D + q, 0] = dv[c, 2 * p + q]
                    W[W_D + 3 + q, 0] = dw[c, 2 * p + q]
            _plant(W, 0, h)
        if W[W_DIV, 0] >= 0:
            break  # diverged: the rest of the record stays NaN
    for q in range(ST.N_ACC):
        A[q, 0] = W[W_ACC + q, 0]
    div[0] = np.int64(W[W_DIV, 0])
    for q in range(N_STATE):
        S[q, 0] = W[W_S + q, 0]


IDEAL = False  # rebound per compiled variant (see _variant)


def _variant(fn: Any, ideal: bool, parallel: bool) -> Any:
    """A compiled copy of the kernel ``fn`` for one controller kind (``IDEAL`` a constant).

    The kind is uniform over a batch; fixing it at compile time keeps the robot loop free
    of a per-robot branch (and a ``prange`` holding both sample loops ran on one thread).
    """
    glb = dict(fn.__globals__)
    glb["IDEAL"] = ideal
    new = types.FunctionType(fn.__code__, glb, fn.__name__, fn.__defaults__, fn.__closure__)
    new.__qualname__ = f"{fn.__qualname__}_{'ideal' if ideal else 'observer'}"
    return njit(parallel=parallel, cache=True, fastmath=FASTMATH, error_model="numpy")(new)


_KERNELS = {
    (kind, ideal): _variant(fn, ideal, kind == "par")
    for kind, fn in (("one", _advance_one_py), ("ser", _advance_py), ("par", _advance_py))
    for ideal in (False, True)
}


# ---------------------------------------------------------------------------------------
# exogenous inputs computed in compiled code (analytic references, deterministic
# disturbances shared by the batch): the same jitable functions InputStream evaluates
REF_KINDS = {"Circle": 0, "Lemniscate": 1, "Line": 2}
DIST_KINDS = {"Constant": 0, "Sine": 1, "Step": 2}
STREAM_CHUNK = 8192  # samples per call when no input needs InputStream


@_inlined
def _dist_sum(out, terms, k0, size, ts, sg):  # type: ignore[no-untyped-def]
    """``out[c] = Sum.evaluate((k0 + c) ts + sg)``; terms are rows ``(kind, a, b, c)`` as
    :data:`DIST_KINDS`. One unit-stride loop over the samples per term (vectorises)."""
    for c in range(size):
        out[c] = 0.0 * ((k0 + c) * ts + sg)
    for q in range(terms.shape[0]):
        kind, p1, p2, p3 = terms[q, 0], terms[q, 1], terms[q, 2], terms[q, 3]
        if kind == 0.0:
            for c in range(size):
                out[c] = out[c] + constant((k0 + c) * ts + sg, p1)
        elif kind == 1.0:
            for c in range(size):
                out[c] = out[c] + sine((k0 + c) * ts + sg, p1, p2, p3)
        else:
            for c in range(size):
                out[c] = out[c] + step((k0 + c) * ts + sg, p1, p2)


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def _analytic_inputs(
    k0, size, ts, steady_from, stage, ref_kind, rp, dv_terms, dw_terms, dv, dw, phir
):  # type: ignore[no-untyped-def]
    """Return ``ref (C, 6)`` and fill ``dv, dw (C, G)``, ``phir (C,)`` for samples ``k0 ..``,
    as :class:`eeso.sim.inputs.InputStream` does for a shared analytic reference and
    disturbance (``ref`` is allocated here: its constant row stride lets the loop vectorise)."""
    ref = np.empty((size, 6))
    p0, p1, p2, p3, p4 = rp[0], rp[1], rp[2], rp[3], rp[4]
    if ref_kind == 0:
        for c in range(size):
            r = circle((k0 + c) * ts, p0, p1, p2, p3, p4)
            for q in range(6):
                ref[c, q] = r[q]
    elif ref_kind == 1:
        for c in range(size):
            r = lemniscate((k0 + c) * ts, p0, p1, p2, p3)
            for q in range(6):
                ref[c, q] = r[q]
    else:
        for c in range(size):
            r = line((k0 + c) * ts, p0, p1, p2, p3)
            for q in range(6):
                ref[c, q] = r[q]
    for c in range(size):  # only the steady-state window uses phi_r (SPEC §6)
        steady = (k0 + c) * ts >= steady_from - 1e-12
        phir[c] = np.arctan2(ref[c, 3], ref[c, 2]) if steady else 0.0
    tmp = np.empty(size)
    for g in range(stage.size):
        for out, terms in ((dv, dv_terms), (dw, dw_terms)):
            _dist_sum(tmp, terms, k0, size, ts, stage[g])
            for c in range(size):
                out[c, g] = tmp[c]
    return ref


_REF_FIELDS = {0: ("radius", "omega", "cx", "cy", "phase"), 1: ("amplitude", "omega", "cx", "cy"),
               2: ("x0", "y0", "heading", "speed")}  # fmt: skip
_DIST_FIELDS = {0: ("value",), 1: ("amplitude", "omega", "phase"), 2: ("amplitude", "time")}


def _scalar_fields(obj: Any, names: tuple[str, ...]) -> list[float] | None:
    values = [np.asarray(getattr(obj, f), dtype=float) for f in names]
    if any(v.ndim != 0 for v in values):
        return None
    return [float(v) for v in values] + [0.0] * (5 - len(values))


def _analytic_plan(plan: Plan) -> tuple[Any, ...] | None:
    """``(ref_kind, ref_params, dv_terms, dw_terms)`` when every input of ``plan`` can be
    computed in compiled code (shared analytic reference, shared constant/sine/step
    disturbances, no OU, no slip, no sensor noise or bias); else None."""
    d = plan.disturbance
    if d.ou_v.terms or d.ou_w.terms or d.slip.terms or plan.noisy:
        return None
    if np.any(np.asarray(plan.bias, dtype=float) != 0.0):
        return None
    kind = REF_KINDS.get(type(plan.reference).__name__)
    if kind is None:
        return None
    rp = _scalar_fields(plan.reference, _REF_FIELDS[kind])
    if rp is None:
        return None
    tables = []
    for terms in (d.v.terms, d.w.terms):
        rows = []
        for term in terms:
            dk = DIST_KINDS.get(type(term).__name__)
            if dk is None:
                return None
            f = _scalar_fields(term, _DIST_FIELDS[dk])
            if f is None:
                return None
            rows.append([float(dk), *f[:3]])
        tables.append(np.array(rows, dtype=float).reshape(-1, 4))
    return kind, np.array(rp), tables[0], tables[1]


def _chunks(plan: Plan):  # type: ignore[no-untyped-def]
    """``(k0, ref, dv, dw, noise, slip, phir)`` per chunk, shared inputs without robot axis."""
    fast = _analytic_plan(plan)
    if fast is None:
        for chunk in InputStream(plan).chunks():
            phir = np.arctan2(chunk.ref[:, 3], chunk.ref[:, 2])
            yield (chunk.k0, _squeeze(chunk.ref), _squeeze(chunk.dv), _squeeze(chunk.dw),
                   _squeeze(chunk.noise), _squeeze(chunk.slip), _squeeze(phir))  # fmt: skip
        return
    kind, rp, dv_terms, dw_terms = fast
    g = 2 * plan.plant_steps + 1
    stage = np.arange(g) * (plan.h / 2.0)
    total = plan.n_steps + 1
    for k0 in range(0, total, STREAM_CHUNK):
        size = min(STREAM_CHUNK, total - k0)
        dv, dw, phir = np.empty((size, g)), np.empty((size, g)), np.empty(size)
        ref = _analytic_inputs(
            k0,
            size,
            plan.ts,
            plan.steady_state_from,
            stage,
            kind,
            rp,
            dv_terms,
            dw_terms,
            dv,
            dw,
            phir,
        )
        yield k0, ref, dv, dw, np.zeros((size, 3)), np.ones((size, 2)), phir


# ---------------------------------------------------------------------------------------
def _params(plan: Plan) -> FloatArray:
    n = plan.n
    P = np.empty((N_PARAMS, n))
    for k, name in enumerate(("m", "j", "r", "R", "l")):
        P[P_ROBOT + k] = per_robot(getattr(plan.robot, name), n)
        P[P_MODEL + k] = per_robot(getattr(plan.model, name), n)
    P[P_KP] = per_robot(plan.kp, n)
    P[P_KD] = per_robot(plan.kd, n)
    P[P_STEP] = per_robot(plan.torque_step, n)
    P[P_LIMIT] = per_robot(plan.torque_limit, n)
    P[P_SPEED] = per_robot(plan.wheel_speed_limit, n)
    ad, bd = np.asarray(plan.gains.ad, dtype=float), np.asarray(plan.gains.bd, dtype=float)
    P[P_AD : P_AD + 36] = (
        ad.reshape(36, 1) if ad.ndim == 2 else ad.reshape(n, 36).T
    )  # row-major entries
    P[P_BD : P_BD + 24] = bd.reshape(24, 1) if bd.ndim == 2 else bd.reshape(n, 24).T
    return P


def _squeeze(a: FloatArray) -> FloatArray:
    """Drop a broadcast robot axis (size 1) so the compiled code sees a shared input."""
    a = a[..., 0] if a.shape[-1] == 1 else a
    return np.ascontiguousarray(a, dtype=float)


def _run(plan: Plan, every: int, record: bool) -> tuple[Trace | None, dict[str, FloatArray]]:
    n, n_t = plan.n, plan.n_steps + 1
    ctrl = plan.controller
    obs = ctrl.observer
    w_out, w_vel, w_ff = ctrl.weights if obs is not None else (0.0, 0.0, 0.0)  # type: ignore[union-attr]
    flags = np.array(
        [
            float(obs is None),
            float(plan.z1_from_measurement),
            w_out,
            w_vel,
            w_ff,
            plan.observer_applied,
        ]
    )
    P = _params(plan)
    S = np.zeros((N_STATE, n))
    S[:5] = plan.initial.T
    if obs is None:
        S[S_Z : S_Z + 6] = np.nan
    ring = np.empty((plan.delay + 1, 3, n))
    ring[:] = plan.initial.T[None, :3]
    div = np.full(n, -1, dtype=np.int64)
    A = ST.new_accumulators(n)
    n_rec = (n_t - 1) // every + 1 if record else 0
    rec = np.full((n_rec + 1, N_ROWS, n), np.nan)
    ref_rec = np.empty((n_rec, 6, n)) if record else None
    kind = "par" if n > BLOCK else ("one" if n == 1 else "ser")
    advance = _KERNELS[(kind, obs is None)]
    args = (plan.n_steps, plan.ts, plan.h, plan.plant_steps, plan.delay)
    thr2 = plan.divergence_threshold**2
    for k0, ref, dv, dw, noise, slip, phir in _chunks(plan):
        size = ref.shape[0]
        k = np.arange(k0, k0 + size)
        keep = (k % every == 0) if record else np.zeros(size, dtype=bool)
        rows = np.where(keep, k // every, n_rec).astype(np.int64)
        if ref_rec is not None:
            ref_rec[rows[keep]] = ref[keep] if ref.ndim == 3 else ref[keep][:, :, None]
        advance(
            k0, size, S, ring, div, A, rec, rows, P, ref, dv, dw, noise, slip, phir, flags,
            *args, thr2, plan.steady_state_from,
        )  # fmt: skip
        if np.all(div >= 0) and k0 + size <= plan.n_steps:
            break  # every robot diverged: the NumPy engine stops here too
    metrics = ST.finalize(A, div, plan.ts)
    if not record:
        return None, metrics
    if np.all(div >= 0):  # samples after the last divergence were never simulated
        rec[int(div.max()) // every + 1 : n_rec] = np.nan
    t = np.arange(n_rec) * every * plan.ts
    div_rec = np.where(div >= 0, -(-div // every), -1)
    assert ref_rec is not None
    return finish_trace(plan, rec[:n_rec], ref_rec, div_rec, t), metrics


def run_numba(plan: Plan) -> Trace:
    """Simulate ``plan`` with the compiled engine and return its :class:`Trace`."""
    trace, _ = _run(plan, 1, True)
    assert trace is not None
    return trace


def run_numba_series(plan: Plan, every: int = 1) -> tuple[Trace, dict[str, FloatArray]]:
    """The trace at every ``every``-th sample and the metrics of the full-rate run.

    A decimated trace's ``diverged_step`` counts its own (decimated) samples.
    """
    if every < 1:
        raise ValueError(f"every must be an integer >= 1; got {every!r}")
    trace, metrics = _run(plan, int(every), True)
    assert trace is not None
    return trace, metrics


def run_numba_metrics(plan: Plan) -> dict[str, FloatArray]:
    """Metrics only (SPEC §6, as :func:`eeso.metrics.metric_arrays`), streamed: no time series
    is stored, so memory does not grow with the number of steps."""
    return _run(plan, 1, False)[1]


def warmup() -> float:
    """Compile (or load from the disk cache) the engine's common variants; return seconds taken."""
    import eeso
    from eeso.sim.plan import build_plan

    t0 = time.perf_counter()
    sc = eeso.load_scenario(
        overrides={"simulation.duration": 0.01, "simulation.steady_state_from": 0.0}
    )
    for ctrl in ("eeso", "ideal"):
        plan = build_plan([sc], ctrl)
        run_numba(plan)  # one robot
        run_numba_metrics(_replace_n(plan, 2))  # one block
        run_numba_metrics(_replace_n(plan, BLOCK + 1))  # parallel blocks
    return time.perf_counter() - t0


def _replace_n(plan: Plan, n: int) -> Plan:
    import dataclasses

    return dataclasses.replace(plan, n=n, initial=np.repeat(plan.initial, n, axis=0))


__all__ = [
    "BLOCK",
    "fast_cos",
    "fast_sin",
    "run_numba",
    "run_numba_metrics",
    "run_numba_series",
    "warmup",
]
_ = math  # keep the import for type checkers
