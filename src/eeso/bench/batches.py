"""The benchmark's built-in runs in batches: the cases one engine call can run together.

A case with a method is one robot-episode. Cases that differ only in values the engine
holds per robot (the start pose, the robot and its nominal model, the reference's and the
disturbances' numbers, the sensor's seed, noise level and bias, the actuator's limits) share
one batch per method: one call of the engine steps them all at once, lane by lane, and
gives each robot what it would get alone (the engines compute each robot in the same order
whatever batch it runs in). What the engine shares across a batch (the horizon and the
sample period, the observer and its gains, the controller's settings, the sensor delay,
the reference's and the disturbances' types, the plant) must agree: :func:`batch_key` says
so, and a batch the engine still refuses falls back to one call per case.

:func:`batch_task` is the task a worker runs; every run in it is answered on its own, a
failed one with its exception, so one bad run is reported as that run, not as its batch.
"""

from __future__ import annotations

import json
import uuid
from collections.abc import Callable, Sequence
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from eeso.metrics import BOOL_METRICS, METRIC_NAMES
from eeso.scenario import Scenario, ScenarioError
from eeso.sim.carry import capture, carried_task
from eeso.sweep import SweepError, SweepStore
from eeso.sweep.store import arrow_schema, runs_table

if TYPE_CHECKING:
    from distributed import Client

    from eeso.bench.suite import Case
    from eeso.sweep import Sweep

MAX_BATCH = 1024  # robots per engine call: beyond it a batch costs the same per robot
#: scenario fields the engine holds per robot: left out of the key (section: fields, or
#: None for every field)
PER_ROBOT: dict[str, tuple[str, ...] | None] = {
    "initial": None,
    "robot": None,
    "sensor": ("bias", "seed"),
}
#: per-robot fields whose presence the key keeps (zero or not, a limit or none)
FLAGGED = {"sensor": ("noise_std",),
           "actuator": ("torque_limit", "torque_rate_limit", "wheel_speed_limit")}  # fmt: skip
#: the numbers of a reference or disturbance term of these types are per robot; other
#: types (a table of points, a file) are compared whole
NUMERIC_TERMS = ("circle", "lemniscate", "line", "sine", "step", "constant", "ou", "slip")


def batch_key(scenario: Scenario) -> str:
    """What a batch of the engine shares, as text: equal keys, one batch.

    The per-robot values are left out, but not whether they are there: a noiseless sensor
    and a noisy one, an actuator limit and none, stay apart (the engine may take another
    path for them).
    """
    data = scenario.model_dump(mode="json")
    for section, fields in PER_ROBOT.items():
        names = tuple(data[section]) if fields is None else fields
        data[section] = {k: v for k, v in data[section].items() if k not in names}
    for section, fields in FLAGGED.items():
        data[section] = {k: _presence(v) if k in fields else v for k, v in data[section].items()}
    data["controller"] = {**data["controller"], "model": None}
    data["reference"] = _shape(data["reference"])
    data["disturbance"] = {ch: [_shape(t) for t in terms]
                           for ch, terms in data["disturbance"].items()}  # fmt: skip
    return json.dumps(data, sort_keys=True, default=repr)


def _presence(value: Any) -> Any:
    """None, zero and nonzero told apart (the value itself left out)."""
    if value is None:
        return None
    if isinstance(value, list):
        return [bool(v) for v in value]
    return bool(value) if isinstance(value, int | float) else repr(value)


def _shape(term: dict[str, Any]) -> dict[str, Any]:
    """A reference or disturbance term without its numbers, where they may differ per robot."""
    if term.get("type") not in NUMERIC_TERMS:
        return term
    return {k: v for k, v in term.items() if isinstance(v, str)}


def group_runs(items: Sequence[tuple[Any, Scenario]]) -> list[list[Any]]:
    """``items`` (``(label, scenario)``) in batches of equal :func:`batch_key`, in order.

    Each batch holds at most :data:`MAX_BATCH` runs; batches come in the order of their
    first item, the items of a batch in their own order.
    """
    groups: dict[str, list[Any]] = {}
    for label, scenario in items:
        groups.setdefault(batch_key(scenario), []).append(label)
    out: list[list[Any]] = []
    for labels in groups.values():
        out.extend(labels[i : i + MAX_BATCH] for i in range(0, len(labels), MAX_BATCH))
    return out


