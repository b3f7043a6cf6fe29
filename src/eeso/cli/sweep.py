"""``eeso sweep``: grids and Monte Carlo on Dask, resumable, one Parquet row per run."""

from __future__ import annotations

import json
import logging
import signal
import sys
import threading
from pathlib import Path
from typing import Any

import click
import pandas as pd

from eeso.cli.common import (
    EXIT_FAILED,
    as_option,
    backend_option,
    dask_options,
    fail,
    one_cluster,
    out_option,
    progress_option,
    require_extra,
    value_option,
    write_atomic,
    write_text,
)
from eeso.cli.progress import Progress
from eeso.cli.provenance import provenance, scenario_toml
from eeso.cli.signals import resumable
from eeso.metrics import CONVERGED, CONVERGENCE_TOLERANCE, DIVERGED, NOT_CONVERGED, outcomes
from eeso.scenario import Scenario, ScenarioError

TABLE_METRICS = ("rms_error", "max_error", "settling_time", "max_torque", "control_energy")


@click.command()
@click.argument("sweep_file", metavar="SWEEP.toml", type=click.Path(dir_okay=False))
@out_option(
    "Output folder (results/, manifest.json, summary.csv, figures/); an existing "
    "one of the same sweep is resumed.",
    required=True,
)
@dask_options(
    "Run on the Dask scheduler at ADDRESS (tcp://host:port); default: an embedded "
    "LocalCluster (its scratch space in a private temp folder, removed at exit).",
    "Workers of the embedded cluster (one thread each). [default: CPU count]",
)
@click.option(
    "--processes/--threads",
    default=None,
    help="Embedded workers as processes or as threads of this process. [default: threads "
    "with the compiled engine, which runs each chunk on every core itself and loads its "
    "code once; processes with the NumPy engine]",
)
@value_option(
    "--chunk-size",
    click.IntRange(min=1),
    None,
    "Runs per engine call (one Dask task). [default: ~4 chunks per worker, <= 4096]",
)
@backend_option()
@progress_option
@click.option("--no-figures", is_flag=True, help="Skip the figures.")
def sweep(
    sweep_file: str,
    out: str,
    scheduler: str | None,
    workers: int | None,
    processes: bool | None,
    chunk_size: int | None,
    backend: str,
    no_progress: bool,
    no_figures: bool,
) -> None:
    """Run the sweep SWEEP.toml (grids, seeded random draws, controllers) on Dask.

    Writes one Parquet row per run under OUT/results/ (run_id, the varied keys, controller,
    seed, sample and every metric), chunk by chunk, each chunk atomically; then prints the
    runs per controller in three classes (diverged / not converged / converged: steady max
    error above or within simulation.convergence_tolerance), a table of metric statistics
    over the converged runs only (also OUT/summary.csv), and draws OUT/figures/steady_error_distribution.png and, for a
    two-key grid, OUT/figures/heatmap_rms_error.png (first grid key across, second up,
    the classes coloured as in eeso map). OUT/scenario.toml is the resolved base scenario,
    OUT/provenance.json the eeso version, backend and command line. Rerun the same command
    to resume after a crash or an interrupt: finished chunks are kept, the rest is run. A
    changed sweep file is refused.

    Exit status 0 on success (diverged runs are results), 2 on a bad sweep file or option
    or a resume with another --backend (nothing written), 1 when a chunk failed on the
    cluster or the output could not be written (disk full), 130 / 143 when interrupted
    (SIGINT / SIGTERM; finished chunks kept). On resume each chunk file is checked
    against its sha256; one that fails (changed, copied in, duplicate) is set aside, not
    deleted, and its runs are computed again.
    """
    require_extra("eeso sweep", "sweep")
    from eeso.sweep import SweepStore, load_sweep, run_sweep
    from eeso.sweep.runner import embedded_processes

    one_cluster(scheduler, workers)
    try:
        sw = load_sweep(sweep_file)
        SweepStore(out).check(sw, backend)
    except ScenarioError as err:
        fail(as_option(str(err)))

    bar = Progress("eeso sweep", sw.n_runs, unit="runs", enabled=not no_progress)
    try:
        processes = embedded_processes(processes, backend)
        with resumable("eeso sweep", "chunks"):
            if scheduler is None and processes:
                quiet_local_workers()
            with bar:
                report = run_sweep(
                    sw,
                    out,
                    scheduler=scheduler,
                    workers=workers,
                    processes=processes,
                    chunk_size=chunk_size,
                    backend=backend,
                    progress=lambda done, total: bar.update(done, total),
                )
    except ValueError as err:  # ScenarioError included
        fail(as_option(str(err)))
    for message in report.set_aside:
        click.echo(f"warning: {message}", err=True)
    click.echo(
        f"{report.n_runs} runs: {report.done_before} kept from earlier sessions, "
        f"{report.computed} computed in {report.chunks} chunks in {report.seconds:.1f} s",
        err=True,
    )
    base = getattr(sw, "base", None)
    folder = Path(out)
    try:
        prov = provenance(backend, base if isinstance(base, Scenario) else None)
        write_text(folder / "provenance.json", json.dumps(prov, indent=2) + "\n")
        if isinstance(base, Scenario):
            write_text(folder / "scenario.toml", scenario_toml(base, prov["command"]))
        tol = base.simulation.convergence_tolerance if isinstance(base, Scenario) else None
        _finish(sw, folder, figures=not no_figures, tolerance=tol)
    except OSError as err:
        click.echo(
            f"error: cannot write the summary ({err.filename or out}): {err.strerror or err}; "
            "the results are complete: free space and rerun to write it",
            err=True,
        )
        sys.exit(EXIT_FAILED)


