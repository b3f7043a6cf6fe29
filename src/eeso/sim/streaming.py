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

from eeso._constants import CONVERGENCE_TOLERANCE, SETTLING_BAND
from eeso._jit import jitable
from eeso._rows import N_ACC
from eeso._types import FloatArray

# accumulator rows
SUM_E2_STEADY, COUNT_STEADY, MAX_E_STEADY, E_LAST, SUM_E, SUM_E2, SUM_TE, E0 = range(8)
LAST_OUT, MAX_TAU, ENERGY, TAU2_LAST, SUM_ORI2, SUM_EST2, COUNT_EST, N_VALID = range(8, 16)


def new_accumulators(n: int) -> FloatArray:
    """Fresh ``(N_ACC, n)`` accumulators."""
    a = np.zeros((N_ACC, n))
    a[MAX_E_STEADY] = -np.inf
    a[MAX_TAU] = -np.inf
    a[LAST_OUT] = -1.0
    a[E0] = np.nan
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

    ``converged``: not diverged and the steady max error at most ``tolerance`` [m]
    (``simulation.convergence_tolerance``).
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
            "converged": (~diverged & (max_error <= tolerance)).astype(float),
            "diverged_at": np.where(diverged, np.maximum(diverged_step, 0) * ts, np.nan),
        }
