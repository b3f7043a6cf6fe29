"""Writing a reproduction: the figures, the animation, ``report.md`` and ``metrics.json``.

:func:`reproduce` runs :func:`~eeso.reproduce.runs.run_paper`,
:func:`~eeso.reproduce.runs.match_paper` and
:func:`~eeso.reproduce.conditions.run_conditions`, judges the claims
(:mod:`eeso.reproduce.claims`) and writes every file (:mod:`eeso.reproduce.report`,
:mod:`eeso.reproduce.render`).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from eeso._io import json_ready, write_text
from eeso.reproduce.claims import Claim, check_claims
from eeso.reproduce.conditions import run_conditions
from eeso.reproduce.render import (
    FIGURE_COST,
    FORMATS,
    FRAMES_PER_COST,
    Job,
    Report,
    default_workers,
    figure_jobs,
    render,
)
from eeso.reproduce.report import figure_list, metrics_document, report_markdown
from eeso.reproduce.runs import (
    CONTROLLERS,
    PAPER_INITIAL_CONDITIONS,
    Progress,
    Reproduction,
    _no_progress,
    match_paper,
    run_paper,
)

if TYPE_CHECKING:
    from eeso.analysis.matching import MatchResult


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
    (:func:`eeso.reproduce.render.render`).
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
        one, :mod:`eeso.reproduce.render`); default 2 where ``fork`` and two CPUs exist.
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
    conditions = run_conditions(rep.scenario, matched, backend)
    done += 1
    progress(done, total, "matched performance and conditions")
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
    claims = tuple(check_claims(rep, matched, conditions))
    text = report_markdown(rep, claims, rel, matched, conditions)
    doc = json_ready(metrics_document(rep, claims, rel, matched, conditions))
    report = out / report_name
    metrics = out / "metrics.json"
    write_text(report, text + "\n")
    body = json.dumps(doc, indent=2, allow_nan=False) + "\n"
    write_text(metrics, body)
    progress(total, total, "report and metrics")
    return Written(report, metrics, fig_paths, gif, frames, claims)


__all__ = ["ANIMATION", "QUICK_ANIMATION", "Written", "reproduce", "work_units", "write_figures"]
