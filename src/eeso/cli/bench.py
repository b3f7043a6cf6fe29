"""``eeso bench``: the standard benchmark (or a suite of your own), every method, a leaderboard."""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable
from pathlib import Path

import click

from eeso import __version__
from eeso._io import output_message, write_text
from eeso._user import DEFAULT_TIMEOUT
from eeso.cli.bench_verify import EXIT_CHANGED, print_changes, tolerance_options, verify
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
)
from eeso.cli.progress import Progress
from eeso.cli.provenance import provenance
from eeso.cli.signals import resumable
from eeso.cli.sweep import quiet_local_workers
from eeso.scenario import ScenarioError

#: library arguments of eeso.bench that are options of this command
BENCH_ARGUMENTS = ("methods", "policy")
SUBCOMMAND = "eeso.bench.subcommand"


class BenchGroup(click.Group):
    """``eeso bench [SUITE.toml] --out DIR`` runs a suite; ``eeso bench verify DIR`` reruns one.

    The suite argument would read ``verify`` as a file name, so a subcommand's name is
    recognised before this command's own options and argument are parsed.
    """

    allow_extra_args = False
    allow_interspersed_args = True

    def parse_args(self, ctx: click.Context, args: list[str]) -> list[str]:
        """Keep a subcommand's arguments for :meth:`invoke`; parse the run's otherwise."""
        if args and args[0] in self.commands:
            ctx.meta[SUBCOMMAND] = list(args)
            return []
        return click.Command.parse_args(self, ctx, args)

    def invoke(self, ctx: click.Context) -> object:
        """Run the subcommand kept by :meth:`parse_args`, or the suite."""
        sub = ctx.meta.pop(SUBCOMMAND, None)
        if sub is None:
            return click.Command.invoke(self, ctx)
        cmd = self.commands[sub[0]]
        with cmd.make_context(sub[0], sub[1:], parent=ctx) as sub_ctx:
            return cmd.invoke(sub_ctx)


class SuiteArgument(click.Argument):
    """``[SUITE.toml]``, left out of a subcommand's usage line (``eeso bench verify DIR``)."""

    def get_usage_pieces(self, ctx: click.Context) -> list[str]:
        return super().get_usage_pieces(ctx) if isinstance(ctx.command, BenchGroup) else []


class PolicyWeights:
    """The progress of a benchmark with a policy, in units of one built-in run's time.

    The built-in runs come first (on the cluster), then the policy's cases, one at a time in
    this process, at a speed unknown until one has finished. Each policy case counts as the
    time the finished ones took on average, in built-in runs, so that the bar's time-based
    ETA (elapsed x work left / work done) is the policy's remaining cases at that pace.

    Examples
    --------
    >>> clock = iter([0.0, 10.0, 30.0]).__next__  # start; built-in runs done; one case done
    >>> w = PolicyWeights(100, 4, clock)
    >>> w(100, 104)[:2]
    (100.0, 104.0)
    >>> w(101, 104)  # a case took 20 s, 200 built-in runs' time
    (300.0, 900.0, 'policy case 1/4')
    """

    def __init__(
        self, n_builtin: int, n_policy: int, clock: Callable[[], float] = time.monotonic
    ) -> None:
        self.n_builtin, self.n_policy, self.clock = n_builtin, n_policy, clock
        self.start = clock()
        self.builtin_done: float | None = None

    def __call__(self, done: int, total: int) -> tuple[float, float, str | None]:
        """``(done, total, label)`` for :meth:`Progress.update` from runs done of ``total``."""
        if not self.n_policy or done < self.n_builtin:
            return float(done), float(total), None
        now = self.clock()
        if self.builtin_done is None:
            self.builtin_done = now
        cases = done - self.n_builtin
        if not cases:
            return float(done), float(total), None
        per_run = max(self.builtin_done - self.start, 1e-9) / max(self.n_builtin, 1)
        weight = max(now - self.builtin_done, 1e-9) / cases / per_run
        label = f"policy case {cases}/{self.n_policy}"
        return self.n_builtin + weight * cases, self.n_builtin + weight * self.n_policy, label


def _discard(folder: Path, before: set[str] | None) -> str:
    """Remove what this run added to ``folder`` at its top level; say what is left."""
    from eeso.bench.run import discard_added

    discard_added(folder, before)
    if before is None or all(name.startswith(".") for name in before):
        return "nothing was written"
    return f"{folder} was a benchmark folder before: its finished runs are kept"


def _as_option(message: str) -> str:
    head, sep, rest = message.partition(": ")
    if sep and head in BENCH_ARGUMENTS:
        return f"--{head}: {rest}"
    return as_option(message)


