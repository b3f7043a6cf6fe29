"""The batched paper loop as a Numba user would write it: ``prange`` over robots, scalar math.

The functions of :mod:`anchors.plain` (floats, ``math.sin``/``cos``, tuples) are compiled
unchanged with ``numba.extending.register_jitable``; :func:`run_batch` runs one
:func:`anchors.plain.episode` per robot inside an ``@njit(parallel=True)`` ``prange``
loop, without ``fastmath``, streaming the steady-state rms and max error (metrics only,
memory ``O(N)``). Reference and disturbance are evaluated inside the loop, per robot,
as straightforward code does.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from anchors import plain
from anchors.paper import PAPER, Paper

_kernel: Any = None


def _compile() -> Any:
    global _kernel
    if _kernel is None:
        import numba
        from numba.extending import register_jitable

        for fn in (plain.tracking_error, plain.control_step, plain.plant_rhs, plain.plant_rk4,
                   plain.episode):  # fmt: skip
            register_jitable(fn)
        episode = plain.episode

        @numba.njit(parallel=True, cache=False)
        def batch(p, n_steps, first_steady, thr2, x0, y0, phi0):  # type: ignore[no-untyped-def]
            n = x0.size
            rms = np.empty(n)
            max_e = np.empty(n)
            diverged = np.empty(n, dtype=np.int64)
            for i in numba.prange(n):
                s, c, m, d = episode(
                    p, n_steps, first_steady, thr2, x0[i], y0[i], phi0[i], 0.0, 0.0
                )
                rms[i] = math.sqrt(s / c) if c > 0 else math.nan
                max_e[i] = math.sqrt(m) if c > 0 else math.nan
                diverged[i] = d
            return rms, max_e, diverged

        _kernel = batch
    return _kernel


@dataclass(frozen=True)
class BatchResult:
    """Per-robot steady-state errors of a batched run and its throughput.

    Parameters
    ----------
    rms_error, max_error : numpy.ndarray
        ``(N,)``, over ``t >= steady_from`` (NaN where the window is empty).
    diverged_step : numpy.ndarray
        ``(N,)`` sample at which the robot diverged, ``-1`` if it did not.
    seconds : float
        Wall time of the run (after compilation).
    robot_steps_per_s : float
        ``N * n_steps / seconds``.
    """

    rms_error: np.ndarray
    max_error: np.ndarray
    diverged_step: np.ndarray
    seconds: float
    robot_steps_per_s: float


def initial_conditions(n: int, seed: int = 0, paper: Paper = PAPER) -> tuple[np.ndarray, ...]:
    """``n`` start poses about the paper's: ``x, y`` +-1 m and ``phi`` +-0.5 rad (seeded).

    Examples
    --------
    >>> x0, y0, phi0 = initial_conditions(3)
    >>> x0.shape, bool(abs(x0 - 3.0).max() <= 1.0)
    ((3,), True)
    """
    if n < 1:
        raise ValueError(f"n must be >= 1; got {n}")
    rng = np.random.default_rng(seed)
    return (paper.x0 + rng.uniform(-1.0, 1.0, n), paper.y0 + rng.uniform(-1.0, 1.0, n),
            paper.phi0 + rng.uniform(-0.5, 0.5, n))  # fmt: skip


def warmup() -> float:
    """Compile the kernel; return the seconds it took."""
    t0 = time.perf_counter()
    x = np.array([PAPER.x0])
    _compile()(PAPER.params(), 1, 0, 1e6, x, x * 0.0 + PAPER.y0, x * 0.0)
    return time.perf_counter() - t0


def run_batch(
    x0: np.ndarray, y0: np.ndarray, phi0: np.ndarray, paper: Paper = PAPER
) -> BatchResult:
    """One paper episode per robot from ``(x0[i], y0[i], phi0[i])``, at rest.

    Examples
    --------
    >>> res = run_batch(*initial_conditions(2), PAPER.with_(duration=0.2, steady_from=0.0))
    >>> res.rms_error.shape, bool((res.diverged_step == -1).all())
    ((2,), True)
    """
    x0, y0, phi0 = (np.ascontiguousarray(a, dtype=np.float64) for a in (x0, y0, phi0))
    if not x0.shape == y0.shape == phi0.shape or x0.ndim != 1:
        raise ValueError(
            f"x0, y0, phi0 must be 1-D of one length; got {x0.shape}, {y0.shape}, {phi0.shape}"
        )
    kernel = _compile()
    t0 = time.perf_counter()
    rms, max_e, div = kernel(paper.params(), paper.n_steps, paper.first_steady,
                             paper.divergence_threshold**2, x0, y0, phi0)  # fmt: skip
    sec = time.perf_counter() - t0
    return BatchResult(rms, max_e, div, sec, x0.size * paper.n_steps / sec)
