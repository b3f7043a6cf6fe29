"""The reproduction's report: figure list, Markdown tables, ``report.md``, ``metrics.json``.

:func:`report_markdown` writes the report of :func:`eeso.reproduce.reproduce` from the
runs, the judged claims (:mod:`eeso.reproduce.claims`) and the matched-performance
comparison; :func:`metrics_document` the same numbers as JSON.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from eeso._version import __version__
from eeso.reproduce.claims import Claim
from eeso.reproduce.measures import eso_error_floor, geometric_heading_offset
from eeso.reproduce.runs import CONTROLLERS, PAPER_INITIAL_CONDITIONS, PAPER_START, Reproduction
from eeso.reproduce.statements import conditions_markdown
from eeso.reproduce.tables import fmt_cell, matched_table_md, md_table

if TYPE_CHECKING:
    from eeso.analysis.matching import MatchResult
    from eeso.reproduce.conditions import Conditions

TABLE_METRICS = ("rms_error", "max_error", "iae", "settling_time", "max_torque", "control_energy")
METRIC_HEADERS = {
    "rms_error": "steady RMS error [m]",
    "max_error": "steady max error [m]",
    "iae": "IAE [m s]",
    "settling_time": "settling time [s]",
    "max_torque": "peak torque [N m]",
    "control_energy": "control energy [N² m² s]",
}


@dataclass(frozen=True)
class Figure:
    """A figure of the reproduction: file stem, caption, and the paper figure it mirrors."""

    name: str
    caption: str
    paper: str | None


def figure_list() -> list[Figure]:
    """Every figure :func:`write_figures` writes, in report order."""
    out = []
    for c, (traj, track, err) in (("eeso", ("2", "3", "4")), ("eso", ("6", "8", "7"))):
        who = "EESO (proposed)" if c == "eeso" else "ESO (paper's comparison)"
        out += [
            Figure(
                f"trajectory_{c}",
                f"{who}: trajectory in the plane from (3, 1, 0), robot drawn every second for the first 5 s.",
                f"Fig. {traj}",
            ),
            Figure(
                f"tracking_{c}",
                f"{who}: heading point p_x, p_y against r_x, r_y, and body heading phi against phi_r.",
                f"Fig. {track}",
            ),
            Figure(
                f"errors_{c}",
                f"{who}: errors x_e = p_x - r_x, y_e = p_y - r_y and phi_e = phi - phi_r; insets magnify t >= 5 s.",
                f"Fig. {err}",
            ),
            Figure(
                f"initial_conditions_{c}",
                f"{who}: heading-point paths from the five initial conditions q1-q5.",
                "Fig. 5" if c == "eeso" else None,
            ),
        ]
    out += [
        Figure(
            "error_comparison",
            "Heading-point error |p - r| of every controller from (3, 1, 0), log scale (ideal: exact feedback linearisation, a lower bound).",
            None,
        ),
        Figure(
            "torques", "Wheel torques of the three observer-based controllers from (3, 1, 0).", None
        ),
        Figure(
            "matched_performance",
            "Matched performance: control energy and peak torque of the ESOs tuned to the EESO's "
            "steady max error, relative to the EESO (1 = the EESO's).",
            None,
        ),
        Figure(
            "disturbance_estimates",
            "Observer estimates z3 against the true signal: the EESO's negative disturbance D - r'' and the ESO's total disturbance D.",
            None,
        ),
    ]
    return out


def _angle(phi: float) -> str:
    """``pi/2``-style text for the angles of the paper's initial conditions."""
    for k, text in ((0.5, "π/2"), (-0.5, "-π/2"), (1.0, "π"), (0.0, "0")):
        if abs(phi - k * math.pi) < 1e-12:
            return text
    return f"{phi:.3g}"


def pose_label(label: str, x: float, y: float, phi: float) -> str:
    """``"q2 (0, -2, π/2)"``."""
    return f"{label} ({x:g}, {y:g}, {_angle(phi)})"


def comparison_table(rep: Reproduction) -> str:
    """Markdown table of every controller (and ``ideal``) from the paper's start."""
    header = ["controller", *(METRIC_HEADERS[m] for m in TABLE_METRICS)]
    rows = [
        [f"`{c}`", *(fmt_cell(rep.result(c).metrics[m]) for m in TABLE_METRICS)]
        for c in (*CONTROLLERS, "ideal")
    ]
    return md_table(header, rows)


