"""The scenario schema (docs/reference/contracts.md): one pydantic model per section, defaults = the paper.

Every key has a type and a finite documented range (:mod:`eeso.scenario.types`); the
models refuse anything else, and :mod:`eeso.scenario.loading` turns the refusals into
messages that name the key.
"""

from __future__ import annotations

import math
import threading
from typing import TYPE_CHECKING, Annotated, Any, ClassVar, Literal, Union

from pydantic import Field, field_validator, model_validator

from eeso._constants import CONVERGENCE_TOLERANCE
from eeso.controllers import get_controller
from eeso.model import RobotParams
from eeso.observers import ObserverGains, bandwidth_gains, gain_matrix
from eeso.scenario.disturbance_specs import (
    Disturbance,
)
from eeso.scenario.members import (
    PlantSection,
    check_discretisation,
    extend,
    field_infos,
    fit,
    fit_plant,
    member_fields,
    member_key,
    registered_params,
    registries,
    set_fields,
    sub_sections,
)
from eeso.scenario.reference_specs import CircleRef, ReferenceSpec
from eeso.scenario.types import (
    MAX_GAIN,
    MAX_STEPS,
    TRACE_BYTES_PER_STEP,
    Fixed,
    Gain,
    NonNegative,
    ObserverGain,
    Period,
    Positive,
    Real,
    Section,
    Seed,
    Time,
    human_bytes,
)

_Section = Section


def _robot_default(name: str) -> float:
    """The default of ``robot.<name>``: that of :class:`~eeso.model.RobotParams` (one home)."""
    return float(getattr(RobotParams, name))


class Robot(_Section):
    """``[robot]``: physical parameters. Defaults: a 10 kg robot with 10 cm wheels.

    The heading-point loop does not depend on ``m, j, r, R`` (they scale the torques);
    ``l = 1.0`` is chosen because the paper's gains converge from all five initial
    conditions of Fig. 5 with it (they diverge for ``l = 0.2``).
    """

    m: Positive = _robot_default("m")
    j: Positive = _robot_default("j")
    r: Positive = _robot_default("r")
    R: Positive = _robot_default("R")
    l: Positive = _robot_default("l")

    def build(self) -> RobotParams:
        """The :class:`~eeso.model.RobotParams` this section describes."""
        return RobotParams(m=self.m, j=self.j, r=self.r, R=self.R, l=self.l)


class Initial(_Section):
    """``[initial]``: robot state at t = 0 (the paper's Fig. 2 start ``(3, 1, 0)``)."""

    x: Real = 3.0
    y: Real = 1.0
    phi: Real = 0.0
    v: Real = 0.0
    w: Real = 0.0


GainSpec = Fixed[
    Union[
        ObserverGain,
        tuple[ObserverGain, ObserverGain],
        tuple[tuple[ObserverGain, ObserverGain], tuple[ObserverGain, ObserverGain]],
    ]
]


class _ObserverBase(_Section):
    """``[observer]``: ``bandwidth`` (w_o, poles at -w_o) or explicit ``beta1..3``.

    The observers of the registered methods add their keys (``delta``, ``alpha``, ...).
    """

    bandwidth: Positive | None = None
    beta1: GainSpec | None = None
    beta2: GainSpec | None = None
    beta3: GainSpec | None = None
    discretisation: Literal["euler", "zoh"] = "euler"
    z1_init: Literal["measurement", "zero"] = "measurement"
    z2_init: Literal["zero", "reference"] = "zero"
    # one parameterisation; the Hurwitz rule reads the betas (bandwidth: poles at -w_o)
    cross_field: ClassVar[frozenset[str]] = frozenset({"beta1", "beta2", "beta3"})

    @model_validator(mode="after")
    def _one_parameterisation(self) -> _ObserverBase:
        betas = [self.beta1, self.beta2, self.beta3]
        given = sum(b is not None for b in betas)
        if given and self.bandwidth is not None:
            raise ValueError("give either observer.bandwidth or observer.beta1..beta3, not both")
        if given not in (0, 3):
            raise ValueError("observer.beta1, beta2 and beta3 must be given together")
        return self

    def gains(self) -> tuple[Any, Any, Any]:
        """The 2x2 gain matrices ``(beta1, beta2, beta3)``: as given, or from ``bandwidth`` (default 30)."""
        if self.beta1 is None:
            return tuple(gain_matrix(b) for b in bandwidth_gains(self.bandwidth or 30.0))  # type: ignore[return-value]
        return gain_matrix(self.beta1), gain_matrix(self.beta2), gain_matrix(self.beta3)  # type: ignore[arg-type]

    def build(self, dt: float) -> ObserverGains:
        """The gains discretised for the sample period ``dt`` [s] (:meth:`ObserverGains.build`)."""
        return ObserverGains.build(*self.gains(), dt=dt, method=self.discretisation)


