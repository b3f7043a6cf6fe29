"""The environment's compiled step: one controller sample of N robots in one call.

:func:`step_robots` is the loop of :func:`eeso.sim.external.run_external` turned inside out:
for each robot it takes the policy's torques, runs the simulator's side of the sample
(:func:`eeso.sim.loop.supervise`: record, divergence check, streaming metrics), advances
the plant over one controller period (:func:`eeso.sim.loop.advance`, ``plant_steps`` RK4
steps) and loads the next sample's inputs, as :meth:`eeso.sim.inputs.Chunk.load` does. The
loop's kernels are the compiled engine's own copies (:func:`eeso.sim.jit.scalar`), so the
arithmetic is that of every other engine.

Inputs come from a table (one row per sample, columns :data:`C_REF` ...) that the Python
side fills from :class:`eeso.sim.inputs.InputStream`; ``rows[i]`` is the row of the sample
robot ``i`` has loaded. ``mode[i]``: :data:`STEP`, :data:`RESET` (start over from the work
array template ``W0`` at the row ``rows[i]``, then step) or :data:`IDLE` (left as it is);
a robot whose episode ends becomes idle.
"""

from __future__ import annotations

import numpy as np
from numba import prange
from numba.extending import register_jitable

from eeso.model import heading_point
from eeso.observers.family import linear_update
from eeso.sim import layout as L
from eeso.sim import loop, trig
from eeso.sim import streaming as ST
from eeso.sim.compiled import BLOCK, compile_cached  # robots per block, as the batch
from eeso.sim.jit import JIT_OPTIONS, scalar
from eeso.sim.kernels import actuate, observer_input

STEP, RESET, IDLE = 0, 1, 2
PAD = 8  # spare columns of a block

# columns of an input table row
C_REF = 0  # r_x, r_y, r_x', r_y', r_x'', r_y''
C_PHIR = 6  # orientation reference
C_SLIP = 7  # slip factors of the right and left wheel
C_NOISE = 9  # additive pose measurement noise (with bias)
C_DV = 12  # d_v at the 2 P + 1 stage times of the sample, then d_w (2 P + 1)


def n_columns(plant_steps: int) -> int:
    """Columns of an input table row for ``plant_steps`` RK4 steps per sample."""
    return C_DV + 2 * (2 * plant_steps + 1)


N_OBS_BASE = 12  # measured x, y, cos phi, sin phi; reference (6); measured error (2)


def _inline(fn):  # type: ignore[no-untyped-def]
    """Register ``fn`` with Numba to be inlined into its compiled caller."""
    register_jitable(**JIT_OPTIONS)(fn)
    return fn


_supervise = scalar(loop.supervise)
_advance = scalar(loop.advance)
_heading = scalar(heading_point)
_errors = scalar(loop.measured_errors)
_start = scalar(loop.start)
_linear = scalar(linear_update)
_clock = scalar(loop.clock)
_obs_input = scalar(observer_input)
_actuate = scalar(actuate)
_sin, _cos = scalar(trig.fast_sin), scalar(trig.fast_cos)


@_inline
def _load(W, i, inp, row, k, ring, delay, n_stage, gi):  # type: ignore[no-untyped-def]
    """Sample ``k`` (table row ``row``) into column ``i``, as ``Chunk.load``.

    ``gi`` is the robot's index in the delay lines ``ring``.
    """
    d1 = delay + 1
    slot = k % d1
    for q in range(3):
        ring[gi, slot, q] = W[L.W_S + q, i]
    ms = (k - delay) % d1 if k >= delay else 0
    for q in range(3):
        W[L.W_M + q, i] = ring[gi, ms, q] + inp[row, C_NOISE + q]
    for q in range(6):
        W[L.W_REF + q, i] = inp[row, C_REF + q]
    W[L.W_PHIR, i] = inp[row, C_PHIR]
    W[L.W_SLIP, i] = inp[row, C_SLIP]
    W[L.W_SLIP + 1, i] = inp[row, C_SLIP + 1]
    for q in range(3):
        W[L.W_D + q, i] = inp[row, C_DV + q]
        W[L.W_D + 3 + q, i] = inp[row, C_DV + n_stage + q]


@_inline
def _error(W, i, x, y, phi):  # type: ignore[no-untyped-def]
    """``|p - r|`` of the point tracked at ``(x, y, phi)`` (the controller model's ``l``)."""
    px, py = _heading(x, y, phi, W[L.W_P + L.P_MODEL + 4, i])
    ex, ey = px - W[L.W_REF, i], py - W[L.W_REF + 1, i]
    return np.sqrt(ex * ex + ey * ey)