def metrics_table_md(rep: Reproduction) -> str:
    """Markdown table: 5 initial conditions x 3 controllers, the :data:`TABLE_METRICS`."""
    header = ["start", "controller", *(METRIC_HEADERS[m] for m in TABLE_METRICS)]
    rows = []
    for i, (lab, x, y, phi) in enumerate(PAPER_INITIAL_CONDITIONS):
        for c in CONTROLLERS:
            m = rep.result(c, i).metrics
            rows.append(
                [pose_label(lab, x, y, phi), f"`{c}`", *(fmt_cell(m[k]) for k in TABLE_METRICS)]
            )
    return md_table(header, rows)


def report_markdown(
    rep: Reproduction,
    claims: Sequence[Claim],
    figures: Mapping[str, str],
    matched: MatchResult | None = None,
    conditions: Conditions | None = None,
) -> str:
    """The reproduction report (Markdown); ``figures`` maps figure name -> relative path.

    ``conditions`` (:func:`eeso.reproduce.conditions.run_conditions`) adds the section
    "Each statement with its conditions".
    """
    sc = rep.scenario
    rb = sc.robot
    offset = geometric_heading_offset(sc)
    floor = eso_error_floor(sc)
    ref = sc.reference
    obs_bw = sc.observer.bandwidth or 30.0
    out: list[str] = []
    add = out.append
    add("# Reproduction of the paper's simulation (§4)\n")
    add(
        f"Generated by `eeso reproduce` (eeso {__version__}). Every number below comes from "
        "the runs of this command; `metrics.json` holds the same numbers.\n"
    )
    if rep.quick:
        add(
            f"> **Quick run**: the runs were shortened to {sc.simulation.duration:g} s. These are "
            "not the paper's numbers; run `eeso reproduce` without `--quick` for them.\n"
        )
    add("## Scenario and physical parameters\n")
    add(
        f"Paper scenario (paper §4): reference r = ({fmt_cell(getattr(ref, 'radius', None))} cos t, "
        f"{fmt_cell(getattr(ref, 'radius', None))} sin t); disturbances d_v = 1.5 sin t, d_w = -1.5 sin t; "
        f"observer bandwidth w_o = {obs_bw:g} (the paper's eps = diag(-90, -2700, -27000)); "
        f"controller gains k_p = {sc.controller.kp:g}, k_d = {sc.controller.kd:g}; "
        f"{sc.simulation.duration:g} s at dt = {sc.simulation.dt:g} s (controller and RK4 step); "
        f"steady-state metrics from t = {sc.simulation.steady_state_from:g} s. Start of Figs. 2-4 "
        "and 6-8: (3, 1, 0); Fig. 5 adds four more starts.\n"
    )
    add(
        md_table(
            ["parameter", "value", "why"],
            [
                [
                    "mass m",
                    f"{rb.m:g} kg",
                    "a small lab robot; in heading-point coordinates it only scales the torques",
                ],
                ["yaw inertia j", f"{rb.j:g} kg m²", "same: scales torques only"],
                ["wheel radius r", f"{rb.r:g} m", "same: scales torques only"],
                ["half track R", f"{rb.R:g} m", "same: scales torques only"],
                [
                    "look-ahead l",
                    f"{rb.l:g} m",
                    "the closed loop depends strongly on l: with the paper's gains l = 0.2 m diverges, l = 1 m converges from all five starts of Fig. 5",
                ],
            ],
        )
        + "\n"
    )
    add("The paper gives none of these values (its §2.1).\n")
    add("## Results at a glance (start (3, 1, 0))\n")
    add(comparison_table(rep) + "\n")
    add(
        "Steady values use t >= "
        f"{sc.simulation.steady_state_from:g} s; IAE and energy (integral of tau . tau) the "
        "whole run; settling time is the first time after which |p - r| stays within 2 % of "
        "its initial value (n/a: never). `ideal` is exact feedback linearisation with the "
        "true state and disturbance, a lower bound.\n"
    )
    add("## The paper's claims, checked\n")
    add(
        "Each claim is quoted from §4 with the figure it is about. The first verdict judges it "
        "under the paper's own conditions (the figure's start, the paper's controllers); the "
        "second, labelled *broader*, under conditions the paper does not claim it for.\n"
    )
    for c in claims:
        add(c.markdown())
    add("")
    if matched is not None:
        add("## Matched performance\n")
        add(
            "Equal gains are not equal performance. Each ESO is tuned until its steady max "
            f"error reaches the EESO's ({1e3 * matched.target:.3g} mm, paper's gains): by its "
            "controller bandwidth at the paper's damping (k_p, k_d), or by its observer "
            "bandwidth w_o. Energy is the integral of tau . tau over the whole run from "
            "(3, 1, 0). Run it on any scenario with `eeso analyze SCENARIO --match`.\n"
        )
        add(matched_table_md(matched) + "\n")
    if conditions is not None:
        add(conditions_markdown(conditions))
    add("## Why the orientation error is about 0.2 rad\n")
    if offset is not None:
        radius = float(getattr(ref, "radius", 0.0))
        add(
            f"`orientation_rms_error` is {rep.result('eeso').metrics['orientation_rms_error']:.3g} "
            f"rad for every controller. The controller places the heading point, l = {rb.l:g} m "
            f"ahead of the axle, on the reference circle of radius {radius:g} m; the body then "
            f"runs on the circle of radius sqrt({radius:g}² - {rb.l:g}²) = "
            f"{math.sqrt(radius**2 - float(rb.l) ** 2):.3f} m and points inside the reference "
            f"tangent by asin(l / radius) = {-offset:.4f} rad. That is the geometry of "
            "heading-point control, not a tracking failure; the figures draw phi_r - asin(l/radius) "
            "as the heading's true steady target.\n"
        )
    add("## The ESO comparison\n")
    if floor is not None:
        add(
            "The paper's ESO controller knows r and r' but not r''. With z3 ~ D its error obeys "
            "e'' + k_d e' + k_p e = -r'', so on the circle it keeps a steady error of "
            f"|r''| / |k_p - w² + j k_d w| = {floor * 1e3:.3g} mm whatever the observer "
            f"bandwidth; the simulated steady RMS error is "
            f"{rep.result('eso').metrics['rms_error'] * 1e3:.3g} mm. `eso-ff` adds the r'' "
            "feed-forward and shows what remains, the observers' lag: the EESO's z3 follows "
            "D - r'' with an RMS error of "
            f"{rep.result('eeso').metrics['disturbance_estimate_rms_error']:.3g} m/s², the "
            "ESO's z3 follows D with "
            f"{rep.result('eso-ff').metrics['disturbance_estimate_rms_error']:.3g} m/s² "
            "(steady state, same bandwidth).\n"
        )
    add("## Figures\n")
    add(
        "Figure numbers follow the paper's text, not its captions: the text calls the EESO's "
        "x, y, phi tracking Fig. 3 and its errors Fig. 4, while the captions of Figs. 3 and 4 "
        "are swapped; the ESO's errors are Fig. 7 and its tracking Fig. 8, as their captions "
        "say.\n"
    )
    for f in figure_list():
        if f.name not in figures:
            continue
        tag = f"{f.paper} of the paper" if f.paper else "not in the paper"
        add(f"### {f.name.replace('_', ' ')} ({tag})\n")
        add(f"![{f.name}]({figures[f.name]})\n")
        add(f"*{f.caption}*\n")
    if "animation" in figures:
        add(f"Animation of the EESO run: [{figures['animation']}]({figures['animation']})\n")
    add("## Every run\n")
    add(metrics_table_md(rep) + "\n")
    return "\n".join(out)


