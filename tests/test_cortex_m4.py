"""The exported controller on a Cortex-M4 (issue 27): cross-compiled, run in QEMU, in lockstep.

``eeso export c --precision single`` is compiled with ``arm-none-eabi-gcc -mcpu=cortex-m4
-mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16`` and the strict flags, linked with a bare-metal
start-up (``tests/cortex_m4/``) and run on QEMU's ``mps2-an386`` board (a Cortex-M4 with
FPU), which prints through Arm semihosting. The firmware steps the controller over the
measurements and references of a simulated run of the paper scenario, with one sample left
out (a missed sample: the overrun policy), and prints the return code and torques of each
step. They are compared with :class:`eeso.Controller` (Python, double precision) up to the
missed sample and with the same code compiled for this machine (``CController``) over all
steps.

Measured and printed (``pytest -s``), and quoted in docs/c_export.md: the stack of
``eeso_controller_step`` from ``-fstack-usage`` and as painted words the run overwrote, and
instructions per step, from QEMU's ``-icount shift=0`` (one instruction per virtual
nanosecond) read through SysTick and calibrated against a loop of known length.

Skips without ``arm-none-eabi-gcc`` (with newlib) or ``qemu-system-arm``: ``.ci/run``
installs them where it can (``gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm``).
"""

from __future__ import annotations

import shutil
import struct
import subprocess
from pathlib import Path

import numpy as np
import pytest

import eeso
from eeso.export import ERROR_CODES, CController, generate_c

HERE = Path(__file__).resolve().parent / "cortex_m4"
ARM_GCC = shutil.which("arm-none-eabi-gcc")
QEMU = shutil.which("qemu-system-arm")
CPU = ["-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16"]
STRICT = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"]
CODES = {name: value for name, value, _ in ERROR_CODES}
N_SAMPLES = 1500
MISSED = 700  # the sample index the firmware never steps
CAL_LOOPS = 100_000


def _toolchain() -> None:
    if ARM_GCC is None or QEMU is None:
        pytest.skip(
            "no arm-none-eabi-gcc or qemu-system-arm (apt-get install gcc-arm-none-eabi "
            "libnewlib-arm-none-eabi qemu-system-arm; .ci/run does)"
        )
    libm = subprocess.run(
        [ARM_GCC, *CPU, "-print-file-name=libm.a"], capture_output=True, text=True, check=False
    ).stdout.strip()
    if not Path(libm).is_file():
        pytest.skip(
            "arm-none-eabi-gcc has no newlib libm (apt-get install libnewlib-arm-none-eabi)"
        )


def _run(cmd: list[str], cwd: Path, timeout: float = 120) -> str:
    proc = subprocess.run(
        cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout, stdin=subprocess.DEVNULL
    )
    assert proc.returncode == 0, f"{' '.join(cmd)}:\n{proc.stdout}\n{proc.stderr}"
    return proc.stdout


def _c_array(name: str, ctype: str, rows: np.ndarray, suffix: str) -> str:
    """A C array of ``rows`` written as exact hexadecimal literals."""
    body = ",\n".join(
        "    {" + ", ".join(float(v).hex() + suffix for v in row) + "}" if rows.ndim == 2
        else "    " + float(row).hex() + suffix
        for row in rows
    )  # fmt: skip
    dims = "".join(f"[{n}]" for n in rows.shape)
    return f"static const {ctype} {name}{dims} = {{\n{body}\n}};\n"


def _float_of(bits: str) -> float:
    return float(struct.unpack("<f", struct.pack("<I", int(bits, 16)))[0])


