"""Matched performance: the gains with which ``eso`` and ``eso-ff`` reach the EESO's steady error.

The paper says that "to achieve the same control performance, the ESO needs more energy
than the EESO". Equal gains are not equal performance, so :func:`match_performance`
first fixes a target steady error (default: the EESO's with the scenario's gains), then
raises one knob of each comparison controller until it reaches the target:

``controller``
    the controller bandwidth ``w_c = sqrt(kp)`` at the scenario's damping
    (``kd = 2 zeta w_c``);
``observer``
    the observer bandwidth ``w_o`` (``beta = (3 w_o, 3 w_o^2, w_o^3)``), gains unchanged.

and compares control energy and peak torque at that equal performance. Each search is
two batched simulations (a log-spaced grid, then a finer grid inside the bracket).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from eeso._io import json_ready
from eeso.scenario import Scenario, with_overrides

if TYPE_CHECKING:
    from matplotlib.figure import Figure

KNOBS = ("controller", "observer")
#: default searches: (controller, knob)
DEFAULT_SEARCHES: tuple[tuple[str, str], ...] = (
    ("eso", "controller"),
    ("eso", "observer"),
    ("eso-ff", "controller"),
    ("eso-ff", "observer"),
)
METRICS = ("max_error", "rms_error")
GRID = 16
#: how far each knob is raised at most, as a factor of its value in the scenario
SPAN = {"controller": 40.0, "observer": 12.0}


@dataclass(frozen=True)
class Match:
    """One controller tuned to the target: the knob's value, the gains, the run's numbers.

    ``reached`` is False when no value up to the search's span reaches the target
    (then the other fields describe the best run found).
    """

    controller: str
    knob: str
    reached: bool
    value: float
    kp: float
    kd: float
    observer_bandwidth: float
    error: float
    control_energy: float
    max_torque: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: a non-finite number (the reference's knob value) becomes None."""
        return dict(json_ready(self.__dict__))


@dataclass(frozen=True)
class MatchResult:
    """The target, the EESO's run at the scenario's gains, and one :class:`Match` per search."""

    metric: str
    target: float
    reference: Match
    matches: tuple[Match, ...]

    def to_dict(self) -> dict[str, Any]:
        """The result as a JSON-ready dict (the matches' own dicts inside)."""
        return {
            "metric": self.metric,
            "target": self.target,
            "reference": self.reference.to_dict(),
            "matches": [m.to_dict() for m in self.matches],
        }

    def table(self) -> list[dict[str, Any]]:
        """Rows (reference first) with the energy and peak torque relative to the reference."""
        ref = self.reference
        return [
            {
                **m.to_dict(),
                "energy_ratio": m.control_energy / ref.control_energy,
                "torque_ratio": m.max_torque / ref.max_torque,
            }
            for m in (ref, *self.matches)
        ]


def _bandwidth(sc: Scenario) -> float:
    if sc.observer.beta1 is not None:
        raise ValueError(
            "match_performance needs observer.bandwidth (explicit beta gains have no single "
            "bandwidth to raise)"
        )
    return float(sc.observer.bandwidth or 30.0)


def _scalar_gains(sc: Scenario) -> tuple[float, float]:
    kp, kd = np.asarray(sc.controller.kp, dtype=float), np.asarray(sc.controller.kd, dtype=float)
    if kp.ndim or kd.ndim:
        raise ValueError("match_performance needs scalar controller.kp and controller.kd")
    return float(kp), float(kd)


def _vary(sc: Scenario, knob: str, values: np.ndarray) -> dict[str, list[float]]:
    kp, kd = _scalar_gains(sc)
    if knob == "controller":
        zeta = kd / (2.0 * math.sqrt(kp))
        return {
            "controller.kp": [float(w * w) for w in values],
            "controller.kd": [float(2.0 * zeta * w) for w in values],
        }
    return {"observer.bandwidth": [float(v) for v in values]}


