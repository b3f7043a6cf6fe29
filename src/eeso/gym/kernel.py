"""The environment's compiled step: one controller sample of N robots in one call.

:func:`step_robots` is the loop of :func:`eeso.sim.external.run_external` turned inside out:
for each robot it takes the policy's torques, runs the simulator's side of the sample
(:func:`eeso.sim.loop.supervise`: record, divergence check, streaming metrics), advances
the plant over one controller period (:func:`eeso.sim.loop.advance`, ``plant_steps`` RK4
steps) and loads the next sample's inputs, as :meth:`eeso.sim.inputs.Chunk.load` does. The
loop's kernels are the compiled engine's own copies (:func:`eeso.sim.jit.scalar`), so the
arithmetic is that of every other engine.

The step is a sequence of small parts, each a loop over the robots of one block (load the
inputs, apply the policy's torques, supervise, end the episodes, advance the plant, put back
what should not move, reward, observe), over the structs of :mod:`eeso.gym.column`:
:data:`FLEET` (the fleet's constants, one record), :class:`Robots` (the per-robot arrays the
step reads and updates) and :class:`Shown` (what the sample shows, written by the step); the
per-robot kernels are there too.

Inputs come from a table in the schedule's layout (one row per sample,
``inp[row, :, 0]``, the columns of :attr:`eeso.sim.inputs.Chunk.table`) that the Python side
fills from :class:`eeso.sim.inputs.InputStream`, loaded by the schedule's own
:func:`eeso.sim.schedule.load`; ``rows[i]`` is the row of the sample robot ``i`` has loaded. ``mode[i]``: :data:`STEP`, :data:`RESET` (start over from the work
array template ``W0`` at the row ``rows[i]``, then step) or :data:`IDLE` (left as it is);
a robot whose episode ends becomes idle.
"""

from __future__ import annotations

import hashlib
import inspect

import numpy as np
from numba import prange

from eeso.gym import column
from eeso.gym.column import (
    BLOCK,
    COLS,
    FLEET,
    IDLE,
    N_OBS_BASE,
    PAD,
    RESET,
    STEP,
    Robots,
    Scratch,
    Shown,
    _act,
    _block,
    _config,
    _cos,
    _error,
    _heading,
    _inline,
    _load,
    _observed,
    _reset,
    _sin,
    _stage,
    n_columns,
)
from eeso.sim import layout as L
from eeso.sim import loop
from eeso.sim import streaming as ST
from eeso.sim.compiled import compile_cached
from eeso.sim.jit import scalar
from eeso.sim.layout import OBS_Z, W_ROWS

_supervise = scalar(loop.supervise)
_advance = scalar(loop.advance)
_clock = scalar(loop.clock)

#: part of the compiled step's cache name: the kernels it inlines from :mod:`eeso.gym.column`
#: (Numba's cache looks at this file only)
TAG = "_" + hashlib.sha256(inspect.getsource(column).encode()).hexdigest()[:8]

# rows the plant step and the next sample's load change: kept for robots that end their episode
MOVED = ((L.W_S, L.W_S + 5), (L.W_M, L.W_OUT))
N_MOVED = 5 + L.W_OUT - L.W_M


@_inline
def _moved(W, i, held, j, save):  # type: ignore[no-untyped-def]
    """Column ``i``'s :data:`MOVED` rows into ``held[:, j]`` (``save``) or back from it."""
    r = 0
    for lo, hi in MOVED:
        for q in range(lo, hi):
            if save:
                held[r, j] = W[q, i]
            else:
                W[q, i] = held[r, j]
            r += 1


# -- the parts of one sample, each over the nb robots of the block in W (robot i0 + i in column i,
#    the per-robot arrays the block's rows: _of_block) -----------------------------------


@_inline
def _hold(W, nb, tmp, r, idle):  # type: ignore[no-untyped-def]
    """The ``idle`` robots' columns into ``tmp.keep`` (put back by :func:`_put_back`).

    The samples into ``tmp.kl``.
    """
    j = 0
    for i in range(nb if idle > 0 else 0):
        if r.mode[i] == IDLE:
            for q in range(W_ROWS):
                tmp.keep[q, j] = W[q, i]
            j += 1
    for i in range(nb):
        tmp.kl[i] = r.ks[i]


