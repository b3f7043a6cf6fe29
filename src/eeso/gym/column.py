"""One robot's column of the environment's step: its inputs, torques, start and error.

The per-robot kernels of :mod:`eeso.gym.kernel` (each on column ``i`` of a block ``W``), the
layout of the input table and the structs the step works over: :data:`FLEET` (the fleet's
constants, one record, read into a :class:`Config`), :class:`Robots` (the per-robot arrays the
step reads and updates), :class:`Shown` (what the sample shows) and :class:`Scratch`.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import types
from numba.core.imputils import impl_ret_borrowed
from numba.extending import intrinsic, register_jitable
from numba.np.arrayobj import make_array, populate_array

from eeso.model import heading_point
from eeso.observers.family import linear_update
from eeso.sim import layout as L
from eeso.sim import loop, schedule, trig
from eeso.sim.compiled import BLOCK  # robots per block, as the batch
from eeso.sim.jit import JIT_OPTIONS, scalar
from eeso.sim.kernels import actuate, observer_input
from eeso.sim.layout import OBS_Z, W_ROWS

STEP, RESET, IDLE = 0, 1, 2
PAD = 8  # spare columns of a block
COLS = BLOCK + PAD  # columns of a block: padded, its rows spread over the cache sets


def n_columns(plant_steps: int) -> int:
    """Columns of an input table row (the schedule's, :data:`eeso.sim.schedule.I_NOISE` ...).

    For ``plant_steps`` RK4 steps per sample: ``d_v`` and ``d_w`` at their ``2 P + 1`` stage
    times after the inputs of the work array's rows.
    """
    return schedule.I_DV + 2 * (2 * plant_steps + 1)


N_OBS_BASE = 12  # measured x, y, cos phi, sin phi; reference (6); measured error (2)

#: the fleet's constants, one record (``Fleet.spec``): the step reads them into a :class:`Config`
FLEET = np.dtype(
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
Config = namedtuple(
    "Config",
    "bound n_steps ts h plant_steps delay thr2 steady_from observe z1_meas w_sup torque_penalty "
    "divergence_penalty last",
)
"""The record's values and a derived one: the table's last row."""
Robots = namedtuple("Robots", "ring inp rows ks mode act")
"""Per robot: delay lines, input table, its row and sample, mode, the policy's action.

``inp`` and ``ring`` are laid out as the schedule's (:func:`eeso.sim.schedule.load`):
``inp[row, :, 0]`` a sample's row of the input table, ``ring[slot, :, i]`` robot ``i``'s
delay line.
"""
Shown = namedtuple("Shown", "obs pose ref times rew term trunc")
"""What the sample shows, one row per robot (written by the step)."""
Scratch = namedtuple("Scratch", "kl cost on held derived action keep")  # on: 0 or 1
"""One thread's work space for a block, allocated at every step (``keep``: only if needed)."""


def _inline(fn):  # type: ignore[no-untyped-def]
    """Register ``fn`` with Numba to be inlined into its compiled caller."""
    register_jitable(**JIT_OPTIONS)(fn)
    return fn


_heading = scalar(heading_point)
_errors = scalar(loop.measured_errors)
_start = scalar(loop.start)
_linear = scalar(linear_update)
_obs_input = scalar(observer_input)
_actuate = scalar(actuate)
_sin, _cos = scalar(trig.fast_sin), scalar(trig.fast_cos)
# the input load of every shell (the schedule's), robot gi's table rows in column 0
_load, _stage = scalar(loop.load), scalar(loop.load_stage)


def block_view(rows: int):  # type: ignore[no-untyped-def]
    """The intrinsic ``_block(F, b)`` for work arrays of ``rows`` rows (see :func:`_block`)."""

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
            data = builder.gep(src.data, [builder.mul(b, const(rows * COLS))])
            view = make_array(ret)(context, builder)
            populate_array(
                view, data=data, shape=[const(rows), const(COLS)],
                strides=[const(COLS * 8), const(8)], itemsize=const(8), meminfo=src.meminfo,
            )  # fmt: skip
            return impl_ret_borrowed(context, builder, ret, view._getvalue())

        return ret(F, b), codegen

    return _block


# the work array laid out for the EESO with the metrics of import time (a step composed for
# other metric members binds its own W_ROWS, OBS_Z, _block, _linear, _start:
# eeso.gym.plant_steps)
_block = block_view(W_ROWS)


@_inline
def _config(spec, inp):  # type: ignore[no-untyped-def]
    """The record ``spec[0]`` (:data:`FLEET`) as a :class:`Config` of values."""
    s = spec[0]
    return Config(
        s.bound, s.n_steps, s.ts, s.h, s.plant_steps, s.delay, s.thr2, s.steady_from, s.observe,
        s.z1_meas, s.w_sup, s.torque_penalty, s.divergence_penalty, inp.shape[0] - 1,
    )  # fmt: skip


@_inline
def _update_z(W, i, uox, uoy):  # type: ignore[no-untyped-def]
    """The linear observer's update with the applied ``U``: the loop's own kernel.

    That is :func:`eeso.observers.family.linear_update`.
    """
    ex, ey, yx, yy = _errors(W, i)
    _linear(W, i, uox, uoy, yx, yy)  # in the EESO's slot, in place


@_inline
def _reset(W, W0, i, gi, r, out, c):  # type: ignore[no-untyped-def]
    """Robot ``gi`` (column ``i``) starts over from ``W0`` at its table row ``rows[i]``.

    ``r`` and ``out`` hold the block's rows (:func:`eeso.gym.kernel._of_block`); ``gi``
    is the robot's column of the delay lines.

    Its mode becomes :data:`STEP`; the block's observation follows (:func:`_observe`).
    """
    out.rew[i] = 0.0
    out.term[i] = False
    out.trunc[i] = False
    for q in range(W_ROWS):
        W[q, i] = W0[q, 0]
    if c.observe:
        for q in range(6):
            W[OBS_Z + q, i] = 0.0
    r.ks[i] = 0
    r.mode[i] = STEP
    _load(W, i, r.inp, r.rows[i], 0, r.ring, gi, 0, c.delay)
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
        W[o + L.R_Z + q, i] = W[OBS_Z + q, i]
    uox, uoy = _obs_input(
        W[L.W_M + 2, i], W[o + L.R_TAU, i], W[o + L.R_TAU + 1, i], 0.0, 0.0, 1.0,
        W[p + L.P_MODEL, i], W[p + L.P_MODEL + 1, i], W[p + L.P_MODEL + 2, i],
        W[p + L.P_MODEL + 3, i], W[p + L.P_MODEL + 4, i],
    )  # fmt: skip
    W[o + L.R_UO, i] = uox
    W[o + L.R_UO + 1, i] = uoy
    _update_z(W, i, uox, uoy)


@_inline
def _error(W, i, x, y, phi):  # type: ignore[no-untyped-def]
    """``|p - r|`` of the point tracked at ``(x, y, phi)`` (the controller model's ``l``)."""
    px, py = _heading(x, y, phi, W[L.W_P + L.P_MODEL + 4, i])
    ex, ey = px - W[L.W_REF, i], py - W[L.W_REF + 1, i]
    return np.sqrt(ex * ex + ey * ey)


__all__ = [
    "BLOCK", "COLS", "Config", "IDLE",
    "N_OBS_BASE", "PAD", "RESET", "Robots", "FLEET", "STEP", "Scratch", "Shown", "block_view",
    "n_columns",
]  # fmt: skip
