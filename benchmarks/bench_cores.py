"""The exported controller on three Cortex-M cores x three precisions (issue 38): the table.

For each of QEMU's ``microbit`` (Cortex-M0, no FPU), ``mps2-an385`` (Cortex-M3, no FPU) and
``mps2-an386`` (Cortex-M4F, single-precision FPU) and each precision (double, single,
fixed) the paper scenario's EESO controller is exported, cross-compiled (``-O2
-ffp-contract=off``, the strict flags), run in QEMU over a simulated run (``--samples``
samples, one missed) by the harness of ``tests/cortex_m/`` and compared with
``eeso.Controller`` up to the missed sample. Prints a Markdown table: instructions per
step (mean and longest; QEMU ``-icount shift=0`` read through SysTick, calibrated), stack
(``-fstack-usage`` of ``eeso_controller_step`` and ``_init``, and the whole firmware
painted), ``.text``/``.data``/``.bss`` of ``eeso_controller.o`` and the largest torque
difference from Python (relative to the largest torque).

    python benchmarks/bench_cores.py                 # 1500 samples (about 30 s)
    python benchmarks/bench_cores.py --tiny          # harness check (100 samples)

Needs ``arm-none-eabi-gcc``, newlib and ``qemu-system-arm``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

import eeso
from eeso.export import generate_c

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "cortex_m"))
import harness  # noqa: E402


def main(argv: list[str] | None = None) -> list[str]:
    """Measure and print the table; return its rows."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--samples", type=int, default=1500)
    ap.add_argument("--tiny", action="store_true", help="100 samples: a harness check")
    ap.add_argument("--controller", default="eeso")
    args = ap.parse_args(argv)
    if args.tiny:
        args.samples = 100
    rows: list[str] = []
    why = harness.missing()
    if why:
        sys.exit(why)
    duration = args.samples / 1000 + 0.1
    sc = eeso.load_scenario(
        overrides={"simulation.duration": duration, "simulation.steady_state_from": duration / 2}
    )
    run = eeso.simulate(sc, controller=args.controller, backend="numpy")
    missed = args.samples // 2
    keep = np.array([k for k in range(args.samples) if k != missed])
    t, pose, ref = run.t[keep], run.measurement[keep], run.reference[keep]
    py = eeso.Controller.from_scenario(sc, args.controller)
    py.reset(t[0], pose[0], ref[0])
    want = np.array([py.step(t[k], pose[k], ref[k]) for k in range(missed)])
    print(
        "| core (QEMU board) | precision | instructions/step (longest) | stack: step / init "
        "(-fstack-usage), firmware (painted) [B] | .text / .data / .bss [B] | "
        "largest torque difference from Python |"
    )
    print("|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory(prefix="eeso-cores-") as tmp:
        for core, c in harness.CORES.items():
            for precision in ("double", "single", "fixed"):
                code = generate_c(sc, args.controller, precision=precision, run=run)
                p, r = pose, ref
                if precision == "single":
                    p, r = pose.astype(np.float32), ref.astype(np.float32)
                m = harness.measure(core, code, t, p, r, Path(tmp) / f"{core}-{precision}")
                diff = float(np.max(np.abs(m["tau"][:missed] - want)) / np.max(np.abs(want)))
                extra = ""
                if code.fixed is not None:
                    extra = f" (bound {code.fixed.torque_bound / np.max(np.abs(want)):.1e})"
                su = m["su"]
                rows.append(
                    f"| {c.name} ({c.machine}) | {precision} | {m['insn_per_step']:.0f} "
                    f"({m['insn_max']:.0f}) | {su['eeso_controller_step']} / "
                    f"{su['eeso_controller_init']}, {m['stack_painted']} | {m['text']} / "
                    f"{m['data']} / {m['bss']} | {diff:.1e}{extra} |"
                )
                print(rows[-1], flush=True)
    return rows


if __name__ == "__main__":
    main()