def _row(controller: str, knob: str, sc: Scenario, vary: dict[str, list[float]], i: int,
         value: float, df: Any, metric: str, reached: bool) -> Match:  # fmt: skip
    kp, kd = _scalar_gains(sc)
    return Match(
        controller=controller,
        knob=knob,
        reached=reached,
        value=float(value),
        kp=float(vary["controller.kp"][i]) if "controller.kp" in vary else kp,
        kd=float(vary["controller.kd"][i]) if "controller.kd" in vary else kd,
        observer_bandwidth=float(vary["observer.bandwidth"][i])
        if "observer.bandwidth" in vary
        else _bandwidth(sc),
        error=float(df[metric].iloc[i]),
        control_energy=float(df["control_energy"].iloc[i]),
        max_torque=float(df["max_torque"].iloc[i]),
    )


def _search(sc: Scenario, controller: str, knob: str, target: float, metric: str,
            backend: str) -> Match:  # fmt: skip
    from eeso.sim import simulate_batch

    kp, _ = _scalar_gains(sc)
    start = math.sqrt(kp) if knob == "controller" else _bandwidth(sc)
    values = start * np.geomspace(1.0, SPAN[knob], GRID)
    for fine in (False, True):
        vary = _vary(sc, knob, values)
        df: Any = simulate_batch(sc, vary, controller=controller, backend=backend, keep="metrics")
        err = np.where(df["diverged"].to_numpy(bool), np.inf, df[metric].to_numpy(float))
        ok = np.nonzero(err <= target)[0]
        if ok.size == 0:
            best = int(np.argmin(err))
            return _row(controller, knob, sc, vary, best, values[best], df, metric, False)
        first = int(ok[0])
        if fine or first == 0:
            return _row(controller, knob, sc, vary, first, values[first], df, metric, True)
        values = np.geomspace(values[first - 1], values[first], GRID)[1:]
    raise AssertionError("the fine pass always returns")


def match_performance(
    sc: Scenario,
    *,
    target: float | None = None,
    metric: str = "max_error",
    searches: Sequence[tuple[str, str]] = DEFAULT_SEARCHES,
    backend: str = "auto",
) -> MatchResult:
    """Tune each ``(controller, knob)`` of ``searches`` to reach ``target``; compare energy.

    Parameters
    ----------
    sc : Scenario
        The scenario (its gains are the starting point of every search).
    target : float, optional
        Steady error to reach [m]; default the EESO's ``metric`` on ``sc``.
    metric : str
        ``"max_error"`` (steady max, the default) or ``"rms_error"``.
    searches : sequence of (controller, knob)
        Controllers ``"eso"``/``"eso-ff"`` (or ``"eeso"``), knobs ``"controller"``
        (bandwidth at fixed damping) or ``"observer"`` (bandwidth).
    backend : str
        Simulation engine.

    Returns
    -------
    MatchResult
        The smallest knob value (to within the fine grid, 0.3 % in bandwidth) at which
        each controller's steady error is at most the target, with its energy and peak
        torque beside the EESO's.

    Examples
    --------
    >>> import eeso
    >>> sc = eeso.load_scenario(overrides={"simulation.duration": 8.0})
    >>> res = match_performance(sc, searches=[("eso-ff", "observer")])  # doctest: +SKIP
    >>> res.matches[0].reached  # doctest: +SKIP
    True
    """
    from eeso.api import simulate

    if metric not in METRICS:
        raise ValueError(f"metric must be one of {list(METRICS)}; got {metric!r}")
    for c, knob in searches:
        if c not in ("eeso", "eso", "eso-ff"):
            raise ValueError(f"controller must be 'eeso', 'eso' or 'eso-ff'; got {c!r}")
        if knob not in KNOBS:
            raise ValueError(f"knob must be one of {list(KNOBS)}; got {knob!r}")
    kp, kd = _scalar_gains(sc)
    base = simulate(sc, controller="eeso", backend=backend).metrics
    if base["diverged"]:
        raise ValueError("the EESO diverges on this scenario: there is no performance to match")
    goal = float(base[metric]) if target is None else float(target)
    if not math.isfinite(goal) or goal <= 0.0:
        raise ValueError(f"target must be finite and > 0; got {target!r}")
    sc = with_overrides(sc, {})  # a validated copy
    reference = Match(
        "eeso", "scenario gains", True, float("nan"), kp, kd, _bandwidth(sc),
        float(base[metric]), float(base["control_energy"]), float(base["max_torque"]),
    )  # fmt: skip
    matches = tuple(_search(sc, c, k, goal, metric, backend) for c, k in searches)
    return MatchResult(metric, goal, reference, matches)


