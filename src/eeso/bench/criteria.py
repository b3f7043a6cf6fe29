"""The benchmark's criteria and score: several numbers per method, each against the case's best.

A *group* is one case of the suite as written (its variants, seeds or starts, together).
Per group ``g``, method ``m`` and criterion ``k`` (:data:`CRITERIA`), with the metrics of
``eeso run --json`` over the group's variants:

- ``steady``: the mean steady RMS error (``rms_error``) [m];
- ``transient``: the mean IAE (``iae``, integral of ``|e|`` over the whole run) [m s];
- ``energy``: the mean control energy (``control_energy``, integral of ``tau . tau``) [N^2 m^2 s];
- ``peak``: the largest peak wheel torque (``max_torque``) [N m], shown beside the case's limit;
- ``spread``: the standard deviation of ``rms_error`` over the variants [m] (groups of two or
  more variants only).

Each value below its criterion's floor counts as the floor (under it, differences are
rounding). A method *passes* the group when every variant converged. The group's reference
value ``v_ref(g, k)`` is the smallest value among the passing *reference methods*: the
built-in methods that see only what the case lets a controller see (every method but the
oracle ``ideal``, which reads the true state, disturbance and robot; a user's policy is
measured against them, never sets the reference). So each case is measured against the best
that was achieved under its own noise, delay, model error and limits (the per-problem best
of Dolan and More's performance profiles, Math. Programming 91, 2002). A group no reference
method passes is *unsolved*, and a *stress* group is labelled so by the suite: both are shown
and kept out of the score.

- a passing method scores ``q = v / v_ref`` (1 is the case's best);
- a failing method (a variant diverged or did not converge) scores, in every criterion,
  ``P`` (:data:`PENALTY_FACTOR`, 10) times the worst ``q`` of the methods that passed (any
  method, a policy and the oracle included): below every success, counted, never left out;
- ranks order ``q`` (1 is best, ties share the better rank); the oracle is scored but not
  ranked.

A family's criterion score is the geometric mean of ``q`` over its scored groups; its
overall score the weighted geometric mean of its criterion scores (:data:`WEIGHTS`: the
steady error twice, each other criterion once); the overall score the geometric mean of the
family scores (each family weighs the same). A geometric mean of ratios orders the methods
the same whatever the reference (Fleming and Wallace, CACM 29(3), 1986): the reference only
says where 1 lies.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from eeso.bench.score import PENALTY_FACTOR, RankedMethods
from eeso.metrics import OUTCOMES, outcomes

#: criterion -> (metric of results.parquet, aggregate over the variants, floor, unit)
CRITERIA: dict[str, tuple[str, str, float, str]] = {
    "steady": ("rms_error", "mean", 1e-6, "m"),
    "transient": ("iae", "mean", 1e-6, "m s"),
    "energy": ("control_energy", "mean", 1e-9, "N^2 m^2 s"),
    "peak": ("max_torque", "max", 1e-6, "N m"),
    "spread": ("rms_error", "std", 1e-6, "m"),
}
WEIGHTS = {"steady": 2.0, "transient": 1.0, "energy": 1.0, "peak": 1.0, "spread": 1.0}
ORACLES = ("ideal",)
STATUS = ("scored", "stress", "unsolved")
TWIN_RTOL = 1e-2  # two groups within 1 % in every method's q and with the same ranks are twins


@dataclass(frozen=True)
class Board(RankedMethods):
    """The scored benchmark.

    Attributes
    ----------
    groups : DataFrame
        One row per group x method: ``group``, ``family``, ``method``, ``status`` (scored,
        stress, unsolved), ``variants``, ``failed`` (variants that diverged or did not
        converge), ``passed``, ``outcome`` (the worst of its variants), and per criterion
        ``k``: ``k`` (the value), ``k_ref`` (the group's reference value), ``k_by`` (the method that set it), ``k_q`` and ``k_rank``
        (NaN where not scored).
    families : DataFrame
        One row per family x method: ``family``, ``method``, per criterion ``k`` (the
        score) and ``k_rank``, then ``score`` and ``rank``.
    overall : DataFrame
        One row per method, best first: ``method``, ``score``, ``rank`` (NaN for an oracle),
        per criterion ``k`` (the geometric mean over families), ``failed_groups``,
        ``failed_runs``, ``runs``.
    """

    groups: pd.DataFrame
    families: pd.DataFrame
    overall: pd.DataFrame

    @property
    def cases(self) -> pd.DataFrame:
        """The scored groups' steady criterion, in the columns the heat map draws.

        ``case`` (the group), ``method``, ``outcome``, ``ratio`` and ``rank``.
        """
        g = self.groups[self.groups["status"] == "scored"]
        return pd.DataFrame({"case": g["group"], "method": g["method"], "outcome": g["outcome"],
                             "ratio": g["steady_q"], "rank": g["steady_rank"]})  # fmt: skip

    def criteria(self, family: str | None = None) -> list[str]:
        """The criteria scored (in ``family``, or anywhere)."""
        rows = self.families if family is None else self.families[self.families["family"] == family]
        return [k for k in CRITERIA if k in rows and rows[k].notna().any()]


def _gmean(values: pd.Series | np.ndarray, weights: np.ndarray | None = None) -> float:
    v = np.asarray(values, dtype=float)
    keep = np.isfinite(v)
    if not keep.any():
        return float("nan")
    w = np.ones_like(v) if weights is None else np.asarray(weights, dtype=float)
    return float(np.exp(np.sum(w[keep] * np.log(v[keep])) / np.sum(w[keep])))


def _aggregate(rows: pd.DataFrame, metric: str, how: str) -> float:
    v = rows[metric].to_numpy(dtype=float)
    if how == "std":
        return float(np.std(v)) if len(v) > 1 else float("nan")
    return float(np.max(v)) if how == "max" else float(np.mean(v))


def group_table(
    results: pd.DataFrame,
    stress: Sequence[str] = (),
    reference_methods: Sequence[str] | None = None,
) -> pd.DataFrame:
    """Each group x method's criteria, reference values, ratios and ranks (:attr:`Board.groups`).

    ``results`` is ``results.parquet`` (a ``group`` column is optional: each case its own
    group without it); ``stress`` the stress groups; ``reference_methods`` the methods that may set a
    reference (default: every method but the oracles).
    """
    df = results.copy()
    if "group" not in df:
        df["group"] = df["case"]
    df["code"] = outcomes(df)
    df["ok"] = df["code"] == OUTCOMES.index("converged")
    refs = set(reference_methods) if reference_methods is not None else None
    out = []
    for (group, method), rows in df.groupby(["group", "method"], sort=False):
        row = {"group": group, "family": rows["family"].iloc[0], "method": method,
               "variants": len(rows), "failed": int((~rows["ok"]).sum())}  # fmt: skip
        row["passed"] = row["failed"] == 0
        row["outcome"] = OUTCOMES[int(rows["code"].min())]
        for k, (metric, how, floor, _unit) in CRITERIA.items():
            value = _aggregate(rows, metric, how)
            row[k] = max(value, floor) if np.isfinite(value) else value
        out.append(row)
    g = pd.DataFrame(out)
    may_set = g["method"].isin(refs) if refs is not None else ~g["method"].isin(ORACLES)
    g["status"] = "scored"
    for group, rows in g.groupby("group", sort=False):
        if group in stress:
            g.loc[rows.index, "status"] = "stress"
        elif not (rows["passed"] & may_set.loc[rows.index]).any():
            g.loc[rows.index, "status"] = "unsolved"
    for k in CRITERIA:
        g[f"{k}_ref"], g[f"{k}_by"], g[f"{k}_q"], g[f"{k}_rank"] = np.nan, None, np.nan, np.nan
    ranked = ~g["method"].isin(ORACLES)
    for _group, rows in g[g["status"] == "scored"].groupby("group", sort=False):
        setters = rows[rows["passed"] & may_set.loc[rows.index]]
        for k in CRITERIA:
            if not np.isfinite(setters[k]).any():
                continue
            best = setters.loc[setters[k].idxmin()]
            q = rows[k] / best[k]
            worst = q[rows["passed"]].max()
            q = q.where(rows["passed"], PENALTY_FACTOR * max(float(worst), 1.0))
            g.loc[rows.index, f"{k}_ref"] = best[k]
            g.loc[rows.index, f"{k}_by"] = best["method"]
            g.loc[rows.index, f"{k}_q"] = q
            mine = rows.index[ranked.loc[rows.index]]
            g.loc[mine, f"{k}_rank"] = q.loc[mine].rank(method="min")
    return g


def board(
    results: pd.DataFrame,
    stress: Sequence[str] = (),
    reference_methods: Sequence[str] | None = None,
) -> Board:
    """Score a results table on every criterion: ratios, ranks, family and overall scores.

    Parameters as :func:`group_table`.

    Examples
    --------
    >>> import pandas as pd
    >>> df = pd.DataFrame({"case": ["a"] * 3, "family": ["f"] * 3,
    ...                    "method": ["ideal", "x", "y"], "rms_error": [1e-5, 1e-3, 4e-3],
    ...                    "iae": [1.0, 2.0, 1.0], "control_energy": [9.0, 9.0, 3.0],
    ...                    "max_torque": [5.0, 5.0, 5.0], "diverged": [False] * 3,
    ...                    "max_error": [1e-5, 2e-3, 8e-3], "converged": [True] * 3})
    >>> b = board(df)
    >>> b.groups.set_index("method").loc["y", ["steady_q", "transient_q", "energy_q"]].tolist()
    [4.0, 1.0, 1.0]
    >>> b.methods, [round(float(v), 3) for v in b.overall["score"]]
    (['x', 'y', 'ideal'], [1.431, 1.741, 0.197])
    """
    g = group_table(results, stress, reference_methods)
    scored = g[g["status"] == "scored"]
    rows = []
    for (family, method), part in scored.groupby(["family", "method"], sort=False):
        row: dict[str, Any] = {"family": family, "method": method}
        for k in CRITERIA:
            row[k] = _gmean(part[f"{k}_q"])
        ks = [k for k in CRITERIA if np.isfinite(row[k])]
        row["score"] = _gmean(np.array([row[k] for k in ks]), np.array([WEIGHTS[k] for k in ks]))
        rows.append(row)
    fam = pd.DataFrame(rows, columns=["family", "method", *CRITERIA, "score"])
    ranked = ~fam["method"].isin(ORACLES)
    for col in [*CRITERIA, "score"]:
        name = "rank" if col == "score" else f"{col}_rank"
        fam[name] = fam[col].where(ranked).groupby(fam["family"]).rank(method="min")
    over = []
    runs = results.assign(group=results.get("group", results["case"]))
    for method in dict.fromkeys(g["method"]):
        part = fam[fam["method"] == method]
        mine = g[g["method"] == method]
        row = {"method": method, "score": _gmean(part["score"])}
        row.update({k: _gmean(part[k]) for k in CRITERIA})
        row["failed_groups"] = int((~mine["passed"] & (mine["status"] == "scored")).sum())
        row["failed_runs"] = int(mine["failed"].sum())
        row["runs"] = int((runs["method"] == method).sum())
        over.append(row)
    overall = pd.DataFrame(over)
    oracle = overall["method"].isin(ORACLES)
    overall["rank"] = overall["score"].where(~oracle).rank(method="min")
    overall = overall.assign(_o=oracle).sort_values(["_o", "rank", "method"], kind="stable")
    overall = overall.drop(columns="_o").reset_index(drop=True)
    cols = ["method", "score", "rank", *CRITERIA, "failed_groups", "failed_runs", "runs"]
    return Board(groups=g, families=fam, overall=overall[cols])


def twins(b: Board, rtol: float = TWIN_RTOL) -> list[tuple[str, str]]:
    """Pairs of scored groups that rank every method the same and score it within ``rtol``.

    Compared on every criterion both groups have; such a pair measures one thing twice.
    """
    g = b.groups[b.groups["status"] == "scored"]
    by = {name: rows.set_index("method") for name, rows in g.groupby("group", sort=False)}
    names = list(by)
    out = []
    for i, a in enumerate(names):
        for c in names[i + 1 :]:
            A, C = by[a], by[c]
            if list(A.index) != list(C.index):
                continue
            same = True
            for k in CRITERIA:
                qa, qc = A[f"{k}_q"].to_numpy(float), C[f"{k}_q"].to_numpy(float)
                if np.isnan(qa).all() or np.isnan(qc).all():
                    continue
                ra, rc = A[f"{k}_rank"].fillna(0).to_numpy(), C[f"{k}_rank"].fillna(0).to_numpy()
                if (ra != rc).any() or not np.allclose(qa, qc, rtol=rtol, atol=0, equal_nan=True):
                    same = False
                    break
            if same:
                out.append((a, c))
    return out


__all__ = ["Board", "CRITERIA", "ORACLES", "STATUS", "WEIGHTS", "board", "group_table", "twins"]
