"""Reproduction of the paper's §4 simulation: runs, metrics table, claims check, report.

:func:`run_paper` simulates the paper scenario (SPEC §5) for ``eeso``, ``eso`` and
``eso-ff`` from the five initial conditions of Fig. 5 (one batched call per controller)
and ``ideal`` from the paper's start ``(3, 1, 0)``. :func:`check_claims` tests the
paper's four claims about its Figs. 2-8 with numbers; :func:`reproduce` writes the
figures, ``report.md`` (or another name) and ``metrics.json``, and an animation.

Examples
--------
>>> from eeso.reproduce import run_paper, check_claims   # doctest: +SKIP
>>> rep = run_paper()                                    # doctest: +SKIP
>>> [c.verdict for c in check_claims(rep)]               # doctest: +SKIP
['holds', 'partly holds', 'holds', 'does not hold']
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from eeso import __version__
from eeso.cli.common import write_atomic
from eeso.model import RobotParams
from eeso.scenario import Scenario, with_overrides
from eeso.sim import BatchResult, Result, simulate, simulate_batch

if TYPE_CHECKING:
    import pandas as pd

#: the five initial conditions of the paper's Fig. 5, ``(label, x, y, phi)``; q5 is the
#: start of Figs. 2-4 and 6-8
PAPER_INITIAL_CONDITIONS: tuple[tuple[str, float, float, float], ...] = (
    ("q1", -2.0, 0.0, 0.0),
    ("q2", 0.0, -2.0, math.pi / 2),
    ("q3", 0.0, 0.0, 0.0),
    ("q4", 0.0, 2.0, -math.pi / 2),
    ("q5", 3.0, 1.0, 0.0),
)
PAPER_START = 4
CONTROLLERS = ("eeso", "eso", "eso-ff")
TABLE_METRICS = ("rms_error", "max_error", "iae", "settling_time", "max_torque", "control_energy")
METRIC_HEADERS = {
    "rms_error": "steady RMS error [m]",
    "max_error": "steady max error [m]",
    "iae": "IAE [m s]",
    "settling_time": "settling time [s]",
    "max_torque": "peak torque [N m]",
    "control_energy": "control energy [N² m² s]",
}
QUICK_DURATION = 6.0
#: an overshoot below this fraction of the initial error counts as "no overshoot"
#: (the same 2 % band as the settling time of SPEC §6)
OVERSHOOT_BAND = 0.02
#: band [rad] around its geometric steady value within which phi counts as settled
PHI_BAND = 0.02
FORMATS = ("png", "svg", "pdf")

Progress = Callable[[float, int, str], None]


def _no_progress(done: float, total: int, label: str) -> None:
    return None


def paper_scenario(*, quick: bool = False) -> Scenario:
    """The paper scenario (SPEC §5); ``quick`` shortens it to :data:`QUICK_DURATION` s."""
    sc = Scenario()
    if quick:
        sc = with_overrides(sc, {"simulation.duration": QUICK_DURATION})
    return sc


@dataclass(frozen=True)
class Reproduction:
    """The runs of a reproduction: one batch (five initial conditions) per controller."""

    scenario: Scenario
    quick: bool
    batches: Mapping[str, BatchResult]
    ideal: Result
    _cache: dict[tuple[str, int], Result] = field(default_factory=dict, repr=False, compare=False)

    @property
    def robot(self) -> RobotParams:
        return self.scenario.robot.build()

    def result(self, controller: str, ic: int = PAPER_START) -> Result:
        """Run of ``controller`` from initial condition ``ic`` (index into the Fig. 5 list)."""
        if controller == "ideal" and ic == PAPER_START:
            return self.ideal
        if controller not in self.batches:
            raise ValueError(f"controller: one of {sorted(self.batches)}; got {controller!r}")
        key = (controller, ic)
        if key not in self._cache:
            self._cache[key] = self.batches[controller].result(ic)
        return self._cache[key]

    def runs(self) -> list[dict[str, Any]]:
        """One JSON-ready row per controller and initial condition: the pose, then every metric."""
        rows = []
        for c in self.batches:
            for i, (label, x, y, phi) in enumerate(PAPER_INITIAL_CONDITIONS):
                row: dict[str, Any] = {
                    "controller": c,
                    "initial_condition": label,
                    "x0": x,
                    "y0": y,
                    "phi0": phi,
                }
                row.update(self.result(c, i).metrics)
                rows.append(row)
        return rows

    def table(self) -> pd.DataFrame:
        """:meth:`runs` as a DataFrame (one row per run)."""
        import pandas as pd

        return pd.DataFrame(self.runs())


def run_paper(
    scenario: Scenario | None = None,
    *,
    quick: bool = False,
    backend: str = "auto",
    progress: Progress = _no_progress,
    total: int | None = None,
) -> Reproduction:
    """Simulate the paper scenario for every controller from the five initial conditions.

    Parameters
    ----------
    scenario : base scenario; default :func:`paper_scenario` (``quick`` applied).
    quick : shorten the runs to :data:`QUICK_DURATION` s (a smoke test, not the paper's numbers).
    backend : simulation engine, as in :func:`eeso.simulate`.
    progress : called as ``progress(done, total, label)`` after each run.
    total : the ``total`` passed to ``progress`` (default: the number of runs here).
    """
    sc = scenario if scenario is not None else paper_scenario(quick=quick)
    vary = {
        "initial.x": [ic[1] for ic in PAPER_INITIAL_CONDITIONS],
        "initial.y": [ic[2] for ic in PAPER_INITIAL_CONDITIONS],
        "initial.phi": [ic[3] for ic in PAPER_INITIAL_CONDITIONS],
    }
    n = total if total is not None else len(CONTROLLERS) + 1
    batches: dict[str, BatchResult] = {}
    for k, c in enumerate(CONTROLLERS):
        batch = simulate_batch(sc, vary, controller=c, backend=backend, keep="series")
        batches[c] = cast(BatchResult, batch)  # keep="series" always returns a BatchResult
        progress(k + 1, n, f"simulated {c} (5 initial conditions)")
    start = PAPER_INITIAL_CONDITIONS[PAPER_START]
    sc_start = with_overrides(
        sc, {"initial.x": start[1], "initial.y": start[2], "initial.phi": start[3]}
    )
    ideal = simulate(sc_start, controller="ideal", backend=backend)
    progress(len(CONTROLLERS) + 1, n, "simulated ideal")
    return Reproduction(scenario=sc, quick=quick, batches=batches, ideal=ideal)


# --- quantities the claims need (beyond the SPEC §6 metrics) -----------------------------


def overshoot(result: Result) -> float:
    """How far [m] the heading point passes the reference, along the initial error direction.

    ``max(0, -min_t e(t) . e(0)/|e(0)|)`` with ``e = p - r``: zero for an error that
    shrinks to the reference from one side.

    Examples
    --------
    >>> import types
    >>> e = np.array([[-1.0, 0.0], [-0.5, 0.0], [0.1, 0.0], [0.0, 0.0]])
    >>> overshoot(types.SimpleNamespace(error=e))
    0.1
    """
    e = np.asarray(result.error)
    n0 = float(np.linalg.norm(e[0]))
    if n0 == 0.0:
        return 0.0
    s = e @ (e[0] / n0)
    return float(max(0.0, -s.min()))


def phi_overshoot(result: Result, offset: float) -> float:
    """How far [rad] ``phi_e`` passes its steady value ``offset``, opposite to where it started."""
    d = np.asarray(result.orientation_error) - offset
    if d[0] == 0.0:
        return 0.0
    return float(max(0.0, (-np.sign(d[0]) * d).max()))


def phi_settling_time(result: Result, offset: float, band: float = PHI_BAND) -> float | None:
    """First time after which ``|phi_e - offset| <= band`` for good (``None`` if never)."""
    out = np.abs(np.asarray(result.orientation_error) - offset) > band
    if not out.any():
        return 0.0
    last = int(np.nonzero(out)[0].max())
    return None if last + 1 >= result.t.size else float(result.t[last + 1])


def window_energy(result: Result, start: float) -> float:
    """``integral of tau . tau`` over ``t >= start`` (held torque, as ``control_energy``)."""
    t = np.asarray(result.t)
    dt = float(t[1] - t[0])
    tau2 = (np.asarray(result.tau) ** 2).sum(axis=1)
    sel = (t >= start - 1e-12)[:-1]
    return float(dt * tau2[:-1][sel].sum())


def geometric_heading_offset(sc: Scenario) -> float | None:
    """``-asin(l / radius)`` for a circle reference (``None`` for other references)."""
    from eeso.plotting.paper import heading_offset

    radius = getattr(sc.reference, "radius", None)
    if getattr(sc.reference, "type", None) != "circle" or radius is None:
        return None
    return heading_offset(float(radius), float(sc.robot.l))


def eso_error_floor(sc: Scenario) -> float | None:
    """Steady error [m] of ``eso`` from its missing ``r''`` feed-forward, on a circle.

    With ``z3 ~ D`` the ``eso`` loop is ``e'' + kd e' + kp e = -r''``; on a circle of
    radius ``a`` at rate ``w`` that leaves ``|e| = a w^2 / |kp - w^2 + j kd w|``.
    """
    ref = sc.reference
    if getattr(ref, "type", None) != "circle":
        return None
    a, w = float(ref.radius), float(ref.omega)  # type: ignore[union-attr]
    kp, kd = float(sc.controller.kp), float(sc.controller.kd)
    return a * w * w / abs(complex(kp - w * w, kd * w))


# --- claims --------------------------------------------------------------------------------


@dataclass(frozen=True)
class Claim:
    """One of the paper's claims, checked: ``verdict`` is "holds", "partly holds" or "does not hold"."""

    key: str
    paper: str
    verdict: str
    detail: str
    numbers: Mapping[str, Any]

    @property
    def holds(self) -> bool:
        return self.verdict == "holds"

    def to_json(self) -> dict[str, Any]:
        return {
            "key": self.key,
            "paper": self.paper,
            "verdict": self.verdict,
            "holds": self.holds,
            "detail": self.detail,
            "numbers": dict(self.numbers),
        }


def _mm(v: float) -> str:
    return f"{1e3 * v:.3g} mm"


def _span(values: Sequence[float], digits: int = 3) -> str:
    """``"a to b"`` (or ``"a"`` when they agree to ``digits`` significant digits)."""
    lo, hi = f"{min(values):.{digits}g}", f"{max(values):.{digits}g}"
    return lo if lo == hi else f"{lo} to {hi}"


def check_claims(rep: Reproduction) -> list[Claim]:
    """The paper's four claims about its simulation (§4), checked against ``rep``."""
    labels = [ic[0] for ic in PAPER_INITIAL_CONDITIONS]
    n_ic = len(labels)
    ee = [rep.result("eeso", i) for i in range(n_ic)]
    es = [rep.result("eso", i) for i in range(n_ic)]
    ff = [rep.result("eso-ff", i) for i in range(n_ic)]
    offset = geometric_heading_offset(rep.scenario) or 0.0
    start = labels[PAPER_START]
    claims = []

    # 1. "tracks the given trajectory fast without any overshoot" (Fig. 3, EESO, start q5)
    ov = [overshoot(r) for r in ee]
    ov_rel = [o / float(np.linalg.norm(r.error[0])) for o, r in zip(ov, ee, strict=True)]
    ph = phi_overshoot(ee[PAPER_START], offset)
    worst = int(np.argmax(ov_rel))
    at_start = ov_rel[PAPER_START] <= OVERSHOOT_BAND
    everywhere = max(ov_rel) <= OVERSHOOT_BAND
    verdict = (
        "holds" if at_start and everywhere else ("partly holds" if at_start else "does not hold")
    )
    claims.append(
        Claim(
            key="no_overshoot",
            paper="the WMR can track the given trajectory fast without any overshoot (Fig. 3)",
            verdict=verdict,
            detail=(
                f"From the paper's start {start} the heading point passes the reference by "
                f"{_mm(ov[PAPER_START])} ({100 * ov_rel[PAPER_START]:.2g} % of the initial "
                f"error) and phi passes its steady value by {ph:.2g} rad: no visible overshoot. "
                f"Over the five starts the largest overshoot is {_mm(ov[worst])} "
                f"({100 * ov_rel[worst]:.2g} % of the initial error, from {labels[worst]}); "
                f"{sum(o <= OVERSHOOT_BAND for o in ov_rel)} of {n_ic} starts stay below "
                f"{100 * OVERSHOOT_BAND:g} %."
            ),
            numbers={
                "overshoot_m": dict(zip(labels, ov, strict=True)),
                "overshoot_fraction": dict(zip(labels, ov_rel, strict=True)),
                "phi_overshoot_rad_at_start": ph,
                "band": OVERSHOOT_BAND,
            },
        )
    )

    # 2. "all the error signals converge to 0 in a short time" (Fig. 4, EESO)
    ts = [r.metrics["settling_time"] for r in ee]
    tphi = [phi_settling_time(r, offset) for r in ee]
    rms = ee[PAPER_START].metrics["rms_error"]
    settled = all(v is not None for v in ts)
    ts_max = max((v for v in ts if v is not None), default=float("nan"))
    tphi_max = max((v for v in tphi if v is not None), default=float("nan"))
    claims.append(
        Claim(
            key="errors_converge",
            paper="all the error signals converge to 0 in a short time (Fig. 4)",
            verdict="partly holds" if settled else "does not hold",
            detail=(
                f"x_e and y_e enter the 2 % band of their initial size within {ts_max:.2g} s "
                f"from every start ({ts[PAPER_START]:.2g} s from {start}), but they settle on a "
                f"residual of {_mm(rms)} RMS, not 0 (ultimately bounded, as the paper's eq. (47) "
                f"states; z3 lags the time-varying D - r''). phi_e does not go to 0: it settles "
                f"at {offset:.3f} rad = -asin(l/radius) (a geometric offset, see below) within "
                f"{tphi_max:.2g} s (band {PHI_BAND} rad)."
            ),
            numbers={
                "settling_time_s": dict(zip(labels, ts, strict=True)),
                "steady_rms_error_m": rms,
                "phi_settling_time_s": dict(zip(labels, tphi, strict=True)),
                "phi_steady_offset_rad": offset,
            },
        )
    )

    # 3. "the controlled errors of x and y of the ESO based controller are greater"
    rms_ratio = [
        b.metrics["rms_error"] / a.metrics["rms_error"] for a, b in zip(ee, es, strict=True)
    ]
    iae_ratio = [b.metrics["iae"] / a.metrics["iae"] for a, b in zip(ee, es, strict=True)]
    ff_ratio = [
        b.metrics["rms_error"] / a.metrics["rms_error"] for a, b in zip(ee, ff, strict=True)
    ]
    bigger = all(r > 1 for r in rms_ratio) and all(r > 1 for r in iae_ratio)
    claims.append(
        Claim(
            key="eso_errors_larger",
            paper="the controlled errors of x and y of the ESO based controller are greater (Figs. 6-8)",
            verdict="holds"
            if bigger
            else ("partly holds" if any(r > 1 for r in rms_ratio) else "does not hold"),
            detail=(
                f"The ESO's steady RMS error is {_span(rms_ratio)} times the EESO's "
                f"({_mm(es[PAPER_START].metrics['rms_error'])} against {_mm(rms)} from {start}) "
                f"and its IAE {_span(iae_ratio, 2)} times, on all five starts. Most of the gap "
                f"is the ESO's missing r'' feed-forward; an ESO given r'' (eso-ff) still has "
                f"{_span(ff_ratio, 2)} times the EESO's steady error."
            ),
            numbers={
                "rms_ratio_eso_over_eeso": dict(zip(labels, rms_ratio, strict=True)),
                "iae_ratio_eso_over_eeso": dict(zip(labels, iae_ratio, strict=True)),
                "rms_ratio_esoff_over_eeso": dict(zip(labels, ff_ratio, strict=True)),
            },
        )
    )

    # 4. "to achieve the same control performance, the ESO needs more energy than the EESO"
    e_ee = [r.metrics["control_energy"] for r in ee]
    e_es = [r.metrics["control_energy"] for r in es]
    more = [b > a for a, b in zip(e_ee, e_es, strict=True)]
    t_ss = float(rep.scenario.simulation.steady_state_from)
    ss_ee = window_energy(ee[PAPER_START], t_ss)
    ss_es = window_energy(es[PAPER_START], t_ss)
    n_more = sum(more)
    verdict = (
        "holds" if n_more == n_ic else ("does not hold" if n_more <= n_ic // 2 else "partly holds")
    )
    which = ", ".join(lab for lab, m in zip(labels, more, strict=True) if m) or "none"
    ratio_start = e_es[PAPER_START] / e_ee[PAPER_START]
    claims.append(
        Claim(
            key="eso_more_energy",
            paper="to achieve the same control performance, the ESO needs more energy than the EESO",
            verdict=verdict,
            detail=(
                f"With the paper's gains the ESO uses more energy than the EESO on {n_more} of "
                f"{n_ic} starts ({which}); from {start} it uses {ratio_start:.3f} times the "
                f"EESO's ({e_es[PAPER_START]:.3g} against {e_ee[PAPER_START]:.3g} N² m² s). "
                f"The difference is spent in the transient: from t = {t_ss:g} s on they need "
                f"{ss_ee:.4g} (EESO) and {ss_es:.4g} (ESO) N² m² s, because the steady torque is set by "
                f"the plant and the disturbance, not by the observer. And the ESO never reaches "
                f'"the same control performance" with these gains: its error floor is set by '
                f"the missing r'' feed-forward, not by the observer."
            ),
            numbers={
                "control_energy_eeso": dict(zip(labels, e_ee, strict=True)),
                "control_energy_eso": dict(zip(labels, e_es, strict=True)),
                "steady_energy_eeso_at_start": ss_ee,
                "steady_energy_eso_at_start": ss_es,
            },
        )
    )
    return claims


# --- output files ----------------------------------------------------------------------------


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
            "disturbance_estimates",
            "Observer estimates z3 against the true signal: the EESO's negative disturbance D - r'' and the ESO's total disturbance D.",
            None,
        ),
    ]
    return out


