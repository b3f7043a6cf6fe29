"""Streaming metrics: the SPEC §6 metrics of :mod:`eeso.metrics` accumulated sample by sample.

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

from eeso._jit import jitable
from eeso._types import FloatArray
from eeso.metrics import SETTLING_BAND

# accumulator rows
SUM_E2_STEADY, COUNT_STEADY, MAX_E_STEADY, E_LAST, SUM_E, SUM_E2, SUM_TE, E0 = range(8)
LAST_OUT, MAX_TAU, ENERGY, TAU2_LAST, SUM_ORI2, SUM_EST2, COUNT_EST, N_VALID = range(8, 16)
N_ACC = 16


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
    """Fold sample ``k`` (time ``tk``) of robot ``i`` into ``A[:, i]``.

    ``valid``: the sample is before divergence; ``bad``: the robot diverges at this sample
    (its recorded values are NaN); ``steady``: ``tk`` is in the steady-state window;
    ``e2 = |p - r|^2``; ``tr, tl`` the applied torques; ``est_x, est_y`` = ``z3`` minus
    its target; ``ori`` the wrapped orientation error.
    """
    e = np.sqrt(e2)
    st = valid and steady
    e0 = (np.nan if bad else e) if k == 0 else A[E0, i]
    A[E0, i] = e0
    A[SUM_E2_STEADY, i] += e2 if st else 0.0
    A[COUNT_STEADY, i] += 1.0 if st else 0.0
    A[MAX_E_STEADY, i] = max(A[MAX_E_STEADY, i], e) if st else A[MAX_E_STEADY, i]
    A[E_LAST, i] = e if valid else A[E_LAST, i]
    A[SUM_E, i] += e if valid else 0.0
    A[SUM_E2, i] += e * e if valid else 0.0
    A[SUM_TE, i] += tk * e if valid else 0.0
    A[LAST_OUT, i] = k if (valid and e > SETTLING_BAND * e0) else A[LAST_OUT, i]
    tau2 = tr * tr + tl * tl
    tau_abs = max(abs(tr), abs(tl))
    A[MAX_TAU, i] = max(A[MAX_TAU, i], tau_abs) if valid else A[MAX_TAU, i]
    A[ENERGY, i] += A[TAU2_LAST, i] if (valid and k > 0) else 0.0
    A[TAU2_LAST, i] = tau2 if valid else A[TAU2_LAST, i]
    A[SUM_ORI2, i] += ori * ori if st else 0.0
    est2 = est_x * est_x + est_y * est_y
    est_ok = st and est2 < np.inf
    A[SUM_EST2, i] += est2 if est_ok else 0.0
    A[COUNT_EST, i] += 1.0 if est_ok else 0.0
    A[N_VALID, i] += 1.0 if valid else 0.0


def finalize(A: FloatArray, diverged_step: np.ndarray, ts: float) -> dict[str, FloatArray]:
    """The metric arrays of :func:`eeso.metrics.metric_arrays` from the accumulators."""
    n_valid = A[N_VALID]
    any_valid = n_valid > 0
    count = A[COUNT_STEADY]
    e0 = np.where(any_valid, A[E0], 0.0)
    e_last = np.where(any_valid, A[E_LAST], 0.0)
    t_last = np.maximum(n_valid - 1, 0) * ts
    settle = A[LAST_OUT] + 1.0
    diverged = diverged_step >= 0
    with np.errstate(invalid="ignore", divide="ignore"):
        return {
            "rms_error": np.where(count > 0, np.sqrt(A[SUM_E2_STEADY] / count), np.nan),
            "max_error": np.where(count > 0, A[MAX_E_STEADY], np.nan),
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
            "diverged_at": np.where(diverged, np.maximum(diverged_step, 0) * ts, np.nan),
        }
