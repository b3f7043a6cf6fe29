"""Running sweeps on Dask distributed: an embedded ``LocalCluster`` or a scheduler by address.

Each task is one chunk (:class:`~eeso.sweep.plan.Chunk`: up to thousands of runs) run
through a single ``eeso.simulate_batch`` call on a worker; only its metrics table travels
back. The client keeps at most ``2 x`` (worker threads) chunks in flight, takes results as
they complete, and writes each one (atomically) before submitting more, so memory stays
flat, the progress bar moves chunk by chunk, and a crash loses at most the chunks in flight.

The embedded cluster's workers are threads of this process with the compiled engine (it
runs each chunk on every core itself, and its compiled code is loaded once, not once per
worker process) and processes with the NumPy engine (:func:`embedded_processes`).

An embedded cluster keeps its scratch space (``dask-scratch-space``: spill files, locks)
in a private temporary folder removed when the sweep ends, never in the shared temp folder;
what a killed run left there is removed at the next start (:mod:`eeso.sweep.scratch`).
"""

from __future__ import annotations

import time
import uuid
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np
import pandas as pd
import pyarrow as pa

from eeso._io import write_reason
from eeso.metrics import METRIC_NAMES
from eeso.scenario import Scenario, ScenarioError
from eeso.sim.carry import capture, carried_task
from eeso.sweep.cluster import SweepError, check_scheduler_address, connect
from eeso.sweep.plan import Chunk, default_chunk_size, make_chunks
from eeso.sweep.spec import Sweep, build_sweep
from eeso.sweep.store import SweepStore, arrow_schema, chunk_table

if TYPE_CHECKING:
    from distributed import Client

Progress = Callable[[int, int], None]


@dataclass(frozen=True)
class SweepReport:
    """What one :func:`run_sweep` call did."""

    out: Path
    n_runs: int
    done_before: int
    computed: int
    chunks: int
    chunk_size: int
    seconds: float
    resumed: bool
    set_aside: tuple[str, ...] = ()
    """Chunk files that failed their checks on resume: what, why and where they were put."""


def simulate_chunk(
    base: Scenario, controller: str, vary: Mapping[str, list[Any]], backend: str
) -> pd.DataFrame:
    """The task run on a worker: one ``eeso.simulate_batch`` call, metrics only.

    The engines give a robot the same result whatever batch it runs in, so results do not
    depend on how the runs were chunked.
    """
    from eeso.sim import simulate_batch

    df = cast(
        pd.DataFrame, simulate_batch(base, vary=dict(vary), controller=controller, backend=backend)
    )
    return df[list(METRIC_NAMES)].reset_index(drop=True)


def task_vary(vary: Mapping[str, list[Any]]) -> dict[str, Any]:
    """A chunk's ``vary`` with every column of floats as a float array (what travels to a task).

    ``eeso.simulate_batch`` reads a float array at once and a list value by value; both give
    the same floats.
    """
    return {k: np.array(v, dtype=float) if v and all(type(x) is float for x in v) else v
            for k, v in vary.items()}  # fmt: skip


def embedded_processes(processes: bool | None, backend: str) -> bool:
    """Whether an embedded cluster's workers are processes: ``processes``, or by the engine.

    ``None`` picks threads for the compiled engine (each chunk runs on every core, and its
    compiled code loads once) and processes for the NumPy engine (which holds Python's lock).

    Examples
    --------
    >>> embedded_processes(None, "numpy"), embedded_processes(False, "numpy")
    (True, False)
    """
    if processes is not None:
        return processes
    from eeso.sim.backends import resolve

    return resolve(backend) != "numba"


