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
what should not move, reward, observe), over three structs: :data:`SPEC` (the fleet's
constants, one record), :class:`Robots` (the per-robot arrays the step reads and updates)
and :class:`Shown` (what the sample shows, written by the step).

Inputs come from a table (one row per sample, columns :data:`C_REF` ...) that the Python
side fills from :class:`eeso.sim.inputs.InputStream`; ``rows[i]`` is the row of the sample
robot ``i`` has loaded. ``mode[i]``: :data:`STEP`, :data:`RESET` (start over from the work
array template ``W0`` at the row ``rows[i]``, then step) or :data:`IDLE` (left as it is);
a robot whose episode ends becomes idle.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import prange, types
from numba.core.imputils import impl_ret_borrowed
from numba.extending import intrinsic, register_jitable
from numba.np.arrayobj import make_array, populate_array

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
COLS = BLOCK + PAD  # columns of a block: padded, its rows spread over the cache sets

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

#: the fleet's constants, one record (``Fleet.spec``): the step reads them into a :class:`Config`
SPEC = np.dtype(
    [
        ("bound", "f8"),  # action bound [N m]
        ("n_steps", "i8"),  # the last sample of an episode
        ("ts", "f8"),
        ("h", "f8"),  # RK4 step
        ("plant_steps", "i8"),
        ("delay", "i8"),  # sensor delay [samples]
        ("thr2", "f8"),  # squared divergence threshold
        ("steady_from", "f8"),
        ("observe", "?"),  # run the observer on the applied torques
        ("z1_meas", "?"),  # its z1 starts at the first measured output
        ("w_sup", "f8"),  # the output weight supervise() is told (0 unobserved)
        ("torque_penalty", "f8"),
        ("divergence_penalty", "f8"),
    ]
)
Config = namedtuple("Config", [*SPEC.names, "n_stage", "last"])
Robots = namedtuple("Robots", "ring inp rows ks mode act")
"""Per robot: delay lines, input table, its row and sample, mode, the policy's action."""
Shown = namedtuple("Shown", "obs pose ref times rew term trunc")
"""What the sample shows, one row per robot (written by the step)."""
Scratch = namedtuple("Scratch", "kl cost on held derived action keep")
"""One thread's work space for a block, allocated at every step (``keep``: only if needed)."""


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


@intrinsic
def _block(typingctx, F, b):  # type: ignore[no-untyped-def]
    """Block ``b`` of ``F`` (``(blocks, W_ROWS, COLS)``) as a work array, in place.

    Its shape and strides are constants of the compiled code, so LLVM sees that the rows
    do not overlap and vectorises the loops over the robots (through ``F[b]``, whose row
    stride it reads at run time, it does not).
    """
    ret = types.Array(types.float64, 2, "C")

    def codegen(context, builder, sig, args):  # type: ignore[no-untyped-def]
        src = make_array(sig.args[0])(context, builder, args[0])
        const = lambda v: context.get_constant(types.intp, v)  # noqa: E731
        b = context.cast(builder, args[1], sig.args[1], types.intp)
        data = builder.gep(src.data, [builder.mul(b, const(L.W_ROWS * COLS))])
        view = make_array(ret)(context, builder)
        populate_array(
            view, data=data, shape=[const(L.W_ROWS), const(COLS)],
            strides=[const(COLS * 8), const(8)], itemsize=const(8), meminfo=src.meminfo,
        )  # fmt: skip
        return impl_ret_borrowed(context, builder, ret, view._getvalue())

    return ret(F, b), codegen


@_inline
def _config(spec, inp):  # type: ignore[no-untyped-def]
    """The record ``spec[0]`` (:data:`SPEC`) as a :class:`Config` of values."""
    s = spec[0]
    return Config(
        s.bound, s.n_steps, s.ts, s.h, s.plant_steps, s.delay, s.thr2, s.steady_from, s.observe,
        s.z1_meas, s.w_sup, s.torque_penalty, s.divergence_penalty, 2 * s.plant_steps + 1,
        inp.shape[0] - 1,
    )  # fmt: skip


