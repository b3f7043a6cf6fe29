"""Real-time factor of the MuJoCo plant on the paper episode (issue 11).

The MuJoCo loop is a shell over the simulator's compiled sample
(:func:`eeso.sim.compiled.plant_sample`); this times one paper episode (20 s at 1 kHz, the
torque limited to 3 N m so that the tyres transmit it) and prints the real-time factor
(simulated seconds per wall-clock second) beside the built-in plant's, measured in the same
run.

    python benchmarks/bench_mujoco.py            # best of 3
    python benchmarks/bench_mujoco.py --quick    # 5 s episode, best of 1
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from machine import cpu, describe  # noqa: E402

import eeso  # noqa: E402


def _best(fn: Any, repeats: int) -> tuple[float, Any]:
    best, out = float("inf"), None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Run the benchmark; print a table and return its figures."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="5 s episode, one repeat")
    ap.add_argument("--json", default=None, help="also write the figures to this file")
    a = ap.parse_args(argv)
    from eeso.plants.mujoco import simulate_mujoco

    duration, repeats = (5.0, 1) if a.quick else (20.0, 3)
    sc = eeso.load_scenario(
        overrides={
            "simulation.duration": duration,
            "simulation.steady_state_from": min(5.0, duration / 2),
            "actuator.torque_limit": 3.0,
        }
    )
    simulate_mujoco(eeso.load_scenario(overrides={"simulation.duration": 0.1,
                                                   "simulation.steady_state_from": 0.0}))  # fmt: skip
    eeso.simulate(sc)  # compile / load both shells first
    mj_s, mj = _best(lambda: simulate_mujoco(sc), repeats)
    ideal_s, ideal = _best(lambda: eeso.simulate(sc), repeats)
    rows = [
        ("MuJoCo plant (eeso.plants.mujoco)", mj_s, mj.metrics["rms_error"]),
        ("built-in plant (eeso.simulate)", ideal_s, ideal.metrics["rms_error"]),
    ]
    print(f"paper episode, {duration:g} s simulated, best of {repeats}; {describe()}")
    print(f"{'case':40s} {'wall s':>9s} {'x real time':>12s} {'rms_error':>11s}")
    for name, s, rms in rows:
        print(f"{name:40s} {s:9.3f} {duration / s:12.1f} {rms:11.3e}")
    out = {"duration": duration, "mujoco_s": mj_s, "ideal_s": ideal_s,
           "mujoco_real_time_factor": duration / mj_s, "machine": cpu()}  # fmt: skip
    if a.json:
        with open(a.json, "w") as f:
            json.dump(out, f, indent=2)
    return out


if __name__ == "__main__":
    main()
