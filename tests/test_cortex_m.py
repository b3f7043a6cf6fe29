"""The exported controller on three Cortex-M cores in QEMU, in lockstep, for every precision.

``eeso export c`` (double, single, fixed) is cross-compiled with ``arm-none-eabi-gcc`` and
the strict flags for a Cortex-M0 (QEMU ``microbit``, no FPU), a Cortex-M3 (``mps2-an385``,
no FPU) and a Cortex-M4F (``mps2-an386``, single-precision FPU), linked with a bare-metal
start-up (``tests/cortex_m/``) and run; the firmware prints through Arm semihosting. It
steps the controller over the measurements and references of a simulated run of the paper
scenario with one sample left out (a missed sample: the overrun policy). The torques are
compared with :class:`eeso.Controller` (Python, double) up to the missed sample and with the
same code compiled for this machine (``CController``) over all steps.

Measured and printed (``pytest -s``; the table in docs/c_export.md comes from
``benchmarks/bench_cores.py``): instructions per step (QEMU ``-icount shift=0``, SysTick,
calibrated), the stack of every function (``-fstack-usage``) and of the whole firmware
(painted), and ``.text``/``.data``/``.bss`` of the controller's object file.

Skips without ``arm-none-eabi-gcc`` (with newlib) or ``qemu-system-arm``: ``.ci/run``
installs ``gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm``.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import eeso
from eeso.export import DOUBLE_TOLERANCE, ERROR_CODES, CController, generate_c

sys.path.insert(0, str(Path(__file__).resolve().parent / "cortex_m"))
import harness  # noqa: E402

CODES = {name: value for name, value, _ in ERROR_CODES}
N_SAMPLES = 600
MISSED = 300  # the sample index the firmware never steps
#: Largest torque difference from Python (relative to the largest torque) per precision;
#: fixed point is held to its own a-priori bound, sample by sample.
TO_PYTHON = {"double": DOUBLE_TOLERANCE, "single": 1e-4}
CASES = [(c, p) for c in harness.CORES for p in ("double", "single", "fixed")]
_CACHE: dict[tuple[str, str], dict[str, Any]] = {}


@pytest.fixture(scope="module")
def scenario_run() -> tuple[Any, Any]:
    why = harness.missing()
    if why:
        pytest.skip(why)
    sc = eeso.load_scenario(
        overrides={"simulation.duration": 1.0, "simulation.steady_state_from": 0.5}
    )
    return sc, eeso.simulate(sc, backend="numpy")


def _firmware(
    scenario_run: tuple[Any, Any], core: str, precision: str, tmp: Path
) -> dict[str, Any]:
    if (core, precision) not in _CACHE:
        sc, run = scenario_run
        keep = np.array([k for k in range(N_SAMPLES) if k != MISSED])
        code = generate_c(sc, precision=precision, run=run)
        t, pose, ref = run.t[keep], run.measurement[keep], run.reference[keep]
        if precision == "single":  # what a float controller is given
            pose, ref = pose.astype(np.float32).astype(float), ref.astype(np.float32).astype(float)
        r = harness.measure(core, code, t, pose, ref, tmp / f"{core}-{precision}")
        _CACHE[core, precision] = {**r, "code": code, "sc": sc, "t": t, "pose": pose, "ref": ref}
    return _CACHE[core, precision]


@pytest.mark.parametrize("core, precision", CASES)
def test_firmware_runs_and_reports(scenario_run, tmp_path, core: str, precision: str) -> None:
    r = _firmware(scenario_run, core, precision, tmp_path)
    su = r["su"]
    print(
        f"\n{harness.CORES[core].name} {precision}: {r['insn_per_step']:.0f} instructions per "
        f"step (longest {r['insn_max']:.0f}); stack {su} (-fstack-usage), "
        f"{r['stack_painted']} bytes painted; .text {r['text']} .data {r['data']} .bss {r['bss']}"
    )
    assert r["init"] == CODES["EESO_OK"]
    assert 100 < r["insn_per_step"] <= r["insn_max"] < 200_000
    assert {
        "eeso_controller_init",
        "eeso_controller_step",
        "eeso_controller_set_wheel_speeds",
    } <= set(su)
    assert 0 < su["eeso_controller_step"] <= r["stack_painted"] < 4096
    assert r["text"] > 0 and r["data"] == 0 and r["bss"] == 0  # no mutable globals


@pytest.mark.parametrize("core, precision", CASES)
def test_matches_python_until_the_missed_sample(
    scenario_run, tmp_path, core: str, precision: str
) -> None:
    r = _firmware(scenario_run, core, precision, tmp_path)
    py = eeso.Controller.from_scenario(r["sc"])
    t, pose, ref = r["t"], r["pose"], r["ref"]
    py.reset(t[0], pose[0], ref[0])
    want = np.array([py.step(t[k], pose[k], ref[k]) for k in range(MISSED)])
    got = r["tau"][:MISSED]
    diff = np.max(np.abs(got - want), axis=1)
    scale = float(np.max(np.abs(want)))
    print(
        f"\n{core} {precision} vs eeso.Controller: {np.max(diff) / scale:.2e} of the largest torque"
    )
    assert r["codes"][:MISSED] == [CODES["EESO_OK"]] * MISSED
    if precision == "fixed":
        bound = r["code"].fixed.bound[:MISSED] + DOUBLE_TOLERANCE * scale
        assert np.all(diff <= bound) and np.max(diff) > 0
    else:
        assert float(np.max(diff)) <= TO_PYTHON[precision] * scale


@pytest.mark.parametrize("core, precision", CASES)
def test_matches_the_host_build_over_the_missed_sample(
    scenario_run, tmp_path, core: str, precision: str
) -> None:
    """The same code on this machine gives the same codes and torques, the late step
    included: bit for bit in fixed point, to the libm's rounding otherwise."""
    r = _firmware(scenario_run, core, precision, tmp_path)
    host = CController(r["code"], r["sc"].reference.build())
    t, pose, ref = r["t"], r["pose"], r["ref"]
    host.reset(t[0], pose[0], ref[0])
    codes, taus = [], []
    for k in range(len(t)):
        rc, tau = host.raw_step(t[k], pose[k], ref[k])
        codes.append(rc)
        taus.append(tau)
    assert codes == r["codes"]
    assert codes[MISSED] == CODES["EESO_LATE"] and host.missed == 1
    got, want = r["tau"], np.array(taus)
    if precision == "fixed":
        assert np.array_equal(got, want)
    else:
        tol = 1e-12 if precision == "double" else 1e-4
        assert float(np.max(np.abs(got - want))) <= tol * float(np.max(np.abs(want)))


def test_the_table_benchmark_measures_every_core_and_precision(scenario_run) -> None:
    """benchmarks/bench_cores.py (the table of docs/c_export.md) at a tiny size."""
    import importlib.util

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_cores.py"
    spec = importlib.util.spec_from_file_location("bench_cores", path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    rows = mod.main(["--tiny"])
    assert len(rows) == len(CASES)
    for (core, precision), row in zip(CASES, rows, strict=True):
        assert row.startswith(f"| {harness.CORES[core].name} (") and f"| {precision} |" in row
