"""The first benchmark's score: steady error relative to the ideal controller, aggregated robustly.

The leaderboard now scores with :mod:`eeso.bench.criteria` (five criteria, each against the
case's best realisable method); this score is kept for results read the first way.

Per case ``c`` and method ``m``, with ``e`` the steady RMS error (``rms_error``, over the
case's steady window ``t >= simulation.steady_state_from``):

- the case's reference error ``e_ref(c)`` is the ``ideal`` method's ``e`` (exact feedback
  linearisation with the true state and disturbance: the best the sampled loop can do);
  where ``ideal`` did not converge, the smallest ``e`` of the methods that did; where none
  did, the case's convergence tolerance. Errors below :data:`REFERENCE_FLOOR` (1 um) count
  as 1 um, here and below: under it the differences are rounding, not tracking;
- a method that converged scores the ratio ``q = e / e_ref``;
- a method that failed (diverged, or not converged: steady max error above
  ``simulation.convergence_tolerance``, or the error growing over the steady window) scores ``q = max(e, P tol) / e_ref`` with
  ``P = PENALTY_FACTOR`` (10): as if its steady RMS error were ten times the tolerance
  (5 m by default, the radius of the paper's circle), or its own error if that is larger.
  A converged run has ``e <= tol``, so a failure always scores worse than any success of
  the same case, and it is counted, never left out;
- the rank in a case orders ``q`` (1 = best; equal ``q`` share the better rank).

A family's score is the geometric mean of ``q`` over its cases, the overall score the
geometric mean of the family scores (each family weighs the same, whatever its number of
cases); both ranked the same way. The geometric mean suits ratios: a method twice as good
on one case and twice as bad on another scores 1, and one bad case moves the score by a
bounded factor instead of swamping it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pandas as pd

from eeso.metrics import CONVERGENCE_TOLERANCE, OUTCOMES, outcomes

PENALTY_FACTOR = 10.0
REFERENCE_FLOOR = 1e-6  # [m]: below a micrometre the errors are numerical, not physical
REFERENCE_METHOD = "ideal"


class RankedMethods:
    """What a scored table shares: the methods in the order of its ``overall`` table."""

    overall: pd.DataFrame

    @property
    def methods(self) -> list[str]:
        """The methods, best overall first (an oracle, unranked, last)."""
        return self.overall["method"].tolist()


@dataclass(frozen=True)
class Score(RankedMethods):
    """The scored benchmark.

    Attributes
    ----------
    cases : DataFrame
        One row per case x method: ``case``, ``family``, ``method``, ``rms_error``,
        ``outcome`` (diverged / not converged / converged), ``reference_error``,
        ``reference`` (which method set it), ``ratio`` (``q``) and ``rank``.
    families : DataFrame
        One row per family x method: ``family``, ``method``, ``cases``, ``score``, ``rank``.
    overall : DataFrame
        One row per method, best first: ``method``, ``score``, ``rank``, ``failed``,
        ``diverged``, ``not_converged`` and ``cases``.
    """

    cases: pd.DataFrame
    families: pd.DataFrame
    overall: pd.DataFrame


def _geomean(values: pd.Series) -> float:
    return float(np.exp(np.mean(np.log(values.to_numpy(dtype=float)))))


def score(
    results: pd.DataFrame, tolerances: Mapping[str, float] | float = CONVERGENCE_TOLERANCE
) -> Score:
    """Score a results table (one row per case x method, as ``results.parquet``).

    Parameters
    ----------
    results : DataFrame
        Columns ``case``, ``family``, ``method``, ``rms_error``, ``diverged``, ``converged``.
    tolerances : mapping or float
        Each case's ``simulation.convergence_tolerance`` [m] (by case id), or one for all.

    Returns
    -------
    Score

    Examples
    --------
    >>> import pandas as pd
    >>> df = pd.DataFrame({"case": ["a", "a", "a"], "family": ["f"] * 3,
    ...                    "method": ["ideal", "good", "lost"],
    ...                    "rms_error": [1e-4, 1e-3, float("nan")],
    ...                    "diverged": [False, False, True], "converged": [True, True, False]})
    >>> s = score(df)
    >>> s.cases["ratio"].round(6).tolist(), s.cases["rank"].tolist()
    ([1.0, 10.0, 50000.0], [1, 2, 3])
    """
    df = results[["case", "family", "method", "rms_error", "diverged", "converged"]].copy()
    codes = outcomes(df)
    df["outcome"] = [OUTCOMES[c] for c in codes]
    ok = df["outcome"] == OUTCOMES[-1]
    err = df["rms_error"].to_numpy(dtype=float)
    tol = df["case"].map(
        (lambda c: float(tolerances[c]))  # type: ignore[index]
        if isinstance(tolerances, Mapping)
        else (lambda c: float(tolerances))  # type: ignore[arg-type]
    )
    ref_err: dict[str, float] = {}
    ref_by: dict[str, str] = {}
    for case, rows in df.groupby("case", sort=False):
        good = rows[ok.loc[rows.index]]
        ideal = good[good["method"] == REFERENCE_METHOD]
        if len(ideal):
            value, by = float(ideal["rms_error"].iloc[0]), REFERENCE_METHOD
        elif len(good):
            best = good.loc[good["rms_error"].idxmin()]
            value, by = float(best["rms_error"]), str(best["method"])
        else:
            value, by = float(tol.loc[rows.index[0]]), "tolerance"
        ref_err[str(case)], ref_by[str(case)] = max(value, REFERENCE_FLOOR), by
    df["reference_error"] = df["case"].map(ref_err)
    df["reference"] = df["case"].map(ref_by)
    penalised = np.fmax(np.nan_to_num(err, nan=0.0), PENALTY_FACTOR * tol.to_numpy(dtype=float))
    floored = np.fmax(err, REFERENCE_FLOOR)
    df["ratio"] = np.where(ok, floored, penalised) / df["reference_error"].to_numpy()
    df["rank"] = df.groupby("case", sort=False)["ratio"].rank(method="min").astype(int)
    fam = (
        df.groupby(["family", "method"], sort=False)
        .agg(cases=("case", "size"), score=("ratio", _geomean))
        .reset_index()
    )
    fam["rank"] = fam.groupby("family", sort=False)["score"].rank(method="min").astype(int)
    overall = fam.groupby("method", sort=False).agg(score=("score", _geomean)).reset_index()
    counts = df.groupby("method", sort=False).agg(
        cases=("case", "size"),
        diverged=("outcome", lambda o: int((o == OUTCOMES[0]).sum())),
        not_converged=("outcome", lambda o: int((o == OUTCOMES[1]).sum())),
    )
    overall = overall.merge(counts.reset_index(), on="method")
    overall["failed"] = overall["diverged"] + overall["not_converged"]
    overall["rank"] = overall["score"].rank(method="min").astype(int)
    overall = overall.sort_values(["rank", "method"], kind="stable").reset_index(drop=True)
    overall = overall[["method", "score", "rank", "failed", "diverged", "not_converged", "cases"]]
    return Score(cases=df.drop(columns=["diverged", "converged"]), families=fam, overall=overall)


__all__ = ["PENALTY_FACTOR", "REFERENCE_FLOOR", "RankedMethods", "Score", "score"]
