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
from eeso.plants.mjcf import (
    GRAVITY,
    INTEGRATORS,
    MassProperties,
    MujocoOptions,
    build_model,
    import_mujoco,
    mass_properties,
    robot_mjcf,
)
from eeso.scenario import Scenario
from eeso.sim import layout as L
from eeso.sim.inputs import InputStream
from eeso.sim.loop import clock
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
    """``p''`` of the heading point from MuJoCo's accelerations of the last step's start
    (``rot``: the chassis rotation of ``data.qpos``, when the caller has it already)."""
    qacc = data.qacc
    if rot is None:
        rot = _rotation(data.qpos[3:7])
    alpha = float(rot.dot(qacc[3:6])[2])
    c, s = math.cos(phi), math.sin(phi)
    return (
        qacc[0].item() + l * (-s * alpha - c * w * w),
        qacc[1].item() + l * (c * alpha - s * w * w),
    )


def _load_py(Wv, st, ring, slot, back, row, w_s, w_m):  # type: ignore[no-untyped-def]
    """``Chunk.load`` of one sample for one robot, compiled: the state ``st`` (5) into ``Wv``
    (rows ``w_s``..) and the delay line ``ring`` (row ``slot``), then the input rows
    ``Wv[w_m:]`` = ``row`` (noise, reference, its orientation, slip, first-stage ``d_v``,
    ``d_w``) with the delayed pose ``ring[back]`` added to the noise."""
    for q in range(5):
        Wv[w_s + q] = st[q]
    for q in range(3):
        ring[slot, q] = st[q]
    for q in range(row.shape[0]):
        Wv[w_m + q] = row[q]
    for q in range(3):
        Wv[w_m + q] += ring[back, q]


def _push_py(Wv, rec_k, w_out, ctrl, w_tau, slip, step, xmat, xfrc, chassis, f, tw):  # type: ignore[no-untyped-def]
    """After the controller sample: its record row into ``rec_k``, the torques times the
    slip factors into ``ctrl`` and, if MuJoCo is to ``step``, the disturbance force ``f``
    along the heading and the torque ``tw`` about the vertical onto the chassis."""
    for q in range(rec_k.shape[0]):
        rec_k[q] = Wv[w_out + q]
    ctrl[0] = Wv[w_tau] * slip[0]
    ctrl[1] = Wv[w_tau + 1] * slip[1]
    if step:
        _force_py(xmat, xfrc, chassis, f, tw)


def _force_py(xmat, xfrc, chassis, f, tw):  # type: ignore[no-untyped-def]
    """The force ``f`` along the chassis heading and the torque ``tw`` about the vertical."""
    heading = math.atan2(xmat[chassis, 3], xmat[chassis, 0])
    xfrc[chassis, 0], xfrc[chassis, 1], xfrc[chassis, 2] = (
        f * math.cos(heading),
        f * math.sin(heading),
        0.0,
    )
    xfrc[chassis, 3], xfrc[chassis, 4], xfrc[chassis, 5] = 0.0, 0.0, tw


def _rotation_py(qpos, out):  # type: ignore[no-untyped-def]
    """:func:`_rotation` of the free joint's quaternion ``qpos[3:7]`` into ``out``."""
    w, x, y, z = qpos[3], qpos[4], qpos[5], qpos[6]
    out[0, 0], out[0, 1], out[0, 2] = (
        1 - 2 * (y * y + z * z),
        2 * (x * y - w * z),
        2 * (x * z + w * y),
    )
    out[1, 0], out[1, 1], out[1, 2] = (
        2 * (x * y + w * z),
        1 - 2 * (x * x + z * z),
        2 * (y * z - w * x),
    )
    out[2, 0], out[2, 1], out[2, 2] = (
        2 * (x * z - w * y),
        2 * (y * z + w * x),
        1 - 2 * (x * x + y * y),
    )


def _acceleration_py(qacc, alpha, st, l, acc_k):  # type: ignore[no-untyped-def]
    """:func:`_heading_acceleration` into ``acc_k`` (``alpha``: the chassis' yaw acceleration,
    ``st``: the state at the sample)."""
    phi, w = st[2], st[4]
    c, s = math.cos(phi), math.sin(phi)
    acc_k[0] = qacc[0] + l * (-s * alpha - c * w * w)
    acc_k[1] = qacc[1] + l * (c * alpha - s * w * w)


def _state_py(qpos, qvel, rot, wz, st):  # type: ignore[no-untyped-def]
    """:func:`read_state` into ``st`` (unwrapped near ``st[2]``; ``wz``: the world yaw rate).

    Returns 0, 1 when a value is not finite, or 2 (``st`` untouched) when the heading change
    is half a turn to the last bit, a tie that :func:`read_state` rounds instead."""
    yaw = math.atan2(rot[1, 0], rot[0, 0])
    two_pi = 2.0 * math.pi
    turn = np.fmod(yaw - st[2], two_pi)  # math.remainder from the exact fmod
    if turn > 0.5 * two_pi:
        turn -= two_pi
    elif turn < -0.5 * two_pi:
        turn += two_pi
    elif turn == 0.5 * two_pi or turn == -0.5 * two_pi:
        return 2
    yaw = st[2] + turn
    st[0], st[1], st[2] = qpos[0], qpos[1], yaw
    st[3], st[4] = qvel[0] * math.cos(yaw) + qvel[1] * math.sin(yaw), wz
    for q in range(5):
        if not np.isfinite(st[q]):
            return 1
    return 0


