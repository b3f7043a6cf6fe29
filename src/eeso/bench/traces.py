"""The series behind the leaderboard's trajectory panels: each family's first case, every method.

They are run on the benchmark's Dask workers (which already hold the compiled engine) and
kept in ``OUT/traces.npz`` (heading point and reference, every :data:`STRIDE`-th sample),
so a resumed benchmark draws them again without running anything.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from eeso._io import write_atomic
from eeso.bench.suite import Case, Suite
from eeso.scenario import Scenario
from eeso.sim.carry import capture, carried_task

if TYPE_CHECKING:
    from distributed import Client

    from eeso.sim.result import Result

STRIDE = 10  # samples between two drawn points: 2 001 points for the paper's 20 s at 1 kHz
FILE = "traces.npz"
#: ``{family: {method: {"heading": (T, 2), "reference": (T, 2)}}}``
Traces = dict[str, dict[str, dict[str, np.ndarray]]]


def shown_cases(suite: Suite) -> dict[str, Case]:
    """The case drawn for each family: its first one."""
    out: dict[str, Case] = {}
    for c in suite.cases:
        out.setdefault(c.family, c)
    return out


def thin(result: Result) -> dict[str, np.ndarray]:
    """The heading point and the reference position of a run, every ``STRIDE``-th sample."""
    return {
        "heading": np.ascontiguousarray(result.heading[::STRIDE]),
        "reference": np.ascontiguousarray(result.reference[::STRIDE, :2]),
    }


def trace_task(scenario: Scenario, method: str, backend: str) -> dict[str, np.ndarray]:
    """The task run on a worker: one run with its series, thinned."""
    from eeso.api import simulate

    return thin(simulate(scenario, controller=method, backend=backend))


def compute_traces(client: Client, suite: Suite, methods: Sequence[str], backend: str) -> Traces:
    """Run every method on each family's first case on ``client``; the thinned series."""
    cases = shown_cases(suite)
    task = carried_task(trace_task, capture())  # the user's members, for process workers
    futures: dict[tuple[str, str], Any] = {
        (family, m): client.submit(task, case.scenario, m, backend, pure=False)
        for family, case in cases.items()
        for m in methods
    }
    values = client.gather(list(futures.values()))
    out: Traces = {}
    for (family, m), value in zip(futures, values, strict=True):
        out.setdefault(family, {})[m] = value
    return out


def save_traces(path: Path, traces: Traces) -> None:
    """Write ``traces`` as one ``.npz`` (keys ``family/method/heading`` and ``.../reference``)."""
    arrays = {
        f"{family}/{m}/{name}": a
        for family, per in traces.items()
        for m, series in per.items()
        for name, a in series.items()
    }

    def write(tmp: Path) -> None:
        with tmp.open("wb") as f:
            np.savez(f, **arrays)  # type: ignore[arg-type]

    write_atomic(path, write)


def load_traces(path: Path, suite: Suite, methods: Sequence[str]) -> Traces | None:
    """The traces of ``path`` when it holds every family and method; None otherwise."""
    try:
        with np.load(path) as data:
            arrays = {k: data[k] for k in data.files}
    except (OSError, ValueError):
        return None
    out: Traces = {}
    for family in shown_cases(suite):
        for m in methods:
            keys = [f"{family}/{m}/{name}" for name in ("heading", "reference")]
            if not all(k in arrays for k in keys):
                return None
            out.setdefault(family, {})[m] = {
                "heading": arrays[keys[0]],
                "reference": arrays[keys[1]],
            }
    return out


__all__ = [
    "FILE",
    "STRIDE",
    "Traces",
    "compute_traces",
    "load_traces",
    "save_traces",
    "shown_cases",
    "thin",
    "trace_task",
]