def metrics_document(
    rep: Reproduction,
    claims: Sequence[Claim],
    figures: Mapping[str, str],
    matched: MatchResult | None = None,
    conditions: Conditions | None = None,
) -> dict[str, Any]:
    """The ``metrics.json`` document: scenario, every run's metrics, ideal, claims, figures."""
    return {
        "eeso_version": __version__,
        "quick": rep.quick,
        "scenario": rep.scenario.model_dump(mode="json"),
        "initial_conditions": [
            {"label": lab, "x": x, "y": y, "phi": phi}
            for lab, x, y, phi in PAPER_INITIAL_CONDITIONS
        ],
        "paper_start": PAPER_INITIAL_CONDITIONS[PAPER_START][0],
        "runs": rep.runs(),
        "ideal": dict(rep.ideal.metrics),
        "claims": [c.to_json() for c in claims],
        "matched_performance": None if matched is None else matched.to_dict(),
        "conditions": None if conditions is None else conditions.to_dict(),
        "figures": dict(figures),
    }


__all__ = [
    "METRIC_HEADERS",
    "TABLE_METRICS",
    "Figure",
    "comparison_table",
    "figure_list",
    "matched_table_md",
    "metrics_document",
    "metrics_table_md",
    "pose_label",
    "report_markdown",
]