_JIT: dict[str, Any] = {}


def _compiled() -> dict[str, Any]:
    """The helpers above compiled by Numba (cached on disk), by name without ``_py``: the
    per-sample work of :func:`simulate_mujoco` other than MuJoCo's and BLAS's calls."""
    if not _JIT:
        import numba

        jit = numba.njit(cache=True)
        globals()["_force_py"] = _JIT["force"] = jit(_force_py)
        for f in (_load_py, _push_py, _rotation_py, _acceleration_py, _state_py):
            _JIT[f.__name__[1:-3]] = jit(f)
    return _JIT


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
    from eeso.sim.compiled import shells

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
    rec = np.full((n_t, L.N_RECORD), np.nan)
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
    # chunk are laid out once as the work array's contiguous input rows (W_M .. W_OUT)
    jit = _compiled()
    load, push, force, rotation = jit["load"], jit["push"], jit["force"], jit["rotation"]
    acceleration, state = jit["acceleration"], jit["state"]
    Wv, d1, steps, delay = W[:, 0], plan.delay + 1, plan.plant_steps, plan.delay
    ring2 = np.ascontiguousarray(ring[:, :, 0])
    ctrl, xmat, xfrc, qpos, qvel = data.ctrl, data.xmat, data.xfrc_applied, data.qpos, data.qvel
    qacc, qacc3, qvel3, chassis = data.qacc, data.qacc[3:6], data.qvel[3:6], hd.chassis
    unstable = data.warning[int(mj.mjtWarning.mjWARN_BADQACC)]  # a live view
    rot, st = np.empty((3, 3)), np.array(s)
    w_tau = L.W_S + L.S_TAU
    try:
        for chunk in InputStream(plan).chunks():
            size, ref = chunk.size, chunk.ref[:, :, 0]
            ref_rec[chunk.k0 : chunk.k0 + size] = ref
            rows = np.empty((size, L.W_OUT - L.W_M))
            rows[:, 0:3] = chunk.noise[:, :, 0]
            rows[:, 3:9] = ref
            rows[:, 9] = np.arctan2(
                np.ascontiguousarray(ref[:, 3]), np.ascontiguousarray(ref[:, 2])
            )
            rows[:, 10:12] = chunk.slip[:, :, 0]
            rows[:, 12:15] = chunk.dv[:, 0:3, 0]
            rows[:, 15:18] = chunk.dw[:, 0:3, 0]
            slip = np.ascontiguousarray(chunk.slip[:, :, 0])
            fv = (m * chunk.dv[:, 0 : 2 * steps : 2, 0]).tolist()  # m d_v and j d_w at each
            tw = (j * chunk.dw[:, 0 : 2 * steps : 2, 0]).tolist()  # MuJoCo step's start
            for c in range(size):
                k = chunk.k0 + c
                load(Wv, st, ring2, k % d1, (k - delay) % d1 if k >= delay else 0, rows[c],
                     L.W_S, L.W_M)  # fmt: skip
                tk, steady = clock(k, plan.ts, plan.steady_state_from)
                bad = plant_sample(W, k, tk, steady, thr2, w_out)
                last = k == plan.n_steps
                push(Wv, rec[k], L.W_OUT, ctrl, w_tau, slip[c], not (bad or last), xmat, xfrc,
                     chassis, fv[c][0], tw[c][0])  # fmt: skip
                if bad:
                    diverged_step = k
                    break
                if last:
                    # the last sample's p'' is that of the held torque over the next interval
                    mj.mj_forward(model, data)
                    acc[k] = _heading_acceleration(data, st[2], st[4], nom_l)
                    break
                for i in range(steps):
                    if i > 0:
                        force(xmat, xfrc, chassis, fv[c][i], tw[c][i])
                    mj.mj_step(model, data)
                    if i == 0:
                        rotation(qpos, rot)
                        acceleration(qacc, rot.dot(qacc3)[2], st, nom_l, acc[k])
                if steps > 1:
                    rotation(qpos, rot)
                status = state(qpos, qvel, rot, rot.dot(qvel3)[2], st)  # np.dot as rot @ v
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
    return Result.from_trace(trace, 0, metrics_row(arrays, 0), name)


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
    "GRAVITY",
    "INTEGRATORS",
    "MassProperties",
    "MujocoOptions",
    "build_model",
    "mass_properties",
    "model_disturbance",
    "read_state",
    "robot_mjcf",
    "set_state",
    "simulate_mujoco",
]