@_inline
def _load(W, i, r, row, k, gi, c):  # type: ignore[no-untyped-def]
    """Sample ``k`` (table row ``row``) of robot ``gi`` into column ``i``, as ``Chunk.load``."""
    d1 = c.delay + 1
    slot = k % d1 if c.delay > 0 else 0  # no integer division without a delay
    for q in range(3):
        r.ring[gi, slot, q] = W[L.W_S + q, i]
    ms = (k - c.delay) % d1 if k >= c.delay and c.delay > 0 else 0
    for q in range(3):
        W[L.W_M + q, i] = r.ring[gi, ms, q] + r.inp[row, C_NOISE + q]
    for q in range(6):
        W[L.W_REF + q, i] = r.inp[row, C_REF + q]
    W[L.W_PHIR, i] = r.inp[row, C_PHIR]
    W[L.W_SLIP, i] = r.inp[row, C_SLIP]
    W[L.W_SLIP + 1, i] = r.inp[row, C_SLIP + 1]
    _stage(W, i, r.inp, row, 0, c)


@_inline
def _stage(W, i, inp, row, s, c):  # type: ignore[no-untyped-def]
    """``d_v, d_w`` at the stage times of the sample's RK4 step ``s`` into column ``i``."""
    for q in range(3):
        W[L.W_D + q, i] = inp[row, C_DV + 2 * s + q]
        W[L.W_D + 3 + q, i] = inp[row, C_DV + c.n_stage + 2 * s + q]


@_inline
def _update_z(W, i, uox, uoy):  # type: ignore[no-untyped-def]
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
def _reset(W, W0, i, gi, r, out, c):  # type: ignore[no-untyped-def]
    """Robot ``gi`` (column ``i``) starts over from ``W0`` at its table row ``rows[gi]``.

    Its mode becomes :data:`STEP`; the block's observation follows (:func:`_observe`).
    """
    out.rew[gi] = 0.0
    out.term[gi] = False
    out.trunc[gi] = False
    for q in range(L.W_ROWS):
        W[q, i] = W0[q, 0]
    if c.observe:
        for q in range(6):
            W[L.W_S + L.S_Z + q, i] = 0.0
    r.ks[gi] = 0
    r.mode[gi] = STEP
    _load(W, i, r, r.rows[gi], 0, gi, c)
    if c.observe and c.z1_meas:
        ex, ey, yx, yy = _errors(W, i)
        _start(W, i, yx, yy)


