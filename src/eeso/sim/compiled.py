"""The compiled shells of the sampled loop: :mod:`eeso.sim.loop` compiled by Numba.

:func:`shells` compiles, once per method's observer and law combination
(:func:`eeso.sim.loop.compose`), and caches on disk:

- ``advance`` (``"serial"``, ``"parallel"``): the batch engine. Robots are cut in blocks of
  :data:`BLOCK`, run in parallel (``prange``) over the cores for large batches. Each block
  is copied into one local work array ``W`` (its rows x ``BLOCK``) whose row stride is a
  compile-time constant, so LLVM can prove that the branch-free loops over the robots of a
  block (gather the inputs, one controller sample, the RK4 steps) carry no memory
  dependence and vectorises them (packed ``*pd`` instructions).
- ``controller_sample``: one sample of :class:`eeso.Controller` (``sample`` only).
- ``plant_sample``: ``sample`` and ``supervise`` for one robot, for a plant stepped
  outside (MuJoCo).

Shared by every method: :func:`external_sample` (``supervise`` around a controller outside
the loop), :func:`plant_advance` (one RK4 step) and :func:`fold_robots` (the streamed metrics
of a stored trace). The compiled functions' names carry a stamp of every kernel source they
inline (Numba's cache only watches this file), so an edited kernel, or a user's member,
compiles afresh instead of loading stale machine code.
"""

from __future__ import annotations

import hashlib
import inspect
import re
import types
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np
from numba import njit, prange

from eeso import _jit
from eeso.controllers import get_controller
from eeso.metrics.family import layout_key, registered
from eeso.plants.rigid import RIGID
from eeso.sim import layout as L
from eeso.sim import loop, streaming, trig
from eeso.sim.jit import FASTMATH, rebound, scalar

BLOCK = 32  # robots per parallel work item
MEMBER_S0, MEMBER_S1 = L.member_layout(get_controller("eeso")).states  # shells() binds each

sample = scalar(loop.sample)  # the paper's EESO; each method's copy: shells()
supervise = scalar(loop.supervise)
clock = scalar(loop.clock)
finished = scalar(loop.finished)
advance = scalar(loop.advance)
load, load_stage, record = scalar(loop.load), scalar(loop.load_stage), scalar(loop.record)
fold = scalar(streaming.fold)
_sin, _cos = scalar(trig.fast_sin), scalar(trig.fast_cos)


def _advance_py(k0, size, G, ring, rec, rows, inp, cfg):  # type: ignore[no-untyped-def]
    """Advance every robot of the work array ``G`` over samples ``k0 .. k0 + size - 1``.

    ``inp`` is the chunk's input table (:attr:`eeso.sim.inputs.Chunk.table`; 2-D when
    the batch shares it, else one column per robot), ``ring`` the delay line; ``rows[c]`` is the
    record row of sample ``c`` (the last row of ``rec`` is scratch: not kept). ``cfg``:
    ``(n_steps, ts, h, plant_steps, delay, thr2, steady_from, w_out)``. Each block of
    robots is copied into its work array ``W``, stepped there and copied back. ``sample``
    is the method's (a global bound per compiled copy, :func:`shells`).
    """
    n_steps, ts, h, plant_steps, delay, thr2, steady_from, w_out = cfg
    n_rows, n = G.shape
    nblocks = (n + BLOCK - 1) // BLOCK
    scratch = rec.shape[0] - 1
    for b in prange(nblocks):
        i0 = b * BLOCK
        nb = min(n, i0 + BLOCK) - i0
        blk = (nb, i0)  # the block's robots (one loop over them per input row)
        W = np.empty((n_rows, BLOCK + 8))  # padded: rows spread over the cache sets
        alive = 0
        for q in range(n_rows):
            for i in range(nb):
                W[q, i] = G[q, i0 + i]
        for i in range(nb):
            alive += W[L.W_DIV, i] < 0
        for c in range(size if alive > 0 else 0):
            k = k0 + c
            tk, steady = clock(k, ts, steady_from)
            load(W, blk, inp, c, blk, ring, blk, k, delay)
            for i in range(nb):
                sample(W, i, k == 0)
                supervise(W, i, k, tk, steady, thr2, w_out)
            row = rows[c]
            if row != scratch:
                for i in range(nb):
                    record(W, i, rec, row, i0 + i)
            alive = 0
            for i in range(nb):
                alive += not finished(W, i, k, n_steps)
            if alive == 0:
                break  # the horizon, or every robot of the block diverged (its record stays NaN)
            for p in range(plant_steps):
                if p > 0:
                    load_stage(W, blk, inp, c, blk, p)
                for i in range(nb):
                    advance(W, i, h)
        for q in range(n_rows):
            for i in range(nb):
                G[q, i0 + i] = W[q, i]


