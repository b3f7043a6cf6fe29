"""Benchmark eeso on a ROS 2 graph: lockstep throughput, and a free-running 1 kHz run's rate and latency.

1. **Lockstep** (``eeso.ros.session.run_lockstep``: the controller and simulator nodes in one
   process, every message through DDS, with or without the bag recorder) against the same
   run with the controller called directly (``eeso.sim.run_external`` with
   ``eeso.Controller``) and against ``eeso.simulate``: seconds and the ratios, after checking
   that the metrics agree (1e-9).
2. **Free-running**: ``eeso ros controller`` and ``eeso ros sim`` (wall clock, 1 kHz) as two
   processes, the benchmark a third listening to ``/eeso_controller/status``. Reports the
   rate at which odometry was published (periods the simulator could not start on time are
   integrated without publishing: overruns), the controller's samples computed on time and
   late (measurement held), the latency from the odometry stamp to the command's
   publication (median, 99th percentile, as the node measures it), and whether the run
   converged, beside the lockstep run's steady RMS error.

    python benchmarks/bench_ros.py                  # the paper scenario, 20 s
    python benchmarks/bench_ros.py --duration 5     # shorter
    python benchmarks/bench_ros.py --quick          # 1 s, a harness check

Options: ``--duration S`` (horizon, default 20), ``--quick``, ``--json PATH``, ``--nice N``
(niceness of the two node processes, default 0; negative values need root),
``--free-only`` (skip the lockstep part), ``--realtime PRIO`` (both nodes with ``--realtime PRIO``: ``SCHED_FIFO`` once started, as
ros2_control runs its loop; needs root). Runs on its own
ROS domain (``ROS_DOMAIN_ID`` 1-100 from the process id unless set), localhost only.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import eeso
from eeso.sim import run_external

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import describe  # noqa: E402


def scenario(duration: float) -> eeso.Scenario:
    """The paper scenario over ``duration`` seconds (steady state from its middle if short)."""
    over: dict[str, Any] = {"simulation.duration": duration}
    if duration <= 5.0:
        over["simulation.steady_state_from"] = duration / 2
    return eeso.load_scenario(overrides=over)


def lockstep(sc: eeso.Scenario) -> dict[str, Any]:
    """Seconds of each route and their ratios; the metrics checked against eeso.simulate."""
    from eeso.ros.session import run_lockstep

    t = time.perf_counter()
    ref = eeso.simulate(sc)
    t_sim = time.perf_counter() - t
    t = time.perf_counter()
    direct = run_external(sc, eeso.Controller.from_scenario(sc))
    t_direct = time.perf_counter() - t
    t = time.perf_counter()
    plain = run_lockstep(sc)
    t_dds = time.perf_counter() - t
    with tempfile.TemporaryDirectory() as d:
        t = time.perf_counter()
        bagged = run_lockstep(sc, bag=Path(d) / "run.mcap")
        t_bag = time.perf_counter() - t
    for res in (direct, plain.result, bagged.result):
        for k in ("rms_error", "iae", "max_torque"):
            assert math.isclose(res.metrics[k], ref.metrics[k], rel_tol=1e-9), k
    n = sc.simulation.n_steps + 1
    return {"samples": n, "simulate_s": t_sim, "direct_s": t_direct, "dds_s": t_dds,
            "dds_bag_s": t_bag, "dds_samples_per_s": n / t_dds,
            "dds_over_direct": t_dds / t_direct, "bag_over_dds": t_bag / t_dds,
            "rms_error": plain.result.metrics["rms_error"]}  # fmt: skip


def raised(niceness: int) -> Any:
    """A ``preexec_fn`` giving the child process ``niceness`` (negative: needs root)."""

    def apply() -> None:
        try:
            os.nice(niceness)
        except PermissionError:
            pass  # an ordinary user: the default priority

    return apply


def free_running(sc_args: list[str], duration: float, niceness: int = 0,
                 realtime: int | None = None) -> dict[str, Any]:  # fmt: skip
    """Controller and simulator as two processes on the wall clock; the last status kept."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from eeso.ros import messages as M

    cmd = [sys.executable, "-m", "eeso", "ros"]
    if realtime is not None:
        sc_args = [*sc_args, "--realtime", str(realtime)]
    ctrl = subprocess.Popen([*cmd, "controller", *sc_args], stderr=subprocess.PIPE, text=True,
                            preexec_fn=raised(niceness))  # fmt: skip
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    last: dict[str, str] = {}
    node = rclpy.create_node("eeso_bench_listener")

    def keep(msg: Any) -> None:
        last.clear()
        last.update({kv.key: kv.value for kv in msg.status[0].values})
        last["level"], last["message"] = str(msg.status[0].level), msg.status[0].message

    node.create_subscription(M.DiagnosticArray, "/eeso_controller/status", keep, 10)
    try:
        sim = subprocess.Popen([*cmd, "sim", *sc_args, "--json", "--wait", "120"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               preexec_fn=raised(niceness))  # fmt: skip
        while sim.poll() is None:
            rclpy.spin_once(node, timeout_sec=0.05)
        out, err = sim.communicate()
    finally:
        ctrl.send_signal(2)
        ctrl.communicate(timeout=60)
        node.destroy_node()
        rclpy.shutdown()
    if not out.strip():
        raise RuntimeError(f"eeso ros sim failed: {err}")
    m = json.loads(out)
    ros = m["ros"]
    samples, late = int(last.get("samples", 0)), int(last.get("late_samples", 0))
    return {"converged": m["converged"], "rms_error": m["rms_error"],
            "max_error": m["max_error"], "odom_published": ros["odom"],
            "odom_rate_hz": ros["odom"] / duration, "overruns": ros["overruns"],
            "controller_samples": samples, "late_samples": late,
            "on_time_rate_hz": (samples - late) / duration,
            "latency_median_ms": float(last.get("latency_median_ms", "nan")),
            "latency_p99_ms": float(last.get("latency_p99_ms", "nan"))}  # fmt: skip


def main() -> None:
    """Run both parts and print them."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--nice", type=int, default=0,
                    help="niceness of the two node processes (negative needs root)")  # fmt: skip
    ap.add_argument("--free-only", action="store_true", help="skip the lockstep part")
    ap.add_argument("--realtime", type=int, default=None, metavar="PRIO",
                    help="run both nodes with --realtime PRIO (SCHED_FIFO; needs root)")  # fmt: skip
    args = ap.parse_args()
    duration = 1.0 if args.quick else args.duration
    os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    print(describe())
    sc = scenario(duration)
    a = {"rms_error": float("nan")} if args.free_only else lockstep(sc)
    if not args.free_only:
        print(f"lockstep, {a['samples']} samples: eeso.simulate {a['simulate_s']:.2f} s, direct "
              f"controller {a['direct_s']:.2f} s, two nodes over DDS {a['dds_s']:.2f} s "
              f"({a['dds_samples_per_s']:.0f} samples/s, {a['dds_over_direct']:.1f}x direct), "
              f"with the bag {a['dds_bag_s']:.2f} s ({a['bag_over_dds']:.2f}x)")  # fmt: skip
    sets = ["--set", f"simulation.duration={duration}"]
    if duration <= 5.0:
        sets += ["--set", f"simulation.steady_state_from={duration / 2}"]
    b = free_running(sets, duration, args.nice, args.realtime)
    how = f"SCHED_FIFO {args.realtime}" if args.realtime else f"nice {args.nice}"
    print(f"free-running 1 kHz, two processes at {how}, {duration:g} s: odometry {b['odom_rate_hz']:.0f} Hz "
          f"({b['overruns']} overruns), on-time samples {b['on_time_rate_hz']:.0f} Hz "
          f"({b['late_samples']} late of {b['controller_samples']}), latency median "
          f"{b['latency_median_ms']:.3f} ms, p99 {b['latency_p99_ms']:.3f} ms; converged "
          f"{b['converged']}, steady RMS {b['rms_error']:.3e} m (lockstep "
          f"{a['rms_error']:.3e} m)")  # fmt: skip
    if args.json is not None:
        args.json.write_text(json.dumps({"lockstep": a, "free_running": b}, indent=2))


if __name__ == "__main__":
    main()
