"""Benchmark the closed loop (issue 7): eeso compiled vs eeso NumPy vs the alternatives.

One run measures, on the paper loop (EESO, paper §4, 1 kHz): eeso's compiled engine
(``backend="numba"``), eeso's NumPy engine, a pure-Python loop, SciPy ``solve_ivp`` on
the continuous closed loop and python-control's ``input_output_response`` on
interconnected ``NonlinearIOSystem`` s; prints medians and ratios to eeso compiled, then
batched metrics-only throughput (robot-steps/s) and peak memory for several N.

    python benchmarks/bench_engine.py                 # full (a few minutes)
    python benchmarks/bench_engine.py --tiny          # harness check (CI)
    python benchmarks/bench_engine.py --json out.json # also write the numbers

Options: ``--duration S`` (episode length, default 20), ``--repeats K`` (default 5),
``--sizes 1,1000,...`` (batch sizes), ``--batch-duration S`` (horizon of the batched
runs, default 1 s: throughput does not depend on it, memory neither), ``--skip NAMES``
(comma-separated of numpy, python, scipy, control).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import resource
import statistics
import sys
import time
import tracemalloc
from collections.abc import Callable
from typing import Any

import numpy as np

import eeso
from eeso.observers import bandwidth_gains


def _scenario(duration: float) -> eeso.Scenario:
    return eeso.load_scenario(
        overrides={
            "simulation.duration": duration,
            "simulation.steady_state_from": min(5.0, duration / 4),
        }
    )


def _median(fn: Callable[[], Any], repeats: int) -> tuple[float, Any]:
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


# ---------------------------------------------------------------------------------------
# the alternatives, written independently of eeso from docs/reference/contracts.md (paper scenario, EESO)
P = {"m": 10.0, "j": 0.5, "r": 0.05, "R": 0.25, "l": 1.0, "kp": 103.0, "kd": 20.0}


def python_loop(duration: float, dt: float = 1e-3) -> float:
    """The sampled loop (ZOH torque, Euler observer, RK4 plant) in plain Python floats."""
    m, j, r, R, l, kp, kd = (P[k] for k in ("m", "j", "r", "R", "l", "kp", "kd"))
    b1, b2, b3 = bandwidth_gains(30.0)
    x, y, phi, v, w = 3.0, 1.0, 0.0, 0.0, 0.0
    px, py = x + l * math.cos(phi), y + l * math.sin(phi)
    z1x, z1y, z2x, z2y, z3x, z3y = px - 5.0, py, 0.0, 0.0, 0.0, 0.0
    sq = 0.0

    def f(x, y, phi, v, w, tr, tl, t):  # type: ignore[no-untyped-def]
        dv, dw = 1.5 * math.sin(t), -1.5 * math.sin(t)
        return (v * math.cos(phi), v * math.sin(phi), w,
                (tr + tl) / (m * r) + dv, R * (tr - tl) / (j * r) + dw)  # fmt: skip

    for k in range(int(round(duration / dt))):
        t = k * dt
        rx, ry = 5.0 * math.cos(t), 5.0 * math.sin(t)
        c, s = math.cos(phi), math.sin(phi)
        px, py = x + l * c, y + l * s
        ex, ey = px - rx, py - ry
        sq += ex * ex + ey * ey
        yx, yy = ex, ey
        ux = -kp * ex - kd * z2x - z3x
        uy = -kp * ey - kd * z2y - z3y
        uf, un = c * ux + s * uy, c * uy - s * ux
        tr = 0.5 * m * r * uf + 0.5 * j * r * un / (l * R)
        tl = 0.5 * m * r * uf - 0.5 * j * r * un / (l * R)
        ix, iy = yx - z1x, yy - z1y
        z1x, z1y, z2x, z2y, z3x, z3y = (
            z1x + dt * (z2x + b1 * ix), z1y + dt * (z2y + b1 * iy),
            z2x + dt * (ux + z3x + b2 * ix), z2y + dt * (uy + z3y + b2 * iy),
            z3x + dt * b3 * ix, z3y + dt * b3 * iy,
        )  # fmt: skip
        h = dt
        a = f(x, y, phi, v, w, tr, tl, t)
        b = f(
            *(q + 0.5 * h * d for q, d in zip((x, y, phi, v, w), a, strict=True)), tr, tl, t + h / 2
        )
        cc = f(
            *(q + 0.5 * h * d for q, d in zip((x, y, phi, v, w), b, strict=True)), tr, tl, t + h / 2
        )
        d = f(*(q + h * e for q, e in zip((x, y, phi, v, w), cc, strict=True)), tr, tl, t + h)
        x, y, phi, v, w = (q + h / 6 * (p1 + 2 * p2 + 2 * p3 + p4)
                           for q, p1, p2, p3, p4 in zip((x, y, phi, v, w), a, b, cc, d, strict=True))  # fmt: skip
    return math.sqrt(sq / max(1, int(round(duration / dt))))


def _continuous_rhs(t: float, q: np.ndarray) -> np.ndarray:
    m, j, r, R, l, kp, kd = (P[k] for k in ("m", "j", "r", "R", "l", "kp", "kd"))
    b1, b2, b3 = bandwidth_gains(30.0)
    x, y, phi, v, w = q[:5]
    c, s = math.cos(phi), math.sin(phi)
    ex, ey = x + l * c - 5.0 * math.cos(t), y + l * s - 5.0 * math.sin(t)
    ux, uy = -kp * ex - kd * q[7] - q[9], -kp * ey - kd * q[8] - q[10]
    uf, un = c * ux + s * uy, c * uy - s * ux
    tr = 0.5 * m * r * uf + 0.5 * j * r * un / (l * R)
    tl = 0.5 * m * r * uf - 0.5 * j * r * un / (l * R)
    ix, iy = ex - q[5], ey - q[6]
    return np.array([
        v * c, v * s, w, (tr + tl) / (m * r) + 1.5 * math.sin(t), R * (tr - tl) / (j * r) - 1.5 * math.sin(t),
        q[7] + b1 * ix, q[8] + b1 * iy, ux + q[9] + b2 * ix, uy + q[10] + b2 * iy, b3 * ix, b3 * iy,
    ])  # fmt: skip


def _q0() -> np.ndarray:
    return np.array([3.0, 1.0, 0.0, 0.0, 0.0, 4.0 - 5.0, 1.0, 0.0, 0.0, 0.0, 0.0])


def scipy_loop(duration: float, dt: float = 1e-3) -> Any:
    """The continuous closed loop (plant + continuous observer) with ``solve_ivp`` (RK45)."""
    from scipy.integrate import solve_ivp

    t_eval = np.arange(int(round(duration / dt)) + 1) * dt
    return solve_ivp(_continuous_rhs, (0.0, duration), _q0(), t_eval=t_eval, rtol=1e-6, atol=1e-8)


def control_loop(duration: float, dt: float = 1e-3) -> Any:
    """Plant and observer-based controller as interconnected ``NonlinearIOSystem`` s."""
    import control as ct

    m, j, r, R, l, kp, kd = (P[k] for k in ("m", "j", "r", "R", "l", "kp", "kd"))
    b1, b2, b3 = bandwidth_gains(30.0)

    def plant_upd(t, s, u, params):  # type: ignore[no-untyped-def]
        x, y, phi, v, w = s
        return [v * math.cos(phi), v * math.sin(phi), w,
                (u[0] + u[1]) / (m * r) + 1.5 * math.sin(t), R * (u[0] - u[1]) / (j * r) - 1.5 * math.sin(t)]  # fmt: skip

    def plant_out(t, s, u, params):  # type: ignore[no-untyped-def]
        return [s[0] + l * math.cos(s[2]), s[1] + l * math.sin(s[2]), s[2]]

    def law(t, z, u):  # type: ignore[no-untyped-def]
        ex, ey = u[0] - 5.0 * math.cos(t), u[1] - 5.0 * math.sin(t)
        ux, uy = -kp * ex - kd * z[2] - z[4], -kp * ey - kd * z[3] - z[5]
        return ex, ey, ux, uy

    def ctrl_upd(t, z, u, params):  # type: ignore[no-untyped-def]
        ex, ey, ux, uy = law(t, z, u)
        ix, iy = ex - z[0], ey - z[1]
        return [
            z[2] + b1 * ix,
            z[3] + b1 * iy,
            ux + z[4] + b2 * ix,
            uy + z[5] + b2 * iy,
            b3 * ix,
            b3 * iy,
        ]

    def ctrl_out(t, z, u, params):  # type: ignore[no-untyped-def]
        _, _, ux, uy = law(t, z, u)
        c, s = math.cos(u[2]), math.sin(u[2])
        uf, un = c * ux + s * uy, c * uy - s * ux
        return [
            0.5 * m * r * uf + 0.5 * j * r * un / (l * R),
            0.5 * m * r * uf - 0.5 * j * r * un / (l * R),
        ]

    plant = ct.nlsys(plant_upd, plant_out, inputs=["tr", "tl"], outputs=["px", "py", "phi"],
                     states=5, name="plant")  # fmt: skip
    ctrl = ct.nlsys(ctrl_upd, ctrl_out, inputs=["px", "py", "phi"], outputs=["tr", "tl"],
                    states=6, name="ctrl")  # fmt: skip
    loop = ct.interconnect([plant, ctrl], inplist=[], outlist=["px", "py"], name="loop")
    t = np.arange(int(round(duration / dt)) + 1) * dt
    q0 = _q0()
    return ct.input_output_response(loop, t, 0.0, X0=np.concatenate([q0[:5], q0[5:]]),
                                    solve_ivp_kwargs={"rtol": 1e-6, "atol": 1e-8})  # fmt: skip


# ---------------------------------------------------------------------------------------
def episode_table(duration: float, repeats: int, skip: set[str]) -> list[dict[str, Any]]:
    from eeso.sim.numba_engine import run_numba, run_numba_metrics
    from eeso.sim.numpy_engine import run_numpy
    from eeso.sim.plan import build_plan

    sc = _scenario(duration)
    plan = build_plan([sc])
    rows = []
    cases: list[tuple[str, Callable[[], Any], int]] = [
        ("eeso compiled (series)", lambda: run_numba(plan), repeats),
        ("eeso compiled (metrics only)", lambda: run_numba_metrics(plan), repeats),
        ("eeso compiled, simulate()", lambda: eeso.simulate(sc, backend="numba"), repeats),
    ]
    if "numpy" not in skip:
        cases.append(("eeso NumPy", lambda: run_numpy(plan), 1))
    if "python" not in skip:
        cases.append(("pure-Python loop", lambda: python_loop(duration), max(1, repeats // 2)))
    if "scipy" not in skip:
        cases.append(("SciPy solve_ivp (RK45)", lambda: scipy_loop(duration), 1))
    if "control" not in skip:
        cases.append(("python-control input_output_response", lambda: control_loop(duration), 1))
    base = None
    for name, fn, k in cases:
        sec, _ = _median(fn, k)
        base = sec if base is None else base
        rows.append({"case": name, "median_s": sec, "ratio": sec / base, "repeats": k})
        print(f"  {name:40s} {sec * 1e3:12.3f} ms   x{sec / base:10.1f}", flush=True)
    return rows


def throughput_table(sizes: list[int], duration: float) -> list[dict[str, Any]]:
    from eeso.sim.numba_engine import run_numba_metrics
    from eeso.sim.plan import build_plan

    plan0 = build_plan([_scenario(duration)])
    rows = []
    rng = np.random.default_rng(0)
    for n in sizes:
        initial = np.repeat(plan0.initial, n, axis=0)
        initial[:, :2] += rng.uniform(-1.0, 1.0, (n, 2))
        plan = dataclasses.replace(plan0, n=n, initial=initial)
        run_numba_metrics(dataclasses.replace(plan, n_steps=2))  # same variant, warm
        tracemalloc.start()
        t0 = time.perf_counter()
        m = run_numba_metrics(plan)
        sec = time.perf_counter() - t0
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        steps = n * plan.n_steps
        row = {"n": n, "steps": plan.n_steps, "seconds": sec, "robot_steps_per_s": steps / sec,
               "peak_mib": peak / 2**20, "diverged": int(np.sum(m["diverged"]))}  # fmt: skip
        rows.append(row)
        print(f"  N = {n:>7d}  {steps / sec:12.3e} robot-steps/s  {sec:8.3f} s  "
              f"peak {peak / 2**20:8.1f} MiB", flush=True)  # fmt: skip
    return rows


def main(argv: list[str] | None = None) -> dict[str, Any]:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--tiny", action="store_true", help="tiny sizes: checks the harness only")
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--sizes", default="1,1000,10000,100000")
    ap.add_argument("--batch-duration", type=float, default=1.0)
    ap.add_argument("--skip", default="")
    ap.add_argument("--json", dest="json_path", default=None)
    a = ap.parse_args(argv)
    if a.tiny:
        a.duration, a.repeats, a.sizes, a.batch_duration = 0.2, 1, "1,300", 0.05
    sizes = [int(s) for s in a.sizes.split(",") if s]
    skip = {s for s in a.skip.split(",") if s}
    import numba

    from eeso.sim import numba_engine

    print(f"eeso engine benchmark  (cpus: {os.cpu_count()}, threads: {numba.get_num_threads()}, "
          f"load: {os.getloadavg()[0]:.1f})")  # fmt: skip
    compile_s = numba_engine.warmup()
    print(f"compile / cache load: {compile_s:.2f} s")
    print(f"one episode ({a.duration:g} s at 1 kHz), median of {a.repeats}:")
    episodes = episode_table(a.duration, a.repeats, skip)
    print(f"batched, metrics only ({a.batch_duration:g} s horizon):")
    batches = throughput_table(sizes, a.batch_duration)
    out = {"compile_s": compile_s, "episodes": episodes, "batches": batches,
           "load": os.getloadavg(), "maxrss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}  # fmt: skip
    if a.json_path:
        with open(a.json_path, "w") as fh:
            json.dump(out, fh, indent=2)
    return out


if __name__ == "__main__":
    main(sys.argv[1:])