def _observer_fields() -> dict[str, Any]:
    """The registered methods' ``observer.*`` keys."""
    return member_fields(registered_params("observer").get("", ()))


if TYPE_CHECKING:  # the type checker sees the section's own keys; the members' come at run time
    Observer = _ObserverBase
else:
    Observer = extend(_ObserverBase, "Observer", _observer_fields())


class NominalModel(_Section):
    """``[controller.model]``: the robot the controller believes in (default: ``[robot]``)."""

    m: Positive | None = None
    j: Positive | None = None
    r: Positive | None = None
    R: Positive | None = None
    l: Positive | None = None

    def build(self, robot: Robot) -> RobotParams:
        """The nominal model: each parameter as set here, else ``robot``'s."""
        values = {k: getattr(self, k) for k in ("m", "j", "r", "R", "l")}
        return RobotParams(
            **{k: (v if v is not None else getattr(robot, k)) for k, v in values.items()}
        )


class _ControllerBase(_Section):
    """``[controller]``: method, gains, sample period, nominal model and per-method keys.

    The gains place the poles of ``s^2 + kd s + kp``; the methods that read more have their
    keys here too, from their declarations (``ki``, ``derivative_filter``: ``pid``;
    ``[controller.smc]``; ``[controller.kinematic]``).
    """

    if TYPE_CHECKING:  # its fields, built below with the registered methods' keys
        type: str = "eeso"
        kp: float = 103.0
        kd: float = 20.0
        ki: float = 200.0
        derivative_filter: float = 0.01
        sample_period: float | None = None
        model: NominalModel = NominalModel()
        smc: Any = None
        kinematic: Any = None

    @field_validator("type", check_fields=False)
    @classmethod
    def _known(cls, name: str) -> str:
        get_controller(name)  # ValueError naming controller.type and the allowed names
        return name


def _controller_fields() -> dict[str, Any]:
    """``[controller]``'s fields: its own and the registered methods' keys and sub-sections."""
    keys = registered_params("controller")
    return {"type": (str, "eeso"), "kp": (Gain, 103.0), "kd": (Gain, 20.0),
            **member_fields(keys.get("", ())),
            "sample_period": (Period | None, None), "model": (NominalModel, NominalModel()),
            **sub_sections("controller", keys)}  # fmt: skip


if TYPE_CHECKING:
    ControllerSection = _ControllerBase
else:
    ControllerSection = extend(_ControllerBase, "ControllerSection", _controller_fields())


class Sensor(_Section):
    """``[sensor]``: pose measurement ``(x, y, phi)`` noise (seeded Gaussian), bias and delay."""

    noise_std: Fixed[tuple[NonNegative, NonNegative, NonNegative]] = (0.0, 0.0, 0.0)
    bias: Fixed[tuple[Real, Real, Real]] = (0.0, 0.0, 0.0)
    delay_samples: Annotated[int, Field(ge=0, le=10_000)] = 0
    seed: Seed = 0


class Actuator(_Section):
    """``[actuator]``: wheel torque limit [N m], torque rate limit [N m/s], wheel speed limit [rad/s].

    Limits scale both wheel torques by one factor, so the commanded heading-point
    acceleration keeps its direction. ``observer_input = "applied"`` feeds the observer
    the input really applied (anti-windup); ``"commanded"`` the unsaturated ``U``.
    """

    torque_limit: Gain | None = None
    torque_rate_limit: Gain | None = None
    wheel_speed_limit: Gain | None = None
    observer_input: Literal["applied", "commanded"] = "applied"


