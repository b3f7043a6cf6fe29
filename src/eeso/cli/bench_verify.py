"""``eeso bench verify DIR``: rerun a benchmark folder and say whether it reproduces."""

from __future__ import annotations

import sys
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import click

from eeso.cli.common import backend_option, fail, progress_option, require_extra, value_option
from eeso.cli.progress import Progress

EXIT_CHANGED = 4  # a cell moved beyond the tolerance, or a file differs from the manifest


def tolerance_options(f: Callable[..., Any]) -> Callable[..., Any]:
    """``--rtol`` and ``--atol``: when a cell of two results tables has moved."""
    f = value_option(
        "--rtol", click.FloatRange(min=0.0), 1e-9,
        "Relative tolerance: a cell moved when |new - old| > atol + rtol |old| "
        "(--rtol 0 --atol 0: bit for bit).",
    )(f)  # fmt: skip
    return value_option(
        "--atol", click.FloatRange(min=0.0), 1e-12, "Absolute tolerance of a moved cell."
    )(f)


def print_changes(changes: Sequence[Any], limit: int = 50) -> None:
    """The moved cells, one a line (``case / method / metric: old -> new``), at most ``limit``."""
    for change in changes[:limit]:
        click.echo(f"  moved: {change}")
    if len(changes) > limit:
        click.echo(f"  ... and {len(changes) - limit} more cells")


@click.command()
@click.argument("folder", metavar="DIR", type=click.Path(file_okay=False, exists=True))
@click.option(
    "--policy",
    metavar="MODULE:CALLABLE",
    default=None,
    help="The policy to rerun the folder's policy rows with. [default: the MODULE:CALLABLE "
    "the manifest names, imported from the current folder]",
)
@backend_option("Engine of the rerun. [default: the one the manifest names]")
@value_option(
    "--workers",
    click.IntRange(min=1),
    None,
    "Workers of the embedded cluster. [default: CPU count]",
)
@click.option(
    "--keep",
    metavar="RERUN_DIR",
    type=click.Path(file_okay=False),
    default=None,
    help="Write the rerun into RERUN_DIR (a new or empty folder) and keep it. [default: a "
    "temporary folder, removed]",
)
@tolerance_options
@progress_option
def verify(
    folder: str,
    policy: str | None,
    backend: str,
    workers: int | None,
    keep: str | None,
    rtol: float,
    atol: float,
    no_progress: bool,
) -> None:
    """Rerun the benchmark folder DIR and say whether it reproduces.

    Reads DIR/manifest.json (written by eeso bench): checks the sha256 of every file it
    lists, reruns every case from DIR/cases/<id>.toml with the methods (and the policy) the
    manifest names, and compares the rerun's results with DIR/results.parquet cell by cell
    (case x method x metric). Prints each file that was edited and each cell that moved.
    Exit status 0 when everything reproduces, 4 when a file or a cell differs, 2 when DIR
    is not a benchmark folder or the policy cannot be loaded, 1 when the rerun failed.
    """
    require_extra("eeso bench verify", "sweep")
    import pandas as pd

    from eeso.bench import SuiteError, load_policy, run_bench
    from eeso.bench.dataset import compare, edited_files, read_manifest, rerun_suite
    from eeso.controllers import CONTROLLERS

    try:
        doc = read_manifest(folder)
        suite = rerun_suite(folder, doc)
        spec = policy or doc.get("policy")
        user = load_policy(spec) if spec else None
    except SuiteError as err:
        fail(f"DIR: {err}")
    except ValueError as err:  # PolicyError
        fail(f"--policy: {err}")
    methods = [m for m in doc["methods"] if m in CONTROLLERS]
    engine = doc.get("backend", "auto") if backend == "auto" else backend
    edited = edited_files(folder, doc)
    n_total = len(suite.cases) * (len(methods) + (user is not None))
    bar = Progress("eeso bench verify", n_total, unit="runs", enabled=not no_progress)
    with tempfile.TemporaryDirectory(prefix="eeso-verify-") as tmp:
        out = Path(keep) if keep is not None else Path(tmp) / "rerun"
        try:
            with bar:
                report = run_bench(suite, out, methods=methods, policy=user, backend=engine,
                                   workers=workers, progress=bar.update, traces=False)  # fmt: skip
        except (ValueError, OSError) as err:
            click.echo(f"error: the rerun failed: {err}", err=True)
            sys.exit(1)
    try:
        old = pd.read_parquet(Path(folder) / "results.parquet")
    except (OSError, ValueError) as err:
        click.echo(f"verify {folder}: results.parquet unreadable ({err}): does not reproduce")
        sys.exit(EXIT_CHANGED)
    changes = compare(old, report.results, rtol, atol)
    runs = f"{report.n_runs} runs on {engine}"
    for path, what in edited.items():
        click.echo(f"  file {what} since the manifest: {path}")
    print_changes(changes)
    if changes or edited:
        click.echo(f"verify {folder}: does not reproduce ({len(changes)} cells moved, "
                   f"{len(edited)} files differ from the manifest; {runs})")  # fmt: skip
        sys.exit(EXIT_CHANGED)
    click.echo(f"verify {folder}: reproduces ({len(old)} rows, every cell within rtol {rtol:g}, "
               f"atol {atol:g}; {runs})")  # fmt: skip


__all__ = ["EXIT_CHANGED", "print_changes", "tolerance_options", "verify"]
