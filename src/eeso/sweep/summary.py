"""Statistics of a sweep's results per controller (the table ``eeso sweep`` prints)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from eeso.metrics import CONVERGED, DIVERGED, NOT_CONVERGED, outcomes
from eeso.metrics.family import Names

#: the metrics summarised: every number but ``diverged_at`` (a live view: members
#: registered later are in it)
SUMMARY_METRICS = Names("float", exclude=("diverged_at",))
STATISTICS = ("mean", "std", "min", "median", "p95", "max")
#: which runs the statistics are over: ``summarize(..., among=...)``
AMONG = ("converged", "not diverged")


def summarize(
    df: pd.DataFrame, metrics: Sequence[str] = SUMMARY_METRICS, *, among: str = "converged"
) -> pd.DataFrame:
    """One row per (controller, metric): run counts by class and statistics of the metric.

    The statistics are over the ``among`` runs where the metric is defined (``count``).

    A run that did not diverge but missed ``simulation.convergence_tolerance`` can be far
    off the reference (metres), and averaging it with the converged ones gives a mean that
    describes neither; so by default the statistics are over the converged runs only, and
    the two other classes are counted apart.

    Parameters
    ----------
    df : DataFrame
        One row per run, with ``controller``, ``diverged``, ``converged`` and the metrics
        (sweep results, :func:`eeso.simulate_batch`).
    metrics : sequence of str
        The metrics to summarise.
    among : {"converged", "not diverged"}
        The runs the statistics are over: the converged ones (default), or every run that
        did not diverge (converged and not converged together).

    Returns
    -------
    DataFrame
        Columns ``controller, metric, runs, diverged, not_converged, converged, among,
        count, mean, std, min, median, p95, max`` (``std`` is the sample standard deviation,
        ``p95`` the 95th percentile, linear interpolation).

    Examples
    --------
    >>> df = pd.DataFrame({"controller": ["eeso"] * 4, "rms_error": [1.0, 2.0, 3.0, 9.0],
    ...                    "diverged": [False] * 4, "converged": [True] * 3 + [False]})
    >>> summarize(df, ["rms_error"])[["not_converged", "median", "max"]].values.tolist()
    [[1.0, 2.0, 3.0]]
    >>> summarize(df, ["rms_error"], among="not diverged")["max"].tolist()
    [9.0]
    """
    if among not in AMONG:
        raise ValueError(f"among: expected one of {', '.join(AMONG)}; got {among!r}")
    rows = []
    for name, group in df.groupby("controller", sort=False):
        codes = outcomes(group)
        keep = codes == CONVERGED if among == "converged" else codes != DIVERGED
        ok = group[keep]
        for m in metrics:
            x = ok[m].to_numpy(dtype=float)
            x = x[np.isfinite(x)]
            stats = (
                dict.fromkeys(STATISTICS, np.nan)
                if x.size == 0
                else {
                    "mean": float(x.mean()),
                    "std": float(x.std(ddof=1)) if x.size > 1 else np.nan,
                    "min": float(x.min()),
                    "median": float(np.median(x)),
                    "p95": float(np.percentile(x, 95)),
                    "max": float(x.max()),
                }
            )
            rows.append(
                {
                    "controller": name,
                    "metric": m,
                    "runs": len(group),
                    "diverged": int((codes == DIVERGED).sum()),
                    "not_converged": int((codes == NOT_CONVERGED).sum()),
                    "converged": int((codes == CONVERGED).sum()),
                    "among": among,
                    "count": int(x.size),
                    **stats,
                }
            )
    return pd.DataFrame(rows)


__all__ = ["AMONG", "STATISTICS", "SUMMARY_METRICS", "summarize"]