def batch_task(
    scenarios: Sequence[Scenario], method: str, backend: str
) -> list[dict[str, Any] | BaseException]:
    """The task run on a worker: every scenario with ``method``, in one engine call if it can.

    Returns one entry per scenario: its metrics (``{name: value}``, a flag as ``bool``, a
    number as ``float``, NaN where undefined) or the exception its run raised. A batch the
    engine refuses (:class:`~eeso.scenario.ScenarioError` when it is built) or that raises
    is run again case by case, each through ``eeso.simulate_batch`` like a single run.
    """
    if len(scenarios) > 1:
        try:
            return _rows(_engine(scenarios, method, backend), len(scenarios))
        except Exception:  # noqa: BLE001 - each run is run again alone and answers for itself
            pass
    out: list[dict[str, Any] | BaseException] = []
    for sc in scenarios:
        try:
            out.extend(_rows(_single(sc, method, backend), 1))
        except Exception as err:  # noqa: BLE001 - reported per run by the caller
            out.append(err)
    return out


def _engine(scenarios: Sequence[Scenario], method: str, backend: str) -> dict[str, Any]:
    """The metric arrays of one engine call over ``scenarios`` (one robot each)."""
    from eeso.sim.backends import get_backend
    from eeso.sim.plan import build_plan

    plan = build_plan(list(scenarios), method)
    if plan.n != len(scenarios):  # pragma: no cover - build_plan keeps one robot per scenario
        raise ScenarioError(f"a batch of {len(scenarios)} runs gave {plan.n} robots")
    _, arrays = get_backend(backend)(plan, 1, False)
    return arrays


def _single(scenario: Scenario, method: str, backend: str) -> pd.DataFrame:
    """One run through ``eeso.simulate_batch``: the route of a run without a batch."""
    from eeso.sim import simulate_batch

    return simulate_batch(scenario, vary={}, controller=method, backend=backend)


def _rows(table: Any, n: int) -> list[dict[str, Any] | BaseException]:
    """``n`` metric rows from the metric arrays (or frame) ``table``."""
    cols = {}
    for name in METRIC_NAMES:
        col = np.asarray(table[name])
        cols[name] = col.astype(bool) if name in BOOL_METRICS else col.astype(float)
        if cols[name].shape != (n,):
            raise ValueError(f"{name}: {cols[name].shape[0]} values for {n} runs")
    return [{name: cols[name][i] for name in METRIC_NAMES} for i in range(n)]


@dataclass
class CaseRuns:
    """One case's runs still to do this session, in its sweep folder ``store``."""

    case: Case
    sweep: Sweep
    store: SweepStore
    todo: set[int]
    """Run ids (one per method, in the order of the sweep's controllers) not yet answered."""
    whole: bool = False
    """Whether the folder held none of the case's runs: all of them are run now."""
    rows: dict[int, dict[str, Any]] = field(default_factory=dict)
    errors: dict[int, BaseException] = field(default_factory=dict)

    def answer(self, run_id: int, value: dict[str, Any] | BaseException) -> bool:
        """Keep one run's answer; True once every run of the case is answered."""
        if isinstance(value, BaseException):
            self.errors[run_id] = value
        else:
            self.rows[run_id] = value
        self.todo.discard(run_id)
        return not self.todo

    def write(self) -> None:
        """The runs that finished, as one chunk file of the case's folder."""
        if not self.rows:
            return
        ids = np.array(sorted(self.rows), dtype=np.int64)
        metrics = {m: [self.rows[int(i)][m] for i in ids] for m in METRIC_NAMES}
        path = self.store.write_chunk(
            runs_table(self.sweep, ids, metrics, arrow_schema(self.sweep))
        )
        self.store.log("chunk", file=path.name, first_run_id=int(ids[0]),
                       last_run_id=int(ids[-1]), run_ids=ids.tolist())  # fmt: skip


