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
blocks of :data:`BLOCK` robots, run in parallel (``prange``) over the cores, and each
sample is a few branch-free loops over the robots of a block. Inputs that the whole
batch shares are passed without a robot axis (one compiled variant per combination).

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
from eeso.sim import kernels as _kernels
from eeso.sim import streaming as ST
from eeso.sim.inputs import InputStream
from eeso.sim.numpy_engine import N_ROWS, finish_trace
from eeso.sim.plan import Plan
from eeso.sim.trace import Trace

BLOCK = 256  # robots per parallel work item
FASTMATH = {"contract", "arcp", "nsz"}  # FMA, reciprocals, signed zeros; NaN/inf stay exact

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


@_inlined
def _obs_row(P, r, i, z0, z1, z2, z3, z4, z5, u0, u1, u2, u3):  # type: ignore[no-untyped-def]
    """Row ``r`` of ``Ad z + Bd [U; y]`` (``Ad``, ``Bd`` row-major in ``P``)."""
    a = P_AD + 6 * r
    b = P_BD + 4 * r
    return (
        P[a, i] * z0 + P[a + 1, i] * z1 + P[a + 2, i] * z2 + P[a + 3, i] * z3
        + P[a + 4, i] * z4 + P[a + 5, i] * z5
        + P[b, i] * u0 + P[b + 1, i] * u1 + P[b + 2, i] * u2 + P[b + 3, i] * u3
    )  # fmt: skip