def write_figures(
    rep: Reproduction,
    folder: Path,
    fmt: str = "png",
    *,
    progress: Callable[[str], None] = lambda label: None,
) -> dict[str, Path]:
    """Write every figure of :func:`figure_list` as ``folder/NAME.fmt``; return name -> path."""
    from eeso.plotting import paper as pp

    if fmt not in FORMATS:
        raise ValueError(f"format: one of {list(FORMATS)}; got {fmt!r}")
    robot = rep.robot
    offset = geometric_heading_offset(rep.scenario)
    labels = [pose_label(*ic) for ic in PAPER_INITIAL_CONDITIONS]
    at_start = {c: rep.result(c) for c in CONTROLLERS}

    def build(name: str) -> Any:
        if name.startswith("trajectory_"):
            return pp.plot_trajectory(rep.result(name.split("_", 1)[1]), robot)
        if name.startswith("tracking_"):
            return pp.plot_tracking(rep.result(name.split("_", 1)[1]), phi_offset=offset)
        if name.startswith("errors_"):
            return pp.plot_errors(rep.result(name.split("_", 1)[1]), phi_offset=offset)
        if name.startswith("initial_conditions_"):
            c = name.rsplit("_", 1)[1]
            runs = [rep.result(c, i) for i in range(len(PAPER_INITIAL_CONDITIONS))]
            return pp.plot_initial_conditions(runs, labels, robot)
        if name == "error_comparison":
            return pp.plot_error_comparison({**at_start, "ideal": rep.ideal})
        if name == "torques":
            return pp.plot_torques(at_start)
        if name == "disturbance_estimates":
            return pp.plot_disturbance_estimates(at_start["eeso"], at_start["eso"])
        raise ValueError(f"unknown figure {name!r}")

    paths: dict[str, Path] = {}
    for fig_spec in figure_list():
        fig = build(fig_spec.name)
        path = folder / f"{fig_spec.name}.{fmt}"
        write_atomic(path, _figure_writer(fig, fmt))
        paths[fig_spec.name] = path
        progress(f"figure {fig_spec.name}")
    return paths