@_inline
def _observe(W, i, gi, obs, pose, ref, observe):  # type: ignore[no-untyped-def]
    """Robot ``gi``'s observation (and the ``info`` pose and reference) from column ``i``."""
    mx, my, mphi = W[L.W_M, i], W[L.W_M + 1, i], W[L.W_M + 2, i]
    px, py = _heading(mx, my, mphi, W[L.W_P + L.P_MODEL + 4, i])
    obs[gi, 0] = mx
    obs[gi, 1] = my
    obs[gi, 2] = _cos(mphi)
    obs[gi, 3] = _sin(mphi)
    for q in range(6):
        obs[gi, 4 + q] = W[L.W_REF + q, i]
        ref[gi, q] = W[L.W_REF + q, i]
    obs[gi, 10] = px - W[L.W_REF, i]
    obs[gi, 11] = py - W[L.W_REF + 1, i]
    for q in range(3):
        pose[gi, q] = W[L.W_M + q, i]
    if observe:
        for q in range(6):
            obs[gi, N_OBS_BASE + q] = W[L.OBS_Z + q, i]


@_inline
def _update_z(W, i, uox, uoy):  # type: ignore[no-untyped-def]
    """The linear observer's update with the applied ``U``: the loop's own kernel.

    That is :func:`eeso.observers.family.linear_update`.
    """
    ex, ey, yx, yy = _errors(W, i)
    _linear(W, i, uox, uoy, yx, yy)  # in the EESO's slot (the environment's work array's)


@_inline
def _reset(W, W0, i, gi, ring, inp, rows, ks, mode, obs, pose, ref, times, rew, term, trunc, delay,
           n_stage, observe, z1_meas):  # fmt: skip
    """Robot ``gi`` (column ``i``) starts over from ``W0`` at its table row ``rows[gi]``.

    Its mode becomes :data:`STEP`.
    """
    rew[gi] = 0.0
    term[gi] = False
    trunc[gi] = False
    for q in range(L.W_ROWS):
        W[q, i] = W0[q, 0]
    if observe:
        for q in range(6):
            W[L.OBS_Z + q, i] = 0.0
    ks[gi] = 0
    times[gi] = 0.0
    mode[gi] = STEP
    _load(W, i, inp, rows[gi], 0, ring, delay, n_stage, gi)
    if observe and z1_meas:
        ex, ey, yx, yy = _errors(W, i)
        _start(W, i, yx, yy)
    _observe(W, i, gi, obs, pose, ref, observe)


@_inline
def _act(W, i, a0, a1, bound, observe):  # type: ignore[no-untyped-def]
    """The applied torques of column ``i`` and, observed, the observer's update.

    The action is clipped to the action space's bound, then the scenario's torque rate limit
    and torque limit apply (as ``eeso bench --policy`` applies them; no wheel-speed limit: a
    pose does not tell speeds). The record is that of any controller outside the loop: no
    ``U``; ``z`` and ``U_observer`` when observed. Returns the torques.
    """
    p, o = L.W_P, L.W_OUT
    tr, tl = _actuate(
        min(max(a0, -bound), bound), min(max(a1, -bound), bound),
        W[L.W_S + L.S_TAU, i], W[L.W_S + L.S_TAU + 1, i], 0.0, 0.0, W[p + L.P_STEP, i],
        W[p + L.P_LIMIT, i], np.inf, W[p + 2, i], W[p + 3, i],
    )  # fmt: skip
    for q in range(L.R_U, L.R_Z + 6):
        W[o + q, i] = np.nan
    for q in range(3):
        W[o + L.R_MEAS + q, i] = W[L.W_M + q, i]
    W[o + L.R_TAU, i] = tr
    W[o + L.R_TAU + 1, i] = tl
    W[L.W_S + L.S_TAU, i] = tr
    W[L.W_S + L.S_TAU + 1, i] = tl
    if observe:
        for q in range(6):
            W[o + L.R_Z + q, i] = W[L.OBS_Z + q, i]
        uox, uoy = _obs_input(
            W[L.W_M + 2, i], tr, tl, 0.0, 0.0, 1.0, W[p + L.P_MODEL, i],
            W[p + L.P_MODEL + 1, i], W[p + L.P_MODEL + 2, i], W[p + L.P_MODEL + 3, i],
            W[p + L.P_MODEL + 4, i],
        )  # fmt: skip
        W[o + L.R_UO, i] = uox
        W[o + L.R_UO + 1, i] = uoy
        _update_z(W, i, uox, uoy)
    return tr, tl


