"""The built-in metrics (docs/reference/contracts.md) as members of the metric family.

Each folds a sample into its accumulator rows (:mod:`eeso.metrics.family`):

- ``tracking``: the heading-point error ``e``: the steady-state RMS and max, the last
  value, the trapezoid integrals IAE, ISE, ITAE over the valid samples, the 2 % settling
  band of the initial error;
- ``torque``: the largest applied torque and the control energy (the held torque's
  ``tau . tau`` integrated exactly over each interval);
- ``orientation``, ``estimate``: steady-state RMS of the orientation error and of the
  disturbance estimate's error;
- ``divergence``: whether and when the run diverged (no rows: from the divergence step);
- ``verdict``: whether the run converged, and the trend of the error over the steady
  window (its quarters and halves; :func:`trend`).

Their ``finish`` gives NaN where a metric has no samples.
"""

from __future__ import annotations

import numpy as np

from eeso._constants import ERROR_FLOOR, GROWTH_MARGIN, SETTLING_BAND
from eeso._jit import jitable
from eeso._types import FloatArray
from eeso.metrics.family import BUILTIN, Metric, Output, Run, register_metric

# rows of the tracking member (relative to its first row)
SUM_E2_STEADY, COUNT_STEADY, MAX_E_STEADY, E_LAST, SUM_E, SUM_E2, SUM_TE, E0 = range(8)
LAST_OUT, N_VALID = 8, 9
# rows of the torque member
MAX_TAU, ENERGY, TAU2_LAST = 0, 1, 2
# rows of the verdict: the steady window's start and quarter length (set at the start),
# the max error of each quarter, the sum of e^2 and the count of its second half
Q_FROM, Q_LEN, MAX_Q, SUM_E2_LATE, COUNT_LATE = 0, 1, 2, 6, 7  # MAX_Q: 4 rows


@jitable
def tracking_accumulate(A, i, a, s):  # type: ignore[no-untyped-def]
    """The heading-point error's sums, max, last value and settling of sample ``s``."""
    where = np.where
    e, valid = s.e, s.valid
    st = np.logical_and(valid, s.steady)
    if s.k == 0:
        A[a + E0, i] = where(s.bad, np.nan, e)
    e0 = A[a + E0, i]
    A[a + SUM_E2_STEADY, i] = A[a + SUM_E2_STEADY, i] + where(st, s.e2, 0.0)
    A[a + COUNT_STEADY, i] = A[a + COUNT_STEADY, i] + where(st, 1.0, 0.0)
    A[a + MAX_E_STEADY, i] = where(
        st, np.maximum(A[a + MAX_E_STEADY, i], e), A[a + MAX_E_STEADY, i]
    )  # fmt: skip
    A[a + E_LAST, i] = where(valid, e, A[a + E_LAST, i])
    A[a + SUM_E, i] = A[a + SUM_E, i] + where(valid, e, 0.0)
    A[a + SUM_E2, i] = A[a + SUM_E2, i] + where(valid, e * e, 0.0)
    A[a + SUM_TE, i] = A[a + SUM_TE, i] + where(valid, s.tk * e, 0.0)
    out = np.logical_and(valid, e > SETTLING_BAND * e0)
    A[a + LAST_OUT, i] = where(out, 1.0 * s.k, A[a + LAST_OUT, i])
    A[a + N_VALID, i] = A[a + N_VALID, i] + where(valid, 1.0, 0.0)


def _tracking_start(n: int, steady_from: float, t_end: float) -> FloatArray:
    a = np.zeros((10, n))
    a[MAX_E_STEADY] = -np.inf
    a[LAST_OUT] = -1.0
    a[E0] = np.nan
    return a


def _tracking_finish(A: FloatArray, run: Run) -> dict[str, FloatArray]:
    ts = run.ts
    n_valid = A[N_VALID]
    any_valid = n_valid > 0
    count = A[COUNT_STEADY]
    e0 = np.where(any_valid, A[E0], 0.0)
    e_last = np.where(any_valid, A[E_LAST], 0.0)
    t_last = np.maximum(n_valid - 1, 0) * ts
    settle = A[LAST_OUT] + 1.0
    return {
        "rms_error": np.where(count > 0, np.sqrt(A[SUM_E2_STEADY] / count), np.nan),
        "max_error": np.where(count > 0, A[MAX_E_STEADY], np.nan),
        "final_error": np.where(any_valid, A[E_LAST], np.nan),
        "iae": ts * (A[SUM_E] - 0.5 * (e0 + e_last)),
        "ise": ts * (A[SUM_E2] - 0.5 * (e0 * e0 + e_last * e_last)),
        "itae": ts * (A[SUM_TE] - 0.5 * (0.0 * e0 + t_last * e_last)),
        "settling_time": np.where(settle < n_valid, settle * ts, np.nan),
    }


