"""The loop's memory layout, written once: the work array's rows and the record's rows.

Every engine keeps the whole closed loop of a batch in one work array ``W`` of shape
``(W_ROWS + n_acc, N)`` (robots on the last axis): the divergence step, the state
(plant, observer, held torques), the parameters, this sample's inputs, the values recorded
for it, the plant member's rows and, from ``W_ACC``, the ``n_acc`` accumulator rows of the
registered metrics (:mod:`eeso.sim.streaming`). :mod:`eeso.sim.loop` reads and writes
these rows; the engines fill the input rows and copy the record rows out.

The record (:data:`RECORD`, ``N_RECORD`` rows per sample) is what a :class:`~eeso.sim.trace.Trace`
is assembled from (:func:`eeso.sim.trace_build.finish_trace`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from eeso._rows import (
    N_MEMBER,
    N_PARAMS,
    N_PLANT,
    N_RECORD,
    N_STATE,
    P_AD,
    P_APPLIED,
    P_BD,
    P_KD,
    P_KP,
    P_LAW,
    P_LIMIT,
    P_MODEL,
    P_OBS,
    P_ROBOT,
    P_SPEED,
    P_STEP,
    P_TS,
    P_WOUT,
    P_Z1,
    P_Z2,
    R_D,
    R_DV,
    R_DW,
    R_MEAS,
    R_SLIP,
    R_STATE,
    R_TARGET,
    R_TAU,
    R_U,
    R_UO,
    R_Z,
    RECORD,
    S_LAW,
    S_TAU,
    S_Z,
    W_ACC,
    W_D,
    W_DIV,
    W_M,
    W_OUT,
    W_P,
    W_PHIR,
    W_PLANT_P,
    W_PLANT_S,
    W_REF,
    W_ROWS,
    W_S,
    W_SLIP,
)
from eeso._types import FloatArray
from eeso.sim import streaming as ST

if TYPE_CHECKING:
    from eeso.sim.plan import Plan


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
    w_out: Any = 1.0,
    applied: Any = 1.0,
    ts: Any = np.nan,
    members: FloatArray | None = None,
    z1_from_output: Any = 1.0,
    z2_at_rest: Any = 0.0,
) -> None:
    """Write the parameter rows ``P`` (``(N_PARAMS, N)``).

    Parameters
    ----------
    P : numpy.ndarray
        The parameter block of a work array, ``(N_PARAMS, N)``.
    robot, model : sequence
        The plant's and the nominal robot's ``m, j, r, R, l``.
    kp, kd : float or numpy.ndarray
        The gains, shared or one per robot.
    torque_step, torque_limit, speed_limit : float or numpy.ndarray
        The limits: torque step per sample, torque, wheel speed.
    ad, bd : numpy.ndarray
        The linear observer's ``Ad`` (6 x 6), ``Bd`` (6 x 4), shared or one per robot.
    w_out, applied : float
        The observer's output weight and input flag.
    ts : float
        The controller's sample period [s].
    z1_from_output, z2_at_rest : float
        The observer's start: 1 puts ``z1`` at the first measured output, 1 puts ``z2`` at
        what the robot at rest has (``-w_out r'``); 0 leaves them at zero.
    members : numpy.ndarray, optional
        The observer's and the law's parameter rows, ``(2 N_MEMBER,)`` or
        ``(2 N_MEMBER, N)`` (default zeros).
    """
    n = P.shape[1]
    for k in range(5):
        P[P_ROBOT + k] = robot[k]
        P[P_MODEL + k] = model[k]
    P[P_KP], P[P_KD] = kp, kd
    P[P_STEP], P[P_LIMIT], P[P_SPEED] = torque_step, torque_limit, speed_limit
    ad, bd = np.asarray(ad, dtype=float), np.asarray(bd, dtype=float)
    P[P_AD : P_AD + 36] = ad.reshape(36, 1) if ad.ndim == 2 else ad.reshape(n, 36).T
    P[P_BD : P_BD + 24] = bd.reshape(24, 1) if bd.ndim == 2 else bd.reshape(n, 24).T
    P[P_WOUT], P[P_APPLIED], P[P_TS] = w_out, applied, ts
    P[P_Z1], P[P_Z2] = z1_from_output, z2_at_rest
    rows = np.zeros(2 * N_MEMBER) if members is None else np.asarray(members, dtype=float)
    P[P_OBS : P_OBS + 2 * N_MEMBER] = rows.reshape(2 * N_MEMBER, -1)


def work_array(plan: Plan, pad: int = 0) -> FloatArray:
    """The initial work array of ``plan``, ``(W_ROWS + n_acc, N + pad)``.

    Accumulators fresh, nobody diverged, the initial state, ``z = 0`` (NaN without an
    observer), zero held torque and every robot's parameters. Input and record rows are
    left NaN for the loop to fill.
    """
    n = plan.n
    window = (plan.steady_state_from, plan.n_steps * plan.ts)  # the verdict's steady window
    acc = ST.new_accumulators(n, *window)
    W = np.full((W_ROWS + acc.shape[0], n + pad), np.nan)
    W[W_ACC:] = 0.0
    W[W_ACC:, :n] = acc
    W[W_DIV] = -1.0
    W[W_S : W_S + 5, :n] = plan.initial.T
    W[W_S + S_Z : W_S + S_Z + 6] = np.nan if plan.controller.observer is None else 0.0
    W[W_S + S_TAU : W_S + S_TAU + 2] = 0.0
    W[W_S + S_LAW : W_S + S_LAW + N_MEMBER] = 0.0
    W[W_PLANT_S : W_PLANT_S + N_PLANT] = 0.0  # the plant member's further states
    rows = np.zeros(N_PLANT) if plan.plant_params is None else plan.plant_params
    W[W_PLANT_P : W_PLANT_P + N_PLANT, :n] = np.asarray(rows, dtype=float).reshape(N_PLANT, -1)
    fill_params(
        W[W_P : W_P + N_PARAMS, :n],
        [getattr(plan.robot, k) for k in ("m", "j", "r", "R", "l")],
        [getattr(plan.model, k) for k in ("m", "j", "r", "R", "l")],
        plan.kp, plan.kd, plan.torque_step, plan.torque_limit, plan.wheel_speed_limit,
        plan.gains.ad, plan.gains.bd, plan.controller.output_weight, plan.observer_applied,
        plan.ts, plan.member_params, float(plan.z1_from_measurement),
        float(plan.z2_from_reference),
    )  # fmt: skip
    if pad:  # padding robots copy the last real one (finite arithmetic, results unused)
        W[:, n:] = W[:, n - 1 : n]
    return W


__all__ = [
    "N_MEMBER",
    "N_PARAMS",
    "N_PLANT",
    "N_RECORD",
    "N_STATE",
    "P_AD",
    "P_APPLIED",
    "P_BD",
    "P_KD",
    "P_KP",
    "P_LAW",
    "P_LIMIT",
    "P_MODEL",
    "P_OBS",
    "P_ROBOT",
    "P_SPEED",
    "P_STEP",
    "P_TS",
    "P_WOUT",
    "P_Z1",
    "P_Z2",
    "RECORD",
    "R_DV",
    "R_D",
    "R_DW",
    "R_MEAS",
    "R_SLIP",
    "R_STATE",
    "R_TARGET",
    "R_TAU",
    "R_U",
    "R_UO",
    "R_Z",
    "S_LAW",
    "S_TAU",
    "S_Z",
    "W_ACC",
    "W_D",
    "W_DIV",
    "W_M",
    "W_OUT",
    "W_P",
    "W_PHIR",
    "W_PLANT_P",
    "W_PLANT_S",
    "W_REF",
    "W_ROWS",
    "W_S",
    "W_SLIP",
    "fill_params",
    "work_array",
]
