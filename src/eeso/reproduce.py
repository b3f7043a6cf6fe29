"""Reproduction of the paper's §4 simulation: runs, metrics table, claims check, report.

:func:`run_paper` simulates the paper scenario (SPEC §5) for ``eeso``, ``eso`` and
``eso-ff`` from the five initial conditions of Fig. 5 (one batched call per controller)
and ``ideal`` from the paper's start ``(3, 1, 0)``; :func:`match_paper` tunes the ESOs
to the EESO's steady error (matched performance). :func:`check_claims`
(:mod:`eeso.reproduce_claims`) judges the paper's four claims with numbers;
:func:`reproduce` writes the figures, ``report.md`` (or another name,
:mod:`eeso.reproduce_report`) and ``metrics.json``, and an animation.

Examples
--------
>>> from eeso.reproduce import run_paper, check_claims   # doctest: +SKIP
>>> rep = run_paper()                                    # doctest: +SKIP
>>> [c.verdict for c in check_claims(rep, match_paper())]  # doctest: +SKIP
['holds', 'partly holds', 'holds', 'holds']
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

from eeso._io import json_ready, write_text
from eeso.model import RobotParams
from eeso.reproduce_claims import (
    OVERSHOOT_BAND,
    PAPER_INITIAL_CONDITIONS,
    PAPER_START,
    PHI_BAND,
    Claim,
    check_claims,
    eso_error_floor,
    geometric_heading_offset,
    overshoot,
    phi_overshoot,
    phi_settling_time,
    window_energy,
)
from eeso.reproduce_render import (
    FIGURE_COST,
    FORMATS,
    FRAMES_PER_COST,
    Job,
    Report,
    default_workers,
    figure_jobs,
    render,
)
from eeso.reproduce_report import (
    CONTROLLERS,
    METRIC_HEADERS,
    TABLE_METRICS,
    Figure,
    comparison_table,
    figure_list,
    matched_table_md,
    metrics_document,
    metrics_table_md,
    pose_label,
    report_markdown,
)
from eeso.scenario import Scenario, with_overrides
from eeso.sim import BatchResult, Result, simulate, simulate_batch

if TYPE_CHECKING:
    import pandas as pd

    from eeso.analysis.matching import MatchResult

QUICK_DURATION = 6.0

Progress = Callable[[float, float, str], None]


def _no_progress(done: float, total: float, label: str) -> None:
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
    total: float | None = None,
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
    n = total if total is not None else float(len(CONTROLLERS) + 1)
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


# --- output files ----------------------------------------------------------------------------


def match_paper(scenario: Scenario | None = None, *, backend: str = "auto") -> MatchResult:
    """Matched performance on the paper scenario from (3, 1, 0) (``eeso.analysis.matching``)."""
    from eeso.analysis.matching import match_performance

    return match_performance(
        scenario if scenario is not None else paper_scenario(), backend=backend
    )


def write_figures(
    rep: Reproduction,
    folder: Path,
    fmt: str = "png",
    *,
    progress: Callable[[str], None] = lambda label: None,
    matched: MatchResult | None = None,
    workers: int = 1,
) -> dict[str, Path]:
    """Write every figure of :func:`figure_list` as ``folder/NAME.fmt``; return name -> path.

    ``matched_performance`` is drawn only when ``matched`` is given; ``progress(label)``
    after each figure; ``workers=2`` draws them on two processes
    (:func:`eeso.reproduce_render.render`).
    """
    jobs = figure_jobs(rep, folder, fmt, matched=matched)

    def done(name: str, fraction: float) -> None:
        if fraction >= 1.0:
            progress(f"figure {name}")

    render(jobs, done, workers=workers)
    return {j.name: folder / f"{j.name}.{fmt}" for j in jobs}


@dataclass(frozen=True)
class Written:
    """What :func:`reproduce` wrote."""

    report: Path
    metrics: Path
    figures: Mapping[str, Path]
    animation: Path | None
    animation_frames: int
    claims: tuple[Claim, ...]


#: (frames per second, seconds) of the GIF: full and ``quick``
ANIMATION = (20, 6.0)
QUICK_ANIMATION = (10, 2.0)


def work_units(animation: bool = True, *, quick: bool = False) -> float:
    """The ``total`` :func:`reproduce` reports progress against, in figures' worth of work.

    A simulation, the matched-performance search and the report count 1 each, every
    figure its :data:`FIGURE_COST`, the animation one per :data:`FRAMES_PER_COST` frames.

    Examples
    --------
    >>> work_units(animation=False)
    20.0
    >>> work_units() - work_units(animation=False), work_units(quick=True) - 20.0
    (6.0, 1.0)
    """
    figures = sum(FIGURE_COST.get(f.name, 1.0) for f in figure_list())
    fps, secs = QUICK_ANIMATION if quick else ANIMATION
    gif = fps * secs / FRAMES_PER_COST if animation else 0.0
    return float(len(CONTROLLERS) + 1 + 1 + figures + gif + 1)


def reproduce(
    out: str | Path,
    *,
    fmt: str = "png",
    quick: bool = False,
    animation: bool = True,
    report_name: str = "report.md",
    backend: str = "auto",
    progress: Progress = _no_progress,
    workers: int | None = None,
) -> Written:
    """Run the reproduction and write every file under ``out``.

    Writes ``out/figures/*.{fmt}``, ``out/REPORT_NAME`` (default ``report.md``),
    ``out/metrics.json`` and, with ``animation``, ``out/figures/animation_eeso.gif``
    (the EESO from (3, 1, 0)). Each file is written atomically; the files do not
    depend on ``workers``.

    Parameters
    ----------
    out : output folder (created).
    fmt : figure format, ``"png"``, ``"svg"`` or ``"pdf"``.
    quick : shortened runs (:data:`QUICK_DURATION` s) and a short animation, for smoke tests.
    animation : also write the GIF.
    report_name : file name of the Markdown report (``"reproduction.md"`` for the docs).
    backend : simulation engine.
    progress : ``progress(done, total, label)`` as the work advances, in the units of
        :func:`work_units` (``done`` goes up frame by frame while the GIF is drawn).
    workers : processes drawing the figures and the GIF: 1, or 2 (this one and a forked
        one, :mod:`eeso.reproduce_render`); default 2 where ``fork`` and two CPUs exist.
    """
    from eeso.plotting.animation import animate, frame_indices

    if fmt not in FORMATS:
        raise ValueError(f"format: one of {list(FORMATS)}; got {fmt!r}")
    if not report_name.endswith(".md") or "/" in report_name or report_name.startswith("."):
        raise ValueError(f"report_name: a plain file name ending in .md; got {report_name!r}")
    if workers not in (None, 1, 2):
        raise ValueError(f"workers: 1, 2 or None (automatic); got {workers!r}")
    out = Path(out)
    total = work_units(animation, quick=quick)
    rep = run_paper(quick=quick, backend=backend, progress=progress, total=total)
    done = float(len(CONTROLLERS) + 1)
    matched = match_paper(rep.scenario, backend=backend)
    done += 1
    progress(done, total, "matched performance")
    for c in CONTROLLERS:  # split the batches once, before a drawing process is forked
        for i in range(len(PAPER_INITIAL_CONDITIONS)):
            rep.result(c, i)
    jobs = figure_jobs(rep, out / "figures", fmt, matched=matched)
    fig_paths = {j.name: out / "figures" / f"{j.name}.{fmt}" for j in jobs}
    rel = {name: p.relative_to(out).as_posix() for name, p in fig_paths.items()}
    gif: Path | None = None
    frames = 0
    if animation:
        gif = out / "figures" / "animation_eeso.gif"
        fps, secs = QUICK_ANIMATION if quick else ANIMATION
        run = rep.result("eeso")
        frames = int(frame_indices(run.t, fps, secs).size)

        def write_gif(report: Report) -> None:
            animate(run, gif, rep.robot, fps=fps, seconds=secs, progress=lambda k, n: report(k / n))

        jobs.append(Job("animation", fps * secs / FRAMES_PER_COST, write_gif))
        rel["animation"] = gif.relative_to(out).as_posix()
    cost = {j.name: j.cost for j in jobs}
    share = dict.fromkeys(cost, 0.0)

    def advance(name: str, fraction: float) -> None:
        before, share[name] = share[name], fraction
        if name != "animation":
            label = f"figure {name}"
        elif fraction < 1.0 or before < 1.0:  # the longest job: report its frames
            label = f"animation frame {round(fraction * frames)}/{frames}"
        else:
            label = "animation written"
        progress(done + sum(cost[n] * f for n, f in share.items()), total, label)

    render(jobs, advance, workers=default_workers() if workers is None else workers)
    claims = tuple(check_claims(rep, matched))
    text = report_markdown(rep, claims, rel, matched)
    doc = json_ready(metrics_document(rep, claims, rel, matched))
    report = out / report_name
    metrics = out / "metrics.json"
    write_text(report, text + "\n")
    body = json.dumps(doc, indent=2, allow_nan=False) + "\n"
    write_text(metrics, body)
    progress(total, total, "report and metrics")
    return Written(report, metrics, fig_paths, gif, frames, claims)


__all__ = [
    "CONTROLLERS",
    "FORMATS",
    "METRIC_HEADERS",
    "OVERSHOOT_BAND",
    "PHI_BAND",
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
    "match_paper",
    "matched_table_md",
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
    "work_units",
    "write_figures",
    "figure_jobs",
    "window_energy",
]
