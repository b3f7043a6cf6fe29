"""Assemble a :class:`~eeso.sim.trace.Trace` from an engine's record (rows of :data:`~eeso.sim.layout.RECORD`).

Shared by every shell of the loop (NumPy engine, compiled engine, MuJoCo plant).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from eeso._types import FloatArray
from eeso.model import heading_point
from eeso.sim.layout import N_RECORD, RECORD
from eeso.sim.plan import Plan
from eeso.sim.trace import Trace


def finish_trace(
    plan: Plan,
    rec: FloatArray,
    ref_rec: FloatArray,
    diverged_step: np.ndarray,
    t: FloatArray | None = None,
    *,
    disturbance: FloatArray | None = None,
    estimate_target: FloatArray | None = None,
) -> Trace:
    """The :class:`Trace` of the record ``rec (T, N_RECORD, N)`` and references ``(T, 6, N)``.

    The true ``D`` and what ``z3`` estimates are the loop's own (recorded by
    :func:`eeso.sim.loop.supervise`); a plant other than the paper's model passes its own
    ``disturbance`` and ``estimate_target``, ``(T, 2, N)``. The heading point is derived
    from the recorded state. ``t`` (default every sample) labels the rows.

    The series are ``(T, N, C)`` views of ``rec`` and ``ref_rec`` (no copies: whoever
    keeps one robot's series, :meth:`eeso.Result.from_trace`, copies that robot's).
    """
    x, y, phi = (rec[:, RECORD["state"].start + q] for q in range(3))
    d = rec[:, RECORD["disturbance"]] if disturbance is None else disturbance
    target = estimate_target
    if target is None:
        target = d if plan.controller.observer is None else rec[:, RECORD["estimate_target"]]
    with np.errstate(all="ignore"):
        heading = np.stack(heading_point(x, y, phi, plan.model.l), axis=-1)

    def tnc(a: FloatArray) -> FloatArray:
        return a.transpose(0, 2, 1)

    return Trace(
        t=np.arange(plan.n_steps + 1) * plan.ts if t is None else t,
        state=tnc(rec[:, RECORD["state"]]),
        measurement=tnc(rec[:, RECORD["measurement"]]),
        reference=tnc(ref_rec),
        heading=heading,
        u=tnc(rec[:, RECORD["u"]]),
        u_observer=tnc(rec[:, RECORD["u_observer"]]),
        tau=tnc(rec[:, RECORD["tau"]]),
        observer=tnc(rec[:, RECORD["observer"]]),
        disturbance=tnc(d),
        estimate_target=tnc(target),
        diverged_step=diverged_step,
    )


class Recorder:
    """Where an engine's shell records the samples: every ``every``-th one.

    They go into one record for the whole run, or (with a ``sink``) into one record per
    chunk of inputs handed to ``sink(trace)`` as soon as the chunk is done, so memory stays
    bounded by a chunk.

    ``record = False`` keeps nothing (metrics only). Every shell asks :meth:`chunk` for the
    record array and the row of each sample (the last row is scratch: not kept), writes the
    record rows there, then calls :meth:`flush`; :meth:`trace` assembles the whole run.
    """

    def __init__(
        self,
        plan: Plan,
        every: int = 1,
        record: bool = True,
        sink: Callable[[Trace], None] | None = None,
    ) -> None:
        self.plan, self.every, self.sink = plan, int(every), sink
        self.record = record or sink is not None
        n_t = plan.n_steps + 1
        self.n_rec = (n_t - 1) // self.every + 1 if self.record and sink is None else 0
        # written by the shell up to each robot's end; trace() sets what was not to NaN
        self.rec = np.empty((self.n_rec + 1, N_RECORD, plan.n))
        self.ref = np.empty((self.n_rec, 6, plan.n))
        self._filled = 0  # reference rows written so far
        self._kept: np.ndarray = np.empty(0, dtype=np.int64)

    def chunk(self, k0: int, ref: FloatArray) -> tuple[FloatArray, np.ndarray]:
        """``(rec, rows)`` for samples ``k0 .. k0 + C - 1`` whose references are ``ref``.

        ``ref`` is ``(C, 6, N)``, or ``(C, 6)`` when shared.
        """
        k = np.arange(k0, k0 + ref.shape[0])
        keep = (k % self.every == 0) if self.record else np.zeros(k.size, dtype=bool)
        ref3 = ref if ref.ndim == 3 else ref[:, :, None]
        if self.sink is None:
            rows = np.where(keep, k // self.every, self.n_rec).astype(np.int64)
            self.ref[rows[keep]] = ref3[keep]
            self._filled = max(self._filled, int(rows[keep].max(initial=-1)) + 1)
            return self.rec, rows
        m = int(keep.sum())
        self.rec = np.full((m + 1, N_RECORD, self.plan.n), np.nan)
        self.ref = np.broadcast_to(ref3[keep], (m, 6, self.plan.n)).copy()
        self._kept = k[keep]
        return self.rec, np.where(keep, np.cumsum(keep) - 1, m).astype(np.int64)

    def flush(self, diverged_step: np.ndarray) -> None:
        """Hand the chunk just recorded to the sink (nothing without one)."""
        if self.sink is None or self._kept.size == 0:
            return
        kept = self._kept
        local = np.where(diverged_step >= 0, np.searchsorted(kept, diverged_step), -1)
        m = kept.size
        self.sink(finish_trace(self.plan, self.rec[:m], self.ref, local, kept * self.plan.ts))
        self._kept = np.empty(0, dtype=np.int64)

    def trace(self, diverged_step: np.ndarray) -> Trace | None:
        """The whole run's :class:`Trace` (None when metrics only or streamed to a sink)."""
        if not self.record or self.sink is not None:
            return None
        every, n_rec = self.every, self.n_rec
        div = np.where(diverged_step >= 0, -(-diverged_step // every), -1)
        self.ref[self._filled :] = np.nan  # the run stopped before (every robot diverged)
        if np.any(div >= 0):  # a diverged robot's rows are NaN (unwritten once its block stopped)
            after = np.arange(n_rec)[:, None] >= np.where(div >= 0, div, n_rec)[None, :]
            self.rec[:n_rec] = np.where(after[:, None, :], np.nan, self.rec[:n_rec])
        t = np.arange(n_rec) * every * self.plan.ts
        return finish_trace(self.plan, self.rec[:n_rec], self.ref, div, t)


__all__ = ["Recorder", "finish_trace"]
