"""The per-sample schedule's parts that every shell of the loop calls, written once.

:func:`clock` (the sample's time and whether it is in the steady window), :func:`load` and
:func:`load_stage` (the sample's inputs from the chunk's input table,
:attr:`eeso.sim.inputs.Chunk.table`, into the work array's input rows), :func:`record` (the
record rows out) and :func:`finished` (the stop rule). :mod:`eeso.sim.loop` re-exports them
beside the controller's and the simulator's kernels.
"""

from __future__ import annotations

import numpy as np

from eeso._jit import add, add_row, jitable, put, take
from eeso.sim.layout import N_RECORD, W_D, W_DIV, W_M, W_OUT, W_PHIR, W_REF, W_S, W_SLIP

# the input table of a chunk of samples (:attr:`eeso.sim.inputs.Chunk.table`, ``(C, cols, n)``):
# per sample the columns of the work array's input rows from ``W_M`` on, the measurement
# noise in place of the measured pose, then ``d_v`` at all ``G = 2 P + 1`` stage times of
# the sample's ``P`` plant steps and ``d_w`` at the same times
I_NOISE = 0  # additive pose measurement noise with its bias (3)
I_REF = W_REF - W_M  # r_x, r_y, r_x', r_y', r_x'', r_y''
I_PHIR = W_PHIR - W_M  # orientation reference
I_SLIP = W_SLIP - W_M  # slip factors of the right and left wheel (2)
I_DV = W_D - W_M  # d_v at the G stage times, then d_w at them


@jitable
def clock(k, ts, steady_from):  # type: ignore[no-untyped-def]
    """The schedule of sample ``k``, written once for every shell.

    Its time ``t_k = k Ts`` and whether it is in the steady-state window
    (``t_k >= steady_state_from``, to round-off).
    """
    tk = k * ts
    return tk, tk >= steady_from - 1e-12


@jitable
def finished(W, i, k, n_steps):  # type: ignore[no-untyped-def]
    """Whether the run of robot(s) ``i`` ends with sample ``k``: the stop rule of every shell.

    At the horizon (``k = n_steps``, the last recorded sample) or once diverged
    (:func:`supervise` set ``W_DIV``); a batch stops when every robot has finished, with no
    plant step after that sample.
    """
    return np.logical_or(k >= n_steps, W[W_DIV, i] >= 0.0)


@jitable
def load(W, i, inp, c, j, ring, g, k, delay):  # type: ignore[no-untyped-def]
    """Sample ``k``'s inputs into the input rows of robot(s) ``i``: the input load of every shell.

    ``inp[c, :, j]`` is the sample's row of the input table (:data:`I_NOISE` ...; ``j`` the
    robot's column there, 0 when the batch shares its inputs). The true pose enters the
    delay line ``ring`` (``(delay + 1, 3, N)``, robot column ``g``) and the measured pose
    is the one ``delay`` samples back plus the noise; then the reference, its orientation,
    the slip factors and the disturbances of the first plant step's stages
    (:func:`load_stage`). ``i``, ``j``, ``g``: integers (one robot), NumPy indices (the
    NumPy engine's robots) or, compiled, one block ``(nb, i0)`` (the batch shell's; see
    :func:`eeso._jit.take`), and ``inp`` then 2-D when the block's robots share it.
    """
    if delay > 0:
        d1 = delay + 1
        back = (k - delay) % d1 if k >= delay else 0
        for q in range(3):
            put(ring, k % d1, q, g, W, W_S + q, i)
        for q in range(3):
            take(W, W_M + q, i, inp, c, I_NOISE + q, j)
            add(W, W_M + q, i, ring, back, q, g)
    else:  # the pose of this sample (the delay line holds only it)
        for q in range(3):
            take(W, W_M + q, i, inp, c, I_NOISE + q, j)
            add_row(W, W_M + q, i, W_S + q)
    for q in range(I_REF, I_DV):
        take(W, W_M + q, i, inp, c, q, j)
    load_stage(W, i, inp, c, j, 0)


@jitable
def load_stage(W, i, inp, c, j, p):  # type: ignore[no-untyped-def]
    """``d_v, d_w`` at the three stage times of plant step ``p`` of sample row ``c`` into ``W_D``."""
    g = (inp.shape[1] - I_DV) // 2
    for q in range(3):
        take(W, W_D + q, i, inp, c, I_DV + 2 * p + q, j)
        take(W, W_D + 3 + q, i, inp, c, I_DV + g + 2 * p + q, j)


@jitable
def record(W, i, rec, row, j):  # type: ignore[no-untyped-def]
    """The record rows of robot(s) ``i`` into ``rec[row, :, j]``: the record copy of every shell."""
    for q in range(N_RECORD):
        rec[row, q, j] = W[W_OUT + q, i]


__all__ = [
    "I_DV",
    "I_NOISE",
    "I_PHIR",
    "I_REF",
    "I_SLIP",
    "clock",
    "finished",
    "load",
    "load_stage",
    "record",
]
