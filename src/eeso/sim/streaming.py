"""Streaming metrics: the registered metric members (:mod:`eeso.metrics.family`) folded sample by sample.

:func:`composed` chains the ``accumulate`` kernels of the registered members, each on its own
rows, into one kernel ``accumulate(A, i, s)`` that folds the :data:`Sample` ``s`` of robot(s)
``i`` into the accumulator block of ``A`` (the work array's rows from ``W_ACC``, laid out in
registry order; :func:`eeso.sim.loop.supervise` calls it); :func:`finalize` turns the block
into the ``(N,)`` arrays of every output, as :func:`eeso.metrics.metric_arrays` computes from
a full trace (:func:`fold`, the same kernels). Memory is ``O(N)``, independent of the number
of steps. Every store is an unconditional select, so the compiled loop over robots stays
branch-free. A member registered after import is picked up by the next composition: the
engines compose the kernels when they build a run's kernels, keyed by
:func:`~eeso.metrics.family.layout_key`.
"""

from __future__ import annotations

import types
from typing import Any

import numpy as np

from eeso._constants import CONVERGENCE_TOLERANCE
from eeso._jit import jitable
from eeso._rows import W_ACC
from eeso._types import FloatArray
from eeso.metrics.family import METRICS, Run, Sample, layout_key, n_rows, offsets, registered
from eeso.metrics.members import E_LAST, trend

_COMPOSED: dict[tuple[Any, ...], Any] = {}


@jitable
def _nothing(A, i, s):  # type: ignore[no-untyped-def]
    """No member: nothing to fold."""
    return None


_before, _member, _ROW = _nothing, None, 0  # bound per link by composed()


@jitable
def _link(A, i, s):  # type: ignore[no-untyped-def]
    """The members before this one, then this one on its rows (``_member`` from row ``_ROW``)."""
    _before(A, i, s)
    _member(A, i, _ROW, s)


def composed(base: int = W_ACC) -> Any:
    """``accumulate(A, i, s)``: every registered member's kernel on its rows from row ``base``.

    One chain per registry state (members and their order) and ``base``; each link is a
    ``jitable`` copy of :func:`_link` whose globals are the member and its first row, so the
    engines rebind and compile it as any kernel (the row numbers are constants there).
    """
    members = registered()
    key = (members, base)
    if key not in _COMPOSED:
        fn, row = _nothing, base
        for m in members:
            if m.rows:
                glb = {**_link.__globals__, "_before": fn, "_member": m.accumulate, "_ROW": row}
                fn = types.FunctionType(_link.__code__, glb, "_link", None, None)
                fn.__qualname__ = f"_link[{m.name}@{row}]"
                fn.__module__ = __name__
                fn = jitable(fn)
            row += m.rows
        _COMPOSED[key] = fn
    return _COMPOSED[key]


accumulate = composed()  # the members registered at import (the loop's default)


def new_accumulators(n: int, steady_from: float = np.inf, t_end: float = np.inf) -> FloatArray:
    """Fresh accumulators ``(n_rows(), n)`` of a run whose steady window is ``[steady_from, t_end]``."""
    parts = [m.initial(n, steady_from, t_end) for m in METRICS.values() if m.rows]
    return np.concatenate(parts) if parts else np.zeros((0, n))


@jitable
def fold(A, i, e2, tr, tl, est_x, est_y, ori, t, div, steady_from):  # type: ignore[no-untyped-def]
    """Fold a recorded series (``(T, N)`` arrays, samples at ``t``) into the accumulators ``A``.

    ``A`` is the accumulator block alone (row 0 the first member's); sample by sample through
    the composed ``accumulate``: the metrics of a stored trace are computed by the same code
    as those streamed by the engines. ``div`` is the divergence step (-1: none).
    """
    for k in range(t.shape[0]):
        d = div[i]
        valid = np.logical_or(d < 0, k < d)
        bad = d == k
        steady = t[k] >= steady_from - 1e-12
        x2 = e2[k, i]
        s = Sample(k, t[k], valid, bad, steady, x2, np.sqrt(x2), tr[k, i], tl[k, i],
                   est_x[k, i], est_y[k, i], ori[k, i])  # fmt: skip
        block_accumulate(A, i, s)


block_accumulate = composed(0)


def folder() -> Any:
    """:func:`fold` over the members registered now (a copy when they changed since import)."""
    chain = composed(0)
    if chain is block_accumulate:
        return fold
    fn = types.FunctionType(fold.__code__, {**fold.__globals__, "block_accumulate": chain}, "fold")
    fn.__qualname__ = f"fold[{layout_key()}]"
    fn.__module__ = __name__
    return jitable(fn)


def finalize(
    A: FloatArray, diverged_step: np.ndarray, ts: float, tolerance: float = CONVERGENCE_TOLERANCE
) -> dict[str, FloatArray]:
    """Every registered output as an ``(N,)`` array from the accumulator block ``A``.

    Each member finishes from its rows, in registry order (a member may read the values of
    those before it). ``tolerance``: ``simulation.convergence_tolerance`` [m].
    """
    if A.shape[0] != n_rows():
        raise ValueError(
            f"accumulators have {A.shape[0]} rows, the registered metrics {n_rows()} "
            f"({layout_key()}): a metric was registered during the run"
        )
    acc = {name: A[row : row + METRICS[name].rows] for name, row in offsets().items()}
    run = Run(np.asarray(diverged_step), ts, tolerance, {}, acc)
    with np.errstate(invalid="ignore", divide="ignore"):
        for m in METRICS.values():
            got = m.finish(acc[m.name], run)
            for o in m.outputs:
                if o.name not in got:
                    raise ValueError(f"metric {m.name!r}: finish gave no {o.name!r}")
                run.values[o.name] = np.asarray(got[o.name], dtype=float)
    return run.values


def metric_block(W: FloatArray) -> FloatArray:
    """The accumulator rows of a work array ``W`` (the members' rows follow them)."""
    return W[W_ACC : W_ACC + n_rows()]


__all__ = [
    "E_LAST",
    "W_ACC",
    "accumulate",
    "composed",
    "finalize",
    "fold",
    "folder",
    "metric_block",
    "new_accumulators",
    "trend",
]
