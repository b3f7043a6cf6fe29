"""Running a benchmark suite: every case with every method, on the sweep machinery.

Each case is one sweep (:func:`eeso.sweep.build_sweep` on the case's scenario, the methods
as its controllers) kept in ``OUT/runs/<case id>/``. The runs go to one Dask client (an
embedded ``LocalCluster`` of ``workers`` threads or processes, or the scheduler at an
address) in batches: a task runs one method on every case that shares its shape, in one
engine call (:mod:`eeso.bench.batches`; each robot's result is the one it gets alone).
Every sweep folder is resumable on its own (finished runs are kept, checked against their
sha256), so an interrupted benchmark reruns only what is missing. A user's policy
(:mod:`eeso.bench.policy`) runs in this process, case by case, and is computed anew on
every call (its code may have changed since); when it fails, what this call added to
``OUT`` is removed.

Layout of ``OUT``::

    bench.json            what the folder holds: suite digest, methods, backend, policy
    suite.toml            the suite file
    cases/<id>.toml       each case resolved: eeso run cases/<id>.toml --controller M
    runs/<id>/            the sweep folder of each case (results/, manifest.json, ...)
    results.parquet       one row per case x method: case, family, method, every metric,
                          group, variant, stress
    traces.npz            the series of the trajectory panels (eeso.bench.traces)
"""

from __future__ import annotations

import json
import shutil
import time
from collections.abc import Callable, Sequence
from contextlib import nullcontext
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pandas as pd

from eeso._io import InputError, read_text, write_atomic, write_text
from eeso.bench.batches import run_cases
from eeso.bench.policy import Policy, PolicyError, run_policy
from eeso.bench.score import REFERENCE_METHOD
from eeso.bench.suite import Case, Suite
from eeso.bench.traces import FILE as TRACE_FILE
from eeso.bench.traces import Traces, compute_traces, load_traces, save_traces, shown_cases, thin
from eeso.controllers import CONTROLLERS
from eeso.metrics import BOOL_METRICS, METRIC_NAMES
from eeso.scenario import ScenarioError
from eeso.scenario.toml import scenario_toml
from eeso.sweep import SweepStore, build_sweep, load_results
from eeso.sweep.cluster import check_scheduler_address, connect

if TYPE_CHECKING:
    from distributed import Client

    from eeso.sweep import Sweep

Progress = Callable[[int, int], None]
MANIFEST = "bench.json"
BENCH_FORMAT = 1
ID_COLUMNS = ("case", "family", "method")
#: after the metrics: the suite case a run belongs to, its variant (0: none), stress label
CASE_COLUMNS = ("group", "variant", "stress")


@dataclass(frozen=True)
class BenchReport:
    """What one :func:`run_bench` call did; ``results`` is the table of ``results.parquet``."""

    out: Path
    results: pd.DataFrame
    methods: tuple[str, ...]
    n_runs: int
    kept: int
    computed: int
    seconds: float
    traces: Traces | None = None
    """The trajectory panels' series (:mod:`eeso.bench.traces`); None with ``traces=False``."""


def resolve_methods(methods: Sequence[str] | None = None) -> tuple[str, ...]:
    """The built-in methods to run: every registered controller by default, in registry order.

    The oracle (``ideal``, the true state fed back) is always run, as the bound the
    leaderboard shows beside the ranked methods; it is added when ``methods`` leaves it out.

    Raises
    ------
    ValueError
        Naming ``methods`` and the allowed names, for an unknown or repeated name.

    Examples
    --------
    >>> resolve_methods(["eso", "eeso"])
    ('eso', 'eeso', 'ideal')
    """
    allowed = tuple(CONTROLLERS)
    if methods is None:
        return allowed
    picked = [m.strip() for m in methods]
    for m in picked:
        if m not in CONTROLLERS:
            raise ValueError(f"methods: unknown method {m!r}; allowed: {', '.join(allowed)}")
    if len(set(picked)) != len(picked) or not picked:
        raise ValueError(f"methods: name each method once; got {', '.join(picked) or 'none'}")
    if REFERENCE_METHOD in CONTROLLERS and REFERENCE_METHOD not in picked:
        picked.append(REFERENCE_METHOD)
    return tuple(picked)


def case_sweep(case: Case, methods: Sequence[str]) -> Sweep:
    """The sweep of one case: its scenario once, with every method."""
    spec = {"bench_case": case.id, "controllers": list(methods)}
    return build_sweep(case.scenario, controllers=tuple(methods), spec=spec)


def case_toml(case: Case, command: str | None = None) -> str:
    """``cases/<id>.toml``: the case's resolved scenario, with a header naming the case."""
    head = (
        f"# benchmark case {case.id} (family {case.family}): {case.description}\n"
        f"# eeso run cases/{case.id}.toml --controller METHOD gives this case's row of "
        "results.parquet\n"
    )
    return head + scenario_toml(case.scenario, command)


