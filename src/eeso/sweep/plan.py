"""Chunking: the runs still to do, cut into batches that one engine call can run.

A chunk holds runs of one controller that agree on every *grouping* key (grid keys such
as ``simulation.dt`` that cannot vary within one batch, see :func:`eeso.sweep.build_sweep`).
Chunks are cut from the sorted run ids of each group, so the set of runs is fixed by the
sweep alone and the chunk size only changes how they are cut: results do not depend on it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from eeso.sweep.spec import Sweep

MAX_DEFAULT_CHUNK = 4096  # an engine call's fixed cost (plan, inputs, tables) spread thin
CHUNKS_PER_THREAD = 4  # enough chunks for load balance and a live progress bar


@dataclass(frozen=True)
class Chunk:
    """Runs for one ``eeso.simulate_batch`` call: same controller, same grouping keys."""

    run_ids: NDArray[np.int64]
    controller: str

    @property
    def n(self) -> int:
        """The number of runs."""
        return int(self.run_ids.size)

    @property
    def first(self) -> int:
        """The first run id."""
        return int(self.run_ids[0])

    @property
    def last(self) -> int:
        """The last run id."""
        return int(self.run_ids[-1])

    def vary(self, sweep: Sweep) -> dict[str, list[Any]]:
        """The ``vary`` mapping of ``eeso.simulate_batch`` for this chunk."""
        return sweep.values(self.run_ids)


def default_chunk_size(n_runs: int, n_threads: int) -> int:
    """About ``CHUNKS_PER_THREAD`` chunks per worker thread, at most ``MAX_DEFAULT_CHUNK`` runs.

    Examples
    --------
    >>> default_chunk_size(1000, 2), default_chunk_size(10**6, 8), default_chunk_size(3, 4)
    (125, 4096, 1)
    """
    per = math.ceil(n_runs / max(1, CHUNKS_PER_THREAD * n_threads))
    return max(1, min(MAX_DEFAULT_CHUNK, per))


def make_chunks(sweep: Sweep, todo: NDArray[np.int64], chunk_size: int) -> list[Chunk]:
    """Cut the run ids ``todo`` into chunks of at most ``chunk_size`` runs.

    Examples
    --------
    >>> from eeso.sweep import build_sweep
    >>> import eeso
    >>> sw = build_sweep(eeso.load_scenario(), grid={"initial.x": [0.0, 1.0, 2.0]})
    >>> [c.run_ids.tolist() for c in make_chunks(sw, np.arange(3), 2)]
    [[0, 1], [2]]
    """
    if chunk_size < 1:
        raise ValueError(f"chunk size must be >= 1; got {chunk_size}")
    todo = np.unique(np.asarray(todo, dtype=np.int64))
    if todo.size == 0:
        return []
    c, gi, _ = sweep.decompose(todo)
    grouping = [k for k, (key, _) in enumerate(sweep.grid) if key in sweep.grouping]
    labels = [c, *(gi[k] for k in grouping)]
    dims = (len(sweep.controllers), *(sweep.grid_shape[k] for k in grouping))
    label = np.ravel_multi_index(labels, dims) if len(labels) > 1 else c
    order = np.argsort(label, kind="stable")
    ids, label = todo[order], label[order]
    cuts = np.flatnonzero(np.diff(label)) + 1
    chunks = []
    for group in np.split(ids, cuts):
        name = sweep.controllers[int(sweep.decompose(group[:1])[0][0])]
        for start in range(0, group.size, chunk_size):
            chunks.append(Chunk(run_ids=group[start : start + chunk_size], controller=name))
    return chunks


__all__ = ["Chunk", "default_chunk_size", "make_chunks"]