class Simulation(_Section):
    """``[simulation]``: horizon, step, RK4 sub-steps, metrics window, divergence and convergence.

    ``convergence_tolerance`` [m] (default :data:`eeso.metrics.CONVERGENCE_TOLERANCE`, 0.5) decides the ``converged`` metric: not
    diverged and steady max error at most this. A run may take at most
    ``MAX_STEPS`` integration steps (``duration / dt * substeps``).
    """

    duration: Period = 20.0
    dt: Period = 1e-3
    substeps: Annotated[int, Field(ge=1, le=1000)] = 1
    steady_state_from: Time = 5.0
    divergence_threshold: Gain = 1e3
    convergence_tolerance: Annotated[float, Field(gt=0.0, le=MAX_GAIN)] = CONVERGENCE_TOLERANCE
    """[m]: a run that did not diverge has converged when its steady max error is at most this."""
    cross_field: ClassVar[frozenset[str]] = frozenset(
        {"duration", "dt", "substeps", "steady_state_from"}
    )

    @model_validator(mode="after")
    def _consistent(self) -> Simulation:
        if self.dt > self.duration:
            raise ValueError(
                f"simulation.dt ({self.dt}) must not exceed simulation.duration ({self.duration})"
            )
        steps = self.duration / self.dt
        work = steps * self.substeps
        if not math.isfinite(work) or work > MAX_STEPS:
            memory = human_bytes(min(steps, 1e300) * TRACE_BYTES_PER_STEP)
            raise ValueError(
                f"simulation.duration / simulation.dt = {steps:.3g} steps"
                + (f" x {self.substeps} substeps" if self.substeps > 1 else "")
                + f" is more than the {MAX_STEPS:.0e} integration steps one run may take "
                f"(its recorded time series alone would need about {memory} of memory); "
                "shorten simulation.duration or raise simulation.dt"
            )
        if abs(steps - round(steps)) > 1e-6 * max(1.0, steps):
            raise ValueError("simulation.duration must be a whole multiple of simulation.dt")
        if self.steady_state_from >= self.duration:
            raise ValueError(
                f"simulation.steady_state_from ({self.steady_state_from}) must be below "
                f"simulation.duration ({self.duration})"
            )
        return self

    @property
    def n_steps(self) -> int:
        """The number of integration steps, ``duration / dt`` rounded."""
        return int(round(self.duration / self.dt))