@_inline
def _apply(W, nb, tmp, r, c):  # type: ignore[no-untyped-def]
    """The policy's torques applied (:func:`_act`), the observer told them.

    The action is first clipped to the action space's bound, into ``tmp.action``: a loop
    that reads the action array and writes ``W`` is not vectorised (LLVM cannot tell they do
    not overlap), nor one with Python's ``min``. The torques' penalty goes into ``tmp.cost``.
    """
    b = c.bound
    for i in range(nb):
        tmp.action[0, i] = np.minimum(np.maximum(r.act[i, 0], -b), b)
        tmp.action[1, i] = np.minimum(np.maximum(r.act[i, 1], -b), b)
    for i in range(nb):
        tr, tl = _act(W, i, tmp.action[0, i], tmp.action[1, i])
        tmp.cost[i] = c.torque_penalty * (tr * tr + tl * tl)
    if c.observe:
        for i in range(nb):
            _observed(W, i)


@_inline
def _supervise_block(W, nb, tmp, c):  # type: ignore[no-untyped-def]
    """The simulator's side of the sample: record, divergence check, streaming metrics."""
    for i in range(nb):
        k = tmp.kl[i]
        tk, steady = _clock(k, c.ts, c.steady_from)
        _supervise(W, i, k, tk, steady, c.thr2, c.w_sup)


@_inline
def _ends(W, nb, tmp, r, out, c):  # type: ignore[no-untyped-def]
    """Who ends the episode here (diverged, or at the horizon): reward and flags.

    ``tmp.on`` tells who steps on; the rows the plant moves are kept for the others
    (:func:`_moved`). Returns how many ended.
    """
    ended = 0
    for i in range(nb):
        tmp.on[i] = r.mode[i] == STEP
        if not tmp.on[i]:
            continue
        out.rew[i] = 0.0
        out.term[i] = False
        out.trunc[i] = False
        if W[L.W_DIV, i] >= 0.0:  # the error reached the threshold: it counts as that
            out.term[i] = True
            out.rew[i] = -np.sqrt(c.thr2) - tmp.cost[i] - c.divergence_penalty
            tmp.on[i] = False
            ended += 1
        elif tmp.kl[i] >= c.n_steps:  # the error of this sample, as the metrics folded it
            out.trunc[i] = True
            out.rew[i] = -W[L.W_ACC + ST.E_LAST, i] - tmp.cost[i]
            tmp.on[i] = False
            ended += 1
    j = 0
    for i in range(nb):
        if r.mode[i] == STEP and not tmp.on[i]:
            _moved(W, i, tmp.held, j, True)
            j += 1
    return ended


@_inline
def _plant(W, i0, nb, tmp, r, c):  # type: ignore[no-untyped-def]
    """The plant over one period (``plant_steps`` RK4 steps), then the next sample's inputs."""
    for s in range(c.plant_steps):
        if s > 0:
            for i in range(nb):
                _stage(W, i, r.inp, r.rows[i], 0, s)
        for i in range(nb):
            _advance(W, i, c.h)
    last, d = c.last, c.delay
    same = True  # the block's robots on one table row (a shared table, started together)
    for i in range(nb):
        same &= r.rows[i] == r.rows[0]
    if d == 0 and same:  # that row, loop-invariant: 5.4 us of 1024 robots, not 8-9
        row = min(r.rows[0] + 1, last)
        for i in range(nb):
            _load(W, i, r.inp, row, 0, r.ring, i0 + i, tmp.kl[i] + 1, 0)
    elif d == 0:  # a literal 0: the load's delay branch compiled out (with it: 2x the step)
        for i in range(nb):
            _load(W, i, r.inp, min(r.rows[i] + 1, last), 0, r.ring, i0 + i, tmp.kl[i] + 1, 0)
    else:
        for i in range(nb):
            _load(W, i, r.inp, min(r.rows[i] + 1, last), 0, r.ring, i0 + i, tmp.kl[i] + 1, d)


@_inline
def _put_back(W, nb, tmp, r):  # type: ignore[no-untyped-def]
    """What should not have moved: an ending robot's moved rows, an idle robot's column.

    Those stepping on count the sample; those ending become idle.
    """
    j = 0
    jj = 0
    for i in range(nb):
        if tmp.on[i]:
            r.ks[i] = tmp.kl[i] + 1
            r.rows[i] += 1
        elif r.mode[i] == STEP:  # ended here: idle until started again
            _moved(W, i, tmp.held, j, False)
            j += 1
            r.mode[i] = IDLE
        elif r.mode[i] == IDLE:
            for q in range(W_ROWS):
                W[q, i] = tmp.keep[q, jj]
            jj += 1


