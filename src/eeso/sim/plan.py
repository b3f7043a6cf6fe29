"""A batch of validated scenarios turned into the engine's parameter arrays.

One :class:`Plan` holds everything a backend needs: components whose fields are floats
(shared by the batch) or arrays of shape ``(N,)`` (one value per robot). Scenarios in a
batch must share structure (reference and disturbance types, horizon, sample period).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from eeso._constants import CONVERGENCE_TOLERANCE
from eeso._types import FloatArray
from eeso.controllers import Controller, Method, get_controller
from eeso.disturbances import DisturbanceSet, Sum
from eeso.model import RobotParams
from eeso.observers import ObserverGains
from eeso.plants import PLANTS, LoopPlant
from eeso.plants.rigid import RIGID
from eeso.references import Reference
from eeso.scenario import Scenario, ScenarioError
from eeso.scenario.members import check_discretisation


@dataclass(frozen=True)
class Plan:
    """Batched closed-loop parameters (see module docstring).

    The controller samples at ``ts``; the plant takes ``plant_steps`` RK4 steps of ``h``
    per sample. Samples are recorded at ``t_k = k ts``, ``k = 0..n_steps``.
    """

    n: int
    controller: Controller
    robot: RobotParams  # the plant
    model: RobotParams  # the controller's nominal robot
    initial: FloatArray  # (N, 5)
    reference: Reference
    disturbance: DisturbanceSet
    kp: FloatArray | float
    kd: FloatArray | float
    gains: ObserverGains  # ad, bd of shape (6, 6)/(6, 4) or (N, 6, 6)/(N, 6, 4)
    z1_from_measurement: bool
    ts: float
    n_steps: int
    plant_steps: int
    noise_std: FloatArray  # (3,) or (N, 3)
    bias: FloatArray  # (3,) or (N, 3)
    delay: int
    sensor_seed: FloatArray | float
    torque_limit: FloatArray | float  # inf when unlimited
    torque_step: FloatArray | float  # rate limit x ts, inf when unlimited
    wheel_speed_limit: FloatArray | float
    observer_applied: float  # 1: observer told the applied input, 0: the commanded U
    steady_state_from: float
    divergence_threshold: float
    convergence_tolerance: float = CONVERGENCE_TOLERANCE
    member_params: FloatArray | None = None  # (n,) or (n, N): the method's members' rows
    z2_from_reference: bool = False
    plant: LoopPlant = RIGID  # the plant member the loop integrates
    plant_params: FloatArray | None = None  # (n,) or (n, N): its n_params parameter rows

    @property
    def h(self) -> float:
        """The plant's integration step [s]: the sample period over the plant steps per sample."""
        return self.ts / self.plant_steps

    @property
    def noisy(self) -> bool:
        """Whether any robot's sensor has noise."""
        return bool(np.any(np.asarray(self.noise_std) > 0.0))


def per_robot(value: FloatArray | float, n: int) -> FloatArray:
    """A Plan field (a float shared by the batch, or an ``(N,)`` array) as an ``(N,)`` view."""
    return np.broadcast_to(np.asarray(value, dtype=float), (n,))


def _stack(items: list[Any], what: str) -> Any:
    """Stack equal-typed values: identical -> the first; floats -> array; dataclasses fieldwise."""
    first = items[0]
    if all(_equal(first, it) for it in items[1:]):
        return first
    if dataclasses.is_dataclass(first):
        if any(type(it) is not type(first) for it in items):
            raise ScenarioError(f"{what}: every run in a batch must use the same type")
        if isinstance(first, Sum):
            if any(len(it.terms) != len(first.terms) for it in items):
                raise ScenarioError(f"{what}: every run in a batch must have the same terms")
            return Sum(
                tuple(_stack([it.terms[i] for it in items], what) for i in range(len(first.terms)))
            )
        fields = [f for f in dataclasses.fields(first) if f.init]
        values = {
            f.name: _stack([getattr(it, f.name) for it in items], f"{what}.{f.name}")
            for f in fields
        }
        if any(isinstance(v, np.ndarray) and v.dtype == object for v in values.values()):
            raise ScenarioError(f"{what} cannot vary within a batch")
        return type(first)(**values)  # type: ignore[misc]
    if isinstance(first, np.ndarray):
        return np.stack(items)
    try:
        return np.asarray(items, dtype=float)
    except (TypeError, ValueError):
        raise ScenarioError(f"{what} cannot vary within a batch") from None