class Scenario(_Section):
    """A whole scenario; every section optional, defaults = the paper scenario (paper §4).

    Examples
    --------
    >>> Scenario().controller.kp
    103.0
    """

    robot: Robot = Robot()
    initial: Initial = Initial()
    reference: ReferenceSpec = CircleRef()
    disturbance: Disturbance = Disturbance()
    observer: Observer = Observer()
    controller: ControllerSection = ControllerSection()
    sensor: Sensor = Sensor()
    actuator: Actuator = Actuator()
    plant: PlantSection = PlantSection()
    simulation: Simulation = Simulation()
    cross_field: ClassVar[frozenset[str]] = frozenset(
        {"reference.type", "controller.sample_period", "simulation.dt", "simulation.duration",
         "observer.beta1", "observer.beta2", "observer.beta3"}
    )  # fmt: skip

    @classmethod
    def model_validate(cls, obj: Any, **kwargs: Any) -> Scenario:  # type: ignore[override]
        """Validate ``obj`` (pydantic's), the member sections first brought up to the registries.

        See :func:`follow_registries`.
        """
        follow_registries()
        return super().model_validate(obj, **kwargs)

    @classmethod
    def model_validate_json(cls, json_data: Any, **kwargs: Any) -> Scenario:  # type: ignore[override]
        """:meth:`model_validate` of a JSON text."""
        follow_registries()
        return super().model_validate_json(json_data, **kwargs)

    def model_dump_json(self, **kwargs: Any) -> str:  # type: ignore[override]
        """:meth:`model_dump` as JSON text."""
        follow_registries()
        return super().model_dump_json(**kwargs)

    def model_dump(self, **kwargs: Any) -> dict[str, Any]:
        """The scenario as a mapping (pydantic's), the member sections brought up to the registries.

        A scenario unpickled where its members were registered after it (a Dask worker)
        holds their keys; the sections' serializers must know them first.
        """
        follow_registries()
        return super().model_dump(**kwargs)

    @model_validator(mode="before")
    @classmethod
    def _default_reference_type(cls, data: Any) -> Any:
        ref = data.get("reference") if isinstance(data, dict) else None
        if isinstance(ref, dict) and "type" not in ref:
            data = {**data, "reference": {"type": "circle", **ref}}
        return data

    @model_validator(mode="after")
    def _sample_period(self) -> Scenario:
        ts = self.controller.sample_period
        if ts is not None:
            if ts > self.simulation.duration:
                raise ValueError(
                    f"controller.sample_period ({ts}) must not exceed simulation.duration "
                    f"({self.simulation.duration})"
                )
            ratio = ts / self.simulation.dt
            if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-6 * max(1.0, ratio):
                raise ValueError(
                    f"controller.sample_period ({ts}) must be a whole multiple of simulation.dt "
                    f"({self.simulation.dt})"
                )
            count = self.simulation.duration / ts
            if abs(count - round(count)) > 1e-6 * max(1.0, count):
                raise ValueError(
                    f"simulation.duration ({self.simulation.duration}) must be a whole multiple of "
                    f"controller.sample_period ({ts})"
                )
            self.observer.build(ts)
        return self

    @model_validator(mode="after")
    def _method_discretisation(self) -> Scenario:
        check_discretisation(self.controller.type, self.observer.discretisation)
        return self

    @property
    def sample_period(self) -> float:
        """Controller sample period ``Ts`` (``controller.sample_period``, default ``simulation.dt``)."""
        return self.controller.sample_period or self.simulation.dt

    @field_validator("observer")
    @classmethod
    def _hurwitz(cls, obs: Observer) -> Observer:
        obs.build(1e-3)  # raises ValueError naming the eigenvalue when A_o is not Hurwitz
        return obs


_BUILT: dict[str, Any] = {"seen": registries(), "key": member_key()}
_LOCK = threading.RLock()
_BUILDING = threading.local()  # set while this thread rebuilds the sections


def follow_registries() -> None:
    """Bring the sections that registered members feed up to the registries, in place.

    ``[observer]`` and ``[controller]`` hold the keys of every registered method's members,
    ``[plant]`` those of every registered loop plant. A method or plant registered after
    ``import eeso`` (:func:`eeso.register_method`, :func:`eeso.plants.register_plant`) adds
    its keys here; one removed takes them away. :meth:`Scenario.model_validate` (every load)
    calls it: when the registries hold the same members as last time it returns at once,
    and the sections are rebuilt only when the keys they show changed.
    """
    seen = registries()
    if seen == _BUILT["seen"] or getattr(_BUILDING, "on", False):
        return  # up to date, or this thread's rebuild validating the new defaults
    with _LOCK:  # another thread waits here until the sections are whole again
        if seen == _BUILT["seen"]:
            return
        key = member_key()
        if key != _BUILT["key"]:
            _BUILDING.on = True
            try:
                _rebuild()
            finally:
                _BUILDING.on = False
            _BUILT["key"] = key
        _BUILT["seen"] = seen  # only now: the unlocked check above passes once it is done


def _rebuild() -> None:
    """The member sections' fields from the registries, then the scenario's defaults of them."""
    fit(Observer, _observer_fields())
    fit(ControllerSection, _controller_fields())
    fit_plant(PlantSection)
    sections = {"observer": Observer, "controller": ControllerSection, "plant": PlantSection}
    fresh = field_infos({name: (model, model()) for name, model in sections.items()})
    set_fields(Scenario, {**Scenario.model_fields, **fresh})