@_inline
def _rewards(W, nb, tmp, out):  # type: ignore[no-untyped-def]
    """The reward of those stepping on: the true error at the next sample, the penalty."""
    for i in range(nb):  # into a local first: a loop storing only there is vectorised
        tmp.cost[i] = -_error(W, i, W[L.W_S, i], W[L.W_S + 1, i], W[L.W_S + 2, i]) - tmp.cost[i]
    for i in range(nb):
        if tmp.on[i]:
            out.rew[i] = tmp.cost[i]


@_inline
def _observe(W, nb, tmp, r, out, c, every):  # type: ignore[no-untyped-def]
    """The observation (and the ``info`` pose, reference and time) of the block's robots.

    Of every robot (``every``) or of those not idle. The values that need arithmetic
    first, in a loop over the robots that LLVM vectorises, then each robot's row of the
    outputs stored in order.
    """
    d = tmp.derived
    for i in range(nb):
        mx, my, mphi = W[L.W_M, i], W[L.W_M + 1, i], W[L.W_M + 2, i]
        px, py = _heading(mx, my, mphi, W[L.W_P + L.P_MODEL + 4, i])
        d[0, i] = _cos(mphi)
        d[1, i] = _sin(mphi)
        d[2, i] = px - W[L.W_REF, i]
        d[3, i] = py - W[L.W_REF + 1, i]
    n_obs = N_OBS_BASE + (6 if c.observe else 0)
    ob, pose, ref, times, ks, mode = out.obs, out.pose, out.ref, out.times, r.ks, r.mode
    for i in range(nb):
        if not every and mode[i] == IDLE:
            continue
        ob[i, 0] = W[L.W_M, i]
        ob[i, 1] = W[L.W_M + 1, i]
        ob[i, 2] = d[0, i]
        ob[i, 3] = d[1, i]
        for q in range(6):
            ob[i, 4 + q] = W[L.W_REF + q, i]
        ob[i, 10] = d[2, i]
        ob[i, 11] = d[3, i]
        for q in range(N_OBS_BASE, n_obs):
            ob[i, q] = W[OBS_Z + q - N_OBS_BASE, i]
        for q in range(3):
            pose[i, q] = W[L.W_M + q, i]
        for q in range(6):
            ref[i, q] = W[L.W_REF + q, i]
        times[i] = ks[i] * c.ts


@_inline
def _of_block(r, out, i0, nb):  # type: ignore[no-untyped-def]
    """The block's rows of :class:`Robots`' and :class:`Shown`'s per-robot arrays.

    The parts index them by the loop's own counter ``i``, which needs no negative-index
    fix-up (a global index ``i0 + i`` does, and keeps LLVM from vectorising the loop);
    the delay lines and the input table stay whole (indexed by robot ``i0 + i``, by row).
    """
    e = i0 + nb
    robots = Robots(r.ring, r.inp, r.rows[i0:e], r.ks[i0:e], r.mode[i0:e], r.act[i0:e])
    shown = Shown(out.obs[i0:e], out.pose[i0:e], out.ref[i0:e], out.times[i0:e],
                  out.rew[i0:e], out.term[i0:e], out.trunc[i0:e])  # fmt: skip
    return robots, shown


@_inline
def _sample(W, W0, i0, nb, idle, tmp, r, out, c):  # type: ignore[no-untyped-def]
    """One sample of the robots of the block ``W``: those stepping, then those starting.

    Every robot of the block is computed; the few that should not move are put back: an
    idle robot entirely, one that ends its episode at this sample (diverged or at the
    horizon) as it was before the plant step, one starting an episode is reset after. So
    each robot's numbers are those of a one-robot loop, bit for bit. ``idle``: how many
    are idle. Returns how many ended.
    """
    r, out = _of_block(r, out, i0, nb)
    going = 0
    for i in range(nb):
        going += r.mode[i] == STEP
    ended = 0
    if going > 0:
        _hold(W, nb, tmp, r, idle)
        _apply(W, nb, tmp, r, c)
        _supervise_block(W, nb, tmp, c)
        ended = _ends(W, nb, tmp, r, out, c)
        _plant(W, i0, nb, tmp, r, c)
        _put_back(W, nb, tmp, r)
        _rewards(W, nb, tmp, out)
    for i in range(nb):
        if r.mode[i] == RESET:  # once an episode
            _reset(W, W0, i, i0 + i, r, out, c)
    _observe(W, nb, tmp, r, out, c, going > 0)
    return ended