def _controller_sample_py(W, meas, ref, speeds, first):  # type: ignore[no-untyped-def]
    """One :class:`eeso.Controller` sample: inputs into ``W``, the sample, the held torque out.

    ``meas`` is the measured pose ``(x, y, phi)``, ``ref`` the reference sample (6),
    ``speeds`` the ``v, w`` the law's wheel-speed limit uses. The sample is
    :func:`~eeso.sim.loop.sample`. A sample whose torques or state are not finite is undone
    (state as before) and returns NaN torques.
    """
    s0, s1 = L.W_S + L.S_TAU, L.W_S + L.N_STATE  # the held torque, then the members' state
    keep, keep_m = W[s0:s1, 0].copy(), W[MEMBER_S0:MEMBER_S1, 0].copy()
    W[L.W_M, 0], W[L.W_M + 1, 0], W[L.W_M + 2, 0] = meas
    W[L.W_REF, 0], W[L.W_REF + 1, 0], W[L.W_REF + 2, 0] = ref[0], ref[1], ref[2]
    W[L.W_REF + 3, 0], W[L.W_REF + 4, 0], W[L.W_REF + 5, 0] = ref[3], ref[4], ref[5]
    W[L.W_S + 3, 0], W[L.W_S + 4, 0] = speeds
    sample(W, 0, first)
    if not (np.all(np.isfinite(W[s0:s1, 0])) and np.all(np.isfinite(W[MEMBER_S0:MEMBER_S1, 0]))):
        W[s0:s1, 0] = keep
        W[MEMBER_S0:MEMBER_S1, 0] = keep_m
        return np.nan, np.nan
    return W[L.W_OUT + L.R_TAU, 0], W[L.W_OUT + L.R_TAU + 1, 0]


def _plant_sample_py(W, k, tk, steady, thr2, w_out, rec):  # type: ignore[no-untyped-def]
    """:func:`~eeso.sim.loop.sample`, :func:`~eeso.sim.loop.supervise` and the record of one robot.

    The caller (a plant stepped elsewhere) loaded its state and inputs into ``W``
    (:func:`load_one`); the record row goes into ``rec[k]`` (``(T, N_RECORD, 1)``).
    """
    sample(W, 0, k == 0)
    supervise(W, 0, k, tk, steady, thr2, w_out)
    record(W, 0, rec, k, 0)
    return W[L.W_DIV, 0] >= 0


def _external_sample_py(W, k, tk, steady, thr2, tr, tl, rec):  # type: ignore[no-untyped-def]
    """:func:`~eeso.sim.loop.supervise` and the record (into ``rec[k]``) of one robot driven from outside.

    Its torque ``tr, tl`` came from a controller outside the loop
    (:func:`eeso.sim.external.run_external`); the record rows the controller does not
    report are NaN.
    """
    o = L.W_OUT
    for q in range(L.R_U, L.R_U + 2):
        W[o + q, 0] = np.nan
    for q in range(L.R_UO, L.R_Z + 6):
        W[o + q, 0] = np.nan
    for q in range(3):
        W[o + L.R_MEAS + q, 0] = W[L.W_M + q, 0]
    W[o + L.R_TAU, 0], W[o + L.R_TAU + 1, 0] = tr, tl
    W[L.W_S + L.S_TAU, 0], W[L.W_S + L.S_TAU + 1, 0] = tr, tl
    supervise(W, 0, k, tk, steady, thr2, 0.0)
    record(W, 0, rec, k, 0)
    return W[L.W_DIV, 0] >= 0


def _plant_advance_py(W, h, inp, c, steps):  # type: ignore[no-untyped-def]
    """The ``steps`` plant steps of one robot's sample ``c`` (:func:`~eeso.sim.loop.advance`).

    Each with its stages' disturbances from the input table ``inp``
    (:func:`~eeso.sim.loop.load_stage`).
    """
    for p in range(steps):
        load_stage(W, 0, inp, c, 0, p)
        advance(W, 0, h)


