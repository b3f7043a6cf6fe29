"""Benchmark eeso against the anchors of issue 12: the same paper loop written by hand.

Two tables, measured side by side in one run on the paper scenario (EESO, 1 kHz):

1. One episode: ``eeso.simulate`` (compiled, with its series), eeso metrics only
   (``simulate_batch``), eeso's NumPy engine, the pure-Python float loop
   (:mod:`anchors.plain`), python-control ``input_output_response`` on the sampled loop
   as a discrete-time ``NonlinearIOSystem`` and on the continuous loop (``solve_ivp``).
   Seconds, ratio to eeso, and each rms_error (steady state from 5 s) beside eeso's.
2. Batched, metrics only, N robots from differing initial conditions: eeso
   (``simulate_batch(..., keep="metrics")``), a plain Numba ``prange`` loop
   (:mod:`anchors.numba_loop`) and the hand-written C kernel (:mod:`anchors.ceiling`,
   built now with the system compiler) on every core and on one, and the same kernel with
   libm's sin/cos instead of its polynomial. Robot-steps/s, ratio to the Numba loop,
   fraction of the ceiling, and the rms agreement with the Numba loop.

The anchors must reproduce eeso's numbers (the sampled loops to ``TOLERANCE`` in
rms_error, relative): the run stops with an error otherwise.

    python benchmarks/bench_ceiling.py            # 20 s episode, N = 10 000 over 2 s
    python benchmarks/bench_ceiling.py --quick    # 2 s episode, N = 1 000 over 0.5 s
    python benchmarks/bench_ceiling.py --control-duration 5 --skip continuous --json out.json
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402
from anchors import numba_loop, plain, pycontrol  # noqa: E402
from anchors.paper import PAPER, Paper  # noqa: E402
from machine import cpu, describe  # noqa: E402

import eeso  # noqa: E402
from eeso.sim import simulate_metrics  # noqa: E402

TOLERANCE = 1e-9  # same loop, different rounding: measured agreement is about 1e-14
SKIPPABLE = ("numpy", "python", "control", "continuous", "c")


def _scenario(paper: Paper) -> Any:
    return eeso.load_scenario(overrides={"simulation.duration": paper.duration,
                                         "simulation.steady_state_from": paper.steady_from})  # fmt: skip


def _median(fn: Callable[[], Any], repeats: int) -> tuple[float, Any]:
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def _check(name: str, rel: float) -> None:
    if not rel <= TOLERANCE:
        raise SystemExit(
            f"{name} disagrees with eeso: relative rms difference {rel:.3e} > {TOLERANCE:g}"
        )


#: the hand-written C kernel on one robot (scalar, one core): the floor of a one-robot episode
C_ONE_ROBOT = "C kernel, one robot (block 1, one core)"


def episode_table(
    paper: Paper, control_paper: Paper, repeats: int, skip: set[str]
) -> list[dict[str, Any]]:
    """One paper episode by every route; rows of seconds, ratio and rms_error."""
    sc = _scenario(paper)
    warm = _scenario(paper.with_(duration=0.1, steady_from=0.0))
    eeso.simulate(warm, backend="numba")  # compile (or load) both variants first
    eeso.simulate_batch(warm, backend="numba")
    cases: list[tuple[str, Callable[[], float], int, bool]] = [
        ("eeso.simulate (compiled, series)",
         lambda: float(eeso.simulate(sc, backend="numba").metrics["rms_error"]), repeats, True),
        ("eeso simulate_batch (compiled, metrics)",
         lambda: float(eeso.simulate_batch(sc, backend="numba")["rms_error"].iloc[0]), repeats, True),
        ("eeso simulate_metrics (compiled, one run)",
         lambda: float(simulate_metrics(sc, backend="numba")["rms_error"]), repeats, True),
    ]  # fmt: skip
    if "c" not in skip:
        from anchors import ceiling

        try:
            one = ceiling.build(block=1)
        except ceiling.CompilerNotFound as err:
            print(f"  C one-robot floor skipped: {err}")
        else:
            pose = [np.array([v]) for v in (paper.x0, paper.y0, paper.phi0)]
            cases.append((C_ONE_ROBOT,
                          lambda: float(one.run(*pose, paper, 1).rms_error[0]), repeats, True))  # fmt: skip
    if "numpy" not in skip:
        cases.append(("eeso.simulate (NumPy)",
                      lambda: float(eeso.simulate(sc, backend="numpy").metrics["rms_error"]), 1, True))  # fmt: skip
    if "python" not in skip:
        cases.append(("pure-Python float loop (anchor)",
                      lambda: plain.run_episode(paper).rms_error, max(1, repeats // 2), True))  # fmt: skip
    rows: list[dict[str, Any]] = []
    base = ref = math.nan
    print(f"one episode ({paper.duration:g} s at {1 / paper.dt:g} Hz), median of {repeats}:")
    print(f"  {'case':44s} {'seconds':>10s} {'ratio':>9s}  {'rms_error':>13s}  {'vs eeso':>8s}")
    for name, fn, k, gated in cases:
        sec, rms = _median(fn, k)
        base, ref = (sec, rms) if not rows else (base, ref)
        rows.append(_row(name, sec, base, rms, ref, gated))
    if "control" not in skip or "continuous" not in skip:
        ref_c = plain.run_episode(control_paper).rms_error if control_paper != paper else ref
        for mode, label in (("sampled", "control"), ("continuous", "continuous")):
            if label in skip:
                continue
            res = pycontrol.run_episode(control_paper, mode)
            # a shorter python-control run is scaled to the episode length for the ratio
            sec = res.seconds * paper.duration / control_paper.duration
            name = f"python-control ({mode}, {control_paper.duration:g} s run)"
            rows.append(_row(name, sec, base, res.rms_error, ref_c, mode == "sampled"))
    return rows


def _row(name: str, sec: float, base: float, rms: float, ref: float, gated: bool) -> dict[str, Any]:
    rel = abs(rms - ref) / ref
    if gated:
        _check(name, rel)
    print(f"  {name:44s} {sec:10.4f} {sec / base:9.1f}  {rms:13.6e}  {rel:8.1e}", flush=True)
    return {
        "case": name,
        "seconds": sec,
        "ratio": sec / base,
        "rms_error": rms,
        "relative_to_eeso": rel,
    }


def batch_table(
    paper: Paper, n: int, skip: set[str], block: int = 8, repeats: int = 3
) -> list[dict[str, Any]]:
    """Batched metrics-only throughput of eeso, the Numba anchor and the C ceiling.

    The cases run in turn ``repeats`` times (round robin, so a burst of load from
    elsewhere hits them alike) and each keeps its best run.
    """
    x0, y0, phi0 = numba_loop.initial_conditions(n)
    sc = _scenario(paper)
    vary = {"initial.x": x0, "initial.y": y0, "initial.phi": phi0}
    small = {k: v[:4] for k, v in vary.items()}
    eeso.simulate_batch(
        _scenario(paper.with_(duration=0.1, steady_from=0.0)), vary=small, backend="numba"
    )
    compile_s = numba_loop.warmup()
    print(f"batched, metrics only: N = {n}, {paper.duration:g} s ({paper.n_steps} steps), "
          f"best of {repeats}; Numba anchor compiled in {compile_s:.1f} s")  # fmt: skip

    def run_eeso() -> tuple[float, np.ndarray]:
        t0 = time.perf_counter()
        df = eeso.simulate_batch(sc, vary=vary, backend="numba", keep="metrics")
        return time.perf_counter() - t0, df["rms_error"].to_numpy()

    def run_anchor() -> tuple[float, np.ndarray]:
        res = numba_loop.run_batch(x0, y0, phi0, paper)
        return res.seconds, res.rms_error

    cases: list[tuple[str, Callable[[], tuple[float, np.ndarray]]]] = [
        ("eeso simulate_batch (compiled)", run_eeso),
        ("plain Numba prange loop (anchor)", run_anchor),
    ]
    if "c" not in skip:
        from anchors import ceiling

        try:
            kernel = ceiling.build(block=block)
        except ceiling.CompilerNotFound as err:
            print(f"  C ceiling skipped: {err}")
        else:
            omp = "OpenMP" if kernel.openmp else "no OpenMP"
            libm = ceiling.build(("-DEESO_LIBM_TRIG",), block=block)
            runs = [(kernel, 0, "all cores"), (kernel, 1, "one core"), (libm, 0, "libm")]
            # what the C kernel's lead over eeso is made of: its FMA contraction (eeso's loop
            # has none: both engines must round alike) and, on AVX-512, the 512-bit integer
            # conversions that let its polynomial sin/cos vectorise (AVX2 has none)
            variants = {"no FMA": ("-ffp-contract=off",)}
            if "avx512f" in cpu()["flags"]:
                variants["AVX2 only"] = ("-mno-avx512f",)
            runs += [(ceiling.build(f, block=block), 0, v) for v, f in variants.items()]
            for k, threads, label in runs:

                def run_c(k: Any = k, threads: int = threads) -> tuple[float, np.ndarray]:
                    res = k.run(x0, y0, phi0, paper, threads)
                    return res.seconds, res.rms_error

                name = (
                    f"C, libm sin/cos ({omp}, all cores)"
                    if k is libm
                    else f"C, {label} ({omp}, all cores)"
                    if label in variants
                    else f"C ceiling ({label}, {omp}, block {k.block})"
                )
                cases.append((name, run_c))
    best: dict[str, tuple[float, np.ndarray]] = {}
    for _ in range(repeats):
        for name, fn in cases:
            sec, rms = fn()
            if name not in best or sec < best[name][0]:
                best[name] = (sec, rms)
    steps = n * paper.n_steps
    numba_rate = steps / best["plain Numba prange loop (anchor)"][0]
    ref = best["plain Numba prange loop (anchor)"][1]
    ceiling_rate = max(
        (steps / s for name, (s, _) in best.items() if name.startswith("C ceiling")),
        default=math.nan,
    )
    print(
        f"  {'case':44s} {'robot-steps/s':>14s} {'x Numba':>8s} {'of ceiling':>10s}  {'rms vs Numba':>12s}"
    )
    rows = []
    for name, (sec, rms) in best.items():
        rate = steps / sec
        rel = float(np.max(np.abs(rms - ref) / ref))
        _check(name, rel)
        rows.append({"case": name, "seconds": sec, "robot_steps_per_s": rate,
                     "ratio_to_numba": rate / numba_rate,
                     "fraction_of_ceiling": rate / ceiling_rate, "max_relative_rms_difference": rel})  # fmt: skip
        print(f"  {name:44s} {rate:14.3e} {rate / numba_rate:8.2f} "
              f"{rate / ceiling_rate:10.2f}  {rel:12.1e}", flush=True)  # fmt: skip
    return rows


def targets(out: dict[str, Any], paper: Paper) -> dict[str, float]:
    """The ratios issues 26 and 37 set, from the two tables of this run (NaN where a case was skipped).

    - ``episode_metrics_vs_batched``: one episode, metrics only (``simulate_batch`` of one
      robot, a DataFrame of one row), over ``n_steps`` times the batched cost per robot-step
      (target at most 1.5); ``one_run_metrics_vs_batched`` the same for
      ``eeso.sim.simulate_metrics`` (a dict, no DataFrame);
    - ``episode_series_vs_batched``: the same with the series (at most 3);
    - ``python_vs_episode_metrics``: the pure-Python loop over the metrics-only episode (at
      least 60);
    - ``batched_vs_c_all_cores``: batched eeso over the C kernel on all cores (at least 0.8);
    - ``c_one_robot_vs_batched``: the C kernel's one-robot episode over the same bar as the
      first: what hand-written scalar C reaches, so no one-robot loop on this machine can do
      better than about this;
    - issue 37, against that floor (the C kernel's one-robot episode of this run):
      ``one_run_metrics_vs_c_one_robot`` (``simulate_metrics``, at most 1.5),
      ``series_vs_c_one_robot`` (``eeso.simulate`` with the series, at most 3), beside
      ``batched_vs_c_all_cores`` (at least 0.8).
    """
    ep = {r["case"]: r["seconds"] for r in out["episodes"]}
    bt = {r["case"]: r for r in out["batches"]}
    nan = float("nan")
    batch_steps = int(round(out["batch_duration"] / paper.dt))
    per_step = bt["eeso simulate_batch (compiled)"]["seconds"] / (out["n"] * batch_steps)
    one = per_step * (paper.n_steps + 1)
    c_all = next((r for name, r in bt.items() if name.startswith("C ceiling (all cores")), None)
    res = {
        "batched_us_per_robot_step": per_step * 1e6,
        "episode_metrics_vs_batched": ep["eeso simulate_batch (compiled, metrics)"] / one,
        "one_run_metrics_vs_batched": ep["eeso simulate_metrics (compiled, one run)"] / one,
        "episode_series_vs_batched": ep["eeso.simulate (compiled, series)"] / one,
        "python_vs_episode_metrics": ep.get("pure-Python float loop (anchor)", nan)
        / ep["eeso simulate_batch (compiled, metrics)"],
        "c_one_robot_vs_batched": ep.get(C_ONE_ROBOT, nan) / one,
        "batched_vs_c_all_cores": (
            bt["eeso simulate_batch (compiled)"]["robot_steps_per_s"] / c_all["robot_steps_per_s"]
            if c_all
            else nan
        ),
    }
    c_one = ep.get(C_ONE_ROBOT, nan)
    res["one_run_metrics_vs_c_one_robot"] = ep["eeso simulate_metrics (compiled, one run)"] / c_one
    res["series_vs_c_one_robot"] = ep["eeso.simulate (compiled, series)"] / c_one
    print(f"targets (issue 26): batched cost {res['batched_us_per_robot_step']:.3f} us per "
          f"robot-step; one episode, metrics only, {res['episode_metrics_vs_batched']:.1f}x "
          f"{paper.n_steps + 1} of them (target <= 1.5; simulate_metrics "
          f"{res['one_run_metrics_vs_batched']:.1f}x), with the series "
          f"{res['episode_series_vs_batched']:.1f}x (<= 3); pure-Python loop "
          f"{res['python_vs_episode_metrics']:.1f}x the metrics-only episode (>= 60); "
          f"batched {res['batched_vs_c_all_cores']:.2f} of the C kernel on all cores (>= 0.8); "
          f"the C kernel's own one-robot episode {res['c_one_robot_vs_batched']:.1f}x the "
          "metrics-only bar (the floor for one robot here)")  # fmt: skip
    print(f"targets (issue 37): simulate_metrics {res['one_run_metrics_vs_c_one_robot']:.2f}x the "
          f"C kernel's one-robot episode (target <= 1.5); eeso.simulate with the series "
          f"{res['series_vs_c_one_robot']:.2f}x (<= 3); batched metrics-only "
          f"{res['batched_vs_c_all_cores']:.2f} of the C kernel on all cores (>= 0.8)")  # fmt: skip
    return res


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Run the benchmark; return (and with ``--json`` write) its numbers."""
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--quick", action="store_true", help="2 s episode, N = 1000 over 0.5 s")
    ap.add_argument("--duration", type=float, default=20.0, help="episode length [s]")
    ap.add_argument("--control-duration", type=float, default=None,
                    help="python-control run length [s] (default: --duration; it is slow)")  # fmt: skip
    ap.add_argument("--repeats", type=int, default=5, help="runs per fast episode case (median)")
    ap.add_argument("--n", type=int, default=10_000, help="robots in the batched table")
    ap.add_argument("--batch-duration", type=float, default=2.0, help="batched horizon [s]")
    ap.add_argument("--batch-repeats", type=int, default=3, help="batched runs per case (best)")
    ap.add_argument("--block", type=int, default=8, help="robots per SIMD block of the C kernel")
    ap.add_argument("--skip", default="", help=f"comma-separated of {', '.join(SKIPPABLE)}")
    ap.add_argument("--json", dest="json_path", default=None, help="also write the numbers here")
    a = ap.parse_args(argv)
    if a.quick:
        a.duration, a.repeats, a.n, a.batch_duration, a.batch_repeats = 2.0, 1, 1_000, 0.5, 1
    skip = {s for s in a.skip.split(",") if s}
    if not skip <= set(SKIPPABLE):
        ap.error(
            f"--skip takes {', '.join(SKIPPABLE)}; got {', '.join(sorted(skip - set(SKIPPABLE)))}"
        )
    if min(a.repeats, a.batch_repeats, a.n) < 1 or not 1 <= a.block <= 1024:
        ap.error("--repeats, --batch-repeats and --n must be >= 1, --block in 1..1024")
    try:
        paper = PAPER.with_(duration=a.duration, steady_from=min(PAPER.steady_from, a.duration / 4))
        cd = a.control_duration or a.duration
        control_paper = PAPER.with_(duration=cd, steady_from=min(PAPER.steady_from, cd / 4))
        batch_paper = PAPER.with_(duration=a.batch_duration, steady_from=0.0)
    except ValueError as err:
        ap.error(str(err))
    machine = cpu()
    print(
        f"eeso vs the hand-written anchors  (cpus: {os.cpu_count()}, load: {os.getloadavg()[0]:.1f})"
    )
    print(f"machine: {describe(machine)}")
    out = {
        "machine": machine,
        "episodes": episode_table(paper, control_paper, a.repeats, skip),
        "batches": batch_table(batch_paper, a.n, skip, a.block, a.batch_repeats),
        "n": a.n,
        "batch_duration": a.batch_duration,
        "load": os.getloadavg(),
    }
    out["targets"] = targets(out, paper)
    if a.json_path:
        Path(a.json_path).write_text(json.dumps(out, indent=2))
    return out


if __name__ == "__main__":
    main(sys.argv[1:])
