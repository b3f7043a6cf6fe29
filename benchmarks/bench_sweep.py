"""Time ``eeso sweep``: a Monte Carlo sweep beside one ``simulate_batch`` call over the same runs.

    python benchmarks/bench_sweep.py                  # 20 000 paper episodes (20 s), 2 workers
    python benchmarks/bench_sweep.py --quick          # 400 runs of 0.5 s: a harness check
    python benchmarks/bench_sweep.py --runs 5000 --duration 5 --workers 2 --json out.json

The sweep draws the start pose of the paper scenario (``initial.x``, ``initial.y``,
``initial.phi``) ``--runs`` times. Measured in the same session, in this order: the plain
alternative, ``eeso.simulate_batch`` over every run in one call in this process (the
floor: no scheduler, no files); ``eeso.sweep.run_sweep`` into a fresh folder on an embedded
cluster of worker processes (what ``eeso sweep`` runs) and of threads; and a resume of the
finished folder (nothing to run). Each ratio is the sweep's time over the plain call's.
The sweep's metrics are compared with the plain call's, cell by cell: they must be equal
bit for bit. Run it twice: the first run may compile the engine (Numba's disk cache).
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

import eeso
from eeso.metrics import BOOL_METRICS, METRIC_NAMES
from eeso.sweep import build_sweep, load_results, run_sweep
from eeso.sweep.schema import Normal, Uniform

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import describe  # noqa: E402

RANDOM = {
    "initial.x": Uniform(dist="uniform", low=-3.0, high=3.0),
    "initial.y": Uniform(dist="uniform", low=-3.0, high=3.0),
    "initial.phi": Normal(dist="normal", mean=0.0, std=0.5),
}


def same(a: Any, b: Any) -> bool:
    """Every metric equal bit for bit (NaN where both are NaN)."""
    for m in METRIC_NAMES:
        x, y = np.asarray(a[m]), np.asarray(b[m])
        if m in BOOL_METRICS:
            if not np.array_equal(x.astype(bool), y.astype(bool)):
                return False
        elif not np.array_equal(x.astype(float), y.astype(float), equal_nan=True):
            return False
    return True


def main(argv: list[str] | None = None) -> dict[str, Any]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=20_000)
    ap.add_argument("--duration", type=float, default=20.0, help="simulation.duration [s]")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--quick", action="store_true", help="400 runs of 0.5 s")
    ap.add_argument("--json", type=Path, default=None, help="also write the numbers here")
    args = ap.parse_args(argv)
    if args.quick:
        args.runs, args.duration = 400, 0.5
    keys = {"simulation.duration": args.duration,
            "simulation.steady_state_from": args.duration / 2}  # fmt: skip
    base = eeso.load_scenario(overrides=keys)
    sweep = build_sweep(base, random=RANDOM, samples=args.runs, seed=0)
    print(f"{describe()}\nMonte Carlo sweep: {args.runs} runs of {args.duration} s "
          f"(paper scenario, random start), {args.workers} workers")  # fmt: skip
    vary = sweep.values(np.arange(sweep.n_runs))
    eeso.simulate_batch(base, vary={k: v[:40] for k, v in vary.items()})  # compiled code loaded
    t = time.perf_counter()
    plain = eeso.simulate_batch(base, vary=vary, controller="eeso")
    t_plain = time.perf_counter() - t
    print(f"simulate_batch, one call, this process:     {t_plain:7.2f} s   1.00")
    work = Path(tempfile.mkdtemp(prefix="eeso-bench-sweep-"))
    rows: dict[str, float] = {"simulate_batch": t_plain}
    identical = True
    try:
        for label, processes in (("run_sweep, worker processes", True),
                                 ("run_sweep, worker threads", False)):  # fmt: skip
            out = work / label.split()[-1]
            t = time.perf_counter()
            run_sweep(sweep, out, workers=args.workers, processes=processes)
            rows[label] = time.perf_counter() - t
            identical &= same(load_results(out), plain)
            print(f"{label + ':':44s}{rows[label]:7.2f} s   {rows[label] / t_plain:.2f}")
        t = time.perf_counter()
        rep = run_sweep(sweep, work / "processes", workers=args.workers)
        rows["resume, nothing to run"] = time.perf_counter() - t
        assert rep.computed == 0
        print(f"{'resume of the finished folder:':44s}{rows['resume, nothing to run']:7.2f} s")
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print(f"metrics of the sweep and of simulate_batch identical bit for bit: {identical}")
    result = {"machine": describe(), "runs": args.runs, "duration": args.duration,
              "workers": args.workers, "seconds": rows, "identical": identical,
              "ratios": {k: v / t_plain for k, v in rows.items()}}  # fmt: skip
    if args.json:
        args.json.write_text(json.dumps(result, indent=2) + "\n")
    if not identical:
        sys.exit("the sweep's metrics differ from simulate_batch's")
    return result


if __name__ == "__main__":
    main()