@_inline
def _act(W, i, a0, a1):  # type: ignore[no-untyped-def]
    """The applied torques of column ``i`` for the (clipped) action ``a0, a1``, recorded.

    The scenario's torque rate limit and torque limit apply (as ``eeso bench --policy``
    applies them; no wheel-speed limit: a pose does not tell speeds). The record is that of
    any controller outside the loop: no ``U`` (nor ``z`` and ``U_observer`` unless
    :func:`_observed` writes them). Returns the torques.
    """
    p, o = L.W_P, L.W_OUT
    tr, tl = _actuate(
        a0, a1, W[L.W_S + L.S_TAU, i], W[L.W_S + L.S_TAU + 1, i], 0.0, 0.0, W[p + L.P_STEP, i],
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
    return tr, tl


@_inline
def _observed(W, i):  # type: ignore[no-untyped-def]
    """The observer on the applied torques of column ``i``: its record, then its update."""
    p, o = L.W_P, L.W_OUT
    for q in range(6):
        W[o + L.R_Z + q, i] = W[L.W_S + L.S_Z + q, i]
    uox, uoy = _obs_input(
        W[L.W_M + 2, i], W[o + L.R_TAU, i], W[o + L.R_TAU + 1, i], 0.0, 0.0, 1.0,
        W[p + L.P_MODEL, i], W[p + L.P_MODEL + 1, i], W[p + L.P_MODEL + 2, i],
        W[p + L.P_MODEL + 3, i], W[p + L.P_MODEL + 4, i],
    )  # fmt: skip
    W[o + L.R_UO, i] = uox
    W[o + L.R_UO + 1, i] = uoy
    _update_z(W, i, uox, uoy)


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


# -- the parts of one sample, each over the robots i0 .. i0 + nb of the block in W --------


@_inline
def _hold(W, i0, nb, tmp, r, idle):  # type: ignore[no-untyped-def]
    """The ``idle`` robots' columns into ``tmp.keep`` (put back by :func:`_put_back`).

    The samples into ``tmp.kl``.
    """
    j = 0
    for i in range(nb if idle > 0 else 0):
        if r.mode[i0 + i] == IDLE:
            for q in range(L.W_ROWS):
                tmp.keep[q, j] = W[q, i]
            j += 1
    for i in range(nb):
        tmp.kl[i] = r.ks[i0 + i]


@_inline
def _apply(W, i0, nb, tmp, r, c):  # type: ignore[no-untyped-def]
    """The policy's torques applied (:func:`_act`), the observer told them.

    The action is first clipped to the action space's bound, into ``tmp.action``: a loop
    that reads the action array and writes ``W`` is not vectorised (LLVM cannot tell they do
    not overlap), nor one with Python's ``min``. The torques' penalty goes into ``tmp.cost``.
    """
    b = c.bound
    for i in range(nb):
        tmp.action[0, i] = np.minimum(np.maximum(r.act[i0 + i, 0], -b), b)
        tmp.action[1, i] = np.minimum(np.maximum(r.act[i0 + i, 1], -b), b)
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
def _ends(W, i0, nb, tmp, r, out, c):  # type: ignore[no-untyped-def]
    """Who ends the episode here (diverged, or at the horizon): reward and flags.

    ``tmp.on`` tells who steps on; the rows the plant moves are kept for the others
    (:func:`_moved`). Returns how many ended.
    """
    ended = 0
    for i in range(nb):
        gi = i0 + i
        tmp.on[i] = r.mode[gi] == STEP
        if not tmp.on[i]:
            continue
        out.rew[gi] = 0.0
        out.term[gi] = False
        out.trunc[gi] = False
        if W[L.W_DIV, i] >= 0.0:  # the error reached the threshold: it counts as that
            out.term[gi] = True
            out.rew[gi] = -np.sqrt(c.thr2) - tmp.cost[i] - c.divergence_penalty
            tmp.on[i] = False
            ended += 1
        elif tmp.kl[i] >= c.n_steps:  # the error of this sample, as the metrics folded it
            out.trunc[gi] = True
            out.rew[gi] = -W[L.W_ACC + ST.E_LAST, i] - tmp.cost[i]
            tmp.on[i] = False
            ended += 1
    j = 0
    for i in range(nb):
        if r.mode[i0 + i] == STEP and not tmp.on[i]:
            _moved(W, i, tmp.held, j, True)
            j += 1
    return ended


@_inline
def _plant(W, i0, nb, tmp, r, c):  # type: ignore[no-untyped-def]
    """The plant over one period (``plant_steps`` RK4 steps), then the next sample's inputs."""
    for s in range(c.plant_steps):
        if s > 0:
            for i in range(nb):
                _stage(W, i, r.inp, r.rows[i0 + i], s, c)
        for i in range(nb):
            _advance(W, i, c.h)
    for i in range(nb):
        gi = i0 + i
        _load(W, i, r, min(r.rows[gi] + 1, c.last), tmp.kl[i] + 1, gi, c)


@_inline
def _put_back(W, i0, nb, tmp, r):  # type: ignore[no-untyped-def]
    """What should not have moved: an ending robot's moved rows, an idle robot's column.

    Those stepping on count the sample; those ending become idle.
    """
    j = 0
    jj = 0
    for i in range(nb):
        gi = i0 + i
        if tmp.on[i]:
            r.ks[gi] = tmp.kl[i] + 1
            r.rows[gi] += 1
        elif r.mode[gi] == STEP:  # ended here: idle until started again
            _moved(W, i, tmp.held, j, False)
            j += 1
            r.mode[gi] = IDLE
        elif r.mode[gi] == IDLE:
            for q in range(L.W_ROWS):
                W[q, i] = tmp.keep[q, jj]
            jj += 1


@_inline
def _error(W, i, x, y, phi):  # type: ignore[no-untyped-def]
    """``|p - r|`` of the point tracked at ``(x, y, phi)`` (the controller model's ``l``)."""
    px, py = _heading(x, y, phi, W[L.W_P + L.P_MODEL + 4, i])
    ex, ey = px - W[L.W_REF, i], py - W[L.W_REF + 1, i]
    return np.sqrt(ex * ex + ey * ey)


@_inline
def _rewards(W, i0, nb, tmp, out):  # type: ignore[no-untyped-def]
    """The reward of those stepping on: the true error at the next sample, the penalty."""
    for i in range(nb):  # into a local first: a loop storing only there is vectorised
        tmp.cost[i] = -_error(W, i, W[L.W_S, i], W[L.W_S + 1, i], W[L.W_S + 2, i]) - tmp.cost[i]
    for i in range(nb):
        if tmp.on[i]:
            out.rew[i0 + i] = tmp.cost[i]


@_inline
def _observe(W, i0, nb, tmp, r, out, c, every):  # type: ignore[no-untyped-def]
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
    for i in range(nb):
        gi = i0 + i
        if not every and r.mode[gi] == IDLE:
            continue
        o = out.obs[gi]
        o[0] = W[L.W_M, i]
        o[1] = W[L.W_M + 1, i]
        o[2] = d[0, i]
        o[3] = d[1, i]
        for q in range(6):
            o[4 + q] = W[L.W_REF + q, i]
        o[10] = d[2, i]
        o[11] = d[3, i]
        for q in range(N_OBS_BASE, n_obs):
            o[q] = W[L.W_S + L.S_Z + q - N_OBS_BASE, i]
        for q in range(3):
            out.pose[gi, q] = W[L.W_M + q, i]
        for q in range(6):
            out.ref[gi, q] = W[L.W_REF + q, i]
        out.times[gi] = r.ks[gi] * c.ts


@_inline
def _sample(W, W0, i0, nb, idle, tmp, r, out, c):  # type: ignore[no-untyped-def]
    """One sample of the robots of the block ``W``: those stepping, then those starting.

    Every robot of the block is computed; the few that should not move are put back: an
    idle robot entirely, one that ends its episode at this sample (diverged or at the
    horizon) as it was before the plant step, one starting an episode is reset after. So
    each robot's numbers are those of a one-robot loop, bit for bit. ``idle``: how many
    are idle. Returns how many ended.
    """
    going = 0
    for i in range(nb):
        going += r.mode[i0 + i] == STEP
    ended = 0
    if going > 0:
        _hold(W, i0, nb, tmp, r, idle)
        _apply(W, i0, nb, tmp, r, c)
        _supervise_block(W, nb, tmp, c)
        ended = _ends(W, i0, nb, tmp, r, out, c)
        _plant(W, i0, nb, tmp, r, c)
        _put_back(W, i0, nb, tmp, r)
        _rewards(W, i0, nb, tmp, out)
    for i in range(nb):
        if r.mode[i0 + i] == RESET:  # once an episode
            _reset(W, W0, i, i0 + i, r, out, c)
    _observe(W, i0, nb, tmp, r, out, c, going > 0)
    return ended


@_inline
def _scratch(idle):  # type: ignore[no-untyped-def]
    """A thread's :class:`Scratch`; room to keep idle robots' columns if ``idle``."""
    return Scratch(
        np.empty(BLOCK, dtype=np.int64), np.empty(BLOCK), np.empty(BLOCK, dtype=np.bool_),
        np.empty((N_MOVED, BLOCK)), np.empty((4, BLOCK)), np.empty((2, BLOCK)),
        np.empty((L.W_ROWS, BLOCK if idle else 0)),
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
    :class:`Shown`, ``spec`` a one-record array of :data:`SPEC`. Each of ``workers`` threads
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
         "_rewards", "_observe", "_reset", "_sample", "_scratch", "_thread")  # fmt: skip

STEP_ROBOTS = {
    "serial": compile_cached(_step_robots_py),
    "parallel": compile_cached(_step_robots_py, True, "_par"),
}


__all__ = [
    "BLOCK", "COLS", "C_DV", "C_NOISE", "C_PHIR", "C_REF", "C_SLIP", "IDLE", "N_OBS_BASE", "PAD",
    "PARTS", "RESET", "SPEC", "STEP", "STEP_ROBOTS", "Robots", "Shown", "n_columns",
]  # fmt: skip
