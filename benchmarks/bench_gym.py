"""Benchmark the Gymnasium environments: the vector env's robot-steps/s against simulate_batch.

``gymnasium.make_vec("eeso/Tracking-v0", num_envs=N, vectorization_mode="vector_entry_point")``
steps N robots by one call of compiled code per controller sample; a policy sits between
the calls. :func:`eeso.simulate_batch` runs the same loop with the built-in EESO and no
Python between samples: the ceiling for the environment. Both run the paper scenario
(differing start positions for the batch), over the same horizon, measured in the same
run; the single environment (``gymnasium.make``, with Gymnasium's wrappers) is timed too.
It prints the ratio vector env / ``simulate_batch`` at N (target: at least 0.6 at N = 1024)
and the single environment's steps/s (target: at least 2e5). On one core, timed by the
calling thread's CPU time (what other processes take does not count), it also gives
``simulate_batch`` on one thread, the vector env with ``parallel=False`` and the single env.

First it checks that the environment computes what the simulator computes: a zero-torque
episode of the vector env gives the metrics of :func:`eeso.sim.external.run_external` with a
controller that returns zero torques.

    python benchmarks/bench_gym.py                 # N = 1024, 2000 steps, best of 3
    python benchmarks/bench_gym.py --quick         # harness check (N = 16, 50 steps)
    python benchmarks/bench_gym.py --json out.json

Options: ``--num-envs N`` (1024), ``--steps K`` (2000), ``--repeats R`` (3, best of),
``--json PATH`` (also write the numbers).
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from typing import Any

import gymnasium
import numba
import numpy as np

import eeso
import eeso.gym  # noqa: F401  (registers eeso/Tracking-v0)
from eeso.sim.external import run_external


class Zero:
    """A controller that always returns zero torques."""

    def reset(self, t0: float, pose: Any, ref: Any = None) -> None:
        pass

    def step(self, t: float, pose: Any, ref: Any = None) -> tuple[float, float]:
        return 0.0, 0.0


def scenario_keys(steps: int, ts: float) -> dict[str, Any]:
    """The paper scenario over ``steps`` samples (``steps - 1`` periods)."""
    duration = (steps - 1) * ts
    return {"simulation.duration": duration, "simulation.steady_state_from": duration / 2}


def check(keys: dict[str, Any]) -> float:
    """|rms_error(vector env, zero torque) / rms_error(run_external, zero torque) - 1|."""
    envs = gymnasium.make_vec(
        "eeso/Tracking-v0", num_envs=2, vectorization_mode="vector_entry_point", scenario=keys
    )
    envs.reset()
    zero = np.zeros((2, 2))
    while True:
        _, _, term, trunc, info = envs.step(zero)
        if term[0] or trunc[0]:
            break
    ref = run_external(eeso.load_scenario(overrides=keys), Zero()).metrics["rms_error"]
    return abs(float(info["metrics"]["rms_error"][0]) / ref - 1.0)


def time_vector(
    n: int,
    steps: int,
    keys: dict[str, Any],
    actions: str,
    repeats: int,
    parallel: bool | None = None,
    clock: Callable[[], float] = time.perf_counter,
) -> float:
    """Best time [s] of ``steps - 1`` vector-env steps of ``n`` robots (after the reset).

    Wall time, or the calling thread's CPU time (``clock=time.thread_time``).
    """
    envs = gymnasium.make_vec(
        "eeso/Tracking-v0", num_envs=n, vectorization_mode="vector_entry_point", scenario=keys,
        parallel=parallel,
    )  # fmt: skip
    bound = float(envs.single_action_space.high[0])
    rng = np.random.default_rng(0)
    if actions == "zero":
        batch = np.zeros((1, n, 2))
    else:  # drawn before the clock starts: the policy's cost is not the env's
        batch = rng.uniform(-bound, bound, (16, n, 2))
    best = np.inf
    for _ in range(repeats):
        envs.reset(seed=0)
        t0 = clock()
        for k in range(steps - 1):
            envs.step(batch[k % batch.shape[0]])
        best = min(best, clock() - t0)
    return best


def time_single(
    steps: int, keys: dict[str, Any], repeats: int, clock: Callable[[], float] = time.perf_counter
) -> float:
    """Best time [s] of ``steps - 1`` steps of one ``gymnasium.make`` env, zero torques."""
    env = gymnasium.make("eeso/Tracking-v0", scenario=keys)
    zero = np.zeros(2)
    best = np.inf
    for _ in range(repeats):
        env.reset(seed=0)
        t0 = clock()
        for _ in range(steps - 1):
            env.step(zero)
        best = min(best, clock() - t0)
    return best


def time_batch(
    n: int, keys: dict[str, Any], repeats: int, clock: Callable[[], float] = time.perf_counter
) -> float:
    """Best time [s] of ``simulate_batch`` over ``n`` robots (metrics only)."""
    sc = eeso.load_scenario(overrides=keys)
    xs = np.linspace(2.0, 4.0, n)
    eeso.simulate_batch(sc, vary={"initial.x": xs[: min(n, 64)]})  # load the compiled code
    best = np.inf
    for _ in range(repeats):
        t0 = clock()
        eeso.simulate_batch(sc, vary={"initial.x": xs})
        best = min(best, clock() - t0)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--num-envs", type=int, default=1024)
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--quick", action="store_true", help="N = 16, 50 steps, 1 repeat")
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    n, steps, repeats = args.num_envs, args.steps, args.repeats
    if args.quick:
        n, steps, repeats = 16, 50, 1
    ts = eeso.load_scenario().sample_period
    keys = scenario_keys(steps, ts)
    error = check(keys)
    print(f"check: zero-torque rms_error, vector env against run_external: {error:.1e} relative")
    robot_steps = n * (steps - 1)
    batch = time_batch(n, keys, repeats)
    rates = {"simulate_batch": n * steps / batch}
    for actions in ("zero", "random"):
        rates[f"vector env, {actions} actions"] = robot_steps / time_vector(
            n, steps, keys, actions, repeats
        )
    rates["vector env, zero actions, parallel=False"] = robot_steps / time_vector(
        n, steps, keys, "zero", repeats, parallel=False
    )
    single = "single env (gymnasium.make), zero actions"
    rates[single] = (steps - 1) / time_single(steps, keys, repeats)
    # one core, timed by the calling thread's CPU time: what other processes on the machine
    # take does not count (a shared machine's wall times of the parallel rows do not tell much)
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    cpu = time.thread_time
    one = {"simulate_batch, one thread": n * steps / time_batch(n, keys, repeats, cpu)}
    numba.set_num_threads(threads)
    one["vector env, zero actions, parallel=False"] = robot_steps / time_vector(
        n, steps, keys, "zero", repeats, parallel=False, clock=cpu
    )
    one[single] = (steps - 1) / time_single(steps, keys, repeats, cpu)
    print(f"N = {n}, {steps} samples, best of {repeats}")
    print(f"{'case':<44} {'robot-steps/s':>14} {'x simulate_batch':>17}")
    for name, rate in rates.items():
        print(f"{name:<44} {rate:>14.3g} {rate / rates['simulate_batch']:>17.3f}")
    print("one core, timed by the calling thread's CPU time:")
    for name, rate in one.items():
        print(f"  {name:<42} {rate:>14.3g} {rate / one['simulate_batch, one thread']:>17.3f}")
    ratio = rates["vector env, zero actions"] / rates["simulate_batch"]
    print(f"vector env / simulate_batch at N = {n}: {ratio:.3f} (target >= 0.6)")
    print(f"single env: {rates[single]:.3g} steps/s (target >= 2e5)")
    if args.json:
        with open(args.json, "w") as fh:
            record = {"num_envs": n, "steps": steps, "check": error, "rates": rates,
                      "ratio": ratio, "one_core_cpu": one}  # fmt: skip
            json.dump(record, fh, indent=2)


if __name__ == "__main__":
    main()