@click.group(cls=BenchGroup, invoke_without_command=True, subcommand_metavar="| verify DIR")
@click.argument(
    "suite_file", cls=SuiteArgument, metavar="[SUITE.toml]", required=False, type=click.Path()
)
@value_option(
    "--suite-version",
    click.Choice(["1", "2"]),
    None,
    "Version of the standard suite to run (without SUITE.toml). [default: 2]",
)
@out_option(
    "Output folder: results.parquet, cases/<id>.toml, suite.toml, leaderboard.md, "
    "leaderboard.html, figures/, runs/ (one resumable sweep folder per case).",
    required=True,
)
@click.option(
    "--methods",
    metavar="A,B,...",
    default=None,
    help="Built-in methods to score (comma-separated; ideal, the oracle bound, is always "
    "added). [default: every registered controller]",
)
@click.option(
    "--policy",
    metavar="MODULE:CALLABLE",
    default=None,
    help="Also score your own controller: policy(t, measured_pose[3], reference[6]) -> "
    "(tau_r, tau_l), with an optional reset(t0, measured_pose, reference); a class is "
    "instantiated once per case. MODULE may be a .py file; the current folder is searched.",
)
@click.option(
    "--policy-timeout",
    type=click.FloatRange(min=0.0),
    default=DEFAULT_TIMEOUT,
    show_default=True,
    metavar="SECONDS",
    help="Longest time one call of the --policy (creating it, reset, a step) may take; "
    "a slower call ends the benchmark with exit 2. 0: no limit.",
)
@backend_option()
@dask_options(
    "Run on the Dask scheduler at ADDRESS (tcp://host:port); default: an embedded LocalCluster.",
    "Workers of the embedded cluster (threads, or processes with --processes). "
    "[default: CPU count]",
)
@click.option(
    "--processes",
    is_flag=True,
    help="Embedded workers as processes (parallel on many cores; each loads the compiled "
    "engine of every method first, seconds each) instead of threads of this process (the "
    "engine loaded once: faster on a few cores).",
)
@progress_option
@click.option("--no-figures", is_flag=True, help="Write the leaderboard without figures.")
@click.option(
    "--compare",
    "compare_dir",
    metavar="OLD_DIR",
    type=click.Path(file_okay=False, exists=True),
    default=None,
    help="Then compare results.parquet with OLD_DIR's, cell by cell (case x method x metric): "
    "print every cell that moved beyond the tolerance; exit status 4 if one did.",
)
@tolerance_options
def bench(
    *,  # click passes every option by name
    suite_file: str | None,
    suite_version: str | None,
    out: str,
    methods: str | None,
    policy: str | None,
    policy_timeout: float,
    backend: str,
    scheduler: str | None,
    workers: int | None,
    processes: bool,
    no_progress: bool,
    no_figures: bool,
    compare_dir: str | None,
    rtol: float,
    atol: float,
) -> None:
    """Run a benchmark suite with every method and write its leaderboard.

    SUITE.toml lists the cases ([suite] name, version; [[case]] id, family, description,
    overrides = { "dotted.key" = value, ... } on the paper scenario, or scenario =
    "file.toml" relative to the suite; variants = [{...}, ...] to run a case over seeds or
    starts; stress = true to keep it out of the score); without it, the standard suite that
    ships with eeso (version 2: 31 cases in 6 families, paper starts, references,
    disturbances, sensing, model mismatch, actuator limits; --suite-version 1 for the first).

    Writes OUT/results.parquet (a row per run x method: case, family, method, every metric
    of eeso run --json, group, variant, stress), OUT/cases/<id>.toml (each run resolved: eeso
    run OUT/cases/<id>.toml --controller METHOD gives that row), OUT/suite.toml,
    OUT/leaderboard.md and OUT/leaderboard.html with the figures under OUT/figures/ (five
    criteria per case: steady error, transient IAE, control energy, peak torque, spread over
    the variants; each a ratio to the case's best realisable method, ranked per case, per
    family and overall; failures counted at a penalty; stress and unsolved cases shown
    apart), and OUT/manifest.json (eeso version, suite, machine, backend, date, the sha256
    of every file). `eeso bench verify OUT` reruns the folder and says whether it
    reproduces.

    The runs go through the sweep machinery (Dask: an embedded cluster of --workers threads,
    or processes with --processes, or the cluster at --scheduler). Rerun the same
    command to resume: finished runs are kept (a --policy is run again each time). Exit
    status 0 on success (failed cases are results), 2 on a bad suite, option or policy
    (nothing written), 1 when a run failed on the cluster or the output could not be
    written, 4 when --compare found a moved cell, 130 / 143 when interrupted.
    """
    require_extra("eeso bench", "sweep")
    from eeso.bench import (
        PolicyError,
        load_policy,
        load_suite,
        resolve_methods,
        run_bench,
        standard_suite,
        write_leaderboard,
    )
    from eeso.bench.dataset import manifest, write_manifest
    from eeso.bench.run import bench_manifest, check_out, top_names

    one_cluster(scheduler, workers)
    if policy_timeout != policy_timeout:  # NaN passes the range check
        fail("--policy-timeout: expected seconds >= 0 (0: no limit); got nan")
    if suite_file is not None and suite_version is not None:
        fail("--suite-version picks a standard suite; it cannot be combined with SUITE.toml")
    old = _old_results(compare_dir) if compare_dir is not None else None
    try:
        if suite_file is not None:
            suite = load_suite(suite_file)
        else:
            suite = standard_suite(suite_version) if suite_version else standard_suite()
    except ScenarioError as err:  # SuiteError, and a file that cannot be read
        fail(f"SUITE: {err}")
    try:
        names = None if methods is None else [m for m in methods.split(",") if m.strip()]
        picked = resolve_methods(names)
        user = load_policy(policy, policy_timeout) if policy is not None else None
        check_out(out, bench_manifest(suite, picked, backend, user))
    except ValueError as err:  # PolicyError and ScenarioError included
        fail(_as_option(str(err)))
    before = top_names(Path(out))

    n_policy = len(suite.cases) if user is not None else 0
    n_total = len(suite.cases) * len(picked) + n_policy
    # with a policy, the bar counts time (its cases' speed is learnt as they run), not runs
    weigh = PolicyWeights(n_total - n_policy, n_policy)
    bar = Progress("eeso bench", n_total, unit="%" if user else "runs", enabled=not no_progress)
    try:
        with resumable("eeso bench", "runs"):
            if scheduler is None and processes:
                quiet_local_workers()
            with bar:
                report = run_bench(
                    suite,
                    out,
                    methods=picked,
                    policy=user,
                    backend=backend,
                    scheduler=scheduler,
                    workers=workers,
                    processes=processes,
                    progress=lambda done, total: bar.update(*weigh(done, total)),
                    traces=not no_figures,
                )
                bar.update(bar.total, label="leaderboard")
                sc = write_leaderboard(
                    out,
                    suite,
                    report.results,
                    traces=report.traces,
                    backend=backend,
                    figures=not no_figures,
                    version=__version__,
                    progress=lambda label: bar.update(bar.total, label=label),
                )
                prov = provenance(backend, None, suite=suite.name, version=suite.version)
                write_text(Path(out) / "provenance.json", json.dumps(prov, indent=2) + "\n")
                doc = manifest(out, suite, report.methods, prov["backend_resolved"], user)
                write_manifest(out, doc)
    except PolicyError as err:  # the user's code raised, returned garbage or overran
        kept = _discard(Path(out), before)
        fail(f"{_as_option(str(err))}; {kept}")
    except ValueError as err:  # ScenarioError included
        fail(_as_option(str(err)))
    except OSError as err:
        click.echo(f"error: {output_message(err)}", err=True)
        sys.exit(EXIT_FAILED)
    click.echo(
        f"{suite.name} v{suite.version}: {len(suite.cases)} cases x {len(report.methods)} "
        f"methods, {report.kept} runs kept, {report.computed} computed in "
        f"{report.seconds:.1f} s",
        err=True,
    )
    for row in sc.overall.itertuples(index=False):
        rank = f"{int(row.rank):>3}" if row.rank == row.rank else "  -"
        click.echo(
            f"{rank}  {row.method:<12} score {row.score:9.3g}   steady {row.steady:9.3g}   "
            f"failed {row.failed_groups} cases ({row.failed_runs} of {row.runs} runs)"
        )
    click.echo(f"leaderboard: {Path(out) / 'leaderboard.md'}", err=True)
    if compare_dir is not None:
        _compare_and_exit(old, report.results, rtol, atol, compare_dir)


def _old_results(folder: str) -> object:
    """OLD_DIR/results.parquet, read before anything runs (exit 2 naming --compare)."""
    import pandas as pd

    try:
        return pd.read_parquet(Path(folder) / "results.parquet")
    except (OSError, ValueError) as err:
        fail(f"--compare: {folder} holds no readable results.parquet ({err})")


def _compare_and_exit(old: object, new: object, rtol: float, atol: float, where: str) -> None:
    from eeso.bench.dataset import compare

    changes = compare(old, new, rtol, atol)  # type: ignore[arg-type]
    if not changes:
        click.echo(f"compare: no cell moved from {where} (rtol {rtol:g}, atol {atol:g})")
        return
    click.echo(f"compare: {len(changes)} cells moved from {where} (rtol {rtol:g}, atol {atol:g})")
    print_changes(changes)
    sys.exit(EXIT_CHANGED)


bench.add_command(verify)


__all__ = ["EXIT_CHANGED", "BenchGroup", "PolicyWeights", "bench"]