def bench_manifest(
    suite: Suite, methods: Sequence[str], backend: str, policy: Policy | None
) -> dict[str, Any]:
    """The identity of a benchmark folder: the same suite, methods, backend and policy resume."""
    return {
        "format": BENCH_FORMAT,
        "suite": suite.name,
        "version": suite.version,
        "suite_digest": suite.digest,
        "cases": [c.id for c in suite.cases],
        "methods": list(methods),
        "backend": backend,
        "policy": policy.name if policy is not None else None,
    }


def check_out(out: str | Path, manifest: dict[str, Any]) -> bool:
    """Refuse an ``out`` folder of another benchmark; True if it is one to resume.

    Writes nothing. Raises :class:`~eeso.scenario.ScenarioError` naming ``out`` (or
    ``backend`` when only the backend differs).
    """
    folder = Path(out)
    if folder.exists() and not folder.is_dir():
        raise ScenarioError(f"out: {folder} exists and is not a directory")
    path = folder / MANIFEST
    if not path.exists():
        if folder.exists() and any(not p.name.startswith(".") for p in folder.iterdir()):
            raise ScenarioError(
                f"out: {folder} is not empty and holds no {MANIFEST}: not an eeso benchmark "
                "folder; give a new or empty folder"
            )
        return False
    try:
        old = json.loads(read_text(path, "benchmark folder file"))
    except (InputError, OSError, json.JSONDecodeError) as err:
        raise ScenarioError(f"out: {path} is unreadable: {err}") from None
    if {**old, "backend": manifest["backend"]} == manifest and old.get("backend") != manifest[
        "backend"
    ]:
        raise ScenarioError(
            f"backend: {folder} was started with backend {old.get('backend')!r}; resume it with "
            "that backend, or give a new out folder"
        )
    if old != manifest:
        changed = [k for k in manifest if old.get(k) != manifest[k]]
        raise ScenarioError(
            f"out: {folder} holds another benchmark (its {', '.join(changed)} differ); "
            "give a new out folder to run this one"
        )
    return True


def run_bench(
    suite: Suite,
    out: str | Path,
    *,
    methods: Sequence[str] | None = None,
    policy: Policy | None = None,
    backend: str = "auto",
    scheduler: str | Client | None = None,
    workers: int | None = None,
    processes: bool = True,
    progress: Progress | None = None,
    traces: bool = True,
) -> BenchReport:
    """Run (or resume) every case of ``suite`` with every method into the folder ``out``.

    Parameters
    ----------
    suite : from :func:`eeso.bench.load_suite` or :func:`eeso.bench.standard_suite`.
    out : output folder (layout in the module docstring); one of the same benchmark is
        resumed, one of another is refused (ScenarioError naming ``out``).
    methods : built-in method names (default: every registered controller); ``ideal``, the
        oracle bound of the leaderboard, is always added.
    policy : a user's controller (:func:`eeso.bench.load_policy`), scored beside them.
    backend : ``"auto"``, ``"numba"`` or ``"numpy"``: the engine of the built-in methods.
    scheduler : a Dask scheduler address or client; default an embedded ``LocalCluster``.
    workers : processes of the embedded cluster (default the CPU count).
    processes : embedded workers as processes (default) or threads.
    progress : called as ``progress(runs_done, n_runs)`` as runs finish.
    traces : also run each family's first case with its series, for the trajectory panels
        (kept in ``out/traces.npz``; see :mod:`eeso.bench.traces`).

    Returns
    -------
    BenchReport
        With the results table (also written to ``out/results.parquet``).

    Examples
    --------
    >>> from eeso.bench import standard_suite
    >>> rep = run_bench(standard_suite(), "runs/bench", workers=2)    # doctest: +SKIP
    >>> rep.results.groupby("method")["converged"].sum()             # doctest: +SKIP
    """
    t0 = time.perf_counter()
    picked = resolve_methods(methods)
    if isinstance(scheduler, str):
        scheduler = check_scheduler_address(scheduler)
    if workers is not None and workers < 1:
        raise ValueError(f"workers: must be >= 1; got {workers}")
    if scheduler is not None and workers is not None:
        raise ValueError("workers: sizes the embedded cluster; not with a scheduler")
    if policy is not None and policy.name in picked:
        raise ValueError(f"policy: {policy.name!r} is the name of a built-in method")
    folder = Path(out)
    manifest = bench_manifest(suite, picked, backend, policy)
    check_out(folder, manifest)
    sweeps = {c.id: case_sweep(c, picked) for c in suite.cases}
    for c in suite.cases:
        SweepStore(folder / "runs" / c.id).check(sweeps[c.id], backend)
    before = top_names(folder)
    try:
        return _run(suite, folder, manifest, picked, policy, backend, sweeps, progress, traces,
                    lambda: connect(scheduler, workers, processes), t0)  # fmt: skip
    except PolicyError:
        discard_added(folder, before)
        raise


