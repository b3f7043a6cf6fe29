"""Writing the reproduction's figures and animation, on one core or two.

Drawing is matplotlib's Python (layout, ticks, text) and holds the GIL, so the only way to
use a second core is a second process. :func:`render` runs a list of :class:`Job` s in
this process or, with ``workers=2`` where ``fork`` exists, splits them by their estimated
cost between this process and one forked child that inherits the simulated runs (nothing
is pickled). Each job writes its own file atomically; what is written does not depend on
the split. The child reports each finished job and each animation frame through a pipe,
so progress keeps moving while it works.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from multiprocessing.connection import Connection
from pathlib import Path
from typing import TYPE_CHECKING, Any

from eeso._io import write_atomic
from eeso.reproduce.measures import geometric_heading_offset
from eeso.reproduce.report import figure_list, pose_label
from eeso.reproduce.runs import CONTROLLERS, PAPER_INITIAL_CONDITIONS, Reproduction

if TYPE_CHECKING:
    from eeso.analysis.matching import MatchResult

FORMATS = ("png", "svg", "pdf")

#: ``report(fraction_of_the_job_done)`` while a job runs (the animation reports frames)
Report = Callable[[float], None]
#: ``progress(name, fraction)`` as jobs advance: fraction 1.0 when ``name`` is finished
JobProgress = Callable[[str, float], None]


@dataclass(frozen=True)
class Job:
    """One file to write: ``run(report)`` writes it; ``cost`` is its estimated seconds."""

    name: str
    cost: float
    run: Callable[[Report], None]


def default_workers() -> int:
    """2 where ``fork`` exists and this process may use at least two CPUs, else 1."""
    if "fork" not in multiprocessing.get_all_start_methods() or sys.platform == "darwin":
        return 1  # macOS: fork is unsafe after its system frameworks are loaded
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return 2 if (cpus or 1) >= 2 else 1


def split(jobs: Sequence[Job]) -> tuple[list[Job], list[Job]]:
    """``(here, there)``: the costliest job and as many others as balance the two sides.

    Longest first, each job goes to the side with less work so far; the order within a
    side is the order of ``jobs``.

    Examples
    --------
    >>> jobs = [Job(n, c, lambda r: None) for n, c in (("a", 1), ("b", 1), ("gif", 3), ("c", 1))]
    >>> here, there = split(jobs)
    >>> [j.name for j in here], [j.name for j in there]
    (['a', 'b', 'c'], ['gif'])
    """
    load = [0.0, 0.0]
    side: dict[str, int] = {}
    for job in sorted(jobs, key=lambda j: -j.cost):
        k = 0 if load[0] < load[1] else 1
        side[job.name] = k
        load[k] += job.cost
    return [j for j in jobs if side[j.name] == 0], [j for j in jobs if side[j.name] == 1]


def render(jobs: Sequence[Job], progress: JobProgress, *, workers: int = 1) -> None:
    """Run every job; with ``workers=2`` share them with one forked process.

    Parameters
    ----------
    jobs : sequence of Job
        Distinct names; each job writes its own file.
    progress : callable
        ``progress(name, fraction)``, always called in this process: with fractions
        below 1 while a job reports, and 1.0 once it is finished.
    workers : int
        1 (this process only) or 2.

    Raises
    ------
    ValueError
        ``workers`` not 1 or 2.
    OSError
        A job could not write its file in the forked process (raised again here).
    RuntimeError
        A job failed otherwise in the forked process (its traceback is in the message).
    """
    if workers not in (1, 2):
        raise ValueError(f"workers: 1 or 2; got {workers!r}")
    if workers == 1 or len(jobs) < 2:
        for job in jobs:
            _run(job, progress)
        return
    here, there = split(jobs)
    recv, send = multiprocessing.get_context("fork").Pipe(duplex=False)
    child = multiprocessing.get_context("fork").Process(
        target=_child, args=(there, send), name="eeso-render", daemon=True
    )
    for stream in (sys.stdout, sys.stderr):  # else the child would write their buffers again
        stream.flush()
    child.start()
    send.close()
    inbox = _Inbox(recv, progress)
    try:
        for job in here:
            _run(job, progress)
            inbox.read(block=False)
        while not inbox.done:
            inbox.read(block=True)
        child.join()
        if inbox.os_error is not None:
            raise inbox.os_error
        if inbox.error is not None or child.exitcode != 0:
            raise RuntimeError(
                f"writing {[j.name for j in there]} in a worker process failed"
                f" (exit code {child.exitcode}):\n{inbox.error or 'no message'}"
            )
    finally:
        if child.is_alive():  # interrupted or failed here: stop the worker before cleanup
            child.terminate()
            child.join()
        recv.close()


def _run(job: Job, progress: JobProgress) -> None:
    job.run(lambda fraction: progress(job.name, fraction))
    progress(job.name, 1.0)


class _Inbox:
    """The parent's end of the pipe: forwards the child's progress, notes its end or error."""

    def __init__(self, conn: Connection, progress: JobProgress) -> None:
        self.conn, self.progress = conn, progress
        self.done = False
        self.error: str | None = None
        self.os_error: OSError | None = None

    def read(self, *, block: bool) -> None:
        while not self.done and (block or self.conn.poll()):
            block = False
            try:
                msg: tuple[Any, ...] = self.conn.recv()
            except EOFError:
                msg = ("error", "the worker process ended without a word")
            if msg[0] == "progress":
                self.progress(msg[1], msg[2])
            else:
                self.done = True
                if msg[0] == "error":
                    self.error, self.os_error = str(msg[1]), msg[2] if len(msg) > 2 else None


def _child(jobs: Sequence[Job], conn: Connection) -> None:
    # the parent handles Ctrl-C and stops this process with SIGTERM
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    try:
        for job in jobs:
            _run(job, lambda name, fraction: conn.send(("progress", name, fraction)))
        conn.send(("end",))
    except BaseException as err:
        text = traceback.format_exc()
        try:  # an OSError (full disk) is raised again as itself in the parent
            conn.send(("error", text, err if isinstance(err, OSError) else None))
        except Exception:
            conn.send(("error", text, None))
        conn.close()
        os._exit(1)
    conn.close()


# --- the reproduction's jobs ----------------------------------------------------------------

#: estimated cost of each output, in figures (a figure takes 0.1-0.4 s on the paper runs)
FIGURE_COST = {"errors_eeso": 1.5, "errors_eso": 1.5, "disturbance_estimates": 2.0}
#: animation frames that cost about one figure (120 frames: about 1 s)
FRAMES_PER_COST = 20


def build_figure(rep: Reproduction, name: str, *, matched: MatchResult | None = None) -> Any:
    """The figure ``name`` of :func:`figure_list`, drawn from the runs of ``rep``.

    ``matched_performance`` needs ``matched``; an unknown name is a ``ValueError``.
    """
    from eeso.plotting import paper as pp

    robot = rep.robot
    offset = geometric_heading_offset(rep.scenario)
    at_start = {c: rep.result(c) for c in CONTROLLERS}
    if name.startswith("trajectory_"):
        return pp.plot_trajectory(rep.result(name.split("_", 1)[1]), robot)
    if name.startswith("tracking_"):
        return pp.plot_tracking(rep.result(name.split("_", 1)[1]), phi_offset=offset)
    if name.startswith("errors_"):
        return pp.plot_errors(rep.result(name.split("_", 1)[1]), phi_offset=offset)
    if name.startswith("initial_conditions_"):
        c = name.rsplit("_", 1)[1]
        runs = [rep.result(c, i) for i in range(len(PAPER_INITIAL_CONDITIONS))]
        return pp.plot_initial_conditions(
            runs, [pose_label(*ic) for ic in PAPER_INITIAL_CONDITIONS], robot
        )
    if name == "error_comparison":
        return pp.plot_error_comparison({**at_start, "ideal": rep.ideal})
    if name == "torques":
        return pp.plot_torques(at_start)
    if name == "disturbance_estimates":
        return pp.plot_disturbance_estimates(at_start["eeso"], at_start["eso"])
    if name == "matched_performance" and matched is not None:
        from eeso.analysis.matching import plot_matched

        return plot_matched(matched)
    raise ValueError(f"figure: one of {[f.name for f in figure_list()]}; got {name!r}")


def figure_jobs(
    rep: Reproduction, folder: Path, fmt: str = "png", *, matched: MatchResult | None = None
) -> list[Job]:
    """One :class:`Job` per figure of :func:`figure_list`: :func:`build_figure`, then save.

    Each writes ``folder/NAME.fmt``; ``matched_performance`` only when ``matched`` is given.
    """
    if fmt not in FORMATS:
        raise ValueError(f"format: one of {list(FORMATS)}; got {fmt!r}")

    def job(name: str) -> Job:
        def run(report: Report) -> None:
            fig = build_figure(rep, name, matched=matched)
            write_atomic(folder / f"{name}.{fmt}", _figure_writer(fig, fmt))

        return Job(name, FIGURE_COST.get(name, 1.0), run)

    return [
        job(f.name) for f in figure_list() if f.name != "matched_performance" or matched is not None
    ]


def _figure_writer(fig: Any, fmt: str) -> Callable[[Path], None]:
    from eeso.plotting.paper import save_figure

    def write(path: Path) -> None:
        save_figure(fig, path, fmt)

    return write


__all__ = [
    "FIGURE_COST",
    "FORMATS",
    "FRAMES_PER_COST",
    "Job",
    "JobProgress",
    "Report",
    "build_figure",
    "default_workers",
    "figure_jobs",
    "render",
    "split",
]
