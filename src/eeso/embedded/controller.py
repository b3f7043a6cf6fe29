""":class:`Controller`, the embeddable, stateful discrete-time controller of any method.

What a ROS node, a hardware loop or another simulator steps once per sample period: the
measured pose ``(x, y, phi)`` in, the wheel torques ``(tau_r, tau_l)`` out. Each step is the
simulator's own controller sample of the method (:func:`eeso.sim.compiled.shells`) on a
one-robot work array. No wall clock (time is an argument) and no global state.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from eeso._types import FloatArray, readonly
from eeso.controllers import Method
from eeso.embedded.methods import embeddable, gains_or_default
from eeso.embedded.sample import Sample, redo_update, sample_time
from eeso.embedded.sample import finite as _finite
from eeso.model import RobotParams, heading_point
from eeso.observers import ObserverGains
from eeso.references import Reference
from eeso.references.grid import GridReference
from eeso.scenario import Scenario
from eeso.sim import layout as L
from eeso.sim.plan import build_plan

EMBEDDABLE = tuple(embeddable())  # the built-in ones; embeddable() includes later registrations
TIME_TOLERANCE = 1e-6  # a step's time may differ from t_prev + Ts by this fraction of Ts
MAX_GAP_SAMPLES = 1000
"""Longest gap, in sample periods, that ``rediscretise=True`` bridges (as the C's catch-up)."""


class Controller:
    """A tracking controller to embed: any method that needs no true state (not ``ideal``).

    Build it with :meth:`from_scenario`; call :meth:`reset` once with the first
    measurement, then :meth:`step` at ``t0`` and once per sample period ``Ts``
    (``sample_period``) after it. Each step computes ``U`` (docs/reference/contracts.md) from the observer
    state, ``tau = Pi^-1 U`` with the nominal robot (``[controller.model]``), applies the
    ``[actuator]`` limits (``torque_rate_limit``, then ``torque_limit``;
    ``wheel_speed_limit`` only when the caller passes ``wheel_speeds``, since a pose
    measurement does not tell them), tells the observer the input per
    ``actuator.observer_input`` and advances the observer to the next sample. The caller
    holds ``tau`` until the next step (zero-order hold).

    The discrete observer is built for ``Ts``: a step whose time is not the previous one
    plus ``Ts`` (within :data:`TIME_TOLERANCE` of ``Ts``) is refused, unless it is asked
    for with ``rediscretise=True`` (the observer is then discretised for that interval).
    Inputs that are not real numbers (strings are not read), are not finite or exceed the
    scenario's limit on physical values (1e6), inputs whose torques overflow and a
    ``rediscretise`` gap of more than :data:`MAX_GAP_SAMPLES` periods are refused with
    ``ValueError`` and leave the state unchanged. Sensor noise, delay and bias of ``[sensor]`` belong to
    the plant side and are not added here.

    Parameters
    ----------
    law : Method
        The method (``eeso.controllers.CONTROLLERS[name]``), one that needs no true state.
    model : RobotParams
        The nominal robot the law inverts ``Pi`` with.
    kp, kd : float
        Gains of the PD part, > 0.
    ad, bd : numpy.ndarray
        The discrete observer ``z+ = Ad z + Bd [U; y]``, shapes (6, 6) and (6, 4).
    sample_period : float
        ``Ts`` [s].
    reference : Reference, optional
        Used when a step is given no reference.
    gains : ObserverGains, optional
        The continuous gains behind ``ad, bd`` (needed for ``rediscretise``), with
        ``discretisation`` the method (``"euler"`` or ``"zoh"``).

    Examples
    --------
    >>> import eeso
    >>> ctrl = eeso.Controller.from_scenario(eeso.load_scenario())
    >>> ctrl.reset(0.0, (3.0, 1.0, 0.0))
    >>> tau_r, tau_l = ctrl.step(0.0, (3.0, 1.0, 0.0))
    >>> round(tau_r, 3), round(tau_l, 3)
    (20.6, 30.9)
    >>> ctrl.step(0.5, (3.0, 1.0, 0.0))
    Traceback (most recent call last):
    ...
    ValueError: t must increase by the sample period 0.001 from step to step: got 0.5 after 0.0 (pass rediscretise=True to step an observer discretised for this interval)
    """

    def __init__(
        self,
        law: Method,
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
        gains: ObserverGains | None = None,
        discretisation: str = "euler",
        member_params: FloatArray | None = None,
        z2_from_reference: bool = False,
    ) -> None:
        if not isinstance(law, Method) or not law.embeddable:
            raise ValueError(f"controller.type must be one of {embeddable()} to embed; got {law!r}")
        for name, value in (("sample_period", sample_period), ("kp", kp), ("kd", kd)):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be finite and > 0; got {value}")
        limits = {"torque_limit": torque_limit, "torque_rate_limit": torque_rate_limit,
                  "wheel_speed_limit": wheel_speed_limit}  # fmt: skip
        for name, value in limits.items():
            if not value > 0.0:
                raise ValueError(f"actuator.{name} must be > 0 (inf: unlimited); got {value}")
        ad, bd = np.asarray(ad, dtype=float), np.asarray(bd, dtype=float)
        if ad.shape != (6, 6) or bd.shape != (6, 4):
            raise ValueError(
                f"observer gains must be ad (6, 6), bd (6, 4); got {ad.shape}, {bd.shape}"
            )
        if not (np.all(np.isfinite(ad)) and np.all(np.isfinite(bd))):
            raise ValueError("observer gains ad, bd must be finite")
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
        self.gains = gains
        self.discretisation = discretisation
        self._nominal = tuple(float(getattr(model, k)) for k in ("m", "j", "r", "R", "l"))
        self._w_out = float(law.output_weight)
        if member_params is None:
            member_params = law.rows({p.key: p.default for p in law.params},
                                     ObserverGains(*gains_or_default(gains), ad, bd),
                                     self.sample_period)  # fmt: skip
        self._layout = lay = L.member_layout(law)
        self._W = np.full((lay.rows, 1), np.nan)
        L.fill_params(  # the wheel-speed limit uses the nominal r, R: the plant's are unknown
            self._W[L.W_P : L.W_P + L.N_PARAMS], self._nominal, self._nominal, self.kp, self.kd,
            self.torque_rate_limit * self.sample_period, self.torque_limit,
            self.wheel_speed_limit, self._w_out, float(observer_applied), self.sample_period,
            z1_from_output=float(z1_from_measurement), z2_at_rest=float(z2_from_reference),
        )  # fmt: skip
        L.fill_members(self._W, lay, law.observer is not None, member_params)
        self._t: float | None = None  # time of the last step
        self._t0: float | None = None  # time of the reset, before the first step
        self._grid: GridReference | None = None  # the scenario reference on the sample grid
        self._k = -1
        self._ref: tuple[float, ...] | None = None
        from eeso.sim.compiled import shells  # imports Numba: the first use compiles

        self._sample = shells(law).controller_sample
        self._first = True
        self._zero_state()

    def _zero_state(self) -> None:
        self._W[L.W_S : L.W_S + L.N_STATE, 0] = 0.0
        self._W[slice(*self._layout.states), 0] = 0.0

    @classmethod
    def from_scenario(cls, sc: Scenario, controller: str | None = None) -> Controller:
        """The controller of scenario ``sc`` (``controller`` overrides ``controller.type``).

        Uses the same :func:`eeso.sim.plan.build_plan` as the simulator: gains
        ``observer.build(sample_period)``, nominal robot ``[controller.model]``, ``kp``,
        ``kd``, the ``[actuator]`` limits and the scenario's reference. ``ideal`` is
        refused: it needs the true state and disturbance, which a real loop does not have.

        Parameters
        ----------
        sc : Scenario
            A validated scenario.
        controller : str, optional
            ``"eeso"``, ``"eso"`` or ``"eso-ff"``; default ``sc.controller.type``.

        Returns
        -------
        Controller
        """
        name = controller or sc.controller.type
        if name not in embeddable():
            raise ValueError(
                f"controller.type must be one of {embeddable()} to embed; got {name!r}"
                + (
                    " ('ideal' uses the true state and disturbance, which a real loop does not have)"
                    if name == "ideal"
                    else ""
                )
            )
        plan = build_plan([sc], name)
        law = plan.controller
        ts = plan.ts
        return cls(
            law, plan.model, float(plan.kp), float(plan.kd), plan.gains.ad, plan.gains.bd, ts,
            plan.reference, z1_from_measurement=plan.z1_from_measurement,
            torque_limit=float(plan.torque_limit), torque_rate_limit=float(plan.torque_step) / ts,
            wheel_speed_limit=float(plan.wheel_speed_limit),
            observer_applied=bool(plan.observer_applied), gains=plan.gains,
            discretisation=sc.observer.discretisation, member_params=plan.member_params,
            z2_from_reference=plan.z2_from_reference,
        )  # fmt: skip

    # -- state -------------------------------------------------------------------------

    @property
    def name(self) -> str:
        """The law's name (``"eeso"``, ``"eso"`` or ``"eso-ff"``)."""
        return self.law.name

    @property
    def z(self) -> FloatArray:
        """The estimates ``(z1x, z1y, z2x, z2y, z3x, z3y)`` for the next step (a copy)."""
        return self._W[list(self._layout.estimates), 0].copy()

    @property
    def observer_state(self) -> FloatArray:
        """The observer's whole state for the next step (a copy; :attr:`z` is six of it)."""
        return self._W[self._layout.obs_z : self._layout.obs_z + self._layout.n_obs_z, 0].copy()

    @property
    def disturbance_estimate(self) -> FloatArray:
        """``z3`` for the next step: ``D`` (ESO) or ``D - r''`` (EESO), paper §3.1."""
        return self.z[4:6]

    @property
    def u(self) -> FloatArray | None:
        """``U`` commanded by the last step (None before the first)."""
        return None if self.last is None else self.last.u.copy()

    @property
    def tau(self) -> tuple[float, float]:
        """The torque returned by the last step (zero before the first)."""
        s = L.W_S + L.S_TAU
        return float(self._W[s, 0]), float(self._W[s + 1, 0])

    @property
    def last(self) -> Sample | None:
        """What the last :meth:`step` saw and did (None before the first)."""
        if self._t is None or self._ref is None:
            return None
        o = self._W[L.W_OUT : L.W_OUT + L.N_RECORD, 0]
        R = L.RECORD
        meas, w_out = o[R["measurement"]], self._w_out
        px, py = heading_point(meas[0], meas[1], meas[2], self._nominal[4])
        return Sample(
            t=self._t,
            measurement=readonly(o[R["measurement"]]),
            reference=readonly(np.array(self._ref)),
            z=readonly(o[R["observer"]]),
            u=readonly(o[R["u"]]),
            u_observer=readonly(o[R["u_observer"]]),
            tau=readonly(o[R["tau"]]),
            y=readonly([px - w_out * self._ref[0], py - w_out * self._ref[1]]),
        )

    # -- inputs ------------------------------------------------------------------------

    def _reference(self, t: float, reference: Sequence[float] | None) -> tuple[float, ...]:
        if reference is None:
            return self._scenario_reference(t)
        return _finite(reference, 6, "reference", "(r_x, r_y, r_x', r_y', r_x'', r_y'')")

    def _scenario_reference(self, t: float, k: int | None = None) -> tuple[float, ...]:
        """The scenario's reference at ``t``, sample ``k`` after the reset.

        Looked up on the sample grid (:class:`~eeso.references.grid.GridReference`);
        evaluated at ``t`` itself off the grid (``k`` None).
        """
        if self.reference is None:
            raise ValueError("reference: none given and the controller has no scenario reference")
        if k is None or self._grid is None:
            sample = self.reference.evaluate(np.array([t]))
            return tuple(float(np.asarray(v).reshape(-1)[0]) for v in sample)
        return self._grid.at(k)

    # -- loop --------------------------------------------------------------------------

    def reset(
        self, t0: float, measurement: Sequence[float], reference: Sequence[float] | None = None
    ) -> None:
        """Start over at time ``t0`` from ``measurement`` (pose ``x, y, phi``).

        ``z1`` starts at the measured heading point (minus ``r(t0)`` for the EESO) when
        ``observer.z1_init = "measurement"``, at zero otherwise; ``z2 = z3 = 0``; the
        previous torque (for the rate limit) is zero. The next :meth:`step` is the sample
        at ``t0`` itself.

        Parameters
        ----------
        t0 : float
            Time of the first sample [s].
        measurement : sequence of float
            Pose ``(x, y, phi)`` at ``t0``.
        reference : sequence of float, optional
            ``(r_x, r_y, r_x', r_y', r_x'', r_y'')`` at ``t0``; default the scenario's.
        """
        t0 = sample_time(t0, "t0")
        pose = _finite(measurement, 3, "measurement", "(x, y, phi)")
        ref = self._reference(t0, reference)
        self._zero_state()
        if self.z1_from_measurement:  # the first step starts the observer again, alike
            w_out = self._w_out
            px, py = heading_point(pose[0], pose[1], pose[2], self._nominal[4])
            z0, z1 = self._layout.estimates[:2]
            self._W[z0, 0], self._W[z1, 0] = px - w_out * ref[0], py - w_out * ref[1]
        self._first = True
        self._t = None
        self._t0 = t0
        self._grid = (
            GridReference(self.reference, t0, self.sample_period) if self.reference else None
        )
        self._k = -1  # the sample index of the last step (-2: off the grid)
        self._ref = None

    def step(
        self,
        t: float,
        measurement: Sequence[float],
        reference: Sequence[float] | None = None,
        *,
        wheel_speeds: Sequence[float] | None = None,
        rediscretise: bool = False,
    ) -> tuple[float, float]:
        """One sample: the torques ``(tau_r, tau_l)`` to hold until the next step.

        A step before :meth:`reset` is refused (as the exported C controller refuses it).

        Parameters
        ----------
        t : float
            Sample time [s]: the reset time for the first step, then the previous step's
            time plus ``sample_period``.
        measurement : sequence of float
            Measured pose ``(x, y, phi)``.
        reference : sequence of float, optional
            ``(r_x, r_y, r_x', r_y', r_x'', r_y'')`` for the heading point at ``t``;
            default the scenario's reference evaluated at ``t``.
        wheel_speeds : sequence of float, optional
            Measured wheel speeds ``(omega_r, omega_l)`` [rad/s]; only needed for
            ``actuator.wheel_speed_limit`` (without them that limit is not applied).
        rediscretise : bool
            Accept an interval other than ``sample_period`` since the last step: the last
            step's observer update is redone over the real interval (needs the gains, as
            from :meth:`from_scenario`). The torque rate limit stays per sample.

        Returns
        -------
        tuple of float
            ``(tau_r, tau_l)`` [N m].

        Raises
        ------
        ValueError
            For a non-finite or malformed input, a time that is not one sample period after
            the last step (or the reset time for the first), or torques that overflow.
        """
        t = sample_time(t)
        pose = _finite(measurement, 3, "measurement", "(x, y, phi)")
        if self._t is None and self._t0 is None:
            raise ValueError(
                "step before reset: call reset(t0, measurement) with the first measurement "
                "first (the exported C controller returns EESO_ERR_NOT_INITIALISED)"
            )
        expected = self._t0 if self._t is None else self._t + self.sample_period
        k = self._k + 1
        if rediscretise or not abs(t - expected) <= TIME_TOLERANCE * self.sample_period:  # type: ignore[operator]
            self._check_time(sample_time(t), rediscretise)
            k = -1  # off the sample grid from here on
        if reference is not None:
            ref = _finite(reference, 6, "reference", "(r_x, r_y, r_x', r_y', r_x'', r_y'')")
        else:
            ref = self._scenario_reference(t, k if self._k >= -1 and k >= 0 else None)
        if wheel_speeds is None:
            if self.law.measures_wheel_speeds:
                raise ValueError(
                    f"wheel_speeds: the {self.name!r} law needs the measured wheel speeds "
                    "(omega_r, omega_l) [rad/s] at every step"
                )
            v = w = 0.0  # zero wheel speed: the speed limit never binds
        else:
            wr, wl = _finite(wheel_speeds, 2, "wheel_speeds", "(omega_r, omega_l)")
            nr, nR = self._nominal[2], self._nominal[3]
            v, w = 0.5 * nr * (wr + wl), 0.5 * nr * (wr - wl) / nR
        tr, tl = self._sample(self._W, (*pose,), (*ref,), (v, w), self._first)
        if not (math.isfinite(tr) and math.isfinite(tl)):
            raise ValueError(
                f"measurement {pose} and reference {ref} give non-finite torques "
                "(overflow): the state is left as it was"
            )
        self._t = t
        self._t0 = None
        self._first = False
        self._ref = ref
        self._k = k if k >= 0 else -2
        return tr, tl

    def _check_time(self, t: float, rediscretise: bool) -> None:
        ts = self.sample_period
        expected = self._t0 if self._t is None else self._t + ts
        assert expected is not None
        if abs(t - expected) <= TIME_TOLERANCE * ts:
            return
        if self._t is None:
            raise ValueError(f"t must be the reset time {expected} for the first step; got {t}")
        if not rediscretise:
            raise ValueError(
                f"t must increase by the sample period {ts} from step to step: got {t} "
                f"after {self._t} (pass rediscretise=True to step an observer discretised "
                "for this interval)"
            )
        dt = t - self._t
        if not dt > 0.0:
            raise ValueError(f"t must increase from step to step; got {t} after {self._t}")
        if dt > MAX_GAP_SAMPLES * ts:
            raise ValueError(
                f"t: a gap of {dt:g} s after {self._t} is more than the {MAX_GAP_SAMPLES} "
                f"sample periods ({MAX_GAP_SAMPLES * ts:g} s) rediscretise may bridge (the "
                "exported C's EESO_MAX_CATCH_UP); reset the controller after such a gap"
            )
        if self.gains is None:
            raise ValueError("rediscretise needs the observer gains (build with from_scenario)")
        if self.law.observer is None or not self.law.observer.linear:
            raise ValueError(f"rediscretise applies to the linear observers, not {self.name!r}")
        last = self.last
        assert last is not None
        z = redo_update(last, self.gains, dt, self.discretisation)
        self._W[list(self._layout.estimates), 0] = z

    def __repr__(self) -> str:
        return (
            f"Controller({self.name!r}, sample_period={self.sample_period}, kp={self.kp}, "
            f"kd={self.kd}, model={self.model})"
        )


__all__ = ["EMBEDDABLE", "MAX_GAP_SAMPLES", "TIME_TOLERANCE", "Controller", "embeddable"]
