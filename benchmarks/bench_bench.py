"""Time ``eeso bench``: the standard suite with every registered method, end to end and by phase.

    python benchmarks/bench_bench.py            # the standard suite, 2 workers
    python benchmarks/bench_bench.py --quick    # 3 cases of 2 s: a harness check
    python benchmarks/bench_bench.py --docs     # also write docs/bench.md and its figures

First the alternative a user would otherwise write, every case x method through
``eeso.simulate_batch`` in this process, one after the other (the plain loop; run once
before it is timed, so that the compiled code is loaded). Then, each as a ratio to the plain
loop: the command end to end (``eeso bench --out DIR``, a fresh folder, a subprocess, with
threads and with ``--processes``), in this process the runs on the embedded cluster
(``eeso.bench.run_bench`` without and with the trajectory series), a resume of the finished
folder, and the leaderboard. The benchmark's metrics are compared with the plain loop's, cell
by cell. Run it twice: the first run may compile the engine (Numba's disk cache).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from eeso.bench import load_suite, resolve_methods, run_bench, standard_suite, write_leaderboard
from eeso.bench.suite import Suite
from eeso.metrics import METRIC_NAMES

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from machine import describe  # noqa: E402

QUICK = """[suite]
name = "quick"
version = "0"
[[case]]
id = "a"
family = "f"
description = "paper, 2 s"
overrides = { "simulation.duration" = 2.0, "simulation.steady_state_from" = 1.0 }
[[case]]
id = "b"
family = "g"
description = "noisy, 2 s"
overrides = { "simulation.duration" = 2.0, "simulation.steady_state_from" = 1.0, "sensor.noise_std" = [0.01, 0.01, 0.0] }
[[case]]
id = "c"
family = "g"
description = "delayed, 2 s"
overrides = { "simulation.duration" = 2.0, "simulation.steady_state_from" = 1.0, "sensor.delay_samples" = 3 }
"""


def serial(suite: Suite, methods: tuple[str, ...]) -> dict[tuple[str, str], dict[str, float]]:
    """Every case x method through eeso.simulate_batch, one after the other, in this process."""
    from eeso.sim import simulate_batch

    out = {}
    for c in suite.cases:
        for m in methods:
            row = simulate_batch(c.scenario, vary={}, controller=m).iloc[0]
            out[(c.id, m)] = {k: row[k] for k in METRIC_NAMES}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="3 short cases (harness check)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--docs", action="store_true", help="write docs/bench.md and its figures")
    ap.add_argument("--skip-serial", action="store_true", help="do not time the serial loop")
    args = ap.parse_args()
    work = Path(tempfile.mkdtemp(prefix="eeso-bench-"))
    if args.quick:
        (work / "quick.toml").write_text(QUICK)
        suite, suite_arg = load_suite(work / "quick.toml"), [str(work / "quick.toml")]
    else:
        suite, suite_arg = standard_suite(), []
    methods = resolve_methods()
    n = len(suite.cases) * len(methods)
    load = os.getloadavg()[0]
    print(f"{describe()}\n{suite.name} v{suite.version}: {len(suite.cases)} cases x "
          f"{len(methods)} methods = {n} runs, {args.workers} workers; load average {load:.1f} "
          f"on {os.cpu_count()} cores")  # fmt: skip

    if not args.skip_serial:
        serial(suite, methods)  # loads every method's compiled code
    t = time.perf_counter()
    ref = serial(suite, methods) if not args.skip_serial else {}
    t_serial = time.perf_counter() - t
    rows: list[tuple[str, float]] = []
    for label, extra in (("threads (default)", []), ("--processes", ["--processes"])):
        folder = work / ("cli" + "".join(extra))
        t = time.perf_counter()
        cmd = [sys.executable, "-m", "eeso", "bench", *suite_arg, "--out", str(folder),
               "--workers", str(args.workers), "--no-progress", *extra]  # fmt: skip
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
        rows.append((f"eeso bench --out DIR, {label}, end to end", time.perf_counter() - t))
        if proc.returncode != 0:
            sys.exit(f"eeso bench failed ({proc.returncode}):\n{proc.stderr}")
    out = work / "cli"
    t = time.perf_counter()
    bare = run_bench(suite, work / "bare", methods=methods, workers=args.workers,
                     processes=False, traces=False)  # fmt: skip
    rows.append(("runs alone (run_bench, threads, no trajectory series)", time.perf_counter() - t))
    lib = work / "lib"
    t = time.perf_counter()
    report = run_bench(suite, lib, methods=methods, workers=args.workers, processes=False)
    rows.append(("runs and trajectory series (run_bench, threads)", time.perf_counter() - t))
    t = time.perf_counter()
    again = run_bench(suite, lib, methods=methods, workers=args.workers, processes=False)
    rows.append(("resume of the finished folder (nothing to run)", time.perf_counter() - t))
    assert again.computed == 0 and again.results.equals(report.results)
    assert bare.results.equals(report.results)
    t = time.perf_counter()
    write_leaderboard(lib, suite, report.results, traces=report.traces, version="bench")
    rows.append(("leaderboard, four figures", time.perf_counter() - t))
    if not args.skip_serial:
        rows.append(("plain loop: every case x method through simulate_batch", t_serial))
    for label, seconds in rows:
        ratio = f"{seconds / t_serial:6.2f}" if not args.skip_serial else "     -"
        print(f"  {label:60s} {seconds:7.2f} s  {ratio}  ({1e3 * seconds / n:5.1f} ms per run)")
    if not args.skip_serial:
        got = report.results.set_index(["case", "method"])
        worst = 0.0
        for key, metrics in ref.items():
            for k, v in metrics.items():
                a, b = float(got.loc[key, k]), float(v)
                if not (np.isnan(a) and np.isnan(b)) and a != b:
                    worst = max(worst, abs(a - b) / max(abs(b), 1e-300))
        print(f"  (ratio: to the plain loop; metrics of the benchmark and the plain loop "
              f"identical: {worst == 0.0}, worst relative difference {worst:.1e})")  # fmt: skip

    if args.docs:
        write_docs(out)
    shutil.rmtree(work, ignore_errors=True)


def write_docs(out: Path) -> None:
    """docs/bench.md: the page's own text, then the leaderboard the command wrote."""
    figures = ROOT / "docs" / "figures" / "bench"
    figures.mkdir(parents=True, exist_ok=True)
    for png in (out / "figures").glob("*.png"):
        shutil.copyfile(png, figures / png.name)
    board = (out / "leaderboard.md").read_text()
    board = board.replace("](figures/", "](figures/bench/")
    board = re.sub(r"^(#+) ", r"#\1 ", board, flags=re.M)  # one level down under the page title
    page = (ROOT / "docs" / "bench.md").read_text()
    head = page.split(MARK)[0]
    (ROOT / "docs" / "bench.md").write_text(head + MARK + "\n\n" + board)
    print(f"wrote {ROOT / 'docs' / 'bench.md'} and {figures}")


MARK = "<!-- the leaderboard below is written by: python benchmarks/bench_bench.py --docs -->"

if __name__ == "__main__":
    main()