def _fmt(v: Any) -> str:
    """Table cell: 3 significant digits (no exponent from 1000 up); ``None`` -> "n/a".

    ``None`` is an undefined metric, e.g. a settling time when the error never settles.
    """
    if v is None:
        return "n/a"
    if isinstance(v, bool):
        return "yes" if v else "no"
    v = float(v)
    return f"{v:.0f}" if 1e3 <= abs(v) < 1e6 else f"{v:.3g}"


def _angle(phi: float) -> str:
    """``pi/2``-style text for the angles of the paper's initial conditions."""
    for k, text in ((0.5, "π/2"), (-0.5, "-π/2"), (1.0, "π"), (0.0, "0")):
        if abs(phi - k * math.pi) < 1e-12:
            return text
    return f"{phi:.3g}"


def pose_label(label: str, x: float, y: float, phi: float) -> str:
    """``"q2 (0, -2, π/2)"``."""
    return f"{label} ({x:g}, {y:g}, {_angle(phi)})"


def _md_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def comparison_table(rep: Reproduction) -> str:
    """Markdown table of every controller (and ``ideal``) from the paper's start."""
    header = ["controller", *(METRIC_HEADERS[m] for m in TABLE_METRICS)]
    rows = [
        [f"`{c}`", *(_fmt(rep.result(c).metrics[m]) for m in TABLE_METRICS)]
        for c in (*CONTROLLERS, "ideal")
    ]
    return _md_table(header, rows)