def match_table_text(result: MatchResult) -> str:
    """The matched-performance table as plain text (``eeso analyze --match``)."""
    lines = [
        f"matched performance: steady {result.metric} <= {result.target:.4g} m "
        "(default target: the EESO's with the scenario's gains)",
        f"{'controller':10s} {'tuned':32s} {'kp':>9s} {'kd':>7s} {'w_o':>7s} {'error [m]':>10s} "
        f"{'energy':>9s} {'x EESO':>7s} {'peak tau':>9s} {'x EESO':>7s}",
    ]
    for row in result.table():
        what = row["knob"] if row["controller"] == "eeso" else f"{row['knob']} bandwidth"
        if not row["reached"]:
            what += " (not reached)"
        lines.append(
            f"{row['controller']:10s} {what:32s} {row['kp']:9.4g} {row['kd']:7.4g} "
            f"{row['observer_bandwidth']:7.4g} {row['error']:10.4g} {row['control_energy']:9.4g} "
            f"{row['energy_ratio']:7.3g} {row['max_torque']:9.4g} {row['torque_ratio']:7.3g}"
        )
    return "\n".join(lines)


def plot_matched(result: MatchResult) -> Figure:
    """Control energy and peak torque relative to the EESO, as points, one pair per search.

    A ratio is a factor, so the axis is logarithmic and the EESO is the line at 1: a point
    below it is less than the EESO needs, above it more, at a distance that reads as the
    factor either way (bars would start from an arbitrary bottom of the log axis and make
    a ratio below 1 look like a small quantity). Searches that do not reach the target are
    drawn hollow and labelled so. Each point's factor is written on the side of the point
    away from the line at 1 (above a ratio of 1 or more, below a smaller one).
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    rows = result.table()[1:]
    labels = [
        f"{r['controller']}\n{r['knob']} bw" + ("" if r["reached"] else "\n(not reached)")
        for r in rows
    ]
    x = np.arange(len(rows))
    fig = Figure(figsize=(8.0, 4.2), layout="constrained")
    ax = fig.add_subplot()
    ax.axhline(1.0, color="black", linestyle="--", linewidth=1.0, label="EESO (paper's gains) = 1")
    for off, key, name, colour, marker in (
        (-0.12, "energy_ratio", "control energy", "tab:orange", "o"),
        (0.12, "torque_ratio", "peak torque", "tab:purple", "s"),
    ):
        for i, r in enumerate(rows):
            ax.plot(
                x[i] + off, r[key], marker, ms=8, mew=1.6, color=colour,
                mfc=colour if r["reached"] else "white", linestyle="none",
                label=name if i == 0 else "_nolegend_",
            )  # fmt: skip
            below = r[key] < 1.0  # the label goes on the side away from the line at 1
            ax.annotate(
                f"{r[key]:.2g}x", (x[i] + off, r[key]), textcoords="offset points",
                xytext=(0, -8 if below else 8), ha="center", va="top" if below else "bottom",
                fontsize=8,
            )  # fmt: skip
    ax.set_yscale("log")
    values = [r[k] for r in rows for k in ("energy_ratio", "torque_ratio")] + [1.0]
    ax.set_ylim(min(values) / 2.0, max(values) * 2.0)
    ax.set_xticks(x, labels, fontsize=8)
    ax.set_xlim(-0.6, len(rows) - 0.4)
    ax.set_ylabel("relative to the EESO (log)")
    ax.set_title(
        f"ESOs tuned to the EESO's steady {result.metric.replace('_', ' ')} "
        f"({1e3 * result.target:.3g} mm)",
        fontsize=10,
    )
    ax.legend(fontsize=8)
    return fig


__all__ = [
    "DEFAULT_SEARCHES",
    "KNOBS",
    "Match",
    "MatchResult",
    "match_performance",
    "match_table_text",
    "plot_matched",
]
