"""Where one robot's paper episode spends its time, stage by stage (thread CPU time).

One run of the compiled engine is: the inputs (:class:`eeso.sim.inputs.InputStream`,
NumPy, shared with the NumPy engine so both engines see the same numbers), the compiled
loop (one block of one lane), then, with the series, the trace assembly
(:func:`eeso.sim.trace_build.finish_trace`) and the :class:`eeso.Result`. Each stage is
timed alone (best of ``--repeats``, ``time.thread_time``: the CPU time of this thread, so
another process's load inflates it less than wall time), beside the whole
``eeso.sim.simulate_metrics`` and ``eeso.simulate`` calls and a floor for the inputs: NumPy's
``sin`` over as many values as the inputs evaluate transcendentally (reference ``sin`` and
``cos``, ``d_v`` and ``d_w`` at the ``2 P + 1`` RK4 stage times, the reference heading's
``arctan2``). The whole calls are also timed in wall time (best of ``--repeats``).

    python benchmarks/bench_one_robot.py            # 20 s paper episode
    python benchmarks/bench_one_robot.py --quick    # 2 s
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402
from machine import describe  # noqa: E402

import eeso  # noqa: E402
from eeso.metrics import metrics_row  # noqa: E402
from eeso.sim import layout as L  # noqa: E402
from eeso.sim import numba_engine as NE  # noqa: E402
from eeso.sim import simulate_metrics  # noqa: E402
from eeso.sim.compiled import shells  # noqa: E402
from eeso.sim.inputs import InputStream  # noqa: E402
from eeso.sim.plan import build_plan  # noqa: E402
from eeso.sim.result import Result  # noqa: E402
from eeso.sim.trace_build import Recorder  # noqa: E402


def _best(
    fn: Callable[[], Any], repeats: int, clock: Callable[[], float] = time.thread_time
) -> float:
    times = []
    for _ in range(repeats):
        t0 = clock()
        fn()
        times.append(clock() - t0)
    return min(times)


def stages(duration: float, repeats: int) -> dict[str, float]:
    """Seconds (thread CPU, best of ``repeats``) of each stage of one paper episode."""
    sc = eeso.load_scenario(overrides={"simulation.duration": duration,
                                       "simulation.steady_state_from": duration / 4})  # fmt: skip
    plan = build_plan([sc], None)
    chunks = list(InputStream(plan).chunks())
    advance = shells(plan.controller).advance["serial"]
    cfg = (int(plan.n_steps), float(plan.ts), float(plan.h), int(plan.plant_steps),
           int(plan.delay), float(plan.divergence_threshold**2),
           float(plan.steady_state_from), float(plan.controller.output_weight))  # fmt: skip

    def loop(record: bool) -> Recorder:
        G = L.work_array(plan)
        ring = np.empty((plan.delay + 1, 3, 1))
        ring[:] = plan.initial.T[None, :3]
        recorder = Recorder(plan, 1, record)
        for chunk in chunks:
            rec, rows = recorder.chunk(chunk.k0, chunk.ref)
            advance(chunk.k0, chunk.size, G, ring, rec, rows, chunk.table[:, :, 0], cfg)
        return recorder

    eeso.simulate(sc, backend="numba")  # compile or load
    trace, metrics = NE.run(plan, 1, True)
    assert trace is not None
    recorded = loop(True)
    div = np.full(1, -1, dtype=np.int64)
    n_t = plan.n_steps + 1
    values = np.linspace(0.0, duration, n_t * (2 + 2 * (2 * plan.plant_steps + 1) + 1))
    return {
        "inputs (InputStream, NumPy)": _best(lambda: list(InputStream(plan).chunks()), repeats),
        "  floor: np.sin over the inputs' transcendental values": _best(
            lambda: np.sin(values), repeats
        ),
        "compiled loop, metrics only": _best(lambda: loop(False), repeats),
        "compiled loop, recording the series": _best(lambda: loop(True), repeats),
        "trace assembly (finish_trace)": _best(lambda: recorded.trace(div), repeats),
        "Result.from_trace (copies)": _best(
            lambda: Result.from_trace(trace, 0, metrics_row(metrics, 0), "eeso", duration / 4),
            repeats,
        ),
        "Result.from_trace (views, as eeso.simulate)": _best(
            lambda: Result.from_trace(
                trace, 0, metrics_row(metrics, 0), "eeso", duration / 4, copy=False
            ),
            repeats,
        ),
        "whole: eeso.sim.simulate_metrics": _best(
            lambda: simulate_metrics(sc, backend="numba"), repeats
        ),
        "whole: eeso.simulate (series)": _best(lambda: eeso.simulate(sc, backend="numba"), repeats),
        "whole, wall clock: eeso.sim.simulate_metrics": _best(
            lambda: simulate_metrics(sc, backend="numba"), repeats, time.perf_counter
        ),
        "whole, wall clock: eeso.simulate (series)": _best(
            lambda: eeso.simulate(sc, backend="numba"), repeats, time.perf_counter
        ),
    }


def main(argv: list[str] | None = None) -> dict[str, float]:
    """Print (and return) the stages' seconds."""
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--duration", type=float, default=20.0, help="episode length [s]")
    ap.add_argument("--repeats", type=int, default=15, help="runs per stage (best)")
    ap.add_argument("--quick", action="store_true", help="2 s episode, 3 repeats")
    a = ap.parse_args(argv)
    if a.quick:
        a.duration, a.repeats = 2.0, 3
    if a.duration <= 0 or a.repeats < 1:
        ap.error("--duration must be > 0 and --repeats >= 1")
    print(f"machine: {describe()}")
    out = stages(a.duration, a.repeats)
    n_t = int(round(a.duration * 1000)) + 1
    print(f"one paper episode ({a.duration:g} s, {n_t} samples), thread CPU, best of {a.repeats}:")
    for name, sec in out.items():
        print(f"  {name:56s} {sec * 1e3:8.2f} ms  {sec / n_t * 1e6:7.3f} us/sample")
    return out


if __name__ == "__main__":
    main(sys.argv[1:])
