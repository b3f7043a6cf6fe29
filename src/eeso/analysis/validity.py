"""When the sampled-loop bound holds: its assumptions, the scenario's violations, its signal sups.

The bound of :mod:`eeso.analysis.sampled` is a theorem about a linear loop. The loop as
simulated is that loop only when the controller's model is the plant, no actuator limit
binds, the pose is measured exactly and on time, no wheel slips, the plant is the ideal
model and the disturbance has a bounded derivative. :func:`violations` lists, in words,
every way a scenario (and its run) leaves that setting; :func:`signal_bounds` measures
the sups the bound needs over the steady window of a run.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from eeso.analysis.bounds import sup_derivative, sup_norm
from eeso.analysis.sampled import SignalBounds
from eeso.scenario import Scenario
from eeso.sim import Result

#: what the sampled-loop bound assumes, as stated in ``eeso analyze`` and its ``--json``
ASSUMPTIONS = (
    "h_bar bounds |d/dt (D - r'')| (eeso) or |d/dt D| (eso, eso-ff) over the steady window; "
    "D is the lumped disturbance of eq. (7) (corrected) along the simulated trajectory",
    "the torque held between samples turns with the heading: |Pi(phi(t)) tau_k - U_k| <= "
    "(t - t_k) sup|w| sup|U| (the hold term)",
    "the controller's model is the plant ([controller.model] = [robot])",
    "no actuator limit binds (torque, torque rate, wheel speed)",
    "the pose is measured exactly and on time (no sensor noise, bias or delay)",
    "no wheel slip; the ideal plant of the paper's §2.1 (not MuJoCo)",
    "the transient has decayed by simulation.steady_state_from (the bound is on the ultimate error)",
)

#: relative margin under which a limit counts as binding
BIND_TOLERANCE = 1e-9


def _model_mismatch(sc: Scenario) -> list[str]:
    model = sc.controller.model
    out = []
    for k in ("m", "j", "r", "R", "l"):
        v = getattr(model, k)
        if v is not None and not math.isclose(float(v), float(getattr(sc.robot, k))):
            out.append(f"{k} = {float(v):g} (robot {float(getattr(sc.robot, k)):g})")
    return out


def _terms(sc: Scenario) -> list[Any]:
    return [*sc.disturbance.v, *sc.disturbance.w]


def scenario_violations(sc: Scenario) -> list[str]:
    """The assumptions ``sc`` breaks whatever its run does (model, sensor, plant, disturbance).

    Examples
    --------
    >>> import eeso
    >>> scenario_violations(eeso.load_scenario())
    []
    >>> scenario_violations(eeso.load_scenario(overrides={"controller.model.m": 12.0}))
    ['mismatched [controller.model]: m = 12 (robot 10)']
    """
    out = []
    mismatch = _model_mismatch(sc)
    if mismatch:
        out.append("mismatched [controller.model]: " + ", ".join(mismatch))
    s = sc.sensor
    if any(float(v) > 0.0 for v in s.noise_std):
        out.append("sensor noise (sensor.noise_std > 0)")
    if any(float(v) != 0.0 for v in s.bias):
        out.append("sensor bias (sensor.bias != 0)")
    if s.delay_samples:
        out.append(f"sensor delay (sensor.delay_samples = {s.delay_samples})")
    if sc.plant.type != "ideal":
        out.append(f"plant.type = {sc.plant.type!r}: not the model the bound is about")
    kinds = {getattr(t, "type", None) for t in _terms(sc)}
    if "slip" in kinds:
        out.append("wheel slip disturbance (the torque the plant gets is not the one sent)")
    if "ou" in kinds:
        out.append("Ornstein-Uhlenbeck disturbance: no bounded derivative, h_bar is not defined")
    return out


def run_violations(sc: Scenario, res: Result) -> list[str]:
    """The assumptions the run ``res`` of ``sc`` breaks: an actuator limit that binds.

    Checked over the steady window (``t >= steady_state_from``), the window the bound is
    about; a limit that binds only in the transient delays the steady state, which
    :func:`transient_violation` covers.
    """
    act = sc.actuator
    t0 = sc.simulation.steady_state_from
    w = np.asarray(res.t) >= t0 - 1e-12
    tau = np.asarray(res.tau)
    out = []
    if act.torque_limit is not None:
        peak = float(np.abs(tau[w]).max()) if w.any() else 0.0
        if peak >= float(act.torque_limit) * (1.0 - BIND_TOLERANCE):
            out.append(f"actuator.torque_limit binds ({peak:.4g} N m reached)")
    if act.torque_rate_limit is not None and w.sum() > 1:
        rate = float(np.abs(np.diff(tau[w], axis=0)).max()) / sc.sample_period
        if rate >= float(act.torque_rate_limit) * (1.0 - 1e-6):
            out.append(f"actuator.torque_rate_limit binds ({rate:.4g} N m/s reached)")
    if act.wheel_speed_limit is not None:
        v, om = np.asarray(res.state)[w, 3], np.asarray(res.state)[w, 4]
        r, big_r = float(sc.robot.r), float(sc.robot.R)
        speed = float(np.maximum(np.abs(v + big_r * om), np.abs(v - big_r * om)).max()) / r
        if speed >= float(act.wheel_speed_limit) * (1.0 - BIND_TOLERANCE):
            out.append(f"actuator.wheel_speed_limit binds ({speed:.4g} rad/s reached)")
    return out


def transient_violation(sc: Scenario, res: Result, decay_rate: float, bound: float) -> list[str]:
    """``["transient ..."]`` when the start's error still shows in the steady window.

    That is when the initial error, decayed at ``decay_rate`` to ``steady_state_from``, is
    still above 1 % of ``bound`` (a generous ``(1 + s t)^3`` allows for repeated poles).
    """
    t0 = float(sc.simulation.steady_state_from)
    e0 = float(np.asarray(res.heading_error)[0])
    x = decay_rate * t0
    left = e0 * math.exp(-x) * (1.0 + x) ** 3
    if left > 0.01 * bound:
        return [
            f"transient not decayed by t = {t0:g} s (slowest decay {decay_rate:.3g} 1/s leaves "
            f"up to {left:.3g} m of the initial {e0:.3g} m)"
        ]
    return []


def signal_bounds(sc: Scenario, controller: str, res: Result) -> SignalBounds:
    """The sups over the steady window of ``res`` that :func:`sampled_bound` needs.

    ``h`` and ``h_dot`` from what ``z3`` estimates (``D - r''`` or ``D``, equal to it at
    the samples when the assumptions hold); ``hold`` from the body rate and ``U``; the
    reference's derivatives (ESOs) from the recorded reference.
    """
    t = np.asarray(res.t)
    t0 = float(sc.simulation.steady_state_from)
    w = t >= t0 - 1e-12
    target = np.asarray(res.estimate_target)
    hold = float(np.abs(np.asarray(res.state)[w, 4]).max()) * float(
        np.linalg.norm(np.asarray(res.u)[w], axis=1).max()
    )
    kw: dict[str, float] = {}
    if controller != "eeso":
        ref = np.asarray(res.reference)
        kw = {
            "r_dot": sup_norm(t, ref[:, 2:4], t0),
            "r_ddot": sup_norm(t, ref[:, 4:6], t0),
            "r_dddot": sup_derivative(t, ref[:, 4:6], t0),
        }
    return SignalBounds(
        h=sup_norm(t, target, t0), h_dot=sup_derivative(t, target, t0), hold=hold, **kw
    )


__all__ = [
    "ASSUMPTIONS",
    "run_violations",
    "scenario_violations",
    "signal_bounds",
    "transient_violation",
]