def _equal(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return bool(np.shape(a) == np.shape(b) and np.array_equal(a, b))
    if dataclasses.is_dataclass(a) and dataclasses.is_dataclass(b):
        return type(a) is type(b) and all(
            _equal(getattr(a, f.name), getattr(b, f.name)) for f in dataclasses.fields(a) if f.init
        )
    if isinstance(a, tuple) and isinstance(b, tuple):
        return len(a) == len(b) and all(_equal(x, y) for x, y in zip(a, b, strict=True))
    return bool(a == b)


def _shared(values: list[Any], key: str) -> Any:
    if any(v != values[0] for v in values[1:]):
        raise ScenarioError(f"{key} cannot vary within a batch")
    return values[0]


def _limit(value: float | None) -> float:
    return math.inf if value is None else float(value)


def setting(sc: Scenario, key: str) -> float:
    """The value of the dotted scenario ``key`` (a family member's parameter) in ``sc``."""
    obj: Any = sc
    for part in key.split("."):
        obj = getattr(obj, f"{part}_" if part == "lambda" else part)
    return float(obj)


def member_rows(
    scenarios: list[Scenario], ctrl: Method, gains: ObserverGains, ts: float
) -> FloatArray:
    """The method's members' parameter rows for a batch (shared when every robot agrees)."""
    settings = {p.key: _stack([setting(sc, p.key) for sc in scenarios], p.key) for p in ctrl.params}
    try:
        return ctrl.rows(settings, gains, ts)
    except ValueError as err:
        raise ScenarioError(str(err)) from None


def plant_rows(scenarios: list[Scenario]) -> tuple[LoopPlant, FloatArray]:
    """The batch's loop plant member and its parameter rows (shared when every robot agrees).

    A plant with its own physics (MuJoCo) steps itself: its plan carries the rigid member,
    which it does not run.
    """
    kind = PLANTS[_shared([sc.plant.type for sc in scenarios], "plant.type")]
    plant = kind.member or RIGID
    settings = [sc.plant.settings() for sc in scenarios]
    values = {p.key: _stack([s[p.key] for s in settings], p.key) for p in plant.params}
    try:
        return plant, plant.param_rows(values)
    except ValueError as err:
        raise ScenarioError(str(err)) from None


def build_plan(scenarios: list[Scenario], controller: str | None = None) -> Plan:
    """Build the batched :class:`Plan` for ``scenarios`` (one per robot).

    ``controller`` overrides every scenario's ``controller.type``.
    """
    if not scenarios:
        raise ScenarioError("a batch needs at least one scenario")
    names = [controller or sc.controller.type for sc in scenarios]
    ctrl = get_controller(_shared(names, "controller.type"))
    for sc in scenarios[:1]:
        check_discretisation(ctrl.name, sc.observer.discretisation)
    sims = [sc.simulation for sc in scenarios]
    dt = _shared([s.dt for s in sims], "simulation.dt")
    ts = _shared([sc.sample_period for sc in scenarios], "controller.sample_period")
    per_sample = int(round(ts / dt))
    substeps = _shared([s.substeps for s in sims], "simulation.substeps")
    duration = _shared([s.duration for s in sims], "simulation.duration")
    gains = [sc.observer.build(ts) for sc in scenarios]
    gain = gains[0]
    if not all(np.array_equal(g.ad, gain.ad) and np.array_equal(g.bd, gain.bd) for g in gains):
        gain = ObserverGains(
            beta1=np.stack([g.beta1 for g in gains]),
            beta2=np.stack([g.beta2 for g in gains]),
            beta3=np.stack([g.beta3 for g in gains]),
            ad=np.stack([g.ad for g in gains]),
            bd=np.stack([g.bd for g in gains]),
        )
    act = [sc.actuator for sc in scenarios]
    rate = [_limit(a.torque_rate_limit) * ts for a in act]
    plant, rows = plant_rows(scenarios)
    return Plan(
        n=len(scenarios),
        controller=ctrl,
        robot=_stack([sc.robot.build() for sc in scenarios], "robot"),
        model=_stack([sc.controller.model.build(sc.robot) for sc in scenarios], "controller.model"),
        initial=np.array(
            [
                [sc.initial.x, sc.initial.y, sc.initial.phi, sc.initial.v, sc.initial.w]
                for sc in scenarios
            ]
        ),
        reference=_stack([sc.reference.build() for sc in scenarios], "reference"),
        disturbance=_stack([sc.disturbance.build() for sc in scenarios], "disturbance"),
        kp=_stack([sc.controller.kp for sc in scenarios], "controller.kp"),
        kd=_stack([sc.controller.kd for sc in scenarios], "controller.kd"),
        gains=gain,
        z1_from_measurement=_shared(
            [sc.observer.z1_init == "measurement" for sc in scenarios], "observer.z1_init"
        ),
        ts=ts,
        n_steps=int(round(duration / ts)),
        plant_steps=per_sample * substeps,
        noise_std=_stack([np.array(sc.sensor.noise_std) for sc in scenarios], "sensor.noise_std"),
        bias=_stack([np.array(sc.sensor.bias) for sc in scenarios], "sensor.bias"),
        delay=_shared([sc.sensor.delay_samples for sc in scenarios], "sensor.delay_samples"),
        sensor_seed=_stack([float(sc.sensor.seed) for sc in scenarios], "sensor.seed"),
        torque_limit=_stack([_limit(a.torque_limit) for a in act], "actuator.torque_limit"),
        torque_step=_stack(rate, "actuator.torque_rate_limit"),
        wheel_speed_limit=_stack(
            [_limit(a.wheel_speed_limit) for a in act], "actuator.wheel_speed_limit"
        ),
        observer_applied=float(
            _shared([a.observer_input == "applied" for a in act], "actuator.observer_input")
        ),
        steady_state_from=_shared(
            [s.steady_state_from for s in sims], "simulation.steady_state_from"
        ),
        divergence_threshold=_shared(
            [s.divergence_threshold for s in sims], "simulation.divergence_threshold"
        ),
        convergence_tolerance=_shared(
            [getattr(s, "convergence_tolerance", CONVERGENCE_TOLERANCE) for s in sims],
            "simulation.convergence_tolerance",
        ),
        member_params=member_rows(scenarios, ctrl, gain, ts),
        z2_from_reference=_shared(
            [sc.observer.z2_init == "reference" for sc in scenarios], "observer.z2_init"
        ),
        plant=plant,
        plant_params=rows,
    )