def run_cases(
    client: Client,
    cases: Sequence[tuple[Case, Sweep, Path]],
    backend: str,
    on_runs: Callable[[int], None] | None = None,
) -> dict[str, dict[int, dict[str, Any]]]:
    """Run every missing run of ``cases`` (``(case, its sweep, its folder)``) on ``client``.

    The runs of each method are cut into batches (:func:`group_runs`), one task each; a
    case's runs are written to its folder (one chunk file) once all of them are answered,
    so an interrupted benchmark keeps every case it finished. ``on_runs(k)`` is called as
    ``k`` runs finish. A run that raised is reported after the others are written:
    :class:`~eeso.scenario.ScenarioError` or :class:`~eeso.sweep.SweepError` naming the
    case and the method.

    Returns ``{case id: {run id: metrics}}`` for the cases whose runs were all run now (the
    rows just written, so that they need not be read back).
    """
    from distributed import as_completed

    with ExitStack() as stack:
        pending = [_open(stack, case, sweep, path, backend) for case, sweep, path in cases]
        pending = [p for p in pending if p.todo]
        futures: dict[Any, tuple[int, list[CaseRuns]]] = {}
        attempt = uuid.uuid4().hex[:8]  # task keys unique to this call (as a sweep's)
        methods = pending[0].sweep.controllers if pending else ()
        order = {id(p): i for i, p in enumerate(pending)}
        tasks = [(k, batch) for k in range(len(methods))
                 for batch in group_runs([(p, p.case.scenario) for p in pending if k in p.todo])]  # fmt: skip
        # a batch's every method before the next batch: its cases finish (and are written)
        # while the others run
        tasks.sort(key=lambda task: (order[id(task[1][0])], task[0]))
        run = carried_task(batch_task, capture())  # the user's members, for process workers
        for n, (k, batch) in enumerate(tasks):
            fut = client.submit(run, [p.case.scenario for p in batch], methods[k],
                                backend, key=f"eeso-bench-{methods[k]}-{attempt}-{n}",
                                retries=2)  # fmt: skip
            futures[fut] = (k, batch)
        try:
            for fut in as_completed(list(futures), loop=client.loop):
                k, batch = futures.pop(fut)
                if fut.status != "finished":
                    _lost(fut, batch, methods[k])
                for p, value in zip(batch, fut.result(), strict=True):
                    if p.answer(k, value):
                        p.write()
                        p.store.log("finish", computed=len(p.rows), failed=len(p.errors))
                fut.release()
                if on_runs:
                    on_runs(len(batch))
        finally:
            for fut in futures:
                fut.cancel()
    _report([(p, k, err) for p in pending for k, err in sorted(p.errors.items())])
    return {p.case.id: p.rows for p in pending if p.whole}


def _open(stack: ExitStack, case: Case, sweep: Sweep, path: Path, backend: str) -> CaseRuns:
    """The case's folder opened (locked, bad files set aside) with the runs it lacks."""
    store = SweepStore(path)
    stack.enter_context(store.lock())
    store.open(sweep, backend)
    done = store.done_run_ids(sweep.n_runs)
    for message in store.set_aside:
        store.log("set_aside", message=message)
    todo = set(range(sweep.n_runs)) - {int(i) for i in done}
    if todo:
        store.log("start", n_runs=sweep.n_runs, done=sweep.n_runs - len(todo), todo=len(todo),
                  backend=backend)  # fmt: skip
    return CaseRuns(case=case, sweep=sweep, store=store, todo=todo,
                    whole=len(todo) == sweep.n_runs)  # fmt: skip


def _lost(fut: Any, batch: list[CaseRuns], method: str) -> None:
    """A task that did not finish (its worker died, the scheduler lost it): SweepError."""
    try:
        err: BaseException | None = fut.exception()
    except BaseException as lost:  # noqa: BLE001 - cancelled: the scheduler lost the task
        err = lost
    ids = ", ".join(p.case.id for p in batch)
    raise SweepError(f"runs of cases {ids} (method {method}) failed: {type(err).__name__}: {err}")


def _report(failed: list[tuple[CaseRuns, int, BaseException]]) -> None:
    """Raise for the runs that failed, each named by its case and method (nothing if none)."""
    if not failed:
        return
    scenario = all(isinstance(e, ScenarioError) for _, _, e in failed)
    lines = [f"case {p.case.id}, method {p.sweep.controllers[k]}: "
             + (str(e) if scenario else f"{type(e).__name__}: {e}") for p, k, e in failed]  # fmt: skip
    more = f" (and {len(lines) - 3} more)" if len(lines) > 3 else ""
    text = "; ".join(lines[:3]) + more
    if scenario:
        raise ScenarioError(text)
    raise SweepError(f"{len(lines)} run{'s' if len(lines) > 1 else ''} failed: {text}")


__all__ = ["MAX_BATCH", "CaseRuns", "batch_key", "batch_task", "group_runs", "run_cases"]
