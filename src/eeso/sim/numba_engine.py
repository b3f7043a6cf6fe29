"""The compiled engine: the sampled loop of :mod:`eeso.sim.loop`, compiled and batched over robots.

The driver here prepares the work array (:func:`eeso.sim.layout.work_array`), streams the
input tables (:class:`eeso.sim.inputs.InputStream`, the NumPy engine's very inputs) through the compiled shell
(the method's ``advance`` of :func:`eeso.sim.compiled.shells`) and assembles the trace and the metrics. Outputs: the
full record (every ``every``-th sample) and, always, the streaming metric accumulators of
:mod:`eeso.sim.streaming`, whose memory does not depend on the number of steps.
:func:`warmup` compiles (or loads from the disk cache) the common variants.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable

import numpy as np

from eeso._types import FloatArray
from eeso.sim import layout as L
from eeso.sim import streaming as ST
from eeso.sim import trig
from eeso.sim.compiled import BLOCK, shells
from eeso.sim.inputs import InputStream
from eeso.sim.jit import scalar
from eeso.sim.loop import finished
from eeso.sim.plan import Plan
from eeso.sim.trace import Trace
from eeso.sim.trace_build import Recorder


def run(
    plan: Plan,
    every: int = 1,
    record: bool = True,
    sink: Callable[[Trace], None] | None = None,
) -> tuple[Trace | None, dict[str, FloatArray]]:
    """Simulate ``plan`` on the compiled shells: the trace and the streamed metrics.

    Arguments and results as in :func:`~eeso.sim.numpy_engine.run_numpy_full`, whose
    results these match.
    """
    n = plan.n
    w_out = float(plan.controller.output_weight)
    G = L.work_array(plan)
    ring = np.empty((plan.delay + 1, 3, n))
    ring[:] = plan.initial.T[None, :3]
    recorder = Recorder(plan, every, record, sink)
    advance = shells(plan.controller, plan.plant).advance[_variant(n)]
    cfg = (int(plan.n_steps), float(plan.ts), float(plan.h), int(plan.plant_steps),
           int(plan.delay), float(plan.divergence_threshold**2),
           float(plan.steady_state_from), w_out)  # fmt: skip
    for chunk in InputStream(plan).chunks():
        rec, rows = recorder.chunk(chunk.k0, chunk.ref)
        table = chunk.table[:, :, 0] if chunk.table.shape[2] == 1 else chunk.table  # shared
        advance(chunk.k0, chunk.size, G, ring, rec, rows, table, cfg)
        recorder.flush(G[L.W_DIV].astype(np.int64))
        if np.all(finished(G, slice(None), chunk.k0 + chunk.size - 1, plan.n_steps)):
            break  # every robot diverged (or the horizon): the NumPy engine stops here too
    div = G[L.W_DIV].astype(np.int64)
    metrics = ST.finalize(ST.metric_block(G), div, plan.ts, plan.convergence_tolerance)
    return recorder.trace(div), metrics


def _variant(n: int) -> str:
    """The compiled shell for ``n`` robots: one block, or blocks over the cores.

    One robot runs the block shell with a single lane: a dedicated one-robot shell (no
    block copy, no lane loops, the same kernels) measured no faster (BENCHMARKS.md).
    """
    return "parallel" if n > BLOCK else "serial"


# the engine's trigonometry, callable from user njit code (and from Python)
fast_sin, fast_cos = scalar(trig.fast_sin), scalar(trig.fast_cos)


def run_numba(plan: Plan) -> Trace:
    """Simulate ``plan`` with the compiled engine and return its :class:`Trace`."""
    trace, _ = run(plan, 1, True)
    assert trace is not None
    return trace


def run_numba_series(plan: Plan, every: int = 1) -> tuple[Trace, dict[str, FloatArray]]:
    """The trace at every ``every``-th sample and the metrics of the full-rate run.

    A decimated trace's ``diverged_step`` counts its own (decimated) samples.
    """
    if every < 1:
        raise ValueError(f"every must be an integer >= 1; got {every!r}")
    trace, metrics = run(plan, int(every), True)
    assert trace is not None
    return trace, metrics


def run_numba_metrics(plan: Plan) -> dict[str, FloatArray]:
    """Metrics only (as :func:`eeso.metrics.metric_arrays`), streamed.

    No time series is stored, so memory does not grow with the number of steps.
    """
    return run(plan, 1, False)[1]


def warmup() -> float:
    """Compile (or load from the disk cache) the engine's common variants; return seconds taken."""
    from eeso.scenario import load_scenario
    from eeso.sim.plan import build_plan

    t0 = time.perf_counter()
    sc = load_scenario(overrides={"simulation.duration": 0.01, "simulation.steady_state_from": 0.0})
    for ctrl in ("eeso", "ideal"):
        plan = build_plan([sc], ctrl)
        run_numba(plan)  # one robot
        run_numba_metrics(_replace_n(plan, 2))  # one block
        run_numba_metrics(_replace_n(plan, BLOCK + 1))  # parallel blocks
    return time.perf_counter() - t0


def _replace_n(plan: Plan, n: int) -> Plan:
    return dataclasses.replace(plan, n=n, initial=np.repeat(plan.initial, n, axis=0))


__all__ = [
    "BLOCK",
    "fast_cos",
    "fast_sin",
    "run",
    "run_numba",
    "run_numba_metrics",
    "run_numba_series",
    "warmup",
]