@pytest.fixture(scope="module")
def firmware_run(tmp_path_factory: pytest.TempPathFactory) -> dict[str, object]:
    _toolchain()
    work = tmp_path_factory.mktemp("m4")
    sc = eeso.load_scenario(
        overrides={"simulation.duration": 1.5, "simulation.steady_state_from": 1.0}
    )
    res = eeso.simulate(sc, backend="numpy")
    keep = np.array([k for k in range(N_SAMPLES) if k != MISSED])
    t = res.t[keep]
    pose = res.measurement[keep].astype(np.float32)  # what a float controller is given
    ref = res.reference[keep].astype(np.float32)
    code = generate_c(sc, precision="single")
    code.write(work)
    for name in ("startup.c", "main.c", "link.ld"):
        shutil.copy(HERE / name, work / name)
    (work / "inputs.h").write_text(
        f"#define N_STEPS {keep.size}\n#define CAL_LOOPS {CAL_LOOPS}\n"
        + _c_array("T", "eeso_time", t, "")
        + _c_array("POSE", "eeso_real", pose, "F")
        + _c_array("REF", "eeso_real", ref, "F")
    )
    assert ARM_GCC is not None and QEMU is not None
    opt = ["-O2", "-ffp-contract=off"]
    _run([ARM_GCC, *CPU, *STRICT, *opt, "-fstack-usage", "-c", "eeso_controller.c"], work)
    _run([ARM_GCC, *CPU, "-std=c99", "-O2", "-c", "main.c", "startup.c"], work)
    _run([ARM_GCC, *CPU, "-nostartfiles", "-T", "link.ld", "eeso_controller.o", "main.o",
          "startup.o", "-lm", "-lc", "-lgcc", "-o", "fw.elf"], work)  # fmt: skip
    _run(
        [QEMU, "-M", "mps2-an386", "-nographic", "-monitor", "none", "-serial", "none",
         "-chardev", "file,id=semihosting,path=semihosting.txt",
         "-semihosting-config", "enable=on,target=native,chardev=semihosting",
         "-icount", "shift=0", "-kernel", "fw.elf"],
        work,
    )  # fmt: skip
    out = (work / "semihosting.txt").read_text()
    lines = [ln.split() for ln in out.splitlines() if ln.strip()]
    assert lines and lines[0][0] == "init", out[-2000:]
    steps = [ln for ln in lines if ln[0] == "step"]
    ticks = next(ln for ln in lines if ln[0] == "ticks")
    stack = next(ln for ln in lines if ln[0] == "stack")
    su = {
        ln.split("\t")[0].rsplit(":", 1)[-1]: int(ln.split("\t")[1])
        for ln in (work / "eeso_controller.su").read_text().splitlines()
    }
    loop, cal = int(ticks[1], 16), int(ticks[2], 16)
    return {
        "sc": sc,
        "t": t,
        "pose": pose,
        "ref": ref,
        "init": struct.unpack("<i", struct.pack("<I", int(lines[0][1], 16)))[0],
        "codes": [struct.unpack("<i", struct.pack("<I", int(s[1], 16)))[0] for s in steps],
        "tau": np.array([[_float_of(s[2]), _float_of(s[3])] for s in steps]),
        "insn_per_step": loop * (2 * CAL_LOOPS / cal) / len(steps),
        "stack_painted": int(stack[1], 16),
        "su": su,
    }


def test_firmware_runs_and_reports(firmware_run: dict[str, object]) -> None:
    r = firmware_run
    su = r["su"]
    assert isinstance(su, dict) and "eeso_controller_step" in su
    print(
        f"\nCortex-M4 (QEMU mps2-an386, -icount shift=0): "
        f"{r['insn_per_step']:.0f} instructions per step; stack: eeso_controller_step "
        f"{su['eeso_controller_step']} bytes (-fstack-usage: {su}), "
        f"{r['stack_painted']} bytes painted (whole program, libm and libgcc included)"
    )
    assert r["init"] == CODES["EESO_OK"]
    assert 100 < float(r["insn_per_step"]) < 50_000  # type: ignore[arg-type]
    assert 0 < su["eeso_controller_step"] <= int(r["stack_painted"])  # type: ignore[call-overload]
    assert int(r["stack_painted"]) < 4096  # type: ignore[call-overload]


def test_m4_matches_python_until_the_missed_sample(firmware_run: dict[str, object]) -> None:
    r = firmware_run
    py = eeso.Controller.from_scenario(r["sc"])  # type: ignore[arg-type]
    t, pose, ref = r["t"], r["pose"], r["ref"]
    py.reset(t[0], pose[0].astype(float), ref[0].astype(float))  # type: ignore[index]
    want = np.array(
        [py.step(t[k], pose[k].astype(float), ref[k].astype(float)) for k in range(MISSED)]  # type: ignore[index]
    )
    got = np.asarray(r["tau"])[:MISSED]
    scale = float(np.max(np.abs(want)))
    print(
        f"\nCortex-M4 vs eeso.Controller: {np.max(np.abs(got - want)) / scale:.2e} of the largest torque"
    )
    assert float(np.max(np.abs(got - want))) <= 1e-4 * scale
    assert r["codes"][:MISSED] == [CODES["EESO_OK"]] * MISSED  # type: ignore[index]


def test_m4_matches_the_host_build_over_the_missed_sample(firmware_run: dict[str, object]) -> None:
    """The same single-precision code on this machine gives the same codes and torques
    (to float rounding: the libm's sinf/cosf differ), the late step included."""
    r = firmware_run
    host = CController.from_scenario(r["sc"], precision="single")  # type: ignore[arg-type]
    t, pose, ref = r["t"], r["pose"], r["ref"]
    host.reset(t[0], pose[0], ref[0])  # type: ignore[index]
    codes, taus = [], []
    for k in range(len(t)):  # type: ignore[arg-type]
        rc, tau = host.raw_step(t[k], pose[k], ref[k])  # type: ignore[index]
        codes.append(rc)
        taus.append(tau)
    assert codes == r["codes"]
    assert codes[MISSED] == CODES["EESO_LATE"] and host.missed == 1
    got, want = np.asarray(r["tau"]), np.array(taus)
    scale = float(np.max(np.abs(want)))
    print(
        f"\nCortex-M4 vs this machine: {np.max(np.abs(got - want)) / scale:.2e} of the largest torque"
    )
    assert float(np.max(np.abs(got - want))) <= 1e-4 * float(np.max(np.abs(want)))