def metrics_table_md(rep: Reproduction) -> str:
    """Markdown table: 5 initial conditions x 3 controllers, the :data:`TABLE_METRICS`."""
    header = ["start", "controller", *(METRIC_HEADERS[m] for m in TABLE_METRICS)]
    rows = []
    for i, (lab, x, y, phi) in enumerate(PAPER_INITIAL_CONDITIONS):
        for c in CONTROLLERS:
            m = rep.result(c, i).metrics
            rows.append(
                [pose_label(lab, x, y, phi), f"`{c}`", *(_fmt(m[k]) for k in TABLE_METRICS)]
            )
    return _md_table(header, rows)


def report_markdown(rep: Reproduction, claims: Sequence[Claim], figures: Mapping[str, str]) -> str:
    """The reproduction report (Markdown); ``figures`` maps figure name -> relative path."""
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
        f"Paper scenario (SPEC §5): reference r = ({_fmt(getattr(ref, 'radius', None))} cos t, "
        f"{_fmt(getattr(ref, 'radius', None))} sin t); disturbances d_v = 1.5 sin t, d_w = -1.5 sin t; "
        f"observer bandwidth w_o = {obs_bw:g} (the paper's eps = diag(-90, -2700, -27000)); "
        f"controller gains k_p = {sc.controller.kp:g}, k_d = {sc.controller.kd:g}; "
        f"{sc.simulation.duration:g} s at dt = {sc.simulation.dt:g} s (controller and RK4 step); "
        f"steady-state metrics from t = {sc.simulation.steady_state_from:g} s. Start of Figs. 2-4 "
        "and 6-8: (3, 1, 0); Fig. 5 adds four more starts.\n"
    )
    add(
        _md_table(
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
    add("The paper gives none of these values (SPEC §1).\n")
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
    for c in claims:
        add(f'- **"{c.paper}"**: **{c.verdict}**. {c.detail}')
    add("")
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
    rep: Reproduction, claims: Sequence[Claim], figures: Mapping[str, str]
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
        "figures": dict(figures),
    }


def _json_default(v: Any) -> Any:
    if isinstance(v, np.generic):
        return v.item()
    raise TypeError(f"not JSON serialisable: {type(v)}")


def _finite(obj: Any) -> Any:
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_finite(v) for v in obj]
    return obj


