"""Figures of sweep results: metric distributions per controller, heat maps of a two-key grid.

Both take the results DataFrame of a sweep (:func:`eeso.sweep.load_results`) and return
a matplotlib :class:`~matplotlib.figure.Figure` (no pyplot, no display needed).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure

from eeso.metrics import CONVERGED, DIVERGED, NOT_CONVERGED, outcomes
from eeso.plotting.style import controller_color, key_label, metric_label, use_style


def steady_error_distribution(
    df: pd.DataFrame, *, metric: str = "rms_error", tolerance: float | None = None
) -> Figure:
    """Histogram (log-spaced bins) of ``metric`` per controller over the runs that did not diverge.

    The legend counts each controller's runs in the three classes
    (:func:`eeso.metrics.outcomes`: converged, not converged, diverged), naming
    ``tolerance`` [m], the runs' ``simulation.convergence_tolerance``, when given. Counts are
    whole numbers, so are the ticks.

    Examples
    --------
    >>> df = pd.DataFrame({"controller": ["eeso", "eso"], "rms_error": [1e-3, 5e-2],
    ...                    "diverged": [False, False], "converged": [True, True]})
    >>> steady_error_distribution(df).axes[0].get_xscale()
    'log'
    """
    from matplotlib.ticker import MaxNLocator

    use_style()
    fig = Figure(figsize=(6.4, 3.8), layout="constrained")
    ax = fig.add_subplot()
    ok = df[~df["diverged"].astype(bool)]
    x = ok[metric].to_numpy(dtype=float)
    x = x[np.isfinite(x) & (x > 0)]
    if x.size:
        lo, hi = float(x.min()), float(x.max())
        if hi <= lo:
            lo, hi = lo / 1.5, hi * 1.5
        bins = np.geomspace(lo, hi, max(10, min(60, int(np.sqrt(x.size)) * 2)))
    lost = (
        "not converged" if tolerance is None else f"not converged (> {tolerance:g} m, or growing)"
    )
    for name, group in df.groupby("controller", sort=False):
        codes = outcomes(group)
        div = codes == DIVERGED
        vals = group.loc[~div, metric].to_numpy(dtype=float)
        vals = vals[np.isfinite(vals) & (vals > 0)]
        label = (
            f"{name}: {int((codes == CONVERGED).sum())} converged, "
            f"{int((codes == NOT_CONVERGED).sum())} {lost}, {int(div.sum())} diverged"
        )
        if vals.size and x.size:
            ax.hist(
                vals,
                bins=list(bins),
                histtype="step",
                lw=1.8,
                color=controller_color(str(name)),
                label=label,
            )
        else:
            ax.plot([], [], color=controller_color(str(name)), label=label)
    ax.set_xscale("log")
    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel(metric_label(metric))
    ax.set_ylabel("runs")
    ax.set_title(f"Distribution of {metric} per controller (runs that did not diverge)")
    ax.legend(loc="best", fontsize=8)
    return fig


def grid_heatmap(
    df: pd.DataFrame,
    x_key: str,
    y_key: str,
    *,
    metric: str = "rms_error",
    controllers: Sequence[str] | None = None,
    tolerance: float | None = None,
) -> Figure:
    """Heat map of ``metric`` over a two-key grid, one panel per controller, drawn as ``eeso map``.

    ``x_key`` across, ``y_key`` up; each cell takes the class of at least half its runs
    (random samples) and the median ``metric`` of its converged runs
    (:func:`eeso.plotting.maps.outcome_grid`); classes and colours are those of the
    stability map (:func:`eeso.plotting.maps.draw_outcomes`), one colour scale for all panels.
    ``tolerance`` [m] (the runs' ``simulation.convergence_tolerance``) only labels the legend.

    Examples
    --------
    >>> df = pd.DataFrame({"robot.l": [0.5, 1.0, 0.5, 1.0], "observer.bandwidth": [10, 10, 20, 20],
    ...                    "controller": "eeso", "rms_error": [1e-2, 1e-3, 5e-3, 5e-4],
    ...                    "diverged": [True, False, False, False],
    ...                    "converged": [False, True, True, True]})
    >>> len(grid_heatmap(df, "robot.l", "observer.bandwidth").axes)  # panel + colour bar
    2
    """
    from eeso.plotting.maps import draw_outcomes, outcome_grid

    use_style()
    names = list(controllers) if controllers is not None else list(dict.fromkeys(df["controller"]))
    codes = outcomes(df)
    grids = {}
    for name in names:
        sel = (df["controller"] == name).to_numpy()
        grids[name] = outcome_grid(df[sel], x_key, y_key, metric, codes[sel])
    vals = [g[2][g[3] == CONVERGED] for g in grids.values()]
    finite = np.concatenate([v[np.isfinite(v) & (v > 0)] for v in vals]) if vals else np.zeros(0)
    norm = None
    if finite.size:
        lo, hi = float(finite.min()), float(finite.max())
        norm = LogNorm(vmin=lo, vmax=hi if hi > lo else lo * 10)
    fig = Figure(figsize=(4.2 * len(names) + 1.4, 4.4), layout="constrained")
    axes = fig.subplots(1, len(names), squeeze=False)[0]
    mesh: Any = None
    handles: list[Any] = []
    for ax, name in zip(axes, names, strict=True):
        xs, ys, values, cls = grids[name]
        m, h = draw_outcomes(ax, xs, ys, values, cls, norm=norm, tolerance=tolerance)
        mesh = mesh or m
        handles += [p for p in h if p.get_label() not in {q.get_label() for q in handles}]
        ax.set_xlabel(key_label(x_key))
        ax.set_ylabel(key_label(y_key))
        ax.set_title(f"{name}: median {metric}")
    if mesh is not None:
        fig.colorbar(mesh, ax=list(axes), label=f"{metric_label(metric)}, converged cells")
    if handles:
        fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=8)
    return fig


__all__ = ["grid_heatmap", "steady_error_distribution"]