def _load_one_py(W, st, inp, c, ring, k, delay):  # type: ignore[no-untyped-def]
    """:func:`~eeso.sim.loop.load` of sample ``k`` (table row ``c``) for one robot.

    ``st``: the state a plant stepped elsewhere read (MuJoCo), written into ``W`` first;
    empty when ``W`` holds it.
    """
    for q in range(st.shape[0]):
        W[L.W_S + q, 0] = st[q]
    load(W, 0, inp, c, 0, ring, 0, k, delay)


def _fold_robots_py(A, e2, tr, tl, est_x, est_y, ori, t, div, steady_from):  # type: ignore[no-untyped-def]
    """:func:`eeso.sim.streaming.fold` for every robot of a stored trace (see :func:`metrics_fold`)."""
    for i in range(A.shape[1]):
        fold(A, i, e2, tr, tl, est_x, est_y, ori, t, div, steady_from)


def _sin_array_py(x):  # type: ignore[no-untyped-def]
    """The engine's sine over a 1-D array (the NumPy engine's ``np.sin``)."""
    out = np.empty(x.shape)
    for i in range(x.size):
        out[i] = _sin(x[i])
    return out


def _cos_array_py(x):  # type: ignore[no-untyped-def]
    """The engine's cosine over a 1-D array (the NumPy engine's ``np.cos``)."""
    out = np.empty(x.shape)
    for i in range(x.size):
        out[i] = _cos(x[i])
    return out


def _source_stamp() -> str:
    """Hash of every kernel source the shells inline, the metrics' row layout, Numba's version."""
    h = hashlib.sha256((numba.__version__ + layout_key()).encode())  # and the metrics' rows
    h.update(inspect.getsource(_jit).encode())  # the column primitives' compiled forms
    for fn in rebound():
        h.update(inspect.getsource(fn).encode())
    return h.hexdigest()[:12]


STAMP = _source_stamp()


def compile_cached(fn: Any, parallel: bool = False, tag: str = "") -> Any:
    """``fn`` compiled (cached on disk under a name carrying :data:`STAMP`)."""
    copy = types.FunctionType(fn.__code__, fn.__globals__, fn.__name__, fn.__defaults__)
    copy.__qualname__ = f"{fn.__qualname__}{tag}_{STAMP}"
    copy.__module__ = fn.__module__
    # nogil: the threads of one process (a benchmark's or a sweep's workers) step at once
    return njit(parallel=parallel, cache=True, fastmath=FASTMATH, error_model="numpy",
                nogil=True)(copy)  # fmt: skip


def _sources(fn: Any, seen: dict[Any, str]) -> None:
    """The source of ``fn`` and of every Python function it calls (transitively)."""
    if fn in seen or not isinstance(fn, types.FunctionType):
        return
    try:
        seen[fn] = inspect.getsource(fn)
    except (OSError, TypeError):  # defined where no source is kept: its bytecode stands in
        seen[fn] = fn.__code__.co_code.hex()
    for name in fn.__code__.co_names:
        _sources(fn.__globals__.get(name), seen)


@dataclass(frozen=True)
class Shells:
    """The compiled shells of one method (one observer and law combination)."""

    advance: dict[str, Any]  # "serial", "parallel": the batch engine
    controller_sample: Any  # eeso.Controller's sample
    plant_sample: Any  # sample + supervise, for a plant stepped elsewhere


_SHELLS: dict[tuple[Any, ...], Shells] = {}


