"""Shared look of eeso figures: controller colours and rc settings."""

from __future__ import annotations

from typing import Any

#: one colour per registered method, the same in every figure (paper, run, sweep, bench,
#: explorer): ColorBrewer's Dark2 (eight colours) and one blue, every pair at least 17 apart
#: in CIEDE2000 colour difference (tests/test_figures.py measures it)
CONTROLLER_COLORS: dict[str, str] = {
    "eeso": "#1b9e77",
    "eso": "#d95f02",
    "eso-ff": "#7570b3",
    "ideal": "#666666",
    "fteso": "#e7298a",
    "kinematic": "#66a61e",
    "nleso": "#1f78b4",
    "pid": "#e6ab02",
    "smc": "#a6761d",
}
#: the colour of a method registered later (``eeso.register_method``), apart from all above
OTHER_METHOD_COLOR = "#17becf"
REFERENCE_COLOR = "#000000"
#: line styles of the controllers where their curves overlap (the eso and eso-ff torques
#: nearly coincide): a dashed curve is drawn above the solid ones, which show through its gaps
CONTROLLER_LINESTYLES: dict[str, Any] = {
    "eeso": "-",
    "eso": "-",
    "eso-ff": (0, (4.0, 2.5)),
    "ideal": (0, (1.0, 1.5)),
}
#: the three outcome classes of a run, drawn alike in ``eeso map`` and the sweep heat map
#: (converged cells show their metric on the viridis scale instead of a flat colour)
DIVERGED_COLOR = "#b2182b"
UNCONVERGED_COLOR = "#f4a582"
#: one colour per initial condition (or other run index): Okabe-Ito, colour-blind safe
RUN_COLORS = ("#0072b2", "#e69f00", "#009e73", "#cc79a7", "#56b4e9", "#d55e00", "#f0e442")

#: units of the scenario keys that maps and sweeps put on axes
KEY_UNITS: dict[str, str] = {
    "robot.m": "kg",
    "robot.j": "kg m^2",
    "robot.r": "m",
    "robot.R": "m",
    "robot.l": "m",
    "initial.x": "m",
    "initial.y": "m",
    "initial.phi": "rad",
    "initial.v": "m/s",
    "initial.w": "rad/s",
    "observer.bandwidth": "rad/s",
    "controller.sample_period": "s",
    "simulation.dt": "s",
    "actuator.torque_limit": "N m",
    "actuator.torque_rate_limit": "N m/s",
    "actuator.wheel_speed_limit": "rad/s",
    "sensor.delay_samples": "samples",
    "plant.friction": "-",
    "plant.wheel_mass": "kg",
    "reference.radius": "m",
    "reference.omega": "rad/s",
}
#: units of the metrics (docs/reference/contracts.md)
METRIC_UNITS: dict[str, str] = {
    "rms_error": "m",
    "max_error": "m",
    "final_error": "m",
    "iae": "m s",
    "ise": "m^2 s",
    "itae": "m s^2",
    "settling_time": "s",
    "max_torque": "N m",
    "control_energy": "N^2 m^2 s",
    "orientation_rms_error": "rad",
    "disturbance_estimate_rms_error": "m/s^2",
    "diverged_at": "s",
}


def key_label(key: str) -> str:
    """Axis label of a scenario key with its unit: ``"robot.l [m]"``.

    Examples
    --------
    >>> key_label("observer.bandwidth")
    'observer.bandwidth [rad/s]'
    >>> key_label("disturbance.v.0.amplitude")
    'disturbance.v.0.amplitude'
    """
    if key in KEY_UNITS:
        return f"{key} [{KEY_UNITS[key]}]"
    if key.startswith("disturbance.") and key.endswith((".omega", ".phase")):
        return f"{key} [{'rad/s' if key.endswith('omega') else 'rad'}]"
    if key.startswith("controller.k"):
        return f"{key} [1/s^{2 if key.endswith('kp') else 1}]"
    return key


def metric_label(metric: str) -> str:
    """Label of a metric with its unit: ``"rms_error [m]"``."""
    unit = METRIC_UNITS.get(metric)
    return f"{metric} [{unit}]" if unit else metric


def controller_color(name: str) -> str:
    """The colour of controller ``name`` in every eeso figure."""
    return CONTROLLER_COLORS.get(name, OTHER_METHOD_COLOR)


def controller_style(name: str) -> dict[str, Any]:
    """``color``, ``linestyle`` and ``zorder`` of controller ``name``'s curves.

    Examples
    --------
    >>> controller_style("eso-ff")["zorder"] > controller_style("eso")["zorder"]
    True
    """
    style = CONTROLLER_LINESTYLES.get(name, "-")
    return {"color": controller_color(name), "linestyle": style, "zorder": 2 if style == "-" else 3}


def use_style() -> dict[str, Any]:
    """Apply and return eeso's matplotlib rc settings (readable at README width)."""
    import matplotlib

    rc: dict[str, Any] = {
        "figure.dpi": 110,
        "savefig.dpi": 150,
        "savefig.bbox": "tight",
        "font.size": 10,
        "axes.grid": True,
        "grid.alpha": 0.3,
        "axes.spines.top": False,
        "axes.spines.right": False,
        "legend.frameon": False,
        "lines.linewidth": 1.6,
    }
    matplotlib.rcParams.update(rc)  # type: ignore[arg-type]
    return rc
