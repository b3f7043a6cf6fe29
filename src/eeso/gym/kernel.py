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
array template ``W0`` at the row ``rows[i]``) or :data:`IDLE` (left as it is).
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
from eeso.sim.compiled import compile_cached
from eeso.sim.jit import JIT_OPTIONS, scalar
from eeso.sim.kernels import actuate, observer_input

STEP, RESET, IDLE = 0, 1, 2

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
def _load(W, i, inp, row, k, ring, delay, n_stage):  # type: ignore[no-untyped-def]
    """Sample ``k`` (table row ``row``) into robot ``i``'s input rows, as ``Chunk.load``."""
    d1 = delay + 1
    slot = k % d1
    for q in range(3):
        ring[i, slot, q] = W[L.W_S + q, i]
    ms = (k - delay) % d1 if k >= delay else 0
    for q in range(3):
        W[L.W_M + q, i] = ring[i, ms, q] + inp[row, C_NOISE + q]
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
def _observe(W, i, obs, pose, ref, observe):  # type: ignore[no-untyped-def]
    """Robot ``i``'s observation (and the ``info`` pose and reference) from ``W``."""
    mx, my, mphi = W[L.W_M, i], W[L.W_M + 1, i], W[L.W_M + 2, i]
    px, py = _heading(mx, my, mphi, W[L.W_P + L.P_MODEL + 4, i])
    obs[i, 0] = mx
    obs[i, 1] = my
    obs[i, 2] = _cos(mphi)
    obs[i, 3] = _sin(mphi)
    for q in range(6):
        obs[i, 4 + q] = W[L.W_REF + q, i]
        ref[i, q] = W[L.W_REF + q, i]
    obs[i, 10] = px - W[L.W_REF, i]
    obs[i, 11] = py - W[L.W_REF + 1, i]
    for q in range(3):
        pose[i, q] = W[L.W_M + q, i]
    if observe:
        for q in range(6):
            obs[i, N_OBS_BASE + q] = W[L.W_S + L.S_Z + q, i]


@_inline
def _init_z1(W, i, w_out):  # type: ignore[no-untyped-def]
    """The observer's start (:func:`eeso.sim.loop.start`) at the first measured output."""
    ex, ey, yx, yy = _errors(W, i)
    _start(W, i, yx, yy)


@_inline
def _update_z(W, i, uox, uoy, w_out):  # type: ignore[no-untyped-def]
    """The linear observer's update with the applied ``U``: the loop's own kernel.

    That is :func:`eeso.observers.family.linear_update`.
    """
    zs = L.W_S + L.S_Z
    ex, ey, yx, yy = _errors(W, i)
    n0, n1, n2, n3, n4, n5 = _linear(
        W, i, W[zs, i], W[zs + 1, i], W[zs + 2, i], W[zs + 3, i], W[zs + 4, i], W[zs + 5, i],
        uox, uoy, yx, yy,
    )  # fmt: skip
    W[zs, i] = n0
    W[zs + 1, i] = n1
    W[zs + 2, i] = n2
    W[zs + 3, i] = n3
    W[zs + 4, i] = n4
    W[zs + 5, i] = n5


