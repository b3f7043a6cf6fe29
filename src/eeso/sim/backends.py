"""Registry of simulation backends: name -> function ``Plan -> Trace``.

``"numba"`` (the compiled engine, :mod:`eeso.sim.numba_engine`) is registered when Numba
imports; ``"auto"`` takes the first registered name of :data:`PREFERENCE`. Backends that
can stream metrics without storing the series also register in :data:`METRICS_BACKENDS`.
"""

from __future__ import annotations

from collections.abc import Callable

from eeso._types import FloatArray
from eeso.sim.numpy_engine import run_numpy
from eeso.sim.plan import Plan
from eeso.sim.trace import Trace

Backend = Callable[[Plan], Trace]
MetricsBackend = Callable[[Plan], dict[str, FloatArray]]
SeriesBackend = Callable[[Plan, int], tuple[Trace, dict[str, FloatArray]]]

BACKENDS: dict[str, Backend] = {"numpy": run_numpy}
METRICS_BACKENDS: dict[str, MetricsBackend] = {}
SERIES_BACKENDS: dict[str, SeriesBackend] = {}
try:
    from eeso.sim.numba_engine import run_numba, run_numba_metrics, run_numba_series

    BACKENDS["numba"] = run_numba
    METRICS_BACKENDS["numba"] = run_numba_metrics
    SERIES_BACKENDS["numba"] = run_numba_series
except ImportError:  # pragma: no cover - numba is a dependency
    pass
PREFERENCE = ("numba", "numpy")  # fastest first; "auto" takes the first registered


def resolve(name: str) -> str:
    """The backend name ``name`` stands for (``"auto"``: the fastest registered)."""
    if name == "auto":
        return next(b for b in PREFERENCE if b in BACKENDS)
    if name not in BACKENDS:
        raise ValueError(f"backend must be one of {['auto', *BACKENDS]}; got {name!r}")
    return name


def get_backend(name: str) -> Backend:
    """The backend called ``name``, or the fastest available for ``"auto"``."""
    return BACKENDS[resolve(name)]
