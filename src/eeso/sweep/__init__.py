"""Sweeps and Monte Carlo studies on Dask (docs/guide/sweeps.md), resumable, with nothing lost.

- :mod:`eeso.sweep.spec`: the sweep file (grids, seeded draws, controllers), validated
  before any work (:func:`load_sweep`, :func:`build_sweep`);
- :mod:`eeso.sweep.plan`: run ids and chunks (one ``eeso.simulate_batch`` call each);
- :mod:`eeso.sweep.runner`: execution on Dask distributed (:func:`run_sweep`,
  :func:`grid_on_dask`);
- :mod:`eeso.sweep.cluster`: the Dask client (an embedded cluster or a scheduler by
  address) and a quiet shutdown when interrupted;
- :mod:`eeso.sweep.store`: the Parquet dataset under ``OUT/results/``, manifest, resume
  (:func:`load_results`);
- :mod:`eeso.sweep.summary`: statistics per controller (:func:`summarize`).
"""

from eeso.sweep.plan import Chunk, default_chunk_size, make_chunks
from eeso.sweep.runner import SweepError, SweepReport, grid_on_dask, run_sweep
from eeso.sweep.spec import Sweep, build_sweep, draw_samples, load_sweep
from eeso.sweep.store import SweepStore, load_results
from eeso.sweep.summary import summarize

__all__ = [
    "Chunk",
    "Sweep",
    "SweepError",
    "SweepReport",
    "SweepStore",
    "build_sweep",
    "default_chunk_size",
    "draw_samples",
    "grid_on_dask",
    "load_results",
    "load_sweep",
    "make_chunks",
    "run_sweep",
    "summarize",
]
