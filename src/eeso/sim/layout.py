"""The loop's memory layout, written once: the work array's rows and the record's rows.

Every engine keeps the whole closed loop of a batch in one work array ``W`` of shape
``(W_ROWS, N)`` (robots on the last axis): the streaming-metric accumulators, the
divergence step, the state (plant, observer, held torques), the parameters, this
sample's inputs and the values recorded for it. :mod:`eeso.sim.loop` reads and writes
these rows; the engines fill the input rows and copy the record rows out.

The record (:data:`RECORD`, ``N_RECORD`` rows per sample) is what a :class:`~eeso.sim.trace.Trace`
is assembled from (:func:`eeso.sim.trace_build.finish_trace`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from eeso._types import FloatArray
from eeso.sim import streaming as ST

if TYPE_CHECKING:
    from eeso.sim.plan import Plan

# parameter rows (offsets inside the block of W_P)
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
# state rows (offsets inside the block of W_S): plant x, y, phi, v, w; observer z (6);
# the held torque tau (2)
S_Z, S_TAU = 5, 11
N_STATE = 13

# the record of one sample (rows of W_OUT, and of an engine's (T, N_RECORD, N) record)
RECORD = {
    "state": slice(0, 5),
    "measurement": slice(5, 8),
    "u": slice(8, 10),
    "u_observer": slice(10, 12),
    "tau": slice(12, 14),
    "observer": slice(14, 20),
    "slip": slice(20, 22),
    "dv": slice(22, 23),
    "dw": slice(23, 24),
}
N_RECORD = 24
R_STATE, R_MEAS, R_U, R_UO, R_TAU, R_Z, R_SLIP, R_DV, R_DW = (
    RECORD[k].start for k in RECORD
)  # fmt: skip

# rows of W
W_ACC = 0  # the N_ACC streaming accumulators (eeso.sim.streaming)
W_DIV = ST.N_ACC  # divergence step (-1: not diverged)
W_S = W_DIV + 1  # the N_STATE state rows
W_P = W_S + N_STATE  # the N_PARAMS parameter rows
W_M = W_P + N_PARAMS  # measured pose (3)
W_REF = W_M + 3  # reference sample (6): r_x, r_y, r_x', r_y', r_x'', r_y''
W_PHIR = W_REF + 6  # orientation reference
W_SLIP = W_PHIR + 1  # slip factors (2) of the right and left wheel
W_D = W_SLIP + 2  # d_v at the 3 stage times of one RK4 step, then d_w (6)
W_OUT = W_D + 6  # the N_RECORD record values of the sample
W_ROWS = W_OUT + N_RECORD


def fill_params(
    P: FloatArray,
    robot: Any,
    model: Any,
    kp: Any,
    kd: Any,
    torque_step: Any,
    torque_limit: Any,
    speed_limit: Any,
    ad: Any,
    bd: Any,
) -> None:
    """Write the parameter rows ``P`` (``(N_PARAMS, N)``): the plant's and the nominal robot's
    ``m, j, r, R, l``, the gains, the limits (torque step per sample, torque, wheel speed) and
    the discrete observer ``Ad`` (6 x 6), ``Bd`` (6 x 4), shared or one per robot."""
    n = P.shape[1]
    for k in range(5):
        P[P_ROBOT + k] = robot[k]
        P[P_MODEL + k] = model[k]
    P[P_KP], P[P_KD] = kp, kd
    P[P_STEP], P[P_LIMIT], P[P_SPEED] = torque_step, torque_limit, speed_limit
    ad, bd = np.asarray(ad, dtype=float), np.asarray(bd, dtype=float)
    P[P_AD : P_AD + 36] = ad.reshape(36, 1) if ad.ndim == 2 else ad.reshape(n, 36).T
    P[P_BD : P_BD + 24] = bd.reshape(24, 1) if bd.ndim == 2 else bd.reshape(n, 24).T


def work_array(plan: Plan, pad: int = 0) -> FloatArray:
    """The initial work array of ``plan``: ``(W_ROWS, N + pad)``, accumulators fresh, nobody
    diverged, the initial state, ``z = 0`` (NaN without an observer), zero held torque and
    every robot's parameters. Input and record rows are left NaN for the loop to fill."""
    n = plan.n
    W = np.full((W_ROWS, n + pad), np.nan)
    W[W_ACC : W_ACC + ST.N_ACC] = 0.0
    W[W_ACC : W_ACC + ST.N_ACC, :n] = ST.new_accumulators(n)
    W[W_DIV] = -1.0
    W[W_S : W_S + 5, :n] = plan.initial.T
    W[W_S + S_Z : W_S + S_Z + 6] = np.nan if plan.controller.observer is None else 0.0
    W[W_S + S_TAU : W_S + S_TAU + 2] = 0.0
    fill_params(
        W[W_P : W_P + N_PARAMS, :n],
        [getattr(plan.robot, k) for k in ("m", "j", "r", "R", "l")],
        [getattr(plan.model, k) for k in ("m", "j", "r", "R", "l")],
        plan.kp, plan.kd, plan.torque_step, plan.torque_limit, plan.wheel_speed_limit,
        plan.gains.ad, plan.gains.bd,
    )  # fmt: skip
    if pad:  # padding robots copy the last real one (finite arithmetic, results unused)
        W[:, n:] = W[:, n - 1 : n]
    return W


__all__ = [name for name in dir() if name.isupper()] + ["fill_params", "work_array"]