@jitable
def torque_accumulate(A, i, a, s):  # type: ignore[no-untyped-def]
    """The largest applied torque and the energy of the torque held before sample ``s``."""
    where = np.where
    valid = s.valid
    tau2 = s.tr * s.tr + s.tl * s.tl
    tau_abs = np.maximum(np.abs(s.tr), np.abs(s.tl))
    A[a + MAX_TAU, i] = where(valid, np.maximum(A[a + MAX_TAU, i], tau_abs), A[a + MAX_TAU, i])
    if s.k > 0:
        A[a + ENERGY, i] = A[a + ENERGY, i] + where(valid, A[a + TAU2_LAST, i], 0.0)
    A[a + TAU2_LAST, i] = where(valid, tau2, A[a + TAU2_LAST, i])


def _torque_start(n: int, steady_from: float, t_end: float) -> FloatArray:
    a = np.zeros((3, n))
    a[MAX_TAU] = -np.inf
    return a


def _torque_finish(A: FloatArray, run: Run) -> dict[str, FloatArray]:
    any_valid = run.rows("tracking")[N_VALID] > 0
    return {
        "max_torque": np.where(any_valid, A[MAX_TAU], np.nan),
        "control_energy": run.ts * A[ENERGY],
    }


@jitable
def orientation_accumulate(A, i, a, s):  # type: ignore[no-untyped-def]
    """The sum of the squared orientation error over the steady window."""
    st = np.logical_and(s.valid, s.steady)
    A[a, i] = A[a, i] + np.where(st, s.ori * s.ori, 0.0)


def _orientation_finish(A: FloatArray, run: Run) -> dict[str, FloatArray]:
    count = run.rows("tracking")[COUNT_STEADY]
    return {"orientation_rms_error": np.where(count > 0, np.sqrt(A[0] / count), np.nan)}


@jitable
def estimate_accumulate(A, i, a, s):  # type: ignore[no-untyped-def]
    """The sum and count of the disturbance estimate's squared error over the steady window."""
    st = np.logical_and(s.valid, s.steady)
    est2 = s.est_x * s.est_x + s.est_y * s.est_y
    ok = np.logical_and(st, est2 < np.inf)
    A[a, i] = A[a, i] + np.where(ok, est2, 0.0)
    A[a + 1, i] = A[a + 1, i] + np.where(ok, 1.0, 0.0)


def _estimate_finish(A: FloatArray, run: Run) -> dict[str, FloatArray]:
    return {"disturbance_estimate_rms_error": np.where(A[1] > 0, np.sqrt(A[0] / A[1]), np.nan)}


def _divergence_finish(A: FloatArray, run: Run) -> dict[str, FloatArray]:
    diverged = run.diverged_step >= 0
    return {
        "diverged": diverged.astype(float),
        "diverged_at": np.where(diverged, np.maximum(run.diverged_step, 0) * run.ts, np.nan),
    }


@jitable
def verdict_accumulate(A, i, a, s):  # type: ignore[no-untyped-def]
    """The max error of each quarter of the steady window, the sums of its second half."""
    e, tk = s.e, s.tk
    st = np.logical_and(s.valid, s.steady)
    base, ql = A[a + Q_FROM, i], A[a + Q_LEN, i]
    for q in range(4):
        lo = tk >= base + q * ql - 1e-12
        inq = np.logical_and(
            st, np.logical_and(lo, np.logical_or(q == 3, tk < base + (q + 1) * ql - 1e-12))
        )
        r = a + MAX_Q + q
        A[r, i] = np.where(inq, np.maximum(A[r, i], e), A[r, i])
    late = np.logical_and(st, tk >= base + 2.0 * ql - 1e-12)
    A[a + SUM_E2_LATE, i] = A[a + SUM_E2_LATE, i] + np.where(late, s.e2, 0.0)
    A[a + COUNT_LATE, i] = A[a + COUNT_LATE, i] + np.where(late, 1.0, 0.0)


def _verdict_start(n: int, steady_from: float, t_end: float) -> FloatArray:
    a = np.zeros((8, n))
    a[Q_FROM] = steady_from
    a[Q_LEN] = 0.25 * max(t_end - steady_from, 0.0) if np.isfinite(t_end) else np.inf
    a[MAX_Q : MAX_Q + 4] = -np.inf
    return a