def _figure_writer(fig: Any, fmt: str) -> Callable[[Path], None]:
    def write(path: Path) -> None:
        fig.savefig(path, format=fmt)

    return write


def _text_writer(text: str) -> Callable[[Path], None]:
    def write(path: Path) -> None:
        path.write_text(text, encoding="utf-8")

    return write


@dataclass(frozen=True)
class Written:
    """What :func:`reproduce` wrote."""

    report: Path
    metrics: Path
    figures: Mapping[str, Path]
    animation: Path | None
    animation_frames: int
    claims: tuple[Claim, ...]


def step_count(animation: bool = True) -> int:
    """Number of progress steps :func:`reproduce` reports."""
    return len(CONTROLLERS) + 1 + len(figure_list()) + int(animation) + 1


def reproduce(
    out: str | Path,
    *,
    fmt: str = "png",
    quick: bool = False,
    animation: bool = True,
    report_name: str = "report.md",
    backend: str = "auto",
    progress: Progress = _no_progress,
) -> Written:
    """Run the reproduction and write every file under ``out``.

    Writes ``out/figures/*.{fmt}``, ``out/REPORT_NAME`` (default ``report.md``),
    ``out/metrics.json`` and, with ``animation``, ``out/figures/animation_eeso.gif``
    (the EESO from (3, 1, 0)). Each file is written atomically.

    Parameters
    ----------
    out : output folder (created).
    fmt : figure format, ``"png"``, ``"svg"`` or ``"pdf"``.
    quick : shortened runs (:data:`QUICK_DURATION` s) and a short animation, for smoke tests.
    animation : also write the GIF.
    report_name : file name of the Markdown report (``"reproduction.md"`` for the docs).
    backend : simulation engine.
    progress : ``progress(done, total, label)`` after each step (``done`` goes up in
        fractions of a step while the animation's frames are drawn).
    """
    from eeso.plotting.animation import animate

    if fmt not in FORMATS:
        raise ValueError(f"format: one of {list(FORMATS)}; got {fmt!r}")
    if not report_name.endswith(".md") or "/" in report_name or report_name.startswith("."):
        raise ValueError(f"report_name: a plain file name ending in .md; got {report_name!r}")
    out = Path(out)
    total = step_count(animation)
    rep = run_paper(quick=quick, backend=backend, progress=progress, total=total)
    done = len(CONTROLLERS) + 1

    def tick(label: str) -> None:
        nonlocal done
        done += 1
        progress(done, total, label)

    fig_paths = write_figures(rep, out / "figures", fmt, progress=tick)
    rel = {name: p.relative_to(out).as_posix() for name, p in fig_paths.items()}
    gif: Path | None = None
    frames = 0
    if animation:
        gif = out / "figures" / "animation_eeso.gif"
        fps, secs = (10, 2.0) if quick else (20, 6.0)
        start = done

        def frame(k: int, n: int) -> None:  # the GIF is the longest step: report its frames
            progress(start + k / n, total, f"animation frame {k}/{n}")

        frames = animate(rep.result("eeso"), gif, rep.robot, fps=fps, seconds=secs, progress=frame)
        rel["animation"] = gif.relative_to(out).as_posix()
        tick("animation")
    claims = tuple(check_claims(rep))
    text = report_markdown(rep, claims, rel)
    doc = _finite(metrics_document(rep, claims, rel))
    report = out / report_name
    metrics = out / "metrics.json"
    write_atomic(report, _text_writer(text + "\n"))
    body = json.dumps(doc, indent=2, default=_json_default, allow_nan=False) + "\n"
    write_atomic(metrics, _text_writer(body))
    tick("report and metrics")
    return Written(report, metrics, fig_paths, gif, frames, claims)


__all__ = [
    "CONTROLLERS",
    "FORMATS",
    "PAPER_INITIAL_CONDITIONS",
    "PAPER_START",
    "QUICK_DURATION",
    "TABLE_METRICS",
    "Claim",
    "Figure",
    "Reproduction",
    "Written",
    "check_claims",
    "comparison_table",
    "eso_error_floor",
    "figure_list",
    "geometric_heading_offset",
    "metrics_document",
    "metrics_table_md",
    "overshoot",
    "paper_scenario",
    "phi_overshoot",
    "phi_settling_time",
    "pose_label",
    "report_markdown",
    "reproduce",
    "run_paper",
    "step_count",
    "window_energy",
]
