"""The machine a benchmark ran on: CPU model, vector extensions, what LLVM compiles for.

Absolute times differ several-fold between CPUs (vector width above all: the C ceiling and
the compiled engine use 256-bit AVX2 or 512-bit AVX-512 registers), so every benchmark
prints :func:`describe` beside its figures.
"""

from __future__ import annotations

import os
import platform
from pathlib import Path
from typing import Any

VECTOR_FLAGS = ("sse4_2", "avx", "avx2", "fma")


def cpu() -> dict[str, Any]:
    """The CPU model, its vector flags (``/proc/cpuinfo``) and LLVM's host CPU (llvmlite).

    Returns
    -------
    dict
        ``model``, ``flags`` (the vector extensions: SSE4.2, AVX, AVX2, FMA, every AVX-512
        subset), ``vector_bits`` (512 with AVX-512F, 256 with AVX2, else 128),
        ``llvm_cpu`` and ``llvm_vector_features`` (what Numba compiles for), ``cpus`` and
        ``load`` (the 1-minute load average).
    """
    model, flags = "", set()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = line.partition(":")
            if key.strip() == "model name" and not model:
                model = value.strip()
            elif key.strip() == "flags" and not flags:
                flags = set(value.split())
    except OSError:
        pass
    model = model or platform.processor() or "unknown CPU"
    vec = sorted(f for f in flags if f in VECTOR_FLAGS or f.startswith("avx512"))
    llvm_cpu, llvm_vec = "unknown", []
    try:
        from llvmlite import binding as llvm

        llvm_cpu = llvm.get_host_cpu_name()
        feats = llvm.get_host_cpu_features()
        llvm_vec = sorted(
            f
            for f, on in feats.items()
            if on and (f in ("avx", "avx2", "fma") or f.startswith("avx512"))
        )
    except Exception:  # noqa: BLE001 - llvmlite is optional here
        pass
    have = set(vec) | set(llvm_vec)
    bits = 512 if ("avx512f" in have) else 256 if ("avx2" in have or "avx" in have) else 128
    return {"model": model, "flags": vec, "vector_bits": bits, "llvm_cpu": llvm_cpu,
            "llvm_vector_features": llvm_vec, "cpus": os.cpu_count(),
            "load": os.getloadavg()[0]}  # fmt: skip


def describe(info: dict[str, Any] | None = None) -> str:
    """One line: ``"AMD EPYC (llvm znver2), 256-bit vectors: avx avx2 fma; 2 cpus, load 1.2"``."""
    c = cpu() if info is None else info
    flags = " ".join(f for f in c["flags"] if f != "sse4_2") or "no AVX"
    return (
        f"{c['model']} (LLVM target {c['llvm_cpu']}), {c['vector_bits']}-bit vectors: {flags}; "
        f"{c['cpus']} cpus, load {c['load']:.1f}"
    )


if __name__ == "__main__":
    print(describe())
