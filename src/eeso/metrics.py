"""Tracking metrics of SPEC §6, computed for a whole batch from its :class:`Trace`.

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

from eeso._types import FloatArray
from eeso.model import wrap_angle

if TYPE_CHECKING:
    from eeso.sim.trace import Trace

METRIC_NAMES = (
    "rms_error",
    "max_error",
    "final_error",
    "iae",
    "ise",
    "itae",
    "settling_time",
    "max_torque",
    "control_energy",
    "orientation_rms_error",
    "disturbance_estimate_rms_error",
    "diverged",
    "diverged_at",
)

SETTLING_BAND = 0.02


def _time_sum(f: FloatArray) -> FloatArray:
    """Sum over time of a ``(T, N)`` array, in an order that does not depend on ``N``.

    NumPy sums a contiguous axis pairwise but a strided one sequentially, so summing
    ``axis=0`` directly would give a lone robot different last bits than a batch.
    """
    return np.ascontiguousarray(f.T).sum(axis=1)


def _trapezoid(f: FloatArray, valid: np.ndarray, dt: float) -> FloatArray:
    g = np.where(valid, f, 0.0)
    n_valid = valid.sum(axis=0)
    last = np.take_along_axis(g, np.maximum(n_valid - 1, 0)[None, :], axis=0)[0]
    return dt * (_time_sum(g) - 0.5 * (g[0] + last))


def _masked(f: FloatArray, mask: np.ndarray, how: str) -> FloatArray:
    count = mask.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        if how == "rms":
            out = np.sqrt(_time_sum(np.where(mask, f * f, 0.0)) / count)
        else:
            out = np.where(mask, f, -np.inf).max(axis=0)
    return np.where(count > 0, out, np.nan)


def heading_error(trace: Trace) -> FloatArray:
    """``(T, N)`` heading-point error ``|p - r|``."""
    d = trace.heading - trace.reference[..., :2]
    return np.hypot(d[..., 0], d[..., 1])


def orientation_error(trace: Trace) -> FloatArray:
    """``(T, N)`` orientation error ``phi - atan2(r_y', r_x')`` wrapped to ``(-pi, pi]``."""
    phi_r = np.arctan2(trace.reference[..., 3], trace.reference[..., 2])
    return wrap_angle(trace.state[..., 2] - phi_r)


def metric_arrays(trace: Trace, steady_state_from: float) -> dict[str, FloatArray]:
    """Every metric as an ``(N,)`` array (NaN where undefined)."""
    t = trace.t
    dt = float(t[1] - t[0]) if t.size > 1 else 0.0
    valid = trace.valid
    steady = valid & (t >= steady_state_from - 1e-12)[:, None]
    e = heading_error(trace)
    n_valid = valid.sum(axis=0)
    last = np.maximum(n_valid - 1, 0)

    band = SETTLING_BAND * e[0]
    outside = valid & (e > band[None, :])
    idx = np.arange(t.size)[:, None]
    last_out = np.where(outside, idx, -1).max(axis=0)
    settle_idx = last_out + 1
    settling = np.where(settle_idx < n_valid, t[np.minimum(settle_idx, t.size - 1)], np.nan)

    tau2 = (trace.tau**2).sum(axis=-1)
    interval = valid & (idx < (n_valid - 1)[None, :])
    est_err = np.linalg.norm(trace.observer[..., 4:6] - trace.estimate_target, axis=-1)
    tau_abs = np.abs(trace.tau).max(axis=-1)

    return {
        "rms_error": _masked(e, steady, "rms"),
        "max_error": _masked(e, steady, "max"),
        "final_error": np.where(
            n_valid > 0, np.take_along_axis(e, last[None, :], axis=0)[0], np.nan
        ),
        "iae": _trapezoid(e, valid, dt),
        "ise": _trapezoid(e * e, valid, dt),
        "itae": _trapezoid(t[:, None] * e, valid, dt),
        "settling_time": settling,
        "max_torque": _masked(tau_abs, valid, "max"),
        "control_energy": dt * _time_sum(np.where(interval, tau2, 0.0)),
        "orientation_rms_error": _masked(orientation_error(trace), steady, "rms"),
        "disturbance_estimate_rms_error": _masked(est_err, steady & np.isfinite(est_err), "rms"),
        "diverged": trace.diverged.astype(float),
        "diverged_at": np.where(trace.diverged, t[np.maximum(trace.diverged_step, 0)], np.nan),
    }


def metrics_row(arrays: dict[str, FloatArray], i: int) -> dict[str, Any]:
    """Metrics of robot ``i`` as JSON-ready Python values (``None`` for undefined)."""
    row: dict[str, Any] = {}
    for name in METRIC_NAMES:
        value = float(arrays[name][i])
        if name == "diverged":
            row[name] = bool(value)
        else:
            row[name] = value if np.isfinite(value) else None
    return row
