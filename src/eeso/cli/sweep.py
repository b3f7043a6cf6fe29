"""``eeso sweep``: grids and Monte Carlo on Dask, resumable, one Parquet row per run."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import click

from eeso.cli.common import backend_option, fail, write_atomic
from eeso.scenario import ScenarioError

EXIT_FAILED, EXIT_INTERRUPTED = 1, 130
TABLE_METRICS = ("rms_error", "max_error", "settling_time", "max_torque", "control_energy")


@click.command()
@click.argument("sweep_file", metavar="SWEEP.toml", type=click.Path(dir_okay=False))
@click.option(
    "--out",
    required=True,
    type=click.Path(file_okay=False),
    help="Output folder (results/, manifest.json, summary.csv, figures/); an existing "
    "one of the same sweep is resumed.",
)
@click.option(
    "--scheduler",
    metavar="ADDRESS",
    default=None,
    callback=lambda ctx, param, value: _scheduler(value),
    help="Run on the Dask scheduler at ADDRESS (tcp://host:port); default: an embedded "
    "LocalCluster (its scratch space in a private temp folder, removed at exit).",
)
@click.option(
    "--workers",
    type=click.IntRange(min=1),
    default=None,
    help="Workers of the embedded cluster (one process, one thread each). [default: CPU count]",
)
@click.option(
    "--chunk-size",
    type=click.IntRange(min=1),
    default=None,
    help="Runs per engine call (one Dask task). [default: ~4 chunks per worker, <= 512]",
)
@backend_option()
@click.option("--no-progress", is_flag=True, help="No progress bar.")
@click.option("--no-figures", is_flag=True, help="Skip the figures.")
def sweep(
    sweep_file: str,
    out: str,
    scheduler: str | None,
    workers: int | None,
    chunk_size: int | None,
    backend: str,
    no_progress: bool,
    no_figures: bool,
) -> None:
    """Run the sweep SWEEP.toml (grids, seeded random draws, controllers) on Dask.

    Writes one Parquet row per run under OUT/results/ (run_id, the varied keys, controller,
    seed, sample and every metric), chunk by chunk, each chunk atomically; then prints a
    table of metric statistics per controller (also OUT/summary.csv) and draws
    OUT/figures/steady_error_distribution.png and, for a two-key grid,
    OUT/figures/heatmap_rms_error.png. Rerun the same command to resume after a crash:
    finished chunks are kept, the rest is run. A changed sweep file is refused.

    Exit status 0 on success (diverged runs are results), 2 on a bad sweep file or option,
    or a resume with another --backend (nothing written), 1 when a chunk failed on the
    cluster or the output could not be written (disk full), 130 when interrupted. On
    resume each chunk file is checked against its sha256; one that fails (changed,
    copied in, duplicate) is set aside, not deleted, and its runs are computed again.
    """
    from eeso.sweep import SweepError, SweepStore, load_sweep, run_sweep

    if scheduler is not None and workers is not None:
        fail("--workers sizes the embedded cluster; it cannot be combined with --scheduler")
    try:
        sw = load_sweep(sweep_file)
        SweepStore(out).check(sw, backend)
    except ScenarioError as err:
        fail(str(err))

    bar = _ProgressBar(enabled=not no_progress)
    try:
        with bar:
            report = run_sweep(
                sw,
                out,
                scheduler=scheduler,
                workers=workers,
                chunk_size=chunk_size,
                backend=backend,
                progress=bar.update,
            )
    except ScenarioError as err:
        fail(str(err))
    except SweepError as err:
        click.echo(f"error: {err}\nfinished chunks are kept; rerun to resume", err=True)
        sys.exit(EXIT_FAILED)
    except KeyboardInterrupt:
        click.echo(
            "interrupted: finished chunks are kept; rerun the same command to resume", err=True
        )
        sys.exit(EXIT_INTERRUPTED)
    for message in report.set_aside:
        click.echo(f"warning: {message}", err=True)
    click.echo(
        f"{report.n_runs} runs: {report.done_before} kept from earlier sessions, "
        f"{report.computed} computed in {report.chunks} chunks in {report.seconds:.1f} s",
        err=True,
    )
    try:
        _finish(sw, Path(out), figures=not no_figures)
    except OSError as err:
        click.echo(
            f"error: cannot write the summary ({err.filename or out}): {err.strerror or err}; "
            "the results are complete: free space and rerun to write it",
            err=True,
        )
        sys.exit(EXIT_FAILED)


def _scheduler(value: str | None) -> str | None:
    """``--scheduler`` checked before any work: a typo fails at once, exit 2."""
    from eeso.sweep.runner import check_scheduler_address

    if value is None:
        return None
    try:
        return check_scheduler_address(value)
    except ValueError as err:
        raise click.BadParameter(str(err).removeprefix("scheduler: ")) from None


class _ProgressBar:
    """A rich progress bar on stderr: runs done / total, rate (runs/s), elapsed, time left."""

    def __init__(self, enabled: bool) -> None:
        self.enabled = enabled
        self.progress: Any = None
        self.task: Any = None

    def __enter__(self) -> _ProgressBar:
        if self.enabled:
            from rich.console import Console
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )

            self.progress = Progress(
                TextColumn("sweep"),
                BarColumn(),
                MofNCompleteColumn(),
                TextColumn("runs"),
                TextColumn("{task.fields[rate]}"),
                TimeElapsedColumn(),
                TextColumn("left"),
                TimeRemainingColumn(),
                console=Console(stderr=True),
            )
            self.progress.start()
        return self

    def update(self, done: int, total: int) -> None:
        if self.progress is None:
            return
        if self.task is None:
            self.task = self.progress.add_task("sweep", total=total, completed=done, rate="")
            return
        self.progress.update(self.task, completed=done)
        speed = self.progress.tasks[0].speed
        self.progress.update(self.task, rate=f"{speed:.1f} runs/s" if speed else "")

    def __exit__(self, *exc: object) -> None:
        if self.progress is not None:
            self.progress.stop()


def _finish(sw: Any, out: Path, figures: bool) -> None:
    """Summary table (stdout and OUT/summary.csv) and figures of the finished sweep."""
    from rich.console import Console
    from rich.table import Table

    from eeso.sweep import load_results, summarize

    df = load_results(out)
    summary = summarize(df)
    write_atomic(out / "summary.csv", lambda p: summary.to_csv(p, index=False))
    table = Table(title=f"{len(df)} runs: statistics over the runs that did not diverge")
    for col in ("controller", "metric", "runs", "diverged", "mean", "median", "p95", "max"):
        table.add_column(col, justify="left" if col in ("controller", "metric") else "right")
    for row in summary[summary["metric"].isin(TABLE_METRICS)].itertuples(index=False):
        table.add_row(
            str(row.controller),
            str(row.metric),
            str(row.runs),
            str(row.diverged),
            *(f"{getattr(row, s):.3g}" for s in ("mean", "median", "p95", "max")),
        )
    Console(width=120).print(table)
    if not figures or df.empty:
        return
    from eeso.plotting.sweeps import grid_heatmap, steady_error_distribution

    made = []
    fig = steady_error_distribution(df)
    path = out / "figures" / "steady_error_distribution.png"
    write_atomic(path, lambda p: fig.savefig(p, format="png"))
    made.append(path)
    numeric = [k for k, vals in sw.grid if all(isinstance(v, (int, float)) for v in vals)]
    if len(sw.grid) == 2 and len(numeric) == 2:
        y_key, x_key = numeric
        fig = grid_heatmap(df, x_key, y_key, controllers=list(sw.controllers))
        path = out / "figures" / "heatmap_rms_error.png"
        write_atomic(path, lambda p: fig.savefig(p, format="png"))
        made.append(path)
    click.echo("figures: " + ", ".join(str(p) for p in made), err=True)


__all__ = ["sweep"]
