"""Writing a run's series (``eeso run --out``) against simulating the same run (issue 26).

One paper run of ``--samples`` samples (default 2e6: 2000 s at 1 kHz), measured side by side
in one run, best of ``--repeats``:

- ``simulate_metrics``: the simulation alone, no series kept (the yardstick);
- ``eeso.simulate``: the simulation with its series in memory;
- ``simulate_to_csv``: the series streamed to CSV by the compiled formatter;
- the CSV writer before issue 26 (each chunk through ``DataFrame.to_csv(float_format=
  "%.10g")``), on ``--old-samples`` samples and scaled to ``--samples`` (it is linear; the
  full size takes minutes);
- ``simulate_to_parquet``, float64 (every value exact) and float32.

Each case prints its seconds, its ratio to the simulation alone and to the simulation with
its series, and the file's bytes per sample. The old and new CSV files of the short run are
compared byte for byte first.

    python benchmarks/bench_series.py            # 2e6 samples, best of 3
    python benchmarks/bench_series.py --quick    # 2e4 samples, best of 1
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from machine import cpu, describe  # noqa: E402

import eeso  # noqa: E402
from eeso.sim import Result, simulate_metrics, simulate_to_csv, simulate_to_parquet  # noqa: E402
from eeso.sim.backends import get_backend  # noqa: E402
from eeso.sim.plan import build_plan  # noqa: E402


def old_csv(sc: Any, path: Path) -> None:
    """The streamed CSV writer as it was: every chunk through pandas' ``to_csv``."""
    plan = build_plan([sc])
    with open(path, "w", newline="") as f:
        first = [True]

        def sink(trace: Any) -> None:
            part = Result.from_trace(trace, 0, {}, plan.controller.name).to_pandas()
            part.to_csv(f, header=first[0], index=False, float_format="%.10g")
            first[0] = False

        get_backend("numba")(plan, 1, True, sink)


def _scenario(samples: int) -> Any:
    duration = (samples - 1) * 1e-3
    return eeso.load_scenario(overrides={"simulation.duration": duration,
                                         "simulation.steady_state_from": duration / 4})  # fmt: skip


def _best(fn: Callable[[], Any], repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Run the benchmark; print a table and return (with ``--json``, write) its figures."""
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--quick", action="store_true", help="2e4 samples, one repeat")
    ap.add_argument("--samples", type=int, default=2_000_000, help="samples of the run")
    ap.add_argument("--old-samples", type=int, default=200_000,
                    help="samples of the old CSV writer's run (scaled to --samples)")  # fmt: skip
    ap.add_argument("--repeats", type=int, default=3, help="runs per case (best)")
    ap.add_argument("--no-memory", action="store_true",
                    help="skip eeso.simulate (the series in memory: 0.6 GB at 2e6 samples)")  # fmt: skip
    ap.add_argument("--json", default=None, help="also write the figures here")
    a = ap.parse_args(argv)
    if a.quick:
        a.samples, a.old_samples, a.repeats = 20_001, 20_001, 1
    if min(a.samples, a.old_samples) < 1000 or a.repeats < 1:
        ap.error("--samples and --old-samples must be >= 1000, --repeats >= 1")
    sc, short = _scenario(a.samples), _scenario(min(a.old_samples, a.samples))
    tmp = Path(tempfile.mkdtemp(prefix="bench_series_"))
    warm = _scenario(2001)
    simulate_metrics(warm)
    eeso.simulate(warm)
    simulate_to_csv(warm, tmp / "w.csv")
    simulate_to_parquet(warm, tmp / "w.parquet")  # compile / load every kernel first

    old_csv(short, tmp / "old.csv")
    simulate_to_csv(short, tmp / "new.csv")
    if (tmp / "old.csv").read_bytes() != (tmp / "new.csv").read_bytes():
        raise SystemExit("the new CSV writer's file differs from the old one's")

    print(f"series of {a.samples} samples (paper scenario, 1 kHz), best of {a.repeats}; "
          f"{describe()}")  # fmt: skip
    cases: list[tuple[str, Callable[[], Any], Path | None, float]] = [
        ("simulate_metrics (no series)", lambda: simulate_metrics(sc), None, 1.0),
    ]
    if not a.no_memory:
        cases.append(("eeso.simulate (series in memory)", lambda: eeso.simulate(sc), None, 1.0))
    cases += [
        ("simulate_to_csv (compiled formatter)", lambda: simulate_to_csv(sc, tmp / "a.csv"),
         tmp / "a.csv", 1.0),
        (f"old CSV writer (pandas; {short.simulation.n_steps + 1} samples, scaled)",
         lambda: old_csv(short, tmp / "b.csv"), tmp / "b.csv",
         a.samples / (short.simulation.n_steps + 1)),
        ("simulate_to_parquet, float64", lambda: simulate_to_parquet(sc, tmp / "a.parquet"),
         tmp / "a.parquet", 1.0),
        ("simulate_to_parquet, float32",
         lambda: simulate_to_parquet(sc, tmp / "b.parquet", precision="float32"),
         tmp / "b.parquet", 1.0),
    ]  # fmt: skip
    rows: list[dict[str, Any]] = []
    base = mem = float("nan")
    print(f"  {'case':56s} {'seconds':>9s} {'x sim':>7s} {'x sim+series':>12s} {'B/sample':>9s}")
    for name, fn, path, scale in cases:
        sec = _best(fn, a.repeats) * scale
        base = sec if name.startswith("simulate_metrics") else base
        mem = sec if name.startswith("eeso.simulate") else mem
        size = path.stat().st_size / (a.samples / scale) if path is not None else float("nan")
        rows.append({"case": name, "seconds": sec, "x_simulation": sec / base,
                     "x_simulation_with_series": sec / mem, "bytes_per_sample": size})  # fmt: skip
        print(f"  {name:56s} {sec:9.3f} {sec / base:7.2f} {sec / mem:12.2f} {size:9.1f}",
              flush=True)  # fmt: skip
        if path is not None:
            path.unlink()
    old = next(r for r in rows if r["case"].startswith("old CSV"))
    new = next(r for r in rows if r["case"].startswith("simulate_to_csv"))
    print(f"  new CSV writer: {old['seconds'] / new['seconds']:.1f}x faster than the old one "
          "(same bytes)")  # fmt: skip
    out = {"samples": a.samples, "machine": cpu(), "load": os.getloadavg(), "cases": rows}
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=2))
    return out


if __name__ == "__main__":
    main(sys.argv[1:])