@_inline
def _robot(  # type: ignore[no-untyped-def]
    W, W0, i, ring, inp, rows, ks, mode, act, obs, pose, ref, rew, term, trunc, bound,
    n_steps, ts, h, plant_steps, delay, thr2, steady_from, observe, z1_meas, w_out,
    torque_penalty, divergence_penalty,
):  # fmt: skip
    """One robot's part of :func:`step_robots`."""
    n_stage = 2 * plant_steps + 1
    m = mode[i]
    if m == IDLE:
        return
    rew[i] = 0.0
    term[i] = False
    trunc[i] = False
    if m == RESET:
        for q in range(L.W_ROWS):
            W[q, i] = W0[q, 0]
        if observe:
            for q in range(6):
                W[L.W_S + L.S_Z + q, i] = 0.0
        ks[i] = 0
        _load(W, i, inp, rows[i], 0, ring, delay, n_stage)
        if observe and z1_meas:
            _init_z1(W, i, w_out)
        _observe(W, i, obs, pose, ref, observe)
        return
    k = ks[i]
    row = rows[i]
    tk, steady = _clock(k, ts, steady_from)
    p, o = L.W_P, L.W_OUT
    # the action space's bound, then the scenario's torque rate limit and torque limit (as
    # eeso bench --policy applies them; no wheel-speed limit: a pose does not tell speeds)
    tr, tl = _actuate(
        min(max(act[i, 0], -bound), bound), min(max(act[i, 1], -bound), bound),
        W[L.W_S + L.S_TAU, i], W[L.W_S + L.S_TAU + 1, i], 0.0, 0.0, W[p + L.P_STEP, i],
        W[p + L.P_LIMIT, i], np.inf, W[p + 2, i], W[p + 3, i],
    )  # fmt: skip
    # the record as for any controller outside the loop: no U; z and U_observer if observed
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
            W[o + L.R_Z + q, i] = W[L.W_S + L.S_Z + q, i]
        uox, uoy = _obs_input(
            W[L.W_M + 2, i], tr, tl, 0.0, 0.0, 1.0, W[p + L.P_MODEL, i],
            W[p + L.P_MODEL + 1, i], W[p + L.P_MODEL + 2, i], W[p + L.P_MODEL + 3, i],
            W[p + L.P_MODEL + 4, i],
        )  # fmt: skip
        W[o + L.R_UO, i] = uox
        W[o + L.R_UO + 1, i] = uoy
        _update_z(W, i, uox, uoy, w_out)
    _supervise(W, i, k, tk, steady, thr2, w_out if observe else 0.0)
    cost = torque_penalty * (tr * tr + tl * tl)
    if W[L.W_DIV, i] >= 0.0:  # the error reached the threshold: it counts as the threshold
        term[i] = True
        rew[i] = -np.sqrt(thr2) - cost - divergence_penalty
    elif k >= n_steps:  # the error of this sample, as the metrics folded it
        trunc[i] = True
        rew[i] = -W[L.W_ACC + ST.E_LAST, i] - cost
    else:
        for s in range(plant_steps):
            if s > 0:
                for q in range(3):
                    W[L.W_D + q, i] = inp[row, C_DV + 2 * s + q]
                    W[L.W_D + 3 + q, i] = inp[row, C_DV + n_stage + 2 * s + q]
            _advance(W, i, h)
        ks[i] = k + 1
        rows[i] = row + 1
        _load(W, i, inp, row + 1, k + 1, ring, delay, n_stage)
        rew[i] = -_error(W, i, W[L.W_S, i], W[L.W_S + 1, i], W[L.W_S + 2, i]) - cost
    _observe(W, i, obs, pose, ref, observe)


def _step_robots_py(  # type: ignore[no-untyped-def]
    W, W0, ring, inp, rows, ks, mode, act, obs, pose, ref, rew, term, trunc, bound,
    n_steps, ts, h, plant_steps, delay, thr2, steady_from, observe, z1_meas, w_out,
    torque_penalty, divergence_penalty,
):  # fmt: skip
    """Step (or reset) every robot of ``W`` by one controller sample (see module docstring)."""
    for i in prange(W.shape[1]):
        if mode[i] == IDLE:  # tested here: an early return inside the inlined body is slow
            continue
        _robot(
            W, W0, i, ring, inp, rows, ks, mode, act, obs, pose, ref, rew, term, trunc, bound,
            n_steps, ts, h, plant_steps, delay, thr2, steady_from, observe, z1_meas, w_out,
            torque_penalty, divergence_penalty,
        )  # fmt: skip


STEP_ROBOTS = {
    "serial": compile_cached(_step_robots_py),
    "parallel": compile_cached(_step_robots_py, True, "_par"),
}


def step_robots(parallel: bool = False):  # type: ignore[no-untyped-def]
    """The compiled step: serial, or parallel over the cores.

    Parallel is worth it on idle cores only: every step ends at a barrier, which a loaded
    machine makes wait for a time slice.
    """
    return STEP_ROBOTS["parallel" if parallel else "serial"]


__all__ = ["C_DV", "C_NOISE", "C_PHIR", "C_REF", "C_SLIP", "IDLE", "N_OBS_BASE", "RESET", "STEP",
           "n_columns", "step_robots"]  # fmt: skip
