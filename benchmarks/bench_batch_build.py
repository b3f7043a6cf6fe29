"""Benchmark building a batch: ``eeso.sim.batch_plan`` vs one scenario per robot.

Times how long :func:`eeso.simulate_batch` spends before the engine starts, for N Monte
Carlo draws of seven numeric keys (initial pose, ``robot.l``, ``controller.kp``,
``observer.bandwidth``, ``disturbance.v.amplitude``; every value distinct): the fast route
(:func:`eeso.sim.batch_plan`) against the per-scenario route
(``build_plan(expand_vary(...))``), and checks that both give the same Plan.

    python benchmarks/bench_batch_build.py                    # N = 1e3, 1e4, 1e5 (fast route)
    python benchmarks/bench_batch_build.py --slow 1000,10000  # also the slow route at these N
    python benchmarks/bench_batch_build.py --sizes 1000 --json out.json

Options: ``--sizes N,...`` (default 1000,10000,100000), ``--slow N,...`` (sizes at which
to time the per-scenario route too and compare the Plans; default 1000; it takes about
1.3-2 ms per robot), ``--repeats K`` (fast-route repeats, median; default 3),
``--json PATH`` (also write the numbers).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import time
from typing import Any

import numpy as np

import eeso
from eeso.sim import batch_plan, build_plan, expand_vary


def draws(n: int, seed: int = 0) -> dict[str, np.ndarray]:
    """N Monte Carlo draws of the seven benchmarked keys."""
    rng = np.random.default_rng(seed)
    return {
        "initial.x": rng.uniform(-3.0, 3.0, n),
        "initial.y": rng.uniform(-3.0, 3.0, n),
        "initial.phi": rng.uniform(-np.pi, np.pi, n),
        "robot.l": rng.uniform(0.8, 1.2, n),
        "controller.kp": rng.uniform(80.0, 120.0, n),
        "observer.bandwidth": rng.uniform(20.0, 40.0, n),
        "disturbance.v.amplitude": rng.uniform(0.0, 2.0, n),
    }


def same(a: Any, b: Any) -> bool:
    """Exact equality of two Plans (arrays: dtype, shape and every value)."""
    if dataclasses.is_dataclass(a):
        return type(a) is type(b) and all(
            same(getattr(a, f.name), getattr(b, f.name)) for f in dataclasses.fields(a) if f.init
        )
    if isinstance(a, tuple):
        return isinstance(b, tuple) and len(a) == len(b) and all(map(same, a, b))
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return (
            isinstance(a, np.ndarray)
            and isinstance(b, np.ndarray)
            and a.dtype == b.dtype
            and a.shape == b.shape
            and bool(np.array_equal(a, b))
        )
    return type(a) is type(b) and bool(a == b)


def main(argv: list[str] | None = None) -> list[dict[str, Any]]:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--sizes", default="1000,10000,100000")
    ap.add_argument("--slow", default="1000")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    sizes = [int(float(s)) for s in args.sizes.split(",") if s]
    slow = {int(float(s)) for s in args.slow.split(",") if s}
    sc = eeso.load_scenario()
    rows = []
    for n in sorted(set(sizes) | slow):
        vary = draws(n)
        times = []
        for _ in range(max(1, args.repeats)):
            t0 = time.perf_counter()
            plan = batch_plan(sc, vary)
            times.append(time.perf_counter() - t0)
        row: dict[str, Any] = {"n": n, "fast_s": statistics.median(times)}
        if n in slow:
            t0 = time.perf_counter()
            ref = build_plan(expand_vary(sc, vary))
            row["slow_s"] = time.perf_counter() - t0
            row["same_plan"] = same(plan, ref)
        rows.append(row)
        extra = (
            f"  per-scenario {row['slow_s']:8.2f} s  same Plan: {row['same_plan']}"
            if "slow_s" in row
            else ""
        )
        print(f"N = {n:>7}: batch_plan {row['fast_s']:7.3f} s{extra}", flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=2)
    return rows


if __name__ == "__main__":
    main()
