"""Streaming metrics: the metrics of :mod:`eeso.metrics` accumulated sample by sample.

:func:`accumulate` folds one sample of one robot into a column of the accumulator array
``A`` (``(N_ACC, N)``); :func:`finalize` turns the columns into the same ``(N,)`` arrays
as :func:`eeso.metrics.metric_arrays` computes from a full trace: trapezoid integrals over
the valid samples, the steady-state window ``t >= steady_state_from``, the 2 % settling
band, the torque held over each interval, NaN where a metric has no samples. Memory is
``O(N)``, independent of the number of steps. Every store is an unconditional select, so
the compiled loop over robots stays branch-free.
"""

from __future__ import annotations

import numpy as np

from eeso._constants import CONVERGENCE_TOLERANCE, ERROR_FLOOR, GROWTH_MARGIN, SETTLING_BAND
from eeso._jit import jitable
from eeso._rows import N_ACC
from eeso._types import FloatArray

# accumulator rows
SUM_E2_STEADY, COUNT_STEADY, MAX_E_STEADY, E_LAST, SUM_E, SUM_E2, SUM_TE, E0 = range(8)
LAST_OUT, MAX_TAU, ENERGY, TAU2_LAST, SUM_ORI2, SUM_EST2, COUNT_EST, N_VALID = range(8, 16)
# the verdict's rows: the steady window's start and quarter length (set at the start, read
# by accumulate), the max error of each quarter, the sum of e^2 and the count of its second half
Q_FROM, Q_LEN, MAX_Q, SUM_E2_LATE, COUNT_LATE = 16, 17, 18, 22, 23  # MAX_Q: 4 rows


def new_accumulators(n: int, steady_from: float = np.inf, t_end: float = np.inf) -> FloatArray:
    """Fresh ``(N_ACC, n)`` accumulators of a run whose steady window is ``[steady_from, t_end]``."""
    a = np.zeros((N_ACC, n))
    a[MAX_E_STEADY] = -np.inf
    a[MAX_TAU] = -np.inf
    a[LAST_OUT] = -1.0
    a[E0] = np.nan
    a[Q_FROM] = steady_from
    a[Q_LEN] = 0.25 * max(t_end - steady_from, 0.0) if np.isfinite(t_end) else np.inf
    a[MAX_Q : MAX_Q + 4] = -np.inf
    return a


@jitable
def accumulate(A, i, k, tk, valid, bad, steady, e2, tr, tl, est_x, est_y, ori):  # type: ignore[no-untyped-def]
    """Fold sample ``k`` (time ``tk``) of robot(s) ``i`` into ``A[:, i]``.

    ``valid``: the sample is before divergence; ``bad``: the robot diverges at this sample
    (its recorded values are NaN); ``steady``: ``tk`` is in the steady-state window;
    ``e2 = |p - r|^2``; ``tr, tl`` the applied torques; ``est_x, est_y`` = ``z3`` minus
    its target; ``ori`` the wrapped orientation error. ``i`` is an index or a slice (every
    store is a select, so the same code runs on one robot or a batch).
    """
    where = np.where
    e = np.sqrt(e2)
    st = np.logical_and(valid, steady)
    if k == 0:
        A[E0, i] = where(bad, np.nan, e)
    e0 = A[E0, i]
    A[SUM_E2_STEADY, i] = A[SUM_E2_STEADY, i] + where(st, e2, 0.0)
    A[COUNT_STEADY, i] = A[COUNT_STEADY, i] + where(st, 1.0, 0.0)
    A[MAX_E_STEADY, i] = where(st, np.maximum(A[MAX_E_STEADY, i], e), A[MAX_E_STEADY, i])
    A[E_LAST, i] = where(valid, e, A[E_LAST, i])
    A[SUM_E, i] = A[SUM_E, i] + where(valid, e, 0.0)
    A[SUM_E2, i] = A[SUM_E2, i] + where(valid, e * e, 0.0)
    A[SUM_TE, i] = A[SUM_TE, i] + where(valid, tk * e, 0.0)
    out = np.logical_and(valid, e > SETTLING_BAND * e0)
    A[LAST_OUT, i] = where(out, 1.0 * k, A[LAST_OUT, i])
    tau2 = tr * tr + tl * tl
    tau_abs = np.maximum(np.abs(tr), np.abs(tl))
    A[MAX_TAU, i] = where(valid, np.maximum(A[MAX_TAU, i], tau_abs), A[MAX_TAU, i])
    if k > 0:
        A[ENERGY, i] = A[ENERGY, i] + where(valid, A[TAU2_LAST, i], 0.0)
    A[TAU2_LAST, i] = where(valid, tau2, A[TAU2_LAST, i])
    A[SUM_ORI2, i] = A[SUM_ORI2, i] + where(st, ori * ori, 0.0)
    est2 = est_x * est_x + est_y * est_y
    est_ok = np.logical_and(st, est2 < np.inf)
    A[SUM_EST2, i] = A[SUM_EST2, i] + where(est_ok, est2, 0.0)
    A[COUNT_EST, i] = A[COUNT_EST, i] + where(est_ok, 1.0, 0.0)
    A[N_VALID, i] = A[N_VALID, i] + where(valid, 1.0, 0.0)
    # the verdict: the steady window's quarters (from A[Q_FROM], each A[Q_LEN] long)
    base, ql = A[Q_FROM, i], A[Q_LEN, i]
    for q in range(4):
        lo = tk >= base + q * ql - 1e-12
        inq = np.logical_and(
            st, np.logical_and(lo, np.logical_or(q == 3, tk < base + (q + 1) * ql - 1e-12))
        )
        A[MAX_Q + q, i] = where(inq, np.maximum(A[MAX_Q + q, i], e), A[MAX_Q + q, i])
    late = np.logical_and(st, tk >= base + 2.0 * ql - 1e-12)
    A[SUM_E2_LATE, i] = A[SUM_E2_LATE, i] + where(late, e2, 0.0)
    A[COUNT_LATE, i] = A[COUNT_LATE, i] + where(late, 1.0, 0.0)