def _advance_py(  # type: ignore[no-untyped-def]
    k0, size, S, ring, div, A, rec, rows, P, ref, dv, dw, noise, slip, phir, flags, n_steps, ts, h,
    plant_steps, delay, thr2, steady_from,
):  # fmt: skip
    """Advance every robot over samples ``k0 .. k0 + size - 1`` (one chunk of inputs).

    ``rows[c]`` is the record row of sample ``c`` (the last row of ``rec`` is scratch);
    ``flags = (ideal, z1_from_measurement, w_out, w_vel, w_ff, applied)``.
    """
    ideal = flags[0] > 0.5
    z1_meas = flags[1] > 0.5
    w_out, w_vel, w_ff, applied = flags[2], flags[3], flags[4], flags[5]
    n = S.shape[1]
    nblocks = (n + BLOCK - 1) // BLOCK
    d1 = delay + 1
    for b in prange(nblocks):
        i0 = b * BLOCK
        i1 = min(n, i0 + BLOCK)
        for c in range(size):
            k = k0 + c
            slot = k % d1
            ms = (k - delay) % d1 if k >= delay else 0
            row = rows[c]
            init = z1_meas and (k == 0) and not ideal
            tk = k * ts
            steady_k = tk >= steady_from - 1e-12
            for i in range(i0, i1):
                ring[slot, 0, i] = S[0, i]
                ring[slot, 1, i] = S[1, i]
                ring[slot, 2, i] = S[2, i]
            for i in range(i0, i1):
                x, y, phi, v, w = S[0, i], S[1, i], S[2, i], S[3, i], S[4, i]
                m, j, r, R = P[0, i], P[1, i], P[2, i], P[3, i]
                nm, nj, nr, nR, nl = P[5, i], P[6, i], P[7, i], P[8, i], P[9, i]
                kp, kd = P[P_KP, i], P[P_KD, i]
                mx = ring[ms, 0, i] + _at(noise, c, 0, i)
                my = ring[ms, 1, i] + _at(noise, c, 1, i)
                mphi = ring[ms, 2, i] + _at(noise, c, 2, i)
                rx, ry = _at(ref, c, 0, i), _at(ref, c, 1, i)
                rdx, rdy = _at(ref, c, 2, i), _at(ref, c, 3, i)
                rddx, rddy = _at(ref, c, 4, i), _at(ref, c, 5, i)
                dv0, dw0 = _at(dv, c, 0, i), _at(dw, c, 0, i)
                z0, z1, z2, z3, z4, z5 = S[5, i], S[6, i], S[7, i], S[8, i], S[9, i], S[10, i]
                pmx, pmy = heading_point(mx, my, mphi, nl)
                z0 = pmx - w_out * rx if init else z0
                z1 = pmy - w_out * ry if init else z1
                ux, uy, tr, tl, yx, yy = observer_control(
                    mx, my, mphi, rx, ry, rdx, rdy, rddx, rddy, z2, z3, z4, z5,
                    kp, kd, w_out, w_vel, w_ff, nm, nj, nr, nR, nl,
                )  # fmt: skip
                iux, iuy, itr, itl = ideal_control(
                    x, y, phi, v, w, dv0, dw0, rx, ry, rdx, rdy, rddx, rddy, kp, kd, m, j, r, R, nl
                )
                ux = iux if ideal else ux
                uy = iuy if ideal else uy
                tr = itr if ideal else tr
                tl = itl if ideal else tl
                tr, tl = actuate(
                    tr, tl, S[S_TAU, i], S[S_TAU + 1, i], v, w, P[P_STEP, i], P[P_LIMIT, i],
                    P[P_SPEED, i], r, R,
                )  # fmt: skip
                uox, uoy = observer_input(mphi, tr, tl, ux, uy, applied, nm, nj, nr, nR, nl)
                uox = np.nan if ideal else uox
                uoy = np.nan if ideal else uoy
                px, py = heading_point(x, y, phi, nl)  # the tracked point: controller's l
                ex, ey = px - rx, py - ry
                e2 = ex * ex + ey * ey
                d_old = div[i]
                bad = (not (e2 < thr2)) and d_old < 0
                div[i] = k if bad else d_old
                valid = d_old < 0 and not bad
                s0, s1 = _at(slip, c, 0, i), _at(slip, c, 1, i)
                tr_p, tl_p = tr * s0, tl * s1
                # record (row = scratch when this sample is not kept)
                rec[row, 0, i] = _nanif(bad, x)
                rec[row, 1, i] = _nanif(bad, y)
                rec[row, 2, i] = _nanif(bad, phi)
                rec[row, 3, i] = _nanif(bad, v)
                rec[row, 4, i] = _nanif(bad, w)
                rec[row, 5, i] = _nanif(bad, mx)
                rec[row, 6, i] = _nanif(bad, my)
                rec[row, 7, i] = _nanif(bad, mphi)
                rec[row, 8, i] = _nanif(bad, ux)
                rec[row, 9, i] = _nanif(bad, uy)
                rec[row, 10, i] = _nanif(bad, uox)
                rec[row, 11, i] = _nanif(bad, uoy)
                rec[row, 12, i] = _nanif(bad, tr)
                rec[row, 13, i] = _nanif(bad, tl)
                rec[row, 14, i] = _nanif(bad, np.nan if ideal else z0)
                rec[row, 15, i] = _nanif(bad, np.nan if ideal else z1)
                rec[row, 16, i] = _nanif(bad, z2)
                rec[row, 17, i] = _nanif(bad, z3)
                rec[row, 18, i] = _nanif(bad, z4)
                rec[row, 19, i] = _nanif(bad, z5)
                rec[row, 20, i] = _nanif(bad, s0)
                rec[row, 21, i] = _nanif(bad, s1)
                rec[row, 22, i] = _nanif(bad, dv0)
                rec[row, 23, i] = _nanif(bad, dw0)
                # streaming metrics
                tx, ty = estimate_target(
                    phi, v, w, tr_p, tl_p, dv0, dw0, uox, uoy, rddx, rddy, w_out, m, j, r, R, nl
                )
                accumulate(
                    A, i, k, tk, valid, bad, steady_k, e2, tr, tl, z4 - tx, z5 - ty,
                    wrap_angle(phi - _at1(phir, c, i)),
                )  # fmt: skip
                # observer and held torque
                n0 = _obs_row(P, 0, i, z0, z1, z2, z3, z4, z5, uox, uoy, yx, yy)
                n1 = _obs_row(P, 1, i, z0, z1, z2, z3, z4, z5, uox, uoy, yx, yy)
                n2 = _obs_row(P, 2, i, z0, z1, z2, z3, z4, z5, uox, uoy, yx, yy)
                n3 = _obs_row(P, 3, i, z0, z1, z2, z3, z4, z5, uox, uoy, yx, yy)
                n4 = _obs_row(P, 4, i, z0, z1, z2, z3, z4, z5, uox, uoy, yx, yy)
                n5 = _obs_row(P, 5, i, z0, z1, z2, z3, z4, z5, uox, uoy, yx, yy)
                S[0, i] = _nanif(bad, x)
                S[1, i] = _nanif(bad, y)
                S[2, i] = _nanif(bad, phi)
                S[3, i] = _nanif(bad, v)
                S[4, i] = _nanif(bad, w)
                S[5, i] = _nanif(bad, n0)
                S[6, i] = _nanif(bad, n1)
                S[7, i] = _nanif(bad, n2)
                S[8, i] = _nanif(bad, n3)
                S[9, i] = _nanif(bad, n4)
                S[10, i] = _nanif(bad, n5)
                S[S_TAU, i] = tr
                S[S_TAU + 1, i] = tl
                S[S_TP, i] = tr_p
                S[S_TP + 1, i] = tl_p
            if k == n_steps:
                break
            for p in range(plant_steps):
                g = 2 * p
                for i in range(i0, i1):
                    x, y, phi, v, w = rk4_step(
                        S[0, i], S[1, i], S[2, i], S[3, i], S[4, i], S[S_TP, i], S[S_TP + 1, i],
                        _at(dv, c, g, i), _at(dv, c, g + 1, i), _at(dv, c, g + 2, i),
                        _at(dw, c, g, i), _at(dw, c, g + 1, i), _at(dw, c, g + 2, i),
                        h, P[0, i], P[1, i], P[2, i], P[3, i],
                    )  # fmt: skip
                    S[0, i] = x
                    S[1, i] = y
                    S[2, i] = phi
                    S[3, i] = v
                    S[4, i] = w


