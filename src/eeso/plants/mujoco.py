"""A differential-drive robot in MuJoCo, closed by the simulator's own sampled loop.

The robot is the MJCF model of :mod:`eeso.plants.mjcf` (:func:`robot_mjcf`), generated
from the scenario's ``[robot]`` values with their mass ``m`` and yaw inertia ``j``; its
names are re-exported here.

What the paper's model leaves out and MuJoCo keeps: the wheels' spin inertia (an
effective mass ``m + 2 I_w / r^2`` and yaw inertia ``j + 2 I_w R^2 / r^2``), soft
contact and finite friction (wheels slip when the torque asks for more than
``mu m g``; the lateral no-slip constraint is a friction force, not an identity).

:func:`simulate_mujoco` runs the closed loop: the scenario's reference, disturbances,
sensor noise/delay and slip factors come from the same :class:`~eeso.sim.inputs.InputStream`
as the built-in plant; ``d_v`` and ``d_w`` act as a force ``m d_v`` along the heading
and a torque ``j d_w`` about the vertical on the chassis.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from eeso.embedded import embeddable
from eeso.metrics import metric_arrays, metrics_row
from eeso.model import apply_pi, lumped_disturbance
from eeso.plants import mjcf
from eeso.plants.mjcf import *  # noqa: F403 - the robot's model (mjcf.__all__), re-exported
from eeso.plants.mjcf import MujocoOptions, build_model, import_mujoco
from eeso.plants.mujoco_kernels import compiled_helpers
from eeso.scenario import Scenario
from eeso.sim import layout as L
from eeso.sim.inputs import InputStream
from eeso.sim.loop import clock, finished
from eeso.sim.plan import build_plan
from eeso.sim.result import Result
from eeso.sim.trace_build import finish_trace

if TYPE_CHECKING:
    import mujoco


@dataclass
class _Handles:
    chassis: int
    qpos_wheels: tuple[int, int]
    dof_wheels: tuple[int, int]


def _handles(model: mujoco.MjModel) -> _Handles:
    mj = import_mujoco()
    body = mj.mj_name2id(model, mj.mjtObj.mjOBJ_BODY, "chassis")
    jr = mj.mj_name2id(model, mj.mjtObj.mjOBJ_JOINT, "right_wheel")
    jl = mj.mj_name2id(model, mj.mjtObj.mjOBJ_JOINT, "left_wheel")
    return _Handles(
        chassis=body,
        qpos_wheels=(int(model.jnt_qposadr[jr]), int(model.jnt_qposadr[jl])),
        dof_wheels=(int(model.jnt_dofadr[jr]), int(model.jnt_dofadr[jl])),
    )


def _rotation(quat: np.ndarray) -> np.ndarray:
    w, x, y, z = quat.tolist()  # Python floats: the same roundings as NumPy's scalars, faster
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def set_state(
    model: mujoco.MjModel, data: mujoco.MjData, x: float, y: float, phi: float, v: float, w: float
) -> None:
    """Place the robot at pose ``(x, y, phi)`` rolling with ``v, w`` (wheels without slip)."""
    mj = import_mujoco()
    hd = _handles(model)
    r = float(model.geom_size[mj.mj_name2id(model, mj.mjtObj.mjOBJ_GEOM, "right_tyre")][0])
    R = float(model.body_pos[mj.mj_name2id(model, mj.mjtObj.mjOBJ_BODY, "left_wheel")][1])
    mj.mj_resetData(model, data)
    data.qpos[0:3] = (x, y, r)
    data.qpos[3:7] = (math.cos(phi / 2), 0.0, 0.0, math.sin(phi / 2))
    data.qvel[0:3] = (v * math.cos(phi), v * math.sin(phi), 0.0)
    data.qvel[3:6] = (0.0, 0.0, w)
    data.qvel[hd.dof_wheels[0]] = (v + R * w) / r
    data.qvel[hd.dof_wheels[1]] = (v - R * w) / r
    mj.mj_forward(model, data)


def read_state(
    data: mujoco.MjData, phi_prev: float | None = None, rot: np.ndarray | None = None
) -> tuple[float, ...]:
    """``(x, y, phi, v, w)`` of the chassis from its free joint; ``phi`` unwrapped near ``phi_prev``.

    ``v`` is the axle midpoint's velocity along the heading, ``w`` the world yaw rate.
    ``rot`` is the chassis rotation of ``data.qpos`` when the caller has it already.
    """
    qpos, qvel = data.qpos, data.qvel
    if rot is None:
        rot = _rotation(qpos[3:7])
    r = rot.tolist()
    yaw = math.atan2(r[1][0], r[0][0])
    if phi_prev is not None:
        yaw = phi_prev + math.remainder(yaw - phi_prev, 2.0 * math.pi)
    x, y, vx, vy = qpos[0].item(), qpos[1].item(), qvel[0].item(), qvel[1].item()
    w = float(rot.dot(qvel[3:6])[2])  # np.dot: the BLAS call of rot @ v, bit for bit
    return (x, y, yaw, vx * math.cos(yaw) + vy * math.sin(yaw), w)


def _heading_acceleration(
    data: mujoco.MjData, phi: float, w: float, l: float, rot: np.ndarray | None = None
) -> tuple[float, float]:
    """``p''`` of the heading point from MuJoCo's accelerations of the last step's start.

    ``rot`` is the chassis rotation of ``data.qpos`` when the caller has it already.
    """
    qacc = data.qacc
    if rot is None:
        rot = _rotation(data.qpos[3:7])
    alpha = float(rot.dot(qacc[3:6])[2])
    c, s = math.cos(phi), math.sin(phi)
    return (
        qacc[0].item() + l * (-s * alpha - c * w * w),
        qacc[1].item() + l * (c * alpha - s * w * w),
    )


def simulate_mujoco(
    sc: Scenario,
    *,
    controller: str | None = None,
    options: Mapping[str, Any] | MujocoOptions | None = None,
) -> Result:
    """Run scenario ``sc`` on the MuJoCo robot and return the same :class:`~eeso.sim.result.Result`.

    A thin shell over the simulator's own sampled loop (:mod:`eeso.sim.loop`): every
    ``controller.sample_period`` the compiled controller sample and supervision
    (:func:`eeso.sim.compiled.plant_sample`) run on the pose read from the chassis' free
    joint (through the scenario's sensor delay and noise, as on the built-in plant); MuJoCo
    then takes ``sample_period / h`` steps of ``h = simulation.dt / simulation.substeps``
    with the torque held, in place of the RK4 steps. ``d_v``, ``d_w`` act as the force
    ``m d_v`` along the heading and the torque ``j d_w`` on the chassis, updated every
    MuJoCo step; slip factors scale the motor torques. ``actuator.wheel_speed_limit`` acts
    on the wheel speeds the chassis motion implies (as on the built-in plant).

    ``disturbance`` in the result is the lumped ``D = p'' - Pi(phi) tau`` actually
    felt (MuJoCo's heading-point acceleration at each sample minus what the paper's
    model attributes to the torque), so it includes wheel inertia, contact and slip;
    ``estimate_target`` is ``p'' - U_observer - w_out r''``, what ``z3`` should track.
    Metrics are computed by :func:`eeso.metrics.metric_arrays` from that trace. MuJoCo's
    warnings go to the caller's handler (``mujoco.set_mju_user_warning``) or nowhere, never
    to ``MUJOCO_LOG.TXT``; a run that MuJoCo finds unstable is reported as diverged.

    Parameters
    ----------
    sc : Scenario
        The scenario.
    controller : str, optional
        ``eeso``, ``eso`` or ``eso-ff`` (default the scenario's); ``ideal`` is refused.
    options : MujocoOptions or mapping, optional
        :class:`MujocoOptions` or a mapping of its fields (friction, wheel_mass, ...).

    Returns
    -------
    Result

    Examples
    --------
    >>> import eeso
    >>> from eeso.plants.mujoco import simulate_mujoco
    >>> sc = eeso.load_scenario(
    ...     overrides={"simulation.duration": 8.0, "actuator.torque_limit": 3.0}
    ... )
    >>> simulate_mujoco(sc).metrics["rms_error"] < 0.01  # doctest: +SKIP
    True
    """
    from eeso.sim.compiled import load_one, shells

    name = controller or sc.controller.type
    if name not in embeddable():
        raise ValueError(
            f"controller.type must be one of {embeddable()} on the MuJoCo plant; got {name!r}"
        )
    opts = MujocoOptions.from_mapping(
        options if isinstance(options, MujocoOptions) else {**sc.plant.options(), **(options or {})}
    )
    mj = import_mujoco()
    plan = build_plan([sc], name)
    plant_sample = shells(plan.controller).plant_sample
    w_out = float(plan.controller.output_weight)
    model = build_model(sc, opts)
    data = mj.MjData(model)
    hd = _handles(model)
    m, j = float(plan.robot.m), float(plan.robot.j)
    nom_l = float(plan.model.l)
    set_state(model, data, *(float(a) for a in plan.initial[0]))

    n_t = plan.n_steps + 1
    W = L.work_array(plan)
    rec = np.full((n_t, L.N_RECORD, 1), np.nan)
    acc = np.full((n_t, 2), np.nan)  # heading-point acceleration p'' over each interval
    ref_rec = np.full((n_t, 6), np.nan)
    diverged_step = -1
    thr2 = plan.divergence_threshold**2
    s = read_state(data)
    ring = np.repeat(np.asarray(s[:3])[None, :, None], plan.delay + 1, axis=0)
    previous = mj.get_mju_user_warning()
    if previous is None:  # no MUJOCO_LOG.TXT in the user's folder; a caller's handler stays
        mj.set_mju_user_warning(lambda message: None)
    # per-sample Python kept to the calls into MuJoCo, the controller sample and BLAS (the
    # rotated velocities, as NumPy computes them); the rest is compiled: the inputs of a
    # chunk are the input table that every shell loads (eeso.sim.loop.load)
    jit = compiled_helpers()
    push, force = jit["push"], jit["force"]
    rotation, finish = jit["rotation"], jit["finish"]
    step, clock_ = mj.mj_step, clock
    Wv, steps, delay = W[:, 0], plan.plant_steps, plan.delay
    ts, steady_from, n_steps = plan.ts, plan.steady_state_from, plan.n_steps
    ctrl, xmat, xfrc, qpos, qvel = data.ctrl, data.xmat, data.xfrc_applied, data.qpos, data.qvel
    qacc, qacc3, qvel3, chassis = data.qacc, data.qacc[3:6], data.qvel[3:6], hd.chassis
    unstable = data.warning[int(mj.mjtWarning.mjWARN_BADQACC)]  # a live view
    rot, st, qa, spare = np.empty((3, 3)), np.array(s), np.empty(2), np.empty(2)
    alpha = 0.0
    try:
        for chunk in InputStream(plan).chunks():
            size, ref = chunk.size, chunk.ref[:, :, 0]
            ref_rec[chunk.k0 : chunk.k0 + size] = ref
            table = chunk.table
            fv = (m * chunk.dv[:, 0 : 2 * steps : 2, 0]).tolist()  # m d_v and j d_w at each
            tw = (j * chunk.dw[:, 0 : 2 * steps : 2, 0]).tolist()  # MuJoCo step's start
            for c in range(size):
                k = chunk.k0 + c
                load_one(W, st, table, c, ring, k, delay)
                tk, steady = clock_(k, ts, steady_from)
                bad = plant_sample(W, k, tk, steady, thr2, w_out, rec)
                end = bool(finished(W, 0, k, n_steps))
                push(Wv, ctrl, not end, xmat, xfrc, chassis, fv[c][0], tw[c][0])
                if end and bad:
                    diverged_step = k
                if end and not bad:
                    # the last sample's p'' is that of the held torque over the next interval
                    mj.mj_forward(model, data)
                    acc[k] = _heading_acceleration(data, st[2], st[4], nom_l)
                if end:
                    break
                for i in range(steps):
                    if i > 0:
                        force(xmat, xfrc, chassis, fv[c][i], tw[c][i])
                    step(model, data)
                    if i == 0:  # p'' from the accelerations at the interval's start
                        rotation(qpos, qacc, rot, qa)
                        alpha = rot.dot(qacc3)[2]  # np.dot: the BLAS call of rot @ v
                if steps > 1:
                    rotation(qpos, qacc, rot, spare)
                status = finish(qpos, qvel, rot, rot.dot(qvel3)[2], qa, alpha, st, nom_l, acc, k)
                if status == 2:
                    st[:] = read_state(data, st[2], rot)
                    status = 0 if all(math.isfinite(a) for a in st) else 1
                if unstable.number > 0 or status:
                    # MuJoCo resets an unstable simulation: report it as diverged instead
                    diverged_step = k + 1
                    break
            else:
                continue
            break
    finally:
        mj.set_mju_user_warning(previous)
    return _result(plan, rec, acc, ref_rec, diverged_step, name, w_out)


def _result(
    plan: Any,
    rec: np.ndarray,
    acc: np.ndarray,
    ref_rec: np.ndarray,
    diverged_step: int,
    name: str,
    w_out: float,
) -> Result:
    rob, nom_l = plan.robot, float(plan.model.l)
    R = L.RECORD
    rec = rec[:, :, 0]
    phi, tau, slip, uo = rec[:, 2], rec[:, R["tau"]], rec[:, R["slip"]], rec[:, R["u_observer"]]
    tau_p = tau * slip
    pi_x, pi_y = apply_pi(phi, tau_p[:, 0], tau_p[:, 1], rob.m, rob.j, rob.r, rob.R, nom_l)
    d = np.stack([acc[:, 0] - pi_x, acc[:, 1] - pi_y], axis=1)
    target = acc - uo - w_out * ref_rec[:, 4:6]
    trace = finish_trace(
        plan, rec[:, :, None], ref_rec[:, :, None], np.array([diverged_step], dtype=np.int64),
        disturbance=d[:, :, None], estimate_target=target[:, :, None],
    )  # fmt: skip
    arrays = metric_arrays(trace, plan.steady_state_from, plan.convergence_tolerance)
    return Result.from_trace(trace, 0, metrics_row(arrays, 0), name, copy=False)


def model_disturbance(res: Result, sc: Scenario) -> np.ndarray:
    """``(T, 2)`` the part of ``res.disturbance`` the paper's model explains.

    The lumped ``D`` of the paper's model (docs/reference/contracts.md) evaluated on the recorded state with the scenario's
    ``d_v, d_w``; ``res.disturbance`` minus this is what MuJoCo adds (wheel inertia,
    contact, slip).
    """
    plan = build_plan([sc], res.controller)
    t = res.t[:, None]
    dv = np.asarray(plan.disturbance.v.evaluate(t), dtype=float).reshape(t.shape[0], -1)[:, 0]
    dw = np.asarray(plan.disturbance.w.evaluate(t), dtype=float).reshape(t.shape[0], -1)[:, 0]
    phi, v, w = res.state[:, 2], res.state[:, 3], res.state[:, 4]
    return np.stack(lumped_disturbance(phi, v, w, dv, dw, float(plan.model.l)), axis=1)


__all__ = [
    *mjcf.__all__,  # the robot's MJCF model (re-exported)
    "model_disturbance",
    "read_state",
    "set_state",
    "simulate_mujoco",
]
