"""Benchmark ``eeso.Controller.step`` against a plain-Python float EESO step (issue 11).

Both controllers are fed the same measured poses (those of the paper episode as eeso
simulates it) at the same sample times; the run first checks that they return the same
torques (to ``1e-11`` relative to ``|tau|`` at every step), then times each over the
sequence and prints microseconds per call and the ratio. The anchor is
:class:`anchors.plain.PlainController`: the step written in floats with ``math.sin``/``cos``.

    python benchmarks/bench_controller_step.py            # 20 000 steps, best of 5
    python benchmarks/bench_controller_step.py --quick    # 2 000 steps, best of 2
    python benchmarks/bench_controller_step.py --json out.json
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from anchors.paper import PAPER  # noqa: E402
from anchors.plain import PlainController  # noqa: E402

import eeso  # noqa: E402

# eeso's sine and cosine are the engines' polynomial (eeso.sim.trig, within 1 ulp of libm's),
# the anchor's are math.sin/cos: an ulp in phi's cosine moves tau by ~1e-12 of |tau| where
# U = -k_p e - k_d z2 - z3 cancels to a small sum of large terms
TOLERANCE = 1e-11


def _poses(n: int) -> tuple[list[float], list[tuple[float, float, float]], Any]:
    """Sample times and measured poses of the first ``n`` samples of the paper episode."""
    from anchors.plain import control_step, plant_rk4, tracking_error

    p = PAPER.params()
    x, y, phi, v, w = PAPER.x0, PAPER.y0, PAPER.phi0, 0.0, 0.0
    ex, ey, _, _ = tracking_error(p, 0.0, x, y, phi)
    z = (ex, ey, 0.0, 0.0, 0.0, 0.0)
    times, poses = [], []
    for k in range(n):
        t = k * PAPER.dt
        times.append(t)
        poses.append((x, y, phi))
        tr, tl, _, z = control_step(p, t, x, y, phi, z)
        x, y, phi, v, w = plant_rk4(p, t, x, y, phi, v, w, tr, tl)
    return times, poses, eeso.load_scenario()


def _refs(times: list[float]) -> list[tuple[float, ...]]:
    """``(r, r', r'')`` of the paper circle at ``times``, for the explicit-reference calls."""
    a = [PAPER.omega * t for t in times]
    rad, om = PAPER.radius, PAPER.omega
    return [(rad * math.cos(x), rad * math.sin(x), -rad * om * math.sin(x), rad * om * math.cos(x),
             -rad * om * om * math.cos(x), -rad * om * om * math.sin(x)) for x in a]  # fmt: skip


def agreement(n: int) -> tuple[float, float, float]:
    """How closely the anchor reproduces ``eeso.Controller.step`` over ``n`` paper samples.

    Returns ``(torque, observer, drift)``: the largest ``|tau_eeso - tau_plain| / |tau_eeso|``
    and ``|z_eeso - z_plain| / |z_eeso|`` when the anchor starts every step from eeso's
    observer state (the same step from the same state: gated at ``TOLERANCE``), and the
    torque difference when both run free for ``n`` steps (rounding in the two observer
    updates drifts apart and ``U = -k_p e - k_d z2 - z3`` cancels to a small sum of large
    terms; reported, not gated).
    """
    times, poses, sc = _poses(n)
    refs = _refs(times)  # the anchor's own reference (math.cos), given to eeso too: the
    # controllers are compared; NumPy's vectorised cos may differ from math.cos by an ulp
    synced, free = PlainController(), PlainController()
    ctrl = eeso.Controller.from_scenario(sc)
    ctrl.reset(times[0], poses[0], refs[0])
    torque = observer = drift = 0.0
    for t, pose, ref in zip(times, poses, refs, strict=True):
        if synced.z is not None:
            synced.z = tuple(float(v) for v in ctrl.z)
        a = ctrl.step(t, pose, ref)
        b = synced.step(t, pose)
        c = free.step(t, pose)
        norm = max(math.hypot(*a), 1e-300)
        torque = max(torque, math.hypot(a[0] - b[0], a[1] - b[1]) / norm)
        drift = max(drift, math.hypot(a[0] - c[0], a[1] - c[1]) / norm)
        z = [float(v) for v in ctrl.z]
        dz = math.sqrt(sum((p - q) ** 2 for p, q in zip(z, synced.z, strict=True)))
        observer = max(observer, dz / max(math.sqrt(sum(v * v for v in z)), 1e-300))
    return torque, observer, drift


def _time(fn: Any, repeats: int) -> float:
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Run the benchmark; return (and with ``--json`` write) its numbers."""
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--quick", action="store_true", help="2 000 steps, best of 2")
    ap.add_argument("--steps", type=int, default=20_000, help="steps per timed run")
    ap.add_argument("--repeats", type=int, default=5, help="timed runs; the best is kept")
    ap.add_argument("--json", dest="json_path", default=None, help="also write the numbers here")
    a = ap.parse_args(argv)
    if a.quick:
        a.steps, a.repeats = 2_000, 2
    if a.steps < 1 or a.repeats < 1:
        ap.error("--steps and --repeats must be >= 1")

    worst, observer, drift = agreement(min(a.steps, 5_000))
    if not max(worst, observer) <= TOLERANCE:
        raise SystemExit(
            f"anchor disagrees with eeso.Controller.step: torque {worst:.3e}, "
            f"observer {observer:.3e} > {TOLERANCE:g}"
        )
    times, poses, sc = _poses(a.steps)
    refs = _refs(times)
    ctrl = eeso.Controller.from_scenario(sc)

    def run_eeso() -> None:
        ctrl.reset(times[0], poses[0])
        for t, pose in zip(times, poses, strict=True):
            ctrl.step(t, pose)

    def run_eeso_ref() -> None:
        ctrl.reset(times[0], poses[0], refs[0])
        for t, pose, ref in zip(times, poses, refs, strict=True):
            ctrl.step(t, pose, ref)

    def run_plain() -> None:
        plain = PlainController()
        for t, pose in zip(times, poses, strict=True):
            plain.step(t, pose)

    cases = [("plain-Python float step (anchor)", run_plain),
             ("eeso.Controller.step(t, pose)", run_eeso),
             ("eeso.Controller.step(t, pose, reference)", run_eeso_ref)]  # fmt: skip
    print(f"Controller.step vs plain-Python anchor  (cpus: {os.cpu_count()}, "
          f"load: {os.getloadavg()[0]:.1f}; {a.steps} steps, best of {a.repeats})")  # fmt: skip
    print(f"  same step from the same state: max |dtau|/|tau| = {worst:.1e}, "
          f"|dz|/|z| = {observer:.1e} (tolerance {TOLERANCE:g}); free-running drift {drift:.1e}")  # fmt: skip
    rows = []
    base = None
    for name, fn in cases:
        us = _time(fn, a.repeats) / a.steps * 1e6
        base = us if base is None else base
        rows.append({"case": name, "us_per_call": us, "ratio": us / base})
        print(f"  {name:44s} {us:9.2f} us/call   x{us / base:6.1f}", flush=True)
    out = {"steps": a.steps, "repeats": a.repeats, "max_relative_torque_difference": worst,
           "max_relative_observer_difference": observer, "free_running_drift": drift,
           "rows": rows, "load": os.getloadavg()}  # fmt: skip
    if a.json_path:
        Path(a.json_path).write_text(json.dumps(out, indent=2))
    return out


if __name__ == "__main__":
    main(sys.argv[1:])
