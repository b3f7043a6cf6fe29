"""Statistics of a sweep's results per controller (the table ``eeso sweep`` prints)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from eeso.metrics import BOOL_METRICS, METRIC_NAMES

SUMMARY_METRICS = tuple(m for m in METRIC_NAMES if m not in (*BOOL_METRICS, "diverged_at"))
STATISTICS = ("mean", "std", "min", "median", "p95", "max")


def summarize(df: pd.DataFrame, metrics: Sequence[str] = SUMMARY_METRICS) -> pd.DataFrame:
    """One row per (controller, metric): run counts and statistics over the runs that did not
    diverge and where the metric is defined (``count``).

    Columns: ``controller, metric, runs, diverged, count, mean, std, min, median, p95, max``
    (``std`` is the sample standard deviation, ``p95`` the 95th percentile, linear
    interpolation).

    Examples
    --------
    >>> df = pd.DataFrame({"controller": ["eeso"] * 3, "rms_error": [1.0, 2.0, 3.0],
    ...                    "diverged": [False] * 3})
    >>> summarize(df, ["rms_error"])[["median", "max"]].values.tolist()
    [[2.0, 3.0]]
    """
    rows = []
    for name, group in df.groupby("controller", sort=False):
        ok = group[~group["diverged"].astype(bool)]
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
                    "diverged": int(group["diverged"].astype(bool).sum()),
                    "count": int(x.size),
                    **stats,
                }
            )
    return pd.DataFrame(rows)


__all__ = ["STATISTICS", "SUMMARY_METRICS", "summarize"]
