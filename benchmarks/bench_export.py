"""Benchmark the exported C controller (issue 17): ns per step beside ``eeso.Controller.step``.

Generates the paper scenario's controller (``eeso export c``), compiles it with the
system compiler at ``-O2`` together with a small timing harness that calls
``eeso_controller_step`` in a loop (``clock_gettime``), and times, in the same run,
``eeso.Controller.step`` (the Python embeddable controller a user would otherwise call)
and the compiled code called through ctypes (``eeso.export.CController``). Prints
medians over repeats and the ratio to the C loop.

    python benchmarks/bench_export.py            # default sizes (a few seconds)
    python benchmarks/bench_export.py --tiny     # harness check
    python benchmarks/bench_export.py --limits   # with torque and rate limits

Options: ``--steps N`` (C loop length, default 2_000_000), ``--py-steps N`` (Python and
ctypes loops, default 20_000), ``--repeats K`` (default 5), ``--precision double|single``.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import eeso
from eeso.export import CController, find_compiler, generate_c

HARNESS = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "eeso_controller.h"

int main(int argc, char **argv)
{
    static eeso_controller c;
    long n = argc > 1 ? atol(argv[1]) : 1000000L, k;
    eeso_real pose[3] = {3, 1, 0}, ref[6] = {5, 0, 0, 5, -5, 0}, tau[2];
    double acc = 0, ns;
    struct timespec a, b;
    eeso_controller_init(&c, 0, pose, ref);
    clock_gettime(CLOCK_MONOTONIC, &a);
    for (k = 0; k < n; ++k) {
        /* a slowly moving pose so that nothing is constant across steps */
        pose[0] = (eeso_real)(3.0 + 1e-7 * (double)(k & 1023));
        pose[2] = (eeso_real)(1e-6 * (double)(k & 4095));
        if (eeso_controller_step(&c, (eeso_real)k * EESO_SAMPLE_PERIOD, pose, ref, tau) != 0) {
            eeso_controller_init(&c, (eeso_real)(k + 1) * EESO_SAMPLE_PERIOD, pose, ref);
        }
        acc += tau[0];
    }
    clock_gettime(CLOCK_MONOTONIC, &b);
    ns = ((double)(b.tv_sec - a.tv_sec) * 1e9 + (double)(b.tv_nsec - a.tv_nsec)) / (double)n;
    printf("%.3f %.6g\n", ns, acc);
    return 0;
}
"""


def build_harness(sc: eeso.Scenario, precision: str, folder: Path) -> Path:
    """Compile the generated controller and the timing harness into one executable."""
    code = generate_c(sc, "eeso", precision=precision)
    code.write(folder)
    (folder / "bench.c").write_text(HARNESS)
    exe = folder / "bench"
    cmd = [*find_compiler(), "-std=c99", "-O2", "-ffp-contract=off", "-I", str(folder)]
    cmd += [str(folder / "bench.c"), str(folder / "eeso_controller.c"), "-lm", "-o", str(exe)]
    subprocess.run(cmd, check=True)
    return exe


def time_c(exe: Path, steps: int) -> float:
    """ns per ``eeso_controller_step`` measured inside the C loop."""
    out = subprocess.run([str(exe), str(steps)], capture_output=True, text=True, check=True)
    return float(out.stdout.split()[0])


def time_python(ctrl: object, steps: int, ts: float) -> float:
    """ns per ``step`` of ``ctrl`` (``eeso.Controller`` or ``CController``) called from Python."""
    pose = np.array([3.0, 1.0, 0.0])
    ref = (5.0, 0.0, 0.0, 5.0, -5.0, 0.0)
    ctrl.reset(0.0, pose, ref)  # type: ignore[attr-defined]
    step = ctrl.step  # type: ignore[attr-defined]
    t0 = time.perf_counter()
    for k in range(steps):
        pose[2] = 1e-6 * (k & 4095)
        step(k * ts, pose, ref)
    return (time.perf_counter() - t0) / steps * 1e9


def main(argv: list[str] | None = None) -> dict[str, float]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2_000_000)
    ap.add_argument("--py-steps", type=int, default=20_000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--precision", choices=["double", "single"], default="double")
    ap.add_argument("--limits", action="store_true", help="torque_limit 20, rate limit 2000")
    ap.add_argument("--tiny", action="store_true", help="tiny sizes: harness check only")
    args = ap.parse_args(argv)
    if args.tiny:
        args.steps, args.py_steps, args.repeats = 20_000, 500, 1
    over = {"actuator.torque_limit": 20.0, "actuator.torque_rate_limit": 2000.0}
    sc = eeso.load_scenario(overrides=over if args.limits else {})
    ts = sc.sample_period
    with tempfile.TemporaryDirectory(prefix="eeso-bench-") as tmp:
        exe = build_harness(sc, args.precision, Path(tmp))
        c_ns = statistics.median(time_c(exe, args.steps) for _ in range(args.repeats))
        cc = CController(generate_c(sc, "eeso", precision=args.precision), folder=Path(tmp) / "lib")
        ctypes_ns = statistics.median(
            time_python(cc, args.py_steps, ts) for _ in range(args.repeats)
        )
    py = eeso.Controller.from_scenario(sc, "eeso")
    py_ns = statistics.median(time_python(py, args.py_steps, ts) for _ in range(args.repeats))
    rows = [
        ("C eeso_controller_step (C loop, -O2)", c_ns),
        ("C through ctypes (CController.step)", ctypes_ns),
        ("eeso.Controller.step (Python)", py_ns),
    ]
    limits = "with limits" if args.limits else "no limits"
    print(f"paper scenario, EESO, {args.precision}, {limits}, median of {args.repeats}")
    for name, ns in rows:
        print(f"  {name:<40} {ns:12.1f} ns/step   x{ns / c_ns:10.1f}")
    return {"c_ns": c_ns, "ctypes_ns": ctypes_ns, "python_ns": py_ns}


if __name__ == "__main__":
    main(sys.argv[1:])