def quiet_local_workers() -> None:
    """Start the embedded cluster's workers so that Ctrl-C reaches only this process.

    Ctrl-C sends SIGINT to every process of the terminal's group, and each Dask worker
    would print its own ``KeyboardInterrupt`` traceback. Workers are forked from a fork
    server started here with SIGINT ignored (an ignored signal stays ignored in the
    processes it forks, and Python keeps it so); this process handles SIGINT as before
    and stops the sweep with one line. Needs Dask to pick its multiprocessing method
    after this call (it reads it when ``distributed`` is first imported).
    """
    import multiprocessing.forkserver

    import dask

    if threading.current_thread() is not threading.main_thread() or "distributed" in sys.modules:
        return
    dask.config.set({"distributed.worker.multiprocessing-method": "forkserver"})
    # an interrupted cluster's scratch folder may be gone before Dask removes it: not news
    logging.getLogger("distributed.diskutils").setLevel(logging.CRITICAL)
    handler = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        multiprocessing.forkserver.ensure_running()
    finally:
        signal.signal(signal.SIGINT, handler)


def _finish(sw: Any, out: Path, figures: bool, tolerance: float | None) -> None:
    """Class counts, summary table (stdout and OUT/summary.csv) and figures of the sweep.

    The classes are the runs' own ``converged`` / ``diverged`` metrics
    (:func:`eeso.metrics.outcomes`); ``tolerance`` (the base scenario's
    ``simulation.convergence_tolerance``) only labels them.
    """
    from rich.console import Console
    from rich.table import Table

    from eeso.sweep import load_results, summarize

    df = load_results(out)
    codes = outcomes(df)
    counts = (
        pd.DataFrame({"controller": df["controller"].to_numpy(), "code": codes})
        .groupby("controller", sort=False)["code"]
        .agg(
            diverged=lambda c: int((c == DIVERGED).sum()),
            not_converged=lambda c: int((c == NOT_CONVERGED).sum()),
            converged=lambda c: int((c == CONVERGED).sum()),
        )
        .reset_index()
    )
    summary = summarize(df)
    if "converged" not in summary.columns:
        summary = summary.merge(
            counts[["controller", "not_converged", "converged"]], on="controller", how="left"
        )
    write_text(out / "summary.csv", summary.to_csv(index=False))
    if "simulation.convergence_tolerance" in df.columns:  # varied by the sweep
        limit, tolerance = "each run's simulation.convergence_tolerance", None
    else:
        tolerance = CONVERGENCE_TOLERANCE if tolerance is None else tolerance
        limit = f"{tolerance:g} m"
    for row in counts.itertuples(index=False):
        click.echo(
            f"{row.controller}: {row.converged} converged, {row.not_converged} not converged "
            f"(steady max error > {limit}, or growing), {row.diverged} diverged"
        )
    table = Table(
        title=f"{len(df)} runs: statistics over the converged runs only "
        "(the not converged and diverged ones are counted, not averaged)"
    )
    columns = ("controller", "metric", "runs", "converged", "mean", "median", "p95", "max")
    for col in columns:
        table.add_column(col, justify="left" if col in ("controller", "metric") else "right")
    for row in summary[summary["metric"].isin(TABLE_METRICS)].itertuples(index=False):
        table.add_row(
            str(row.controller),
            str(row.metric),
            str(row.runs),
            str(row.converged),
            *(f"{getattr(row, s):.3g}" for s in ("mean", "median", "p95", "max")),
        )
    Console(width=120).print(table)
    if not figures or df.empty:
        return
    from eeso.plotting.sweeps import grid_heatmap, steady_error_distribution

    made = []
    fig = steady_error_distribution(df, tolerance=tolerance)
    path = out / "figures" / "steady_error_distribution.png"
    write_atomic(path, lambda p: fig.savefig(p, format="png"))
    made.append(path)
    numeric = [k for k, vals in sw.grid if all(isinstance(v, (int, float)) for v in vals)]
    if len(sw.grid) == 2 and len(numeric) == 2:
        x_key, y_key = numeric  # as eeso map: the first key across, the second up
        fig = grid_heatmap(df, x_key, y_key, controllers=list(sw.controllers), tolerance=tolerance)
        path = out / "figures" / "heatmap_rms_error.png"
        write_atomic(path, lambda p: fig.savefig(p, format="png"))
        made.append(path)
    click.echo("figures: " + ", ".join(str(p) for p in made), err=True)


__all__ = ["sweep"]
