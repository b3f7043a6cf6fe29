"""Benchmark the first run after an install: ``eeso run`` with an empty Numba cache, then warm.

A fresh install has no compiled machine code on disk, so its first simulation compiles the
engine's shells for the method it runs (Numba, cached on disk afterwards). Each case runs
as a user runs it, the ``eeso`` command in a fresh process:

- cold: with ``NUMBA_CACHE_DIR`` pointing at a new, empty folder (nothing compiled yet);
- warm: the same command again, ``--repeats`` times, loading the cache the cold run wrote;

and prints the cold and the warm wall times, their ratio and the difference (what the first
compile costs), with the CPU seconds beside them (less disturbed than the wall clock on a
busy machine). ``--explain`` runs each case cold once more with Numba's compile events
recorded and lists what was compiled and how long each took.

    python benchmarks/bench_coldstart.py                  # eeso run, eeso run --out
    python benchmarks/bench_coldstart.py --reproduce      # also eeso reproduce
    python benchmarks/bench_coldstart.py --quick          # eeso run only (harness check)
    python benchmarks/bench_coldstart.py --explain        # and what each cold run compiled
    python benchmarks/bench_coldstart.py --json out.json

Target (issue 37): a fresh install's first ``eeso run`` of the paper scenario in at most 20 s,
compiling included. The machine is shared and noisy: compare the numbers of one run only.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import describe  # noqa: E402

EESO = Path(sys.executable).with_name("eeso")
TARGET_S = 20.0

# run the eeso command in this interpreter with Numba's compile events recorded; the list of
# top-level compiles (cache misses) goes to the file named by EESO_BENCH_EVENTS
_EXPLAIN = """
import atexit, json, os, sys, time
import numba.core.event as ev
recs, stack = [], []
class Rec(ev.Listener):
    def on_start(self, event):
        stack.append(time.perf_counter())
    def on_end(self, event):
        s = time.perf_counter() - stack.pop()
        if not stack:
            recs.append((event.data["dispatcher"].py_func.__qualname__, s))
ev.register("numba:compile", Rec())
atexit.register(lambda: open(os.environ["EESO_BENCH_EVENTS"], "w").write(json.dumps(recs)))
from eeso.cli import main
sys.argv = ["eeso", *sys.argv[1:]]
main()
"""


def _run(args: list[str], cache: Path, events: Path | None = None) -> tuple[float, float]:
    """Wall and CPU seconds (user + sys, children) of ``eeso ARGS`` with the cache ``cache``."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
    cmd = [str(EESO), *args]
    if events is not None:
        env["EESO_BENCH_EVENTS"] = str(events)
        cmd = [sys.executable, "-c", _EXPLAIN, *args]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    done = subprocess.run(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                          text=True)  # fmt: skip
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise SystemExit(f"eeso {' '.join(args)} failed ({done.returncode}):\n{done.stderr}")
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def case(label: str, args: list[str], repeats: int, root: Path) -> dict[str, Any]:
    """One command cold (a new, empty cache folder) and then warm (``repeats`` times)."""
    cache = Path(tempfile.mkdtemp(prefix="cache-", dir=root))
    load = os.getloadavg()[0]
    cold, cold_cpu = _run(args, cache)
    warm = [_run(args, cache) for _ in range(repeats)]
    w, c = statistics.median(x for x, _ in warm), statistics.median(x for _, x in warm)
    return {"case": label, "command": "eeso " + " ".join(args), "cold_s": cold,
            "cold_cpu_s": cold_cpu, "warm_s": w, "warm_cpu_s": c, "ratio": cold / w,
            "compile_s": cold - w, "load_before": load, "load_after": os.getloadavg()[0]}  # fmt: skip


def explain(args: list[str], root: Path) -> list[tuple[str, float]]:
    """What ``eeso ARGS`` compiles with an empty cache: (function, seconds), longest first."""
    events = root / "events.json"
    _run(args, Path(tempfile.mkdtemp(prefix="cache-", dir=root)), events)
    recs = json.loads(events.read_text())
    short = [(re.sub(r"_[0-9a-f]{10,12}", "", name), s) for name, s in recs]
    return sorted(short, key=lambda r: -r[1])


def main(argv: list[str] | None = None) -> dict[str, Any]:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--repeats", type=int, default=3, help="warm runs per case (median)")
    ap.add_argument("--reproduce", action="store_true", help="also eeso reproduce")
    ap.add_argument("--quick", action="store_true", help="eeso run only, one warm run")
    ap.add_argument("--explain", action="store_true", help="list what each cold run compiles")
    ap.add_argument("--json", dest="json_path", default=None)
    a = ap.parse_args(argv)
    repeats = 1 if a.quick else a.repeats
    print(f"eeso cold-start benchmark  ({describe()})")
    rows, compiles = [], {}
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        cases = [("eeso run (paper scenario)", ["run"]),
                 ("eeso run --out", ["run", "--out", str(root / "run"), "--force"])]  # fmt: skip
        if a.reproduce:
            cases.append(("eeso reproduce", ["reproduce", "--out", str(root / "rep"), "--force",
                                             "--no-progress"]))  # fmt: skip
        cases = cases[:1] if a.quick else cases
        print(f"{'case':28s} {'cold s':>7s} {'warm s':>7s} {'ratio':>6s} {'compile s':>9s}"
              f" {'CPU cold/warm s':>16s}  load")  # fmt: skip
        for label, args in cases:
            r = case(label, args, repeats, root)
            rows.append(r)
            print(f"{label:28s} {r['cold_s']:7.2f} {r['warm_s']:7.2f} {r['ratio']:6.1f}"
                  f" {r['compile_s']:9.2f} {r['cold_cpu_s']:7.2f} / {r['warm_cpu_s']:6.2f}"
                  f"  {r['load_before']:.1f} -> {r['load_after']:.1f}")  # fmt: skip
            if a.explain:
                compiles[label] = explain(args, root)
        for label, recs in compiles.items():
            print(f"compiled by a cold {label} ({sum(s for _, s in recs):.2f} s in all):")
            for name, s in recs:
                print(f"  {s:6.2f} s  {name}")
    first, cpu = rows[0]["cold_s"], rows[0]["cold_cpu_s"]
    verdict = "met" if first <= TARGET_S else "NOT met"
    print(
        f"target: a fresh install's first eeso run at most {TARGET_S:.0f} s: "
        f"{first:.1f} s ({cpu:.1f} s CPU), {verdict}"
    )
    load, cpus = max(r["load_before"] for r in rows), os.cpu_count() or 1
    if load > cpus:
        print(
            f"note: load {load:.1f} on {cpus} cpus stretches every wall time; the cold run's "
            f"CPU seconds are about what a quiet machine's wall clock gives (the compile runs "
            f"on one core)"
        )
    out = {
        "machine": describe(),
        "cases": rows,
        "compiles": compiles,
        "target_met": first <= TARGET_S,
    }
    if a.json_path:
        Path(a.json_path).write_text(json.dumps(out, indent=2))
    return out


if __name__ == "__main__":
    main(sys.argv[1:])