def _run(
    suite: Suite,
    folder: Path,
    manifest: dict[str, Any],
    picked: tuple[str, ...],
    policy: Policy | None,
    backend: str,
    sweeps: dict[str, Sweep],
    progress: Progress | None,
    traces: bool,
    client: Callable[[], Any],
    t0: float,
) -> BenchReport:
    """:func:`run_bench` once its arguments are checked (``client`` opens the Dask client)."""
    write_text(folder / MANIFEST, json.dumps(manifest, indent=2) + "\n")
    write_text(folder / "suite.toml", suite.text)
    for c in suite.cases:
        write_text(folder / "cases" / f"{c.id}.toml", case_toml(c))
    per_case = len(picked) + (policy is not None)
    n_runs = per_case * len(suite.cases)
    done_before = {c.id: _done(folder / "runs" / c.id, sweeps[c.id]) for c in suite.cases}
    kept = sum(done_before.values())
    finished = kept
    if progress:
        progress(finished, n_runs)
    todo = [c for c in suite.cases if done_before[c.id] < len(picked)]
    trace_file = folder / TRACE_FILE
    series = load_traces(trace_file, suite, picked) if traces else None
    need = bool(todo) or (traces and series is None)

    def moved(count: int) -> None:
        nonlocal finished
        finished += count
        if progress:
            progress(finished, n_runs)

    fresh: dict[str, dict[int, dict[str, Any]]] = {}  # the rows of cases run whole now
    with client() if need else nullcontext(None) as dask:
        if todo and dask is not None:
            fresh = run_cases(dask, [(c, sweeps[c.id], folder / "runs" / c.id) for c in todo],
                              backend, moved)  # fmt: skip
        if traces and series is None and dask is not None:
            series = compute_traces(dask, suite, picked, backend)
            save_traces(trace_file, series)
    shown = {c.id: family for family, c in shown_cases(suite).items()}
    rows: list[dict[str, Any]] = []
    for c in suite.cases:
        rows.extend(_row(c, method, metrics) for method, metrics in
                    zip(picked, _case_metrics(folder / "runs" / c.id, picked, fresh.get(c.id)),
                        strict=True))  # fmt: skip
        if policy is not None:
            res = run_policy(c.scenario, policy, c.id)
            rows.append(_row(c, policy.name, dict(res.metrics)))
            if series is not None and c.id in shown:
                series[shown[c.id]][policy.name] = thin(res)
            moved(1)
    results = results_frame(rows)
    write_atomic(folder / "results.parquet", lambda p: results.to_parquet(p, index=False))
    return BenchReport(
        out=folder,
        results=results,
        methods=(*picked, *((policy.name,) if policy is not None else ())),
        n_runs=n_runs,
        kept=kept,
        computed=n_runs - kept,
        seconds=time.perf_counter() - t0,
        traces=series,
    )


def _case_metrics(
    path: Path, methods: Sequence[str], rows: dict[int, dict[str, Any]] | None
) -> list[dict[str, Any]]:
    """Every method's metrics of one case: ``rows`` (by run id) if given, else its folder's."""
    if rows is not None:
        return [rows[k] for k in range(len(methods))]
    df = load_results(path)
    return [df[df["controller"] == m].iloc[0][list(METRIC_NAMES)].to_dict() for m in methods]


def top_names(folder: Path) -> set[str] | None:
    """What ``folder`` holds at its top level before the run (None: it does not exist)."""
    return {p.name for p in folder.iterdir()} if folder.is_dir() else None


def discard_added(folder: Path, before: set[str] | None) -> None:
    """Remove what this run added to ``folder`` at its top level (the folder, if it made it).

    A benchmark folder resumed keeps what it held before: its finished runs.
    """
    if before is None:
        shutil.rmtree(folder, ignore_errors=True)
        return
    for path in folder.iterdir() if folder.is_dir() else ():
        if path.name in before:
            continue
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink(missing_ok=True)


def _done(path: Path, sweep: Sweep) -> int:
    """Runs of one case already in its sweep folder (read only; nothing is set aside)."""
    if not (path / "manifest.json").exists():
        return 0
    ids, _ = SweepStore(path).verify(sweep.n_runs)
    return int(ids.size)


def _row(case: Case, method: str, metrics: dict[str, Any]) -> dict[str, Any]:
    row: dict[str, Any] = {"case": case.id, "family": case.family, "method": method}
    for name in METRIC_NAMES:
        value = metrics.get(name)
        if name in BOOL_METRICS:
            row[name] = bool(value)
        else:
            row[name] = float("nan") if value is None else float(value)
    row.update(group=case.group, variant=case.variant, stress=case.stress)
    return row


def results_frame(rows: list[dict[str, Any]]) -> pd.DataFrame:
    """The results table: ``case``, ``family``, ``method``, every metric, the case's columns.

    A metric is NaN where undefined; ``group``, ``variant`` and ``stress`` follow
    (:data:`CASE_COLUMNS`).
    """
    columns = [*ID_COLUMNS, *METRIC_NAMES, *CASE_COLUMNS]
    df = pd.DataFrame(rows, columns=columns)
    for name in METRIC_NAMES:
        df[name] = df[name].astype(bool if name in BOOL_METRICS else float)
    return df.astype({"group": str, "variant": "int64", "stress": bool})


__all__ = [
    "CASE_COLUMNS",
    "BenchReport",
    "REFERENCE_METHOD",
    "bench_manifest",
    "case_sweep",
    "case_toml",
    "check_out",
    "discard_added",
    "resolve_methods",
    "results_frame",
    "run_bench",
    "top_names",
]
