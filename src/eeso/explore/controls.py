"""The explorer's controls: its sliders, the values a scenario gives them, the overrides they make.

The page's controls are the general sliders (:data:`SLIDERS`: gains, bandwidth, ``l``,
disturbance amplitudes, noise, torque limit, controller period) and one slider per parameter
key of the registered methods (:func:`method_sliders`), enabled for the chosen method only.
:func:`overrides_for` turns their values into dotted scenario overrides.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from eeso.controllers import CONTROLLERS
from eeso.scenario import Scenario
from eeso.sim.plan import setting

CONTROLLER_NAMES = ("eeso", "eso", "eso-ff", "ideal")  # simulated beside the chosen method


def method_names() -> tuple[str, ...]:
    """Every registered method (the controller menu), the compared four first."""
    rest = sorted(name for name in CONTROLLERS if name not in CONTROLLER_NAMES)
    return tuple(name for name in CONTROLLER_NAMES if name in CONTROLLERS) + tuple(rest)


@dataclass(frozen=True)
class Slider:
    """One numeric control: its range on the page and the scenario key it sets.

    ``scale`` converts the shown unit to the scenario's (milliseconds to seconds for the
    controller period); ``zero_is_none`` makes 0 mean "not set" (no torque limit).
    """

    name: str
    label: str
    key: str
    start: float
    end: float
    step: float
    scale: float = 1.0
    zero_is_none: bool = False


SLIDERS: tuple[Slider, ...] = (
    Slider("kp", "k_p (controller.kp)", "controller.kp", 1.0, 1000.0, 1.0),
    Slider("kd", "k_d (controller.kd)", "controller.kd", 0.5, 200.0, 0.5),
    Slider("w_o", "observer.bandwidth [rad/s]", "observer.bandwidth", 2.0, 300.0, 1.0),
    Slider("l", "robot.l [m]", "robot.l", 0.05, 2.5, 0.05),
    Slider("d_v", "d_v amplitude [m/s^2]", "disturbance.v.amplitude", -5.0, 5.0, 0.1),
    Slider("d_w", "d_w amplitude [rad/s^2]", "disturbance.w.amplitude", -5.0, 5.0, 0.1),
    Slider("noise_xy", "sensor noise std x, y [m]", "sensor.noise_std", 0.0, 0.05, 0.001),
    Slider("noise_phi", "sensor noise std phi [rad]", "sensor.noise_std", 0.0, 0.05, 0.001),
    Slider(
        "torque_limit",
        "torque limit [N m] (0 = none)",
        "actuator.torque_limit",
        0.0,
        100.0,
        0.5,
        zero_is_none=True,
    ),
    Slider(
        "period_ms",
        "controller period [ms]",
        "controller.sample_period",
        1.0,
        20.0,
        1.0,
        scale=1e-3,
    ),
)
SLIDER_BY_NAME = {s.name: s for s in SLIDERS}


def method_sliders() -> tuple[Slider, ...]:
    """One slider per parameter key of the registered methods (named by the key).

    Its range is the parameter's allowed range, cut to ten times the default where that
    range is unbounded or very wide; about 200 steps of 1, 2 or 5 times a power of ten.

    Examples
    --------
    >>> s = {m.name: m for m in method_sliders()}["controller.smc.lambda"]
    >>> s.key, s.start > 0.0, s.end
    ('controller.smc.lambda', True, 100.0)
    """
    out: dict[str, Slider] = {}
    for name in method_names():
        for p in CONTROLLERS[name].params:
            if p.key in out:
                continue
            end = min(p.high, max(10.0 * abs(p.default), 1.0))
            step = _nice_step((end - p.low) / 200)
            start = math.ceil(p.low / step - 1e-9) * step
            if p.low_open and start <= p.low:
                start += step
            unit = f" [{p.unit}]" if p.unit else ""
            out[p.key] = Slider(p.key, f"{p.key}{unit}: {p.doc}", p.key, start, end, step)
    return tuple(out.values())


def _nice_step(raw: float) -> float:
    """1, 2 or 5 times a power of ten, the nearest to ``raw`` (> 0)."""
    mag = 10.0 ** math.floor(math.log10(raw))
    return float(f"{mag * min((1, 2, 5, 10), key=lambda f: abs(f * mag - raw)):.12g}")


def method_values(sc: Scenario) -> dict[str, float]:
    """The value of every method parameter (:func:`method_sliders`) in ``sc``.

    Examples
    --------
    >>> import eeso
    >>> method_values(eeso.load_scenario())["observer.alpha"]
    0.9
    """
    return {p.key: setting(sc, p.key) for name in method_names() for p in CONTROLLERS[name].params}


def method_uses(method: str, key: str) -> bool:
    """Whether ``method`` reads the parameter ``key`` (its slider is enabled)."""
    spec = CONTROLLERS.get(method)
    return spec is not None and any(p.key == key for p in spec.params)


def _amplitude(terms: Sequence[Any]) -> float | None:
    """The amplitude of a disturbance made of one sine or step term, else None (no slider)."""
    if len(terms) == 1 and hasattr(terms[0], "amplitude"):
        return float(terms[0].amplitude)
    return None


def control_values(sc: Scenario) -> dict[str, float | None]:
    """The slider values that describe ``sc``; None where a slider does not apply.

    ``w_o`` does not apply to explicit observer gains, the amplitudes only to a single
    sine or step term.

    Examples
    --------
    >>> import eeso
    >>> v = control_values(eeso.load_scenario())
    >>> v["w_o"], v["kp"], v["d_v"], v["torque_limit"], v["period_ms"]
    (30.0, 103.0, 1.5, 0.0, 1.0)
    """
    obs = sc.observer
    noise = sc.sensor.noise_std
    return {
        "kp": sc.controller.kp,
        "kd": sc.controller.kd,
        "w_o": None if obs.beta1 is not None else (obs.bandwidth or 30.0),
        "l": sc.robot.l,
        "d_v": _amplitude(sc.disturbance.v),
        "d_w": _amplitude(sc.disturbance.w),
        "noise_xy": float(noise[0]) if noise[0] == noise[1] else None,
        "noise_phi": float(noise[2]) if noise[0] == noise[1] else None,
        "torque_limit": sc.actuator.torque_limit or 0.0,
        "period_ms": sc.sample_period * 1e3,
    }


def slider_range(s: Slider, value: float | None, dt: float) -> tuple[float, float, float]:
    """``(start, end, step)`` of slider ``s``, widened to hold ``value``.

    The controller-period slider steps by ``simulation.dt`` (a period must be a whole
    multiple of it).
    """
    step = dt * 1e3 if s.name == "period_ms" else s.step
    start, end = s.start, s.end
    if s.name == "period_ms":
        start = step
    if value is not None:
        start, end = min(start, value), max(end, value)
    return start, end, step


def _clean_number(x: float) -> float | int:
    """A slider float as the value a user would type (``31.0`` stays a float)."""
    return float(f"{x:.12g}")


def overrides_for(values: Mapping[str, Any], start: Mapping[str, Any]) -> dict[str, Any]:
    """Dotted overrides for the controls that differ from ``start`` (both by slider name).

    ``values`` may also hold ``"controller"`` (the controller type).

    Examples
    --------
    >>> overrides_for({"w_o": 40.0, "kp": 103.0}, {"w_o": 30.0, "kp": 103.0})
    {'observer.bandwidth': 40.0}
    >>> overrides_for({"torque_limit": 0.0, "period_ms": 2.0}, {"torque_limit": 50.0, "period_ms": 1.0})
    {'actuator.torque_limit': None, 'controller.sample_period': 0.002}
    """
    out: dict[str, Any] = {}
    by_name = {**SLIDER_BY_NAME, **{m.name: m for m in method_sliders()}}
    for name in [n for n in by_name if n in values]:  # one order, whatever the caller's
        value = values[name]
        if value is None or value == start.get(name) or name.startswith("noise_"):
            continue
        s = by_name[name]
        if s.zero_is_none and value == 0:
            out[s.key] = None
        else:
            out[s.key] = _clean_number(value * s.scale)
    noise = [values.get(k, start.get(k)) for k in ("noise_xy", "noise_phi")]
    if None not in noise and noise != [start.get("noise_xy"), start.get("noise_phi")]:
        xy, phi = (_clean_number(float(v)) for v in noise)  # type: ignore[arg-type]
        out["sensor.noise_std"] = [xy, xy, phi]
    if "controller" in values and values["controller"] != start.get("controller"):
        out["controller.type"] = values["controller"]
    return out


__all__ = [
    "CONTROLLER_NAMES",
    "SLIDERS",
    "SLIDER_BY_NAME",
    "Slider",
    "control_values",
    "method_names",
    "method_sliders",
    "method_uses",
    "method_values",
    "overrides_for",
    "slider_range",
]