def execute(
    client: Client,
    sweep: Sweep,
    chunks: Sequence[Chunk],
    on_result: Callable[[Chunk, pd.DataFrame], None],
    *,
    backend: str = "auto",
) -> None:
    """Run ``chunks`` on ``client``, calling ``on_result`` in this thread as each completes.

    On a failed chunk the chunks in flight are cancelled and :class:`SweepError` (or the
    worker's :class:`~eeso.scenario.ScenarioError`) is raised; results already passed to
    ``on_result`` stay.
    """
    from distributed import as_completed

    threads = sum(client.nthreads().values()) or 1
    limit = max(2, 2 * threads)
    pending = iter(chunks)
    running: dict[Any, Chunk] = {}
    ac = as_completed(loop=client.loop)
    # task keys unique to this call: a rerun on the same client after a failure must not be
    # handed the futures this call cancelled (same key, status "cancelled", no exception)
    attempt = uuid.uuid4().hex[:8]
    task = carried_task(simulate_chunk, capture())  # the user's members, for process workers

    def submit() -> bool:
        chunk = next(pending, None)
        if chunk is None:
            return False
        key = (
            f"eeso-chunk-{sweep.digest[:12]}-{chunk.controller}-{chunk.first}-{chunk.n}-"
            f"{backend}-{attempt}"
        )
        fut = client.submit(
            task,
            sweep.base,
            chunk.controller,
            task_vary(chunk.vary(sweep)),
            backend,
            key=key,
            retries=2,
        )
        running[fut] = chunk
        ac.add(fut)
        return True

    for _ in range(limit):
        if not submit():
            break
    try:
        for fut in ac:
            chunk = running.pop(fut)
            if fut.status != "finished":
                try:
                    err = fut.exception()
                except BaseException as lost:  # cancelled: the scheduler lost the task
                    err = lost
                what = f"chunk of runs {chunk.first}..{chunk.last} ({chunk.controller})"
                if isinstance(err, ScenarioError):
                    raise ScenarioError(f"{what}: {err}")
                raise SweepError(f"{what} failed: {type(err).__name__}: {err}")
            df = fut.result()
            fut.release()
            on_result(chunk, df)
            submit()
    finally:
        for fut in running:
            fut.cancel()


def run_sweep(
    sweep: Sweep,
    out: str | Path,
    *,
    scheduler: str | Client | None = None,
    workers: int | None = None,
    chunk_size: int | None = None,
    backend: str = "auto",
    processes: bool | None = None,
    progress: Progress | None = None,
) -> SweepReport:
    """Run (or resume) ``sweep`` into the folder ``out``.

    Parameters
    ----------
    sweep : from :func:`eeso.sweep.load_sweep`.
    out : output folder; an existing one of the same sweep is resumed (finished chunks
        kept, the rest run), one of another sweep is refused (ScenarioError).
    scheduler : address of a running Dask scheduler (``tcp://host:port``) or a
        ``distributed.Client``; default an embedded ``LocalCluster``.
    workers : number of embedded workers (default: the CPU count).
    chunk_size : runs per engine call (default: about 4 chunks per worker thread, <= 4096).
    backend : engine backend passed to ``eeso.simulate_batch``.
    processes : embedded workers as processes (True) or threads (False); default
        (None) by the engine, :func:`embedded_processes`.
    progress : called as ``progress(runs_done, n_runs)`` at the start and after each chunk.

    Examples
    --------
    >>> sw = load_sweep("examples/sweep_monte_carlo.toml")            # doctest: +SKIP
    >>> run_sweep(sw, "runs/mc", workers=2).computed                  # doctest: +SKIP
    """
    if chunk_size is not None and chunk_size < 1:
        raise ValueError(f"chunk_size: must be >= 1; got {chunk_size}")
    if isinstance(scheduler, str):
        scheduler = check_scheduler_address(scheduler)  # before anything is written
    t0 = time.perf_counter()
    processes = embedded_processes(processes, backend)
    store = SweepStore(out)
    store.check(sweep, backend)
    schema = arrow_schema(sweep)
    try:
        with store.lock():
            return _run_locked(
                sweep,
                store,
                schema,
                t0,
                scheduler,
                workers,
                chunk_size,
                backend,
                processes,
                progress,
            )
    except OSError as err:  # disk full, read-only or vanished folder: say so, keep what is done
        where = err.filename or store.out
        raise SweepError(
            f"cannot write the sweep's output ({where}): {write_reason(err)}; the chunks "
            "finished before are kept, free space (or fix the folder) and rerun to resume"
        ) from err


