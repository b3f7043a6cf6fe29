"""Build and drive the hand-written C kernel of the batched loop (``benchmarks/ceiling/loop.c``).

:func:`build` compiles it with the system C compiler (``$CC``, else ``cc``) into a
temporary folder, with ``-O3 -march=native`` and FMA contraction (``-ffp-contract=fast``;
no ``-ffast-math``, whose reassociation would undo the Cody-Waite argument reduction of
its sin/cos), 512-bit vectors on x86-64 (GCC prefers 256 by default; on AVX-512 machines
the kernel runs about 1.5x faster with 512) and OpenMP when the compiler has them, dropping
what the compiler refuses, and loads it with :mod:`ctypes`. It
measures what this machine can do for this loop: the ceiling eeso's engine is a fraction of.
"""

from __future__ import annotations

import ctypes
import os
import platform
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from anchors.numba_loop import BatchResult
from anchors.paper import PAPER, Paper

SOURCE = Path(__file__).resolve().parent.parent / "ceiling" / "loop.c"
FLAGS = ("-O3", "-march=native", "-ffp-contract=fast", "-fno-math-errno", "-fno-trapping-math")

_D = ctypes.POINTER(ctypes.c_double)
_I = ctypes.POINTER(ctypes.c_int64)


class CompilerNotFound(RuntimeError):
    """No C compiler on this machine (set ``CC`` to one)."""


@dataclass(frozen=True)
class Ceiling:
    """The compiled kernel.

    Parameters
    ----------
    lib : ctypes.CDLL
        The loaded shared library.
    command : tuple of str
        The compiler command that built it.
    openmp : bool
        Whether it was built with OpenMP (else it runs on one core).
    block : int
        Robots per SIMD block.
    """

    lib: ctypes.CDLL
    command: tuple[str, ...]
    openmp: bool
    block: int

    def sincos(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The kernel's polynomial ``(sin x, cos x)``, elementwise."""
        x = np.ascontiguousarray(x, dtype=np.float64).ravel()
        s, c = np.empty_like(x), np.empty_like(x)
        self.lib.eeso_sincos(_ptr(x), _ptr(s), _ptr(c), ctypes.c_int64(x.size))
        return s, c

    def run(self, x0: np.ndarray, y0: np.ndarray, phi0: np.ndarray, paper: Paper = PAPER,
            threads: int = 0) -> BatchResult:  # fmt: skip
        """One paper episode per robot, as :func:`anchors.numba_loop.run_batch`.

        ``threads`` <= 0 uses the OpenMP default (every core).
        """
        x0, y0, phi0 = (np.ascontiguousarray(a, dtype=np.float64) for a in (x0, y0, phi0))
        if not x0.shape == y0.shape == phi0.shape or x0.ndim != 1:
            raise ValueError(
                f"x0, y0, phi0 must be 1-D of one length; got {x0.shape}, {y0.shape}, {phi0.shape}"
            )
        n = x0.size
        p = np.array(paper.params(), dtype=np.float64)
        rms, max_e = np.empty(n), np.empty(n)
        div = np.empty(n, dtype=np.int64)
        t0 = time.perf_counter()
        rc = self.lib.eeso_batch(
            _ptr(p), ctypes.c_int64(paper.n_steps), ctypes.c_int64(paper.first_steady),
            ctypes.c_double(paper.divergence_threshold**2), _ptr(x0), _ptr(y0), _ptr(phi0),
            ctypes.c_int64(n), _ptr(rms), _ptr(max_e), div.ctypes.data_as(_I), ctypes.c_int(threads),
        )  # fmt: skip
        sec = time.perf_counter() - t0
        if rc != 0:
            raise MemoryError("ceiling kernel: out of memory for the input table")
        return BatchResult(rms, max_e, div, sec, n * paper.n_steps / sec)


def _ptr(a: np.ndarray) -> ctypes._Pointer:  # type: ignore[type-arg]
    return a.ctypes.data_as(_D)


_built: dict[tuple[str, ...], Ceiling] = {}


def build(extra_flags: tuple[str, ...] = (), block: int = 8) -> Ceiling:
    """Compile ``loop.c`` (cached per process) and load it.

    Parameters
    ----------
    extra_flags : tuple of str
        Appended to :data:`FLAGS` (e.g. ``("-ffast-math",)`` to try it).
    block : int
        Robots per SIMD block (``-DBLOCK``), 1 to 1024.

    Raises
    ------
    CompilerNotFound
        When neither ``$CC`` nor ``cc`` is on the path.
    RuntimeError
        When compilation fails (with the compiler's message).
    """
    if not 1 <= block <= 1024:
        raise ValueError(f"block must be in 1..1024; got {block}")
    cc = shutil.which(os.environ.get("CC", "cc"))
    if cc is None:
        raise CompilerNotFound("no C compiler: set CC or install cc to measure the ceiling")
    key = (cc, *extra_flags, str(block))
    if key in _built:
        return _built[key]
    folder = Path(tempfile.mkdtemp(prefix="eeso-ceiling-"))
    out = folder / "loop.so"
    base = [
        cc,
        *FLAGS,
        *extra_flags,
        f"-DBLOCK={block}",
        "-shared",
        "-fPIC",
        str(SOURCE),
        "-o",
        str(out),
        "-lm",
    ]
    wide = ("-mprefer-vector-width=512",) if platform.machine() in ("x86_64", "AMD64") else ()
    err = ""
    for options in (("-fopenmp", *wide), ("-fopenmp",), ()):  # the most the compiler takes
        cmd = [base[0], *options, *base[1:]]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode == 0:
            lib = ctypes.CDLL(str(out))
            shutil.rmtree(folder, ignore_errors=True)  # the loaded library stays mapped
            lib.eeso_batch.restype = ctypes.c_int
            lib.eeso_sincos.restype = None
            ceiling = Ceiling(lib, tuple(cmd), bool(lib.eeso_openmp()), int(lib.eeso_block()))
            _built[key] = ceiling
            return ceiling
        err = proc.stderr
    shutil.rmtree(folder, ignore_errors=True)
    raise RuntimeError(f"building {SOURCE.name} failed:\n{err}")
