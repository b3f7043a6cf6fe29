"""Cross-compile the exported controller for a Cortex-M core, run it in QEMU, read what it did.

Used by ``tests/test_cortex_m.py`` (lockstep) and ``benchmarks/bench_cores.py`` (the table
of cores x precisions). The firmware (``main.c``, ``startup.c``, a linker script per board)
steps the controller over the samples it is given and prints, through Arm semihosting, each
step's return code and torques, SysTick counts (QEMU ``-icount shift=0``: one instruction
per virtual nanosecond; calibrated on a loop of known length) and the stack it used.
"""

from __future__ import annotations

import shutil
import struct
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
ARM_GCC = shutil.which("arm-none-eabi-gcc")
ARM_SIZE = shutil.which("arm-none-eabi-size")
QEMU = shutil.which("qemu-system-arm")
STRICT = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"]
CAL_LOOPS = 100_000


@dataclass(frozen=True)
class Core:
    """A core: its name, QEMU board, compiler flags and linker script."""

    name: str
    machine: str
    flags: tuple[str, ...]
    link: str


CORES = {
    "m0": Core("Cortex-M0", "microbit", ("-mcpu=cortex-m0", "-mthumb", "-mfloat-abi=soft"),
               "link_microbit.ld"),
    "m3": Core("Cortex-M3", "mps2-an385", ("-mcpu=cortex-m3", "-mthumb", "-mfloat-abi=soft"),
               "link_mps2.ld"),
    "m4": Core("Cortex-M4F", "mps2-an386", ("-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard",
               "-mfpu=fpv4-sp-d16"), "link_mps2.ld"),
}  # fmt: skip


def missing() -> str | None:
    """Why the harness cannot run here, or None."""
    if ARM_GCC is None or QEMU is None or ARM_SIZE is None:
        return (
            "no arm-none-eabi-gcc or qemu-system-arm (apt-get install gcc-arm-none-eabi "
            "libnewlib-arm-none-eabi qemu-system-arm; .ci/run does)"
        )
    libm = subprocess.run(
        [ARM_GCC, *CORES["m0"].flags, "-print-file-name=libm.a"],
        capture_output=True, text=True, check=False,
    ).stdout.strip()  # fmt: skip
    if not Path(libm).is_file():
        return "arm-none-eabi-gcc has no newlib libm (apt-get install libnewlib-arm-none-eabi)"
    return None


def _run(cmd: list[str], cwd: Path, timeout: float = 120) -> str:
    proc = subprocess.run(
        cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout, stdin=subprocess.DEVNULL
    )
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)}:\n{proc.stdout}\n{proc.stderr}")
    return proc.stdout


def _array(name: str, ctype: str, rows: Any, fmt: Any) -> str:
    body = ",\n".join(
        "    {" + ", ".join(fmt(v, j) for j, v in enumerate(row)) + "}" for row in rows
    )
    return f"static const {ctype} {name}[{len(rows)}][{len(rows[0])}] = {{\n{body}\n}};\n"


def inputs_h(code: Any, t: Any, pose: Any, ref: Any) -> str:
    """``inputs.h``: the samples in the interface's types, written exactly."""
    fixed = code.fixed
    if fixed is not None:

        def q(formats: Any) -> Any:
            return lambda v, j: str(int(np.rint(v * 2.0 ** formats[j])))

        times = ", ".join(f"{round(v * 1e9)}LL" for v in t)
        p, r = (
            _array("POSE", "eeso_real", pose, q(fixed.pose)),
            _array("REF", "eeso_real", ref, q(fixed.ref)),
        )
    else:
        sfx = "F" if code.precision == "single" else ""
        cast = np.float32 if code.precision == "single" else float

        def lit(v: float, j: int) -> str:
            return float(cast(v)).hex() + sfx

        times = ", ".join(float(v).hex() for v in t)
        p, r = _array("POSE", "eeso_real", pose, lit), _array("REF", "eeso_real", ref, lit)
    return (
        f"#define N_STEPS {len(t)}\n#define CAL_LOOPS {CAL_LOOPS}\n"
        f"static const eeso_time T[{len(t)}] = {{{times}}};\n{p}{r}"
    )


def _word(w: str) -> int:
    return struct.unpack("<i", struct.pack("<I", int(w, 16)))[0]


def _tau(words: list[str], code: Any) -> list[float]:
    u = [int(w, 16) for w in words]
    if code.precision == "double":
        return [struct.unpack("<d", struct.pack("<II", u[i], u[i + 1]))[0] for i in (0, 2)]
    if code.precision == "single":
        return [struct.unpack("<f", struct.pack("<I", v))[0] for v in u]
    return [_word(w) * 2.0**-code.fixed.tau for w in words]


def measure(core: str, code: Any, t: Any, pose: Any, ref: Any, work: Path) -> dict[str, Any]:
    """Build ``code`` for ``core``, run it over the samples, return what it printed and sizes."""
    c = CORES[core]
    work.mkdir(parents=True, exist_ok=True)
    code.write(work)
    for name in ("startup.c", "main.c", c.link):
        shutil.copy(HERE / name, work / name)
    (work / "inputs.h").write_text(inputs_h(code, t, pose, ref))
    assert ARM_GCC is not None and QEMU is not None and ARM_SIZE is not None
    flags = list(c.flags)
    _run([ARM_GCC, *flags, *STRICT, "-O2", "-ffp-contract=off", "-fstack-usage", "-c",
          "eeso_controller.c"], work)  # fmt: skip
    _run([ARM_GCC, *flags, "-std=c99", "-O2", "-c", "main.c", "startup.c"], work)
    _run([ARM_GCC, *flags, "-nostartfiles", "-T", c.link, "eeso_controller.o", "main.o",
          "startup.o", "-lm", "-lc", "-lgcc", "-o", "fw.elf"], work)  # fmt: skip
    size = _run([ARM_SIZE, "eeso_controller.o"], work).splitlines()[1].split()
    _run(
        [QEMU, "-M", c.machine, "-nographic", "-monitor", "none", "-serial", "none",
         "-chardev", "file,id=semihosting,path=semihosting.txt",
         "-semihosting-config", "enable=on,target=native,chardev=semihosting",
         "-icount", "shift=0", "-kernel", "fw.elf"],
        work,
    )  # fmt: skip
    out = (work / "semihosting.txt").read_text()
    lines = [ln.split() for ln in out.splitlines() if ln.strip()]
    if not lines or lines[0][0] != "init":
        raise RuntimeError(f"the firmware printed no init line:\n{out[-2000:]}")
    steps = [ln for ln in lines if ln[0] == "step"]
    ticks = [int(w, 16) for w in next(ln for ln in lines if ln[0] == "ticks")[1:]]
    total, cal, empty, longest = ticks
    per_insn = 2 * CAL_LOOPS / cal  # instructions per SysTick tick
    su = {}
    for ln in (work / "eeso_controller.su").read_text().splitlines():
        where, n, _ = ln.split("\t")
        su[where.rsplit(":", 1)[-1]] = int(n)
    return {
        "init": _word(lines[0][1]),
        "codes": [_word(s[1]) for s in steps],
        "tau": np.array([_tau(s[2:], code) for s in steps]),
        "insn_per_step": (total - len(steps) * empty) * per_insn / len(steps),
        "insn_max": (longest - empty) * per_insn,
        "insn_per_tick": per_insn,
        "stack_painted": _word(next(ln for ln in lines if ln[0] == "stack")[1]),
        "su": su,
        "text": int(size[0]),
        "data": int(size[1]),
        "bss": int(size[2]),
    }


__all__ = ["CORES", "Core", "inputs_h", "measure", "missing"]