@_inline
def _scratch(idle):  # type: ignore[no-untyped-def]
    """A thread's :class:`Scratch`; room to keep idle robots' columns if ``idle``.

    Views of two arrays: two allocations a step (each costs, in the single environment).
    """
    ints = np.empty((2, BLOCK), dtype=np.int64)
    m = N_MOVED
    floats = np.empty((m + 7 + (W_ROWS if idle else 0), BLOCK))
    return Scratch(
        ints[0], floats[0], ints[1], floats[1 : 1 + m], floats[1 + m : 5 + m],
        floats[5 + m : 7 + m], floats[7 + m :],
    )  # fmt: skip


@_inline
def _thread(F, W0, robots, act, shown, spec, t, workers):  # type: ignore[no-untyped-def]
    """Thread ``t`` of ``workers``: its contiguous run of blocks. Returns how many ended.

    The structs are made here, not across ``prange`` (its lowering does not know them).
    """
    r = Robots(robots[0], robots[1], robots[2], robots[3], robots[4], act)
    out = Shown(shown[0], shown[1], shown[2], shown[3], shown[4], shown[5], shown[6])
    c = _config(spec, r.inp)
    n = r.mode.shape[0]
    nblocks = F.shape[0]
    lo, hi = t * nblocks // workers, (t + 1) * nblocks // workers
    idle = False
    for i in range(lo * BLOCK, min(n, hi * BLOCK)):
        idle |= r.mode[i] == IDLE
    tmp = _scratch(idle)
    ended = 0
    for b in range(lo, hi):
        i0 = b * BLOCK
        nb = min(n, i0 + BLOCK) - i0
        idle = 0
        for i in range(nb):
            idle += r.mode[i0 + i] == IDLE
        if idle < nb:
            ended += _sample(_block(F, b), W0, i0, nb, idle, tmp, r, out, c)
    return ended


def _step_robots_py(F, W0, robots, act, shown, spec, workers):  # type: ignore[no-untyped-def]
    """Step (or reset) every robot of ``F`` by one controller sample (see module docstring).

    ``F`` holds the robots' work arrays in blocks of :data:`BLOCK` (:func:`blocked`):
    ``(blocks, W_ROWS, COLS)``, each block stepped where it lies (:func:`_block`) by
    :func:`_sample`, a sequence of branch-free loops over its robots, which LLVM vectorises.
    ``robots`` is :class:`Robots` but the action ``act`` (``(n, 2)``), ``shown`` is
    :class:`Shown`, ``spec`` a one-record array of :data:`FLEET`. Each of ``workers`` threads
    takes a contiguous run of blocks (interleaved blocks would share the cache lines of the
    per-robot flags between the cores).

    The outputs (``times``: the time of the loaded sample) are written for every robot of
    a block that is not all idle (an idle robot's as they were).

    Returns the number of robots whose episode ended, or -1 (nothing done) when an action
    is not finite.
    """
    finite = True
    for i in range(act.shape[0]):  # no branch: a vectorised reduction
        finite &= np.isfinite(act[i, 0]) & np.isfinite(act[i, 1])
    if not finite:
        return -1
    ended = 0
    for t in prange(workers):
        ended += _thread(F, W0, robots, act, shown, spec, t, workers)
    return ended


#: the functions a plant's copy of the step rebinds (:func:`eeso.gym.plant_steps.step_robots`)
PARTS = ("_moved", "_hold", "_apply", "_supervise_block", "_ends", "_plant", "_put_back",
         "_rewards", "_observe", "_sample", "_scratch", "_thread")  # fmt: skip

STEP_ROBOTS = {
    "serial": compile_cached(_step_robots_py, tag=TAG),
    "parallel": compile_cached(_step_robots_py, True, TAG + "_par"),
}


__all__ = [
    "BLOCK", "COLS", "IDLE", "MOVED", "N_OBS_BASE",
    "PAD", "PARTS", "RESET", "FLEET", "STEP", "STEP_ROBOTS", "TAG", "Robots", "Scratch", "Shown",
    "n_columns",
]  # fmt: skip