def shells(method: Any, plant: Any = RIGID) -> Shells:
    """The compiled shells of ``method`` on ``plant``: one compiled copy per combination.

    Each is cached on disk under a name carrying a stamp of every kernel source it inlines.

    Parameters
    ----------
    method : eeso.controllers.Method
        The method whose observer and law the shells run.
    plant : eeso.plants.LoopPlant
        The plant member ``advance`` integrates (default the rigid plant).
    """
    key = (method.key, plant, registered())  # and the metric members registered now
    if key in _SHELLS:
        return _SHELLS[key]
    composed = loop.compose(method)
    sup, adv = loop.plant_kernels(plant, method)
    seen: dict[Any, str] = {}
    for fn in (composed, sup, adv):
        _sources(fn, seen)
    lay = L.member_layout(method, plant)
    # the slots' rows and the metrics' layout: constants compiled in
    h = hashlib.sha256((STAMP + repr(lay) + layout_key()).encode())
    for text in sorted(seen.values()):
        h.update(text.encode())
    name = method.key if plant is RIGID else f"{method.key}_{plant.name}"
    tag = "_" + re.sub(r"\W", "_", name) + "_" + h.hexdigest()[:10]
    smp = scalar(composed)
    sup, adv = scalar(sup), scalar(adv)

    def build(fn: Any, parallel: bool = False, extra: str = "") -> Any:
        glb = dict(fn.__globals__)
        glb["sample"] = smp
        glb["supervise"] = sup
        glb["advance"] = adv
        glb["MEMBER_S0"], glb["MEMBER_S1"] = lay.states
        copy = types.FunctionType(fn.__code__, glb, fn.__name__, fn.__defaults__)
        copy.__qualname__ = fn.__qualname__
        return compile_cached(copy, parallel, tag + extra)

    out = Shells(
        {"serial": build(_advance_py), "parallel": build(_advance_py, True, "_par")},
        build(_controller_sample_py),
        build(_plant_sample_py),
    )
    _SHELLS[key] = out
    return out


def kernel_tag(name: str, kernels: Any) -> str:
    """``_<name>_<hash>``: a compiled copy's name part for ``kernels`` (their sources, inlined).

    An edited kernel (a user's member too) then compiles afresh instead of loading stale
    machine code from the disk cache.
    """
    seen: dict[Any, str] = {}
    for fn in kernels:
        _sources(fn, seen)
    text = layout_key() + "".join(sorted(seen.values()))  # and the metrics' row layout
    digest = hashlib.sha256(text.encode()).hexdigest()[:10]
    return "_" + re.sub(r"\W", "_", name) + "_" + digest


_PLANT_SHELLS: dict[tuple[Any, ...], tuple[Any, Any]] = {}


def plant_shells(plant: Any, method: Any = None) -> tuple[Any, Any]:
    """:func:`external_sample` and :func:`plant_advance` on the plant member ``plant``.

    One compiled pair per plant, set of metric members and, for a plant with rows of its
    own, where the work array laid out for ``method`` (default the EESO) has them (the module's
    own where :func:`eeso.sim.loop.shares_kernels` says they serve).
    """
    method = method or get_controller("eeso")
    if loop.shares_kernels(plant, method):
        return external_sample, plant_advance
    lay = L.member_layout(method, plant)
    key = (plant, registered(), lay.plant_s, lay.n_obs_z)
    if key not in _PLANT_SHELLS:
        kernels = loop.plant_kernels(plant, method)
        sup, adv = (scalar(f) for f in kernels)
        where = f"{plant.name}_{lay.plant_s}_{lay.plant_p}_{lay.n_obs_z}"  # rows compiled in
        tag = kernel_tag(where, kernels)
        out = []
        for fn in (_external_sample_py, _plant_advance_py):
            glb = {**fn.__globals__, "supervise": sup, "advance": adv}
            out.append(compile_cached(types.FunctionType(fn.__code__, glb, fn.__name__), tag=tag))
        _PLANT_SHELLS[key] = (out[0], out[1])
    return _PLANT_SHELLS[key]


_FOLDS: dict[tuple[Any, ...], Any] = {}


def metrics_fold() -> Any:
    """:func:`fold_robots` over the metric members registered now (compiled once per set)."""
    fn = streaming.folder()
    if fn is streaming.fold:
        return fold_robots
    key = registered()
    if key not in _FOLDS:
        glb = {**_fold_robots_py.__globals__, "fold": scalar(fn)}
        copy = types.FunctionType(_fold_robots_py.__code__, glb, "_fold_robots_py")
        _FOLDS[key] = compile_cached(copy, tag=kernel_tag("fold", [fn]))
    return _FOLDS[key]


external_sample = compile_cached(_external_sample_py)
plant_advance = compile_cached(_plant_advance_py)
load_one = compile_cached(_load_one_py)
fold_robots = compile_cached(_fold_robots_py)
sin_array = compile_cached(_sin_array_py)
cos_array = compile_cached(_cos_array_py)

__all__ = [
    "BLOCK",
    "STAMP",
    "Shells",
    "compile_cached",
    "external_sample",
    "fold_robots",
    "kernel_tag",
    "metrics_fold",
    "load_one",
    "plant_advance",
    "plant_shells",
    "shells",
]
