"""Registry of simulation backends: name -> function ``Plan -> Trace``.

``"numba"`` (the compiled engine, :mod:`eeso.sim.numba_engine`, imported on first use) is
registered when Numba is installed; ``"auto"`` takes the first registered name of :data:`PREFERENCE`. Backends that
can stream metrics without storing the series also register in :data:`METRICS_BACKENDS`.
"""

from __future__ import annotations

import importlib.util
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
if importlib.util.find_spec("numba") is not None:
    # imported on first use: Numba and the engine's kernel set-up take a second or two

    def _run_numba(plan: Plan) -> Trace:
        from eeso.sim.numba_engine import run_numba

        return run_numba(plan)

    def _run_numba_metrics(plan: Plan) -> dict[str, FloatArray]:
        from eeso.sim.numba_engine import run_numba_metrics

        return run_numba_metrics(plan)

    def _run_numba_series(plan: Plan, every: int) -> tuple[Trace, dict[str, FloatArray]]:
        from eeso.sim.numba_engine import run_numba_series

        return run_numba_series(plan, every)

    BACKENDS["numba"] = _run_numba
    METRICS_BACKENDS["numba"] = _run_numba_metrics
    SERIES_BACKENDS["numba"] = _run_numba_series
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
