"""An embeddable, stateful discrete-time EESO/ESO controller for a user's own loop.

:class:`Controller` is what a ROS node, a hardware loop or another simulator steps once
per sample period: it takes the measured pose ``(x, y, phi)`` and returns the wheel
torques ``(tau_r, tau_l)``. It runs the same arithmetic as the built-in simulator, the
kernels of :mod:`eeso.sim.kernels` (``observer_control``, ``actuate``,
``observer_input``) and :func:`eeso.observers.observer_step` with the scenario's
discretised gains, called on one-robot arrays exactly as the NumPy engine calls them:
there is one implementation of the control law.

It holds no wall clock (time is an argument of every call) and no global state; two
controllers built from the same scenario and fed the same measurements return the same
torques.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from eeso._types import FloatArray, readonly
from eeso.controllers import ObserverController
from eeso.model import RobotParams, heading_point
from eeso.observers import observer_step
from eeso.references import Reference
from eeso.scenario import Scenario
from eeso.sim import kernels as K
from eeso.sim.plan import build_plan

EMBEDDABLE = ("eeso", "eso", "eso-ff")


@dataclass(frozen=True)
class Sample:
    """What one :meth:`Controller.step` saw and did (all arrays read-only).

    ``z`` is the observer state the control used (the estimate at ``t``, before the
    update); ``u`` the commanded ``U``; ``u_observer`` the ``U`` the observer was told;
    ``tau`` the torque returned (after the actuator limits); ``y`` the observer's output.
    """

    t: float
    measurement: FloatArray  # (3,) x, y, phi
    reference: FloatArray  # (6,) r_x, r_y, r_x', r_y', r_x'', r_y''
    z: FloatArray  # (6,) z1x, z1y, z2x, z2y, z3x, z3y used by the control at t
    u: FloatArray  # (2,)
    u_observer: FloatArray  # (2,)
    tau: FloatArray  # (2,) tau_r, tau_l
    y: FloatArray  # (2,)


class Controller:
    """Observer-based tracking controller (``eeso``, ``eso`` or ``eso-ff``) to embed.

    Build it with :meth:`from_scenario`; call :meth:`reset` once with the first
    measurement, then :meth:`step` once per sample period ``Ts`` (``sample_period``).
    Each step computes ``U`` (SPEC §3) from the observer state, ``tau = Pi^-1 U`` with
    the nominal robot (``[controller.model]``), applies the ``[actuator]`` limits
    (``torque_rate_limit``, then ``torque_limit``; ``wheel_speed_limit`` only when the
    caller passes ``wheel_speeds``, since a pose measurement does not tell them), tells
    the observer the input per ``actuator.observer_input`` and advances the observer to
    the next sample. The caller holds ``tau`` until the next step (zero-order hold).

    The discrete observer's gains are built for ``Ts``: step it at that period. Sensor
    noise, delay and bias of ``[sensor]`` belong to the plant side and are not added here.

    Examples
    --------
    >>> import eeso
    >>> ctrl = eeso.Controller.from_scenario(eeso.load_scenario())
    >>> ctrl.reset(0.0, (3.0, 1.0, 0.0))
    >>> tau_r, tau_l = ctrl.step(0.0, (3.0, 1.0, 0.0))
    >>> round(tau_r, 3), round(tau_l, 3)
    (20.6, 30.9)
    """

    def __init__(
        self,
        law: ObserverController,
        model: RobotParams,
        kp: float,
        kd: float,
        ad: FloatArray,
        bd: FloatArray,
        sample_period: float,
        reference: Reference | None = None,
        *,
        z1_from_measurement: bool = True,
        torque_limit: float = math.inf,
        torque_rate_limit: float = math.inf,
        wheel_speed_limit: float = math.inf,
        observer_applied: bool = True,
    ) -> None:
        if not isinstance(law, ObserverController):
            raise ValueError(
                f"controller.type must be one of {list(EMBEDDABLE)} to embed; got {law!r}"
            )
        for name, value in (("sample_period", sample_period), ("kp", kp), ("kd", kd)):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be finite and > 0; got {value}")
        for name, value in (
            ("actuator.torque_limit", torque_limit),
            ("actuator.torque_rate_limit", torque_rate_limit),
            ("actuator.wheel_speed_limit", wheel_speed_limit),
        ):
            if not value > 0.0:
                raise ValueError(f"{name} must be > 0 (inf: unlimited); got {value}")
        ad, bd = np.asarray(ad, dtype=float), np.asarray(bd, dtype=float)
        if ad.shape != (6, 6) or bd.shape != (6, 4):
            raise ValueError(
                f"observer gains must be ad (6, 6), bd (6, 4); got {ad.shape}, {bd.shape}"
            )
        self.law = law
        self.model = model
        self.kp, self.kd = float(kp), float(kd)
        self.ad, self.bd = ad, bd
        self.sample_period = float(sample_period)
        self.reference = reference
        self.z1_from_measurement = z1_from_measurement
        self.torque_limit = float(torque_limit)
        self.torque_rate_limit = float(torque_rate_limit)
        self.wheel_speed_limit = float(wheel_speed_limit)
        self.observer_applied = bool(observer_applied)
        self._nominal = tuple(float(getattr(model, k)) for k in ("m", "j", "r", "R", "l"))
        self._z = np.zeros((1, 6))
        self._tau_prev = (np.zeros(1), np.zeros(1))
        self._t: float | None = None
        self._started = False
        self.last: Sample | None = None

    @classmethod
    def from_scenario(cls, sc: Scenario, controller: str | None = None) -> Controller:
        """The controller of scenario ``sc`` (``controller`` overrides ``controller.type``).

        Uses the same :func:`eeso.sim.plan.build_plan` as the simulator: gains
        ``observer.build(sample_period)``, nominal robot ``[controller.model]``, ``kp``,
        ``kd``, the ``[actuator]`` limits and the scenario's reference. ``ideal`` is
        refused: it needs the true state and disturbance, which a real loop does not have.
        """
        name = controller or sc.controller.type
        if name not in EMBEDDABLE:
            raise ValueError(
                f"controller.type must be one of {list(EMBEDDABLE)} to embed; got {name!r}"
                + (
                    " ('ideal' uses the true state and disturbance, which a real loop does not have)"
                    if name == "ideal"
                    else ""
                )
            )
        plan = build_plan([sc], name)
        law = plan.controller
        assert isinstance(law, ObserverController)  # EMBEDDABLE are all observer-based
        ts = plan.ts
        return cls(
            law,
            plan.model,
            float(plan.kp),
            float(plan.kd),
            plan.gains.ad,
            plan.gains.bd,
            ts,
            plan.reference,
            z1_from_measurement=plan.z1_from_measurement,
            torque_limit=float(plan.torque_limit),
            torque_rate_limit=float(plan.torque_step) / ts,
            wheel_speed_limit=float(plan.wheel_speed_limit),
            observer_applied=bool(plan.observer_applied),
        )

    # -- state -------------------------------------------------------------------------

    @property
    def name(self) -> str:
        return self.law.name

    @property
    def z(self) -> FloatArray:
        """Observer state ``(z1x, z1y, z2x, z2y, z3x, z3y)`` for the next step (a copy)."""
        return self._z[0].copy()

    @property
    def disturbance_estimate(self) -> FloatArray:
        """``z3`` for the next step: ``D`` (ESO) or ``D - r''`` (EESO), SPEC §2."""
        return self._z[0, 4:6].copy()

    @property
    def u(self) -> FloatArray | None:
        """``U`` commanded by the last step (None before the first)."""
        return None if self.last is None else self.last.u.copy()

    @property
    def tau(self) -> tuple[float, float]:
        """The torque returned by the last step (zero before the first)."""
        return float(self._tau_prev[0][0]), float(self._tau_prev[1][0])

    # -- inputs ------------------------------------------------------------------------

    def _reference(self, t: float, reference: Sequence[float] | None) -> FloatArray:
        if reference is None:
            if self.reference is None:
                raise ValueError(
                    "reference: none given and the controller has no scenario reference"
                )
            sample = self.reference.evaluate(np.array([t]))
            return np.array([float(np.asarray(v).reshape(-1)[0]) for v in sample])
        ref = np.asarray(reference, dtype=float).reshape(-1)
        if ref.size != 6 or not np.all(np.isfinite(ref)):
            raise ValueError(
                "reference must be 6 finite numbers (r_x, r_y, r_x', r_y', r_x'', r_y''); "
                f"got {reference!r}"
            )
        return ref

    @staticmethod
    def _pose(measurement: Sequence[float]) -> FloatArray:
        pose = np.asarray(measurement, dtype=float).reshape(-1)
        if pose.size != 3 or not np.all(np.isfinite(pose)):
            raise ValueError(
                f"measurement must be 3 finite numbers (x, y, phi); got {measurement!r}"
            )
        return pose

    @staticmethod
    def _time(t: float) -> float:
        t = float(t)
        if not math.isfinite(t):
            raise ValueError(f"t must be finite; got {t}")
        return t

    # -- loop --------------------------------------------------------------------------

    def reset(
        self, t0: float, measurement: Sequence[float], reference: Sequence[float] | None = None
    ) -> None:
        """Start over at time ``t0`` from ``measurement`` (pose ``x, y, phi``).

        ``z1`` starts at the measured heading point (minus ``r(t0)`` for the EESO) when
        ``observer.z1_init = "measurement"``, at zero otherwise; ``z2 = z3 = 0``; the
        previous torque (for the rate limit) is zero.
        """
        t0 = self._time(t0)
        pose = self._pose(measurement)
        ref = self._reference(t0, reference)
        self._z = np.zeros((1, 6))
        if self.z1_from_measurement:
            w_out = self.law.weights[0]
            px, py = heading_point(pose[0:1], pose[1:2], pose[2:3], self._nominal[4])
            self._z[:, 0], self._z[:, 1] = px - w_out * ref[0], py - w_out * ref[1]
        self._tau_prev = (np.zeros(1), np.zeros(1))
        self._t = None
        self._started = True
        self.last = None

    def step(
        self,
        t: float,
        measurement: Sequence[float],
        reference: Sequence[float] | None = None,
        *,
        wheel_speeds: Sequence[float] | None = None,
    ) -> tuple[float, float]:
        """One sample: the torques ``(tau_r, tau_l)`` to hold until the next step.

        Parameters
        ----------
        t : sample time [s]; must increase from step to step (call every ``Ts``).
        measurement : measured pose ``(x, y, phi)``.
        reference : ``(r_x, r_y, r_x', r_y', r_x'', r_y'')`` for the heading point at ``t``;
            default the scenario's reference evaluated at ``t``.
        wheel_speeds : measured wheel speeds ``(omega_r, omega_l)`` [rad/s]; only needed
            for ``actuator.wheel_speed_limit`` (without them that limit is not applied).

        A first step without :meth:`reset` resets at ``t`` from ``measurement``.
        """
        t = self._time(t)
        pose = self._pose(measurement)
        ref = self._reference(t, reference)
        if not self._started:
            self.reset(t, pose.tolist(), ref.tolist())
        if self._t is not None and not t > self._t:
            raise ValueError(f"t must increase from step to step; got {t} after {self._t}")
        if wheel_speeds is None:
            v = w = np.zeros(1)  # zero wheel speed: the speed limit never binds
        else:
            ws = np.asarray(wheel_speeds, dtype=float).reshape(-1)
            if ws.size != 2 or not np.all(np.isfinite(ws)):
                raise ValueError(f"wheel_speeds must be 2 finite numbers; got {wheel_speeds!r}")
            nr, nR = self._nominal[2], self._nominal[3]
            v = np.array([0.5 * nr * (ws[0] + ws[1])])
            w = np.array([0.5 * nr * (ws[0] - ws[1]) / nR])

        mx, my, mphi = pose[0:1], pose[1:2], pose[2:3]
        refs = [ref[i : i + 1] for i in range(6)]
        z = self._z
        w_out, w_vel, w_ff = self.law.weights
        ux, uy, tr, tl, yx, yy = K.observer_control(  # type: ignore[call-arg]
            mx, my, mphi, *refs, *z.T[2:], self.kp, self.kd, w_out, w_vel, w_ff, *self._nominal
        )
        tr, tl = K.actuate(
            tr, tl, *self._tau_prev, v, w, self.torque_rate_limit * self.sample_period,
            self.torque_limit, self.wheel_speed_limit, self._nominal[2], self._nominal[3],
        )  # fmt: skip
        uox, uoy = K.observer_input(
            mphi, tr, tl, ux, uy, float(self.observer_applied), *self._nominal
        )
        uy_obs = np.empty((1, 4))
        uy_obs[:, 0], uy_obs[:, 1], uy_obs[:, 2], uy_obs[:, 3] = uox, uoy, yx, yy
        self.last = Sample(
            t=t,
            measurement=readonly(pose),
            reference=readonly(ref),
            z=readonly(z[0]),
            u=readonly([ux[0], uy[0]]),
            u_observer=readonly([uox[0], uoy[0]]),
            tau=readonly([tr[0], tl[0]]),
            y=readonly([yx[0], yy[0]]),
        )
        self._z = np.asarray(observer_step(z, uy_obs, self.ad, self.bd), dtype=float)
        self._tau_prev = (tr, tl)
        self._t = t
        return float(tr[0]), float(tl[0])

    def __repr__(self) -> str:
        return (
            f"Controller({self.name!r}, sample_period={self.sample_period}, kp={self.kp}, "
            f"kd={self.kd}, model={self.model})"
        )


__all__ = ["EMBEDDABLE", "Controller", "Sample"]