def trend(
    V: FloatArray, T: FloatArray, diverged: np.ndarray, ts: float
) -> tuple[np.ndarray, FloatArray, FloatArray]:
    """``growing``, ``growth_rate`` [1/s] and ``late_max_error`` [m] from the accumulators.

    ``V``: the verdict's rows, ``T`` the tracking member's. The steady window's second half
    against its first: ``growing`` when both its max and its RMS error exceed the first
    half's by more than ``GROWTH_MARGIN`` (20 %), the max error rises from each quarter of
    the window to the next, and the second half's max is above ``ERROR_FLOOR`` (1 nm). A
    stationary random error passes the halves' test by chance now and then, seldom the
    quarters' too; a periodic one repeats its max in each half once a half holds a whole
    period. ``growth_rate`` is ``ln(RMS_2 / RMS_1)`` over the time between the halves
    (negative: decaying). Undefined (NaN, never growing) for a diverged run and a window
    with a quarter without samples.
    """
    mq = V[MAX_Q : MAX_Q + 4]
    n_late = V[COUNT_LATE]
    n_early = T[COUNT_STEADY] - n_late
    judged = ~diverged & np.all(mq > -np.inf, axis=0)
    first, second = np.maximum(mq[0], mq[1]), np.maximum(mq[2], mq[3])
    rising = (mq[1] > mq[0]) & (mq[2] > mq[1]) & (mq[3] > mq[2])
    grow = 1.0 + GROWTH_MARGIN
    with np.errstate(invalid="ignore", divide="ignore"):
        ms_early = (T[SUM_E2_STEADY] - V[SUM_E2_LATE]) / n_early
        ms_late = V[SUM_E2_LATE] / n_late
        rate = 0.5 * np.log(ms_late / ms_early) / (0.5 * (n_early + n_late) * ts)
        growing = (
            judged
            & rising
            & (second > grow * first)
            & (ms_late > grow * grow * ms_early)
            & (second > ERROR_FLOOR)
        )
    late_max = np.where(~diverged & (mq[2] > -np.inf), second, np.nan)
    return growing, np.where(judged & np.isfinite(rate), rate, np.nan), late_max


def _verdict_finish(A: FloatArray, run: Run) -> dict[str, FloatArray]:
    diverged = run.diverged_step >= 0
    growing, rate, late_max = trend(A, run.rows("tracking"), diverged, run.ts)
    ok = ~diverged & (run.values["max_error"] <= run.tolerance) & ~growing
    return {
        "converged": ok.astype(float),
        "growing": growing.astype(float),
        "growth_rate": rate,
        "late_max_error": late_max,
    }


_M, _RAD, _NM = "m", "rad", "N m"
BUILTINS = (
    Metric(
        "tracking",
        (
            Output("rms_error", _M, "steady-state RMS of the heading-point error e = |p - r|"),
            Output("max_error", _M, "steady-state max of e"),
            Output("final_error", _M, "e at the last valid sample"),
            Output("iae", "m s", "integral of e over the run (trapezoid rule)"),
            Output("ise", "m^2 s", "integral of e^2 over the run"),
            Output("itae", "m s^2", "integral of t e over the run"),
            Output("settling_time", "s", "time e stays within 2 % of the initial error"),
        ),
        10, tracking_accumulate, _tracking_finish, _tracking_start,
        "the heading-point error",
    ),
    Metric(
        "torque",
        (
            Output("max_torque", _NM, "largest applied wheel torque"),
            Output("control_energy", "N^2 m^2 s", "integral of tau . tau (the held torque)"),
        ),
        3, torque_accumulate, _torque_finish, _torque_start, "the applied torques",
    ),
    Metric(
        "orientation",
        (Output("orientation_rms_error", _RAD, "steady-state RMS of the orientation error"),),
        1, orientation_accumulate, _orientation_finish, None, "the orientation error",
    ),
    Metric(
        "estimate",
        (
            Output(
                "disturbance_estimate_rms_error", "m/s^2",
                "steady-state RMS of z3 minus what it estimates",
            ),
        ),
        2, estimate_accumulate, _estimate_finish, None, "the disturbance estimate's error",
    ),
    Metric(
        "divergence",
        (
            Output("diverged", "", "the error reached the divergence threshold", "bool"),
            Output("diverged_at", "s", "when it did (null if not)"),
        ),
        0, None, _divergence_finish, None, "divergence",
    ),
    Metric(
        "verdict",
        (
            Output("converged", "", "not diverged, steady max error within the tolerance, "
                   "not growing", "bool"),
            Output("growing", "", "the steady window's second half worse than its first", "bool"),
            Output("growth_rate", "1/s", "ln(RMS_2 / RMS_1) over the time between the halves"),
            Output("late_max_error", _M, "max of e over the steady window's second half"),
        ),
        8, verdict_accumulate, _verdict_finish, _verdict_start,
        "the verdict and the error's trend",
    ),
)  # fmt: skip
for _m in BUILTINS:
    register_metric(_m)
    BUILTIN.add(_m.name)

__all__ = ["BUILTINS", "trend"]
