"""A batch of validated scenarios turned into the engine's parameter arrays.

One :class:`Plan` holds everything a backend needs: components whose fields are floats
(shared by the batch) or arrays of shape ``(N,)`` (one value per robot). Scenarios in a
batch must share structure (reference and disturbance types, horizon and ``dt``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from eeso._types import FloatArray
from eeso.controllers import Controller, get_controller
from eeso.disturbances import Sum
from eeso.model import RobotParams
from eeso.observers import ObserverGains
from eeso.references import Reference
from eeso.scenario import Scenario, ScenarioError


@dataclass(frozen=True)
class Plan:
    """Batched closed-loop parameters (see module docstring)."""

    n: int
    controller: Controller
    robot: RobotParams
    model: RobotParams
    initial: FloatArray  # (N, 5)
    reference: Reference
    dist_v: Sum
    dist_w: Sum
    kp: FloatArray | float
    kd: FloatArray | float
    gains: ObserverGains  # ad, bd of shape (6, 6)/(6, 4) or (N, 6, 6)/(N, 6, 4)
    z1_from_measurement: bool
    dt: float
    n_steps: int
    substeps: int
    steady_state_from: float
    divergence_threshold: float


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
            terms = tuple(
                _stack([it.terms[i] for it in items], what) for i in range(len(first.terms))
            )
            return Sum(terms)
        fields = {
            f.name: _stack([getattr(it, f.name) for it in items], f"{what}.{f.name}")
            for f in dataclasses.fields(first)
        }
        return type(first)(**fields)  # type: ignore[misc]
    return np.asarray(items, dtype=float)


def _equal(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return bool(np.array_equal(a, b))
    if dataclasses.is_dataclass(a) and dataclasses.is_dataclass(b):
        return type(a) is type(b) and all(
            _equal(getattr(a, f.name), getattr(b, f.name)) for f in dataclasses.fields(a)
        )
    if isinstance(a, tuple) and isinstance(b, tuple):
        return len(a) == len(b) and all(_equal(x, y) for x, y in zip(a, b, strict=True))
    return bool(a == b)


def _shared(values: list[Any], key: str) -> Any:
    if any(v != values[0] for v in values[1:]):
        raise ScenarioError(f"{key} cannot vary within a batch")
    return values[0]


def build_plan(scenarios: list[Scenario], controller: str | None = None) -> Plan:
    """Build the batched :class:`Plan` for ``scenarios`` (one per robot).

    ``controller`` overrides every scenario's ``controller.type``.
    """
    if not scenarios:
        raise ScenarioError("a batch needs at least one scenario")
    names = [controller or sc.controller.type for sc in scenarios]
    ctrl = get_controller(_shared(names, "controller.type"))
    sims = [sc.simulation for sc in scenarios]
    dt = _shared([s.dt for s in sims], "simulation.dt")
    robots = [sc.robot.build() for sc in scenarios]
    dists = [sc.disturbance.build() for sc in scenarios]
    gains = [sc.observer.build(dt) for sc in scenarios]
    gain = gains[0]
    if not all(np.array_equal(g.ad, gain.ad) and np.array_equal(g.bd, gain.bd) for g in gains):
        gain = ObserverGains(
            beta1=np.stack([g.beta1 for g in gains]),
            beta2=np.stack([g.beta2 for g in gains]),
            beta3=np.stack([g.beta3 for g in gains]),
            ad=np.stack([g.ad for g in gains]),
            bd=np.stack([g.bd for g in gains]),
        )
    robot = _stack(robots, "robot")
    return Plan(
        n=len(scenarios),
        controller=ctrl,
        robot=robot,
        model=robot,
        initial=np.array(
            [
                [sc.initial.x, sc.initial.y, sc.initial.phi, sc.initial.v, sc.initial.w]
                for sc in scenarios
            ]
        ),
        reference=_stack([sc.reference.build() for sc in scenarios], "reference"),
        dist_v=_stack([d[0] for d in dists], "disturbance.v"),
        dist_w=_stack([d[1] for d in dists], "disturbance.w"),
        kp=_stack([sc.controller.kp for sc in scenarios], "controller.kp"),
        kd=_stack([sc.controller.kd for sc in scenarios], "controller.kd"),
        gains=gain,
        z1_from_measurement=_shared(
            [sc.observer.z1_init == "measurement" for sc in scenarios], "observer.z1_init"
        ),
        dt=dt,
        n_steps=_shared([s.n_steps for s in sims], "simulation.duration"),
        substeps=_shared([s.substeps for s in sims], "simulation.substeps"),
        steady_state_from=_shared(
            [s.steady_state_from for s in sims], "simulation.steady_state_from"
        ),
        divergence_threshold=_shared(
            [s.divergence_threshold for s in sims], "simulation.divergence_threshold"
        ),
    )