@jitable
def fold(A, i, e2, tr, tl, est_x, est_y, ori, t, div, steady_from):  # type: ignore[no-untyped-def]
    """Fold a recorded series (``(T, N)`` arrays, samples at ``t``) into ``A[:, i]``.

    Sample by sample through :func:`accumulate`: the metrics of a stored trace are computed
    by the same code as those streamed by the engines. ``div`` is the divergence step (-1:
    none).
    """
    for k in range(t.shape[0]):
        d = div[i]
        valid = np.logical_or(d < 0, k < d)
        bad = d == k
        steady = t[k] >= steady_from - 1e-12
        accumulate(
            A, i, k, t[k], valid, bad, steady, e2[k, i], tr[k, i], tl[k, i], est_x[k, i],
            est_y[k, i], ori[k, i],
        )  # fmt: skip


def finalize(
    A: FloatArray, diverged_step: np.ndarray, ts: float, tolerance: float = CONVERGENCE_TOLERANCE
) -> dict[str, FloatArray]:
    """The metric arrays (plus ``converged``) from the accumulators.

    The trend over the steady window: its second half against its first (:func:`trend`).
    ``converged``: not diverged, the steady max error at most ``tolerance`` [m]
    (``simulation.convergence_tolerance``) and not ``growing``.
    """
    n_valid = A[N_VALID]
    any_valid = n_valid > 0
    count = A[COUNT_STEADY]
    e0 = np.where(any_valid, A[E0], 0.0)
    e_last = np.where(any_valid, A[E_LAST], 0.0)
    t_last = np.maximum(n_valid - 1, 0) * ts
    settle = A[LAST_OUT] + 1.0
    diverged = diverged_step >= 0
    max_error = np.where(count > 0, A[MAX_E_STEADY], np.nan)
    growing, growth_rate, late_max = trend(A, diverged, ts)
    with np.errstate(invalid="ignore", divide="ignore"):
        return {
            "rms_error": np.where(count > 0, np.sqrt(A[SUM_E2_STEADY] / count), np.nan),
            "max_error": max_error,
            "final_error": np.where(any_valid, A[E_LAST], np.nan),
            "iae": ts * (A[SUM_E] - 0.5 * (e0 + e_last)),
            "ise": ts * (A[SUM_E2] - 0.5 * (e0 * e0 + e_last * e_last)),
            "itae": ts * (A[SUM_TE] - 0.5 * (0.0 * e0 + t_last * e_last)),
            "settling_time": np.where(settle < n_valid, settle * ts, np.nan),
            "max_torque": np.where(any_valid, A[MAX_TAU], np.nan),
            "control_energy": ts * A[ENERGY],
            "orientation_rms_error": np.where(count > 0, np.sqrt(A[SUM_ORI2] / count), np.nan),
            "disturbance_estimate_rms_error": np.where(
                A[COUNT_EST] > 0, np.sqrt(A[SUM_EST2] / A[COUNT_EST]), np.nan
            ),
            "diverged": diverged.astype(float),
            "converged": (~diverged & (max_error <= tolerance) & ~growing).astype(float),
            "diverged_at": np.where(diverged, np.maximum(diverged_step, 0) * ts, np.nan),
            "growing": growing.astype(float),
            "growth_rate": growth_rate,
            "late_max_error": late_max,
        }


def trend(
    A: FloatArray, diverged: np.ndarray, ts: float
) -> tuple[np.ndarray, FloatArray, FloatArray]:
    """``growing``, ``growth_rate`` [1/s] and ``late_max_error`` [m] from the accumulators.

    The steady window's second half against its first: ``growing`` when both its max and
    its RMS error exceed the first half's by more than ``GROWTH_MARGIN`` (20 %), the max
    error rises from each quarter of the window to the next, and the second half's max is
    above ``ERROR_FLOOR`` (1 nm). A stationary random error passes the halves' test by
    chance now and then, seldom the quarters' too; a periodic one repeats its max in each
    half once a half holds a whole period. ``growth_rate`` is ``ln(RMS_2 / RMS_1)`` over
    the time between the halves (negative: decaying). Undefined (NaN, never growing) for a
    diverged run and a window with a quarter without samples.
    """
    mq = A[MAX_Q : MAX_Q + 4]
    n_late = A[COUNT_LATE]
    n_early = A[COUNT_STEADY] - n_late
    judged = ~diverged & np.all(mq > -np.inf, axis=0)
    first, second = np.maximum(mq[0], mq[1]), np.maximum(mq[2], mq[3])
    rising = (mq[1] > mq[0]) & (mq[2] > mq[1]) & (mq[3] > mq[2])
    grow = 1.0 + GROWTH_MARGIN
    with np.errstate(invalid="ignore", divide="ignore"):
        ms_early = (A[SUM_E2_STEADY] - A[SUM_E2_LATE]) / n_early
        ms_late = A[SUM_E2_LATE] / n_late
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
