"""What the certificate reads from a scenario: its reference and disturbance classes, its start.

:func:`scenario_classes` turns the scenario into the sups the certificate needs (or
:class:`NoCertificate` naming what it cannot bound); :func:`initial_state` is the sampled
loop's state at ``t = 0``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from eeso._types import FloatArray
from eeso.scenario import Scenario


class NoCertificate(Exception):
    """Why nothing is certified (the message is the reason printed)."""


# --- the scenario's classes ---------------------------------------------------------------


@dataclass(frozen=True)
class Classes:
    """The reference's ``S``, ``Omega`` and the disturbance's sups (body frame)."""

    speed: float
    turn_rate: float
    dv: float  # sup |d_v|
    dw: float  # sup |d_w|
    dv_dot: float
    dw_dot: float


def reference_class(sc: Scenario) -> tuple[float, float]:
    """``(S, Omega)`` of a circle or a line reference; :class:`NoCertificate` for others.

    Examples
    --------
    >>> import eeso
    >>> reference_class(eeso.load_scenario())
    (5.0, 1.0)
    """
    ref = sc.reference
    kind = getattr(ref, "type", None)
    if kind == "circle":
        return float(ref.radius) * abs(float(ref.omega)), float(ref.omega)  # type: ignore[union-attr]
    if kind == "line":
        return float(ref.speed), 0.0  # type: ignore[union-attr]
    raise NoCertificate(
        f"reference.type = {kind!r}: the certificate covers references of constant speed and "
        "turn rate (circle, line), whose derivatives and zero dynamics it bounds in closed form"
    )


def _term_sups(terms: list[Any], key: str) -> tuple[float, float]:
    level = slope = 0.0
    for t in terms:
        kind = getattr(t, "type", None)
        if kind == "sine":
            level += abs(float(t.amplitude))
            slope += abs(float(t.amplitude) * float(t.omega))
        elif kind == "constant":
            level += abs(float(t.value))
        elif kind == "step" and float(t.time) <= 0.0:
            level += abs(float(t.amplitude))
        elif kind == "step":
            raise NoCertificate(
                f"disturbance.{key}: a step at t = {float(t.time):g} s has no bounded derivative"
            )
        elif kind == "ou":
            raise NoCertificate(
                f"disturbance.{key}: an Ornstein-Uhlenbeck process is not bounded (a Gaussian "
                "has no sup); nothing is certified without a probabilistic assumption"
            )
        else:
            raise NoCertificate(
                f"disturbance.{key}: type {kind!r} (wheel slip) changes the torque the plant gets"
            )
    return level, slope


def scenario_classes(sc: Scenario) -> Classes:
    """The classes the certificate reads, or :class:`NoCertificate` saying which it cannot."""
    if sc.plant.type != "ideal":
        raise NoCertificate(
            f"plant.type = {sc.plant.type!r}: not the model the certificate is about"
        )
    for k in ("m", "j", "r", "R", "l"):
        v = getattr(sc.controller.model, k)
        if v is not None and not math.isclose(float(v), float(getattr(sc.robot, k))):
            raise NoCertificate(f"controller.model.{k} differs from robot.{k} (model mismatch)")
    s = sc.sensor
    if any(float(v) > 0.0 for v in s.noise_std) or any(float(v) != 0.0 for v in s.bias):
        raise NoCertificate("sensor noise or bias: the pose is not measured exactly")
    if s.delay_samples:
        raise NoCertificate(
            f"sensor.delay_samples = {s.delay_samples}: the loop is not the one analysed"
        )
    act = sc.actuator
    if any(v is not None for v in (act.torque_limit, act.torque_rate_limit, act.wheel_speed_limit)):
        raise NoCertificate("actuator limits: the certificate is about the unsaturated loop")
    speed, turn = reference_class(sc)
    if speed <= 0.0:
        raise NoCertificate("the reference stands still: the zero dynamics do not contract")
    dv, dv_dot = _term_sups(list(sc.disturbance.v), "v")
    dw, dw_dot = _term_sups(list(sc.disturbance.w), "w")
    return Classes(speed, turn, dv, dw, dv_dot, dw_dot)


def _rot(a: float) -> FloatArray:
    return np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])


def initial_state(sc: Scenario, controller: str) -> tuple[FloatArray, dict[str, FloatArray], float]:
    """``(X_0, u_0, theta_0)``: the sampled loop's start.

    The sampled loop's state at ``t = 0`` (10), each channel's input at ``t = 0`` and the
    angle from the body to the reference direction.
    """
    ini = sc.initial
    l = float(sc.robot.l)
    phi = float(ini.phi)
    t_b, n_b = _rot(phi) @ [1.0, 0.0], _rot(phi) @ [0.0, 1.0]
    p = np.array([ini.x, ini.y]) + l * t_b
    p_dot = float(ini.v) * t_b + l * float(ini.w) * n_b
    ref = sc.reference.build().evaluate(np.array([0.0]))
    r = np.array([float(np.asarray(ref.x).ravel()[0]), float(np.asarray(ref.y).ravel()[0])])
    r1 = np.array([float(np.asarray(ref.dx).ravel()[0]), float(np.asarray(ref.dy).ravel()[0])])
    r2 = np.array([float(np.asarray(ref.ddx).ravel()[0]), float(np.asarray(ref.ddy).ravel()[0])])
    dset = sc.disturbance.build()
    dv0, dw0 = float(dset.v.evaluate(0.0)), float(dset.w.evaluate(0.0))
    jp = np.array([-p_dot[1], p_dot[0]])
    d0 = float(ini.w) * jp + dv0 * t_b + l * dw0 * n_b
    e0, e1 = p - r, p_dot - r1
    zero_z1 = sc.observer.z1_init == "zero"
    x0 = np.zeros(10)
    x0[0:2], x0[2:4] = e0, e1
    if controller == "eeso":
        x0[4:6] = 0.0 if zero_z1 else e0
        if getattr(sc.observer, "z2_init", "zero") == "reference":  # the robot taken at rest
            x0[6:8] = -r1
        u0 = {"disturbance": d0 - r2}
    else:
        x0[4:6] = -r if zero_z1 else e0
        x0[6:8] = -r1
        u0 = {"disturbance": d0, "r_ddot": r2, "r_dot": r1}
    theta0 = math.atan2(r1[1], r1[0]) - phi
    theta0 = (theta0 + math.pi) % (2.0 * math.pi) - math.pi
    return x0, u0, theta0


__all__ = ["Classes", "NoCertificate", "initial_state", "reference_class", "scenario_classes"]