def _run_locked(
    sweep: Sweep,
    store: SweepStore,
    schema: pa.Schema,
    t0: float,
    scheduler: str | Client | None,
    workers: int | None,
    chunk_size: int | None,
    backend: str,
    processes: bool,
    progress: Progress | None,
) -> SweepReport:
    resumed = store.open(sweep, backend)
    all_ids = np.arange(sweep.n_runs, dtype=np.int64)
    done = np.intersect1d(store.done_run_ids(sweep.n_runs), all_ids)
    for message in store.set_aside:
        store.log("set_aside", message=message)
    todo = np.setdiff1d(all_ids, done)
    n_done = int(done.size)
    if progress:
        progress(n_done, sweep.n_runs)
    store.log("start", n_runs=sweep.n_runs, done=n_done, todo=int(todo.size), backend=backend)
    size = chunk_size or 1
    n_chunks = 0
    if todo.size:
        with connect(scheduler, workers, processes) as client:
            threads = sum(client.nthreads().values()) or 1
            size = chunk_size or default_chunk_size(int(todo.size), threads)
            chunks = make_chunks(sweep, todo, size)

            def write(chunk: Chunk, df: pd.DataFrame) -> None:
                nonlocal n_done, n_chunks
                path = store.write_chunk(chunk_table(sweep, chunk, df, schema))
                n_done += chunk.n
                n_chunks += 1
                store.log(
                    "chunk",
                    file=path.name,
                    first_run_id=chunk.first,
                    last_run_id=chunk.last,
                    run_ids=chunk.run_ids.tolist(),
                )
                if progress:
                    progress(n_done, sweep.n_runs)

            execute(client, sweep, chunks, write, backend=backend)
    seconds = time.perf_counter() - t0
    store.log("finish", computed=int(todo.size), seconds=seconds)
    return SweepReport(
        out=store.out,
        n_runs=sweep.n_runs,
        done_before=int(done.size),
        computed=int(todo.size),
        chunks=n_chunks,
        chunk_size=size,
        seconds=seconds,
        resumed=resumed,
        set_aside=tuple(store.set_aside),
    )


def grid_on_dask(
    scenario: Scenario,
    x_key: str,
    x_values: Sequence[Any],
    y_key: str,
    y_values: Sequence[Any],
    *,
    controller: str = "eeso",
    scheduler: str | Client | None = None,
    workers: int | None = None,
    chunk_size: int | None = None,
    backend: str = "auto",
) -> pd.DataFrame:
    """Simulate every cell of a two-key grid on Dask; one metrics row per cell.

    Rows are in the order of ``np.meshgrid(x_values, y_values)`` raveled (``x`` fastest),
    and the frame equals ``eeso.simulate_batch(scenario, vary={x_key: xs.ravel(), y_key:
    ys.ravel()}, controller=controller)``: columns ``x_key``, ``y_key``, ``controller``,
    then every metric (bit for bit, except to ~1e-13 relative when observer gains are
    among the keys: the engine's path depends on whether a batch shares its gains).
    Keys that one batch cannot vary (``simulation.dt``) are allowed. Nothing is written.

    Parameters
    ----------
    scenario : the base scenario.
    x_key, y_key : dotted scenario keys (different); x_values, y_values : their values.
    controller : one controller name.
    scheduler : a Dask scheduler address or ``distributed.Client``; default an embedded
        ``LocalCluster`` of ``workers`` processes.
    chunk_size : cells per engine call (default: about 4 chunks per worker thread).

    Examples
    --------
    >>> import eeso, numpy as np                                       # doctest: +SKIP
    >>> df = grid_on_dask(eeso.load_scenario(), "robot.l", np.linspace(0.2, 1.5, 40),
    ...                   "observer.bandwidth", np.linspace(5, 80, 40))  # doctest: +SKIP
    """
    if x_key == y_key:
        raise ScenarioError(f"grid_on_dask: x_key and y_key are both {x_key!r}")
    xs = np.asarray(x_values).tolist()
    ys = np.asarray(y_values).tolist()
    sweep = build_sweep(scenario, grid={y_key: ys, x_key: xs}, controllers=(controller,))
    results: dict[int, pd.DataFrame] = {}

    def keep(chunk: Chunk, df: pd.DataFrame) -> None:
        results[chunk.first] = df.set_axis(chunk.run_ids.tolist())

    with connect(scheduler, workers, processes=True) as client:
        threads = sum(client.nthreads().values()) or 1
        size = chunk_size or default_chunk_size(sweep.n_runs, threads)
        execute(
            client,
            sweep,
            make_chunks(sweep, np.arange(sweep.n_runs), size),
            keep,
            backend=backend,
        )
    metrics = pd.concat(results.values()).sort_index()
    values = sweep.values(np.arange(sweep.n_runs))
    table: dict[str, Any] = {x_key: values[x_key], y_key: values[y_key]}
    table["controller"] = [controller] * sweep.n_runs
    for name in METRIC_NAMES:
        table[name] = metrics[name].to_numpy()
    return pd.DataFrame(table)


__all__ = [
    "SweepError",
    "SweepReport",
    "check_scheduler_address",
    "connect",
    "embedded_processes",
    "execute",
    "grid_on_dask",
    "run_sweep",
    "simulate_chunk",
    "task_vary",
]
