"""Tracking metrics (docs/reference/contracts.md), computed for a whole batch from its :class:`Trace`.

The metrics are the members of the metric family (:mod:`eeso.metrics.family`; the built-in
ones in :mod:`eeso.metrics.members`); :func:`register_metric` adds one, and every run,
table and store reports it from then on.

Heading-point error ``e(t) = |p - r|``. ``rms_error``, ``max_error``,
``orientation_rms_error`` and ``disturbance_estimate_rms_error`` use the steady-state
window ``t >= steady_state_from``; ``iae``, ``ise``, ``itae`` integrate (trapezoidal
rule) over the whole run; ``control_energy`` integrates ``tau . tau`` exactly for the
held torque. Metrics of a diverged run use the samples before divergence; a metric
with no samples is ``None`` (JSON ``null``), never NaN.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from eeso._constants import CONVERGENCE_TOLERANCE
from eeso._types import FloatArray
from eeso.metrics import members as _members  # noqa: F401  (registers the built-in metrics)
from eeso.metrics.family import METRICS, Metric, Names, Output, Run, Sample, register_metric
from eeso.model import wrap_angle

if TYPE_CHECKING:
    from eeso.sim.trace import Trace

#: the outputs of the registered metric members (:mod:`eeso.metrics.family`), in order: a
#: live view, so a metric registered later is among them
METRIC_NAMES = Names()
#: those stored as booleans (JSON true/false, Parquet bool)
BOOL_METRICS = Names("bool")
#: the three outcome classes of a run, worst first; a class's index is its code
OUTCOMES = ("diverged", "not converged", "converged")
DIVERGED, NOT_CONVERGED, CONVERGED = 0, 1, 2


def heading_error(trace: Trace) -> FloatArray:
    """``(T, N)`` heading-point error ``|p - r|``."""
    d = trace.heading - trace.reference[..., :2]
    return np.hypot(d[..., 0], d[..., 1])


def orientation_error(trace: Trace) -> FloatArray:
    """``(T, N)`` orientation error ``phi - atan2(r_y', r_x')`` wrapped to ``(-pi, pi]``."""
    phi_r = np.arctan2(trace.reference[..., 3], trace.reference[..., 2])
    return wrap_angle(trace.state[..., 2] - phi_r)


def metric_arrays(
    trace: Trace, steady_state_from: float, convergence_tolerance: float = CONVERGENCE_TOLERANCE
) -> dict[str, FloatArray]:
    """Every metric as an ``(N,)`` array (NaN where undefined) for a stored trace.

    The samples are folded one by one through the same accumulator the engines stream
    (:func:`eeso.sim.streaming.fold`), so a stored trace and a streamed run give the same
    numbers by the same code.
    """
    from eeso.sim import streaming as ST

    t = trace.t
    dt = float(t[1] - t[0]) if t.size > 1 else 0.0
    d = trace.heading - trace.reference[..., :2]
    e2 = np.ascontiguousarray(d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1])
    est = trace.observer[..., 4:6] - trace.estimate_target
    args = (
        e2,
        np.ascontiguousarray(trace.tau[..., 0]),
        np.ascontiguousarray(trace.tau[..., 1]),
        np.ascontiguousarray(est[..., 0]),
        np.ascontiguousarray(est[..., 1]),
        np.ascontiguousarray(orientation_error(trace)),
        np.ascontiguousarray(t, dtype=float),
        np.asarray(trace.diverged_step, dtype=np.int64),
        float(steady_state_from),
    )
    t_end = float(t[-1]) if t.size else 0.0
    A = ST.new_accumulators(e2.shape[1], float(steady_state_from), t_end)
    with np.errstate(all="ignore"):
        try:  # every robot through the compiled fold, else over the batch at once
            from eeso.sim.compiled import metrics_fold
        except ImportError:  # pragma: no cover - numba is a dependency
            ST.folder()(A, slice(None), *args)
        else:
            metrics_fold()(A, *args)
    return ST.finalize(A, trace.diverged_step, dt, convergence_tolerance)


def outcomes(runs: Any) -> Any:
    """Outcome class of runs: 0 diverged, 1 not converged, 2 converged (:data:`OUTCOMES`).

    The one reading of the engine's ``diverged`` and ``converged`` metrics (``converged``
    already holds ``simulation.convergence_tolerance``: nothing is recomputed here).

    Parameters
    ----------
    runs : mapping or DataFrame
        One run's metrics (``Result.metrics``, a metrics.json) or a table with one row per
        run (:func:`eeso.simulate_batch`, sweep results): anything indexable by
        ``"diverged"`` and ``"converged"``.

    Returns
    -------
    int or ndarray of int8
        The class code of the run, or one per row.

    Raises
    ------
    ValueError
        If ``runs`` has no ``converged`` (metrics written before the metric existed).

    Examples
    --------
    >>> outcomes({"diverged": False, "converged": True})
    2
    >>> import pandas as pd
    >>> df = pd.DataFrame({"diverged": [True, False, False], "converged": [False, False, True]})
    >>> outcomes(df).tolist(), [OUTCOMES[c] for c in outcomes(df)]
    ([0, 1, 2], ['diverged', 'not converged', 'converged'])
    """
    try:
        div, conv = runs["diverged"], runs["converged"]
    except KeyError as err:
        raise ValueError(
            f"runs: need the metrics 'diverged' and 'converged'; {err} is missing "
            "(results written by an older eeso: simulate them again)"
        ) from None
    div = np.asarray(div, dtype=bool)
    conv = np.asarray(conv, dtype=bool)
    codes = np.where(div, DIVERGED, np.where(conv, CONVERGED, NOT_CONVERGED)).astype(np.int8)
    return int(codes) if codes.ndim == 0 else codes


#: the verdict of a run, by its class code (:func:`outcomes`)
VERDICTS = ("diverged", "not settled", "converged")


def verdict(m: Any) -> str:
    """A run's verdict from its metrics: ``"converged"``, ``"not settled"`` or ``"diverged"``.

    Converged: not diverged, the steady max error within ``simulation.convergence_tolerance``
    and the error not ``growing`` (the steady window's second half against its first).
    Not settled: neither; :func:`verdict_reason` says why (growing, still decaying, or
    bounded above the tolerance).

    Examples
    --------
    >>> verdict({"diverged": False, "converged": False, "growing": True})
    'not settled'
    """
    return VERDICTS[outcomes(m)]


def verdict_reason(m: Any, tol: float) -> str:
    """Why a run is not converged, from its metrics (the evidence, with numbers).

    Examples
    --------
    >>> verdict_reason({"diverged": False, "converged": False, "growing": True,
    ...                 "growth_rate": 0.0446, "max_error": 0.0298, "late_max_error": 0.0298}, 0.5)
    "not settled: the error is growing (0.0446 1/s, the steady window's second half against its first; steady max error 0.0298 m)"
    """
    code = outcomes(m)
    if code == CONVERGED:
        return "converged"
    if code == DIVERGED:
        return f"diverged at t = {m['diverged_at']:.3f} s"
    if m.get("growing"):
        return (
            f"not settled: the error is growing ({m['growth_rate']:.3g} 1/s, the steady "
            f"window's second half against its first; steady max error {m['max_error']:.3g} m)"
        )
    late, worst, rate = m.get("late_max_error"), m.get("max_error"), m.get("growth_rate")
    if worst is None or late is None:
        return "not settled: the steady window holds no samples to judge"
    state = "still decaying" if late <= tol or (rate is not None and rate < 0.0) else "bounded"
    return (
        f"not settled: steady max error {worst:.3g} m is above simulation.convergence_tolerance"
        f" = {tol:g} m ({state}: {late:.3g} m over the steady window's second half)"
    )


def metrics_row(arrays: dict[str, FloatArray], i: int) -> dict[str, Any]:
    """Metrics of robot ``i`` as JSON-ready Python values (``None`` for undefined)."""
    row: dict[str, Any] = {}
    for name in METRIC_NAMES:
        value = float(arrays[name][i])
        if name in BOOL_METRICS:
            row[name] = bool(value)
        else:
            row[name] = value if np.isfinite(value) else None
    return row


__all__ = [
    "BOOL_METRICS",
    "CONVERGED",
    "DIVERGED",
    "METRICS",
    "METRIC_NAMES",
    "NOT_CONVERGED",
    "OUTCOMES",
    "VERDICTS",
    "Metric",
    "Output",
    "Run",
    "Sample",
    "heading_error",
    "metric_arrays",
    "metrics_row",
    "orientation_error",
    "outcomes",
    "register_metric",
    "verdict",
    "verdict_reason",
]