# the rows of W that change from sample to sample: divergence and state, the inputs (the
# record rows are written before they are read in every sample; the parameter rows are the
# template's), then the metrics' accumulators and the observer's state that follows them
# (the work array is laid out for the EESO the environment observes with)
FIRST = L.W_S + L.N_STATE  # rows 0 .. FIRST, W_M .. W_OUT, then W_ACC .. LAST
LAST = L.OBS_Z + 6
DYNAMIC = ((0, FIRST), (L.W_M, L.W_OUT), (L.W_ACC, LAST))
N_DYNAMIC = sum(hi - lo for lo, hi in DYNAMIC)
COLS = BLOCK + PAD  # columns of a block: padded, its rows spread over the cache sets

# the parameter rows, the template's (the loop's, then the plant member's)
PARAMETERS = ((L.W_P, L.W_M), (L.W_PLANT_P, L.W_ACC), (L.LAW_S, L.W_ROWS))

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


def _step_robots_py(  # type: ignore[no-untyped-def]
    D, W0, ring, inp, rows, ks, mode, act, obs, pose, ref, times, rew, term, trunc, bound,
    n_steps, ts, h, plant_steps, delay, thr2, steady_from, observe, z1_meas, w_out,
    torque_penalty, divergence_penalty, workers,
):  # fmt: skip
    """Step (or reset) every robot of ``D`` by one controller sample (see module docstring).

    ``D`` holds the rows of the work array that change from sample to sample
    (:data:`DYNAMIC`), the robots in blocks of :data:`BLOCK` (:func:`blocked`). Each of
    ``workers`` threads takes a contiguous run of blocks (interleaved blocks would share the
    cache lines of the per-robot flags between the cores) into its local work array ``W`` of
    fixed row stride, as in the batch engine, whose parameter rows it fills once from the
    template ``W0`` (every robot runs the one scenario): the sample, the supervision and
    the RK4 steps run there as branch-free loops over the robots of the block, which LLVM
    vectorises (it does not through a view of ``D``, whose strides it cannot see). Every
    robot of a block is computed; the few that should not move are put back: an idle robot
    entirely, one that ends its episode at this sample (diverged or at the horizon) as it
    was before the plant step, one starting an episode is reset after. So each robot's
    numbers are those of a one-robot loop, bit for bit.

    The outputs ``obs, pose, ref, times`` (time of the loaded sample), ``rew, term, trunc`` are
    written for every robot that is not idle; an idle robot's entries are left as they are.

    Returns the number of robots whose episode ended, or -1 (nothing done) when an action
    is not finite.
    """
    n = mode.shape[0]
    for i in range(n):
        if not (np.isfinite(act[i, 0]) and np.isfinite(act[i, 1])):
            return -1
    nblocks = D.shape[0]
    ended = 0
    n_stage = 2 * plant_steps + 1
    last = inp.shape[0] - 1
    w_sup = w_out if observe else 0.0
    for t in prange(workers):
        W = np.empty((L.W_ROWS, COLS))
        Wf = W.reshape(L.W_ROWS * COLS)
        for lo, hi in PARAMETERS:
            for q in range(lo, hi):
                v = W0[q, 0]
                for i in range(COLS):
                    W[q, i] = v
        kl = np.empty(BLOCK, dtype=np.int64)
        cost = np.empty(BLOCK)
        on = np.empty(BLOCK, dtype=np.bool_)  # steps on after this sample
        keep = np.empty((L.W_ROWS, BLOCK))  # idle robots' columns
        held = np.empty((N_MOVED, BLOCK))  # MOVED rows of those ending their episode
        for b in range(t * nblocks // workers, (t + 1) * nblocks // workers):
            i0 = b * BLOCK
            nb = min(n, i0 + BLOCK) - i0
            going = 0
            idle = 0
            for i in range(nb):
                going += mode[i0 + i] == STEP
                idle += mode[i0 + i] == IDLE
            if idle == nb:
                continue
            Df = D[b].reshape(N_DYNAMIC * COLS)
            d = 0
            for lo, hi in DYNAMIC:  # flat copies: vectorised
                for j in range(lo * COLS, hi * COLS):
                    Wf[j] = Df[j + (d - lo) * COLS]
                d += hi - lo
            if going > 0:
                ended += _step_block(
                    W, i0, nb, keep, held, kl, cost, on, ring, inp, rows, ks, mode, act, obs,
                    pose, ref, times, rew, term, trunc, bound, n_steps, ts, h, plant_steps,
                    delay, thr2, steady_from, observe, w_sup, torque_penalty,
                    divergence_penalty, n_stage, last,
                )  # fmt: skip
            for i in range(nb):
                if mode[i0 + i] == RESET:  # once an episode
                    _reset(W, W0, i, i0 + i, ring, inp, rows, ks, mode, obs, pose, ref, times, rew,
                           term, trunc, delay, n_stage, observe, z1_meas)  # fmt: skip
            d = 0
            for lo, hi in DYNAMIC:
                for j in range(lo * COLS, hi * COLS):
                    Df[j + (d - lo) * COLS] = Wf[j]
                d += hi - lo
    return ended


@_inline
def _step_block(  # type: ignore[no-untyped-def]
    W, i0, nb, keep, held, kl, cost, on, ring, inp, rows, ks, mode, act, obs, pose, ref, times,
    rew, term, trunc, bound, n_steps, ts, h, plant_steps, delay, thr2, steady_from, observe, w_sup,
    torque_penalty, divergence_penalty, n_stage, last,
):  # fmt: skip
    """One sample of the stepping robots of the block in ``W`` (robots ``i0 .. i0 + nb``).

    Returns the number of them whose episode ended.
    """
    j = 0  # idle robots' columns into keep, put back at the end
    for i in range(nb):
        if mode[i0 + i] == IDLE:
            for q in range(L.W_ROWS):
                keep[q, j] = W[q, i]
            j += 1
    for i in range(nb):
        kl[i] = ks[i0 + i]
    # the sample: applied torques, observer, supervision
    for i in range(nb):
        tr, tl = _act(W, i, act[i0 + i, 0], act[i0 + i, 1], bound, observe)
        cost[i] = torque_penalty * (tr * tr + tl * tl)
    for i in range(nb):
        k = kl[i]
        tk, steady = _clock(k, ts, steady_from)
        _supervise(W, i, k, tk, steady, thr2, w_sup)
    # who ends the episode here: reward, observation and the rows the plant moves
    ended = 0
    for i in range(nb):
        gi = i0 + i
        on[i] = mode[gi] == STEP
        if not on[i]:
            continue
        rew[gi] = 0.0
        term[gi] = False
        trunc[gi] = False
        if W[L.W_DIV, i] >= 0.0:  # the error reached the threshold: it counts as that
            term[gi] = True
            rew[gi] = -np.sqrt(thr2) - cost[i] - divergence_penalty
            on[i] = False
            ended += 1
        elif kl[i] >= n_steps:  # the error of this sample, as the metrics folded it
            trunc[gi] = True
            rew[gi] = -W[L.W_ACC + ST.E_LAST, i] - cost[i]
            on[i] = False
            ended += 1
    j = 0
    for i in range(nb):
        if mode[i0 + i] == STEP and not on[i]:
            _moved(W, i, held, j, True)
            j += 1
    # the plant over one period, then the next sample's inputs
    for s in range(plant_steps):
        if s > 0:
            for i in range(nb):
                row = rows[i0 + i]
                for q in range(3):
                    W[L.W_D + q, i] = inp[row, C_DV + 2 * s + q]
                    W[L.W_D + 3 + q, i] = inp[row, C_DV + n_stage + 2 * s + q]
        for i in range(nb):
            _advance(W, i, h)
    for i in range(nb):
        gi = i0 + i
        _load(W, i, inp, min(rows[gi] + 1, last), kl[i] + 1, ring, delay, n_stage, gi)
    # put back what should not have moved
    j = 0
    jj = 0
    for i in range(nb):
        gi = i0 + i
        if on[i]:
            ks[gi] = kl[i] + 1
            rows[gi] += 1
        elif mode[gi] == STEP:  # ended here: idle until started again
            _moved(W, i, held, j, False)
            j += 1
            mode[gi] = IDLE
        elif mode[gi] == IDLE:
            for q in range(L.W_ROWS):
                W[q, i] = keep[q, jj]
            jj += 1
    # the reward of those going on; every observation (of the others: as it was, from the
    # rows put back)
    for i in range(nb):  # into a local first: a loop storing only there is vectorised
        cost[i] = -_error(W, i, W[L.W_S, i], W[L.W_S + 1, i], W[L.W_S + 2, i]) - cost[i]
    for i in range(nb):
        if on[i]:
            rew[i0 + i] = cost[i]
    for i in range(nb):
        _observe(W, i, i0 + i, obs, pose, ref, observe)
        times[i0 + i] = ks[i0 + i] * ts
    return ended


STEP_ROBOTS = {
    "serial": compile_cached(_step_robots_py),
    "parallel": compile_cached(_step_robots_py, True, "_par"),
}


__all__ = [
    "BLOCK", "C_DV", "C_NOISE", "C_PHIR", "C_REF", "C_SLIP", "DYNAMIC", "IDLE", "N_DYNAMIC",
    "N_OBS_BASE", "PAD", "RESET", "STEP", "STEP_ROBOTS", "n_columns",
]  # fmt: skip