_advance_par = njit(parallel=True, cache=True, fastmath=FASTMATH, error_model="numpy")(_advance_py)
_advance_ser = njit(parallel=False, cache=True, fastmath=FASTMATH, error_model="numpy")(_advance_py)


# ---------------------------------------------------------------------------------------
def _column(value: Any, n: int) -> FloatArray:
    a = np.asarray(value, dtype=float)
    return np.broadcast_to(a, (n,)) if a.ndim == 0 else a


def _params(plan: Plan) -> FloatArray:
    n = plan.n
    P = np.empty((N_PARAMS, n))
    for k, name in enumerate(("m", "j", "r", "R", "l")):
        P[P_ROBOT + k] = _column(getattr(plan.robot, name), n)
        P[P_MODEL + k] = _column(getattr(plan.model, name), n)
    P[P_KP] = _column(plan.kp, n)
    P[P_KD] = _column(plan.kd, n)
    P[P_STEP] = _column(plan.torque_step, n)
    P[P_LIMIT] = _column(plan.torque_limit, n)
    P[P_SPEED] = _column(plan.wheel_speed_limit, n)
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
    advance = _advance_par if n > BLOCK else _advance_ser
    args = (plan.n_steps, plan.ts, plan.h, plan.plant_steps, plan.delay)
    thr2 = plan.divergence_threshold**2
    for chunk in InputStream(plan).chunks():
        k = np.arange(chunk.k0, chunk.k0 + chunk.size)
        keep = (k % every == 0) if record else np.zeros(chunk.size, dtype=bool)
        rows = np.where(keep, k // every, n_rec).astype(np.int64)
        if ref_rec is not None:
            ref_rec[rows[keep]] = chunk.ref[keep]
        phir = np.arctan2(chunk.ref[:, 3], chunk.ref[:, 2])
        advance(
            chunk.k0, chunk.size, S, ring, div, A, rec, rows, P, _squeeze(chunk.ref),
            _squeeze(chunk.dv), _squeeze(chunk.dw), _squeeze(chunk.noise), _squeeze(chunk.slip),
            _squeeze(phir), flags, *args, thr2, plan.steady_state_from,
        )  # fmt: skip
        if np.all(div >= 0) and chunk.k0 + chunk.size <= plan.n_steps:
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
        run_numba(plan)
        big = _replace_n(plan, BLOCK + 1)
        run_numba_metrics(big)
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
