"""Figures of sweep results: metric distributions per controller, heat maps of a two-key grid.

Both take the results DataFrame of a sweep (:func:`eeso.sweep.load_results`) and return
a matplotlib :class:`~matplotlib.figure.Figure` (no pyplot, no display needed).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd
from matplotlib import colormaps
from matplotlib.colors import LogNorm, Normalize
from matplotlib.figure import Figure

from eeso.plotting.style import controller_color, use_style

DIVERGED_COLOR = "#bbbbbb"


def _edges(values: np.ndarray) -> np.ndarray:
    """Cell edges around sorted centre values (midpoints; half a step beyond the ends)."""
    v = np.asarray(values, dtype=float)
    if v.size == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[v[0] - (mid[0] - v[0])], mid, [v[-1] + (v[-1] - mid[-1])]])


def steady_error_distribution(df: pd.DataFrame, *, metric: str = "rms_error") -> Figure:
    """Histogram (log-spaced bins) of ``metric`` per controller over the runs that did not
    diverge; the legend gives each controller's run count and diverged count.

    Examples
    --------
    >>> df = pd.DataFrame({"controller": ["eeso", "eso"], "rms_error": [1e-3, 5e-2],
    ...                    "diverged": [False, False]})
    >>> steady_error_distribution(df).axes[0].get_xscale()
    'log'
    """
    use_style()
    fig = Figure(figsize=(6.4, 3.8))
    ax = fig.add_subplot()
    ok = df[~df["diverged"].astype(bool)]
    x = ok[metric].to_numpy(dtype=float)
    x = x[np.isfinite(x) & (x > 0)]
    if x.size:
        lo, hi = float(x.min()), float(x.max())
        if hi <= lo:
            lo, hi = lo / 1.5, hi * 1.5
        bins = np.geomspace(lo, hi, max(10, min(60, int(np.sqrt(x.size)) * 2)))
    for name, group in df.groupby("controller", sort=False):
        div = int(group["diverged"].astype(bool).sum())
        vals = group.loc[~group["diverged"].astype(bool), metric].to_numpy(dtype=float)
        vals = vals[np.isfinite(vals) & (vals > 0)]
        label = f"{name} ({len(group)} runs, {div} diverged)"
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
    ax.set_xlabel(f"{metric} [m]" if metric.endswith("_error") else metric)
    ax.set_ylabel("runs")
    ax.set_title(f"Distribution of {metric} per controller")
    ax.legend(loc="best")
    return fig


def grid_heatmap(
    df: pd.DataFrame,
    x_key: str,
    y_key: str,
    *,
    metric: str = "rms_error",
    controllers: Sequence[str] | None = None,
) -> Figure:
    """Heat map of ``metric`` over a two-key grid, one panel per controller.

    A cell shows the median over its runs (random samples) with diverged runs counted as
    infinite, so a cell where half or more of the runs diverged is grey, as in the
    stability map. Colours are logarithmic when every value is positive.

    Examples
    --------
    >>> df = pd.DataFrame({"robot.l": [0.5, 1.0, 0.5, 1.0], "observer.bandwidth": [10, 10, 20, 20],
    ...                    "controller": "eeso", "rms_error": [1e-2, 1e-3, 5e-3, 5e-4],
    ...                    "diverged": [True, False, False, False]})
    >>> len(grid_heatmap(df, "robot.l", "observer.bandwidth").axes)  # panel + colour bar
    2
    """
    use_style()
    names = list(controllers) if controllers is not None else list(dict.fromkeys(df["controller"]))
    value = df[metric].to_numpy(dtype=float).copy()
    value[df["diverged"].astype(bool).to_numpy()] = np.inf
    data = df.assign(_value=value)
    xs = np.sort(data[x_key].unique().astype(float))
    ys = np.sort(data[y_key].unique().astype(float))
    grids = {}
    for name in names:
        sub = data[data["controller"] == name]
        table = sub.pivot_table(index=y_key, columns=x_key, values="_value", aggfunc="median")
        grids[name] = table.reindex(index=ys, columns=xs).to_numpy(dtype=float)
    finite = np.concatenate([g[np.isfinite(g)] for g in grids.values()]) if grids else np.zeros(0)
    norm: Any
    if finite.size and finite.min() > 0:
        lo, hi = float(finite.min()), float(finite.max())
        norm = LogNorm(vmin=lo, vmax=hi if hi > lo else lo * 10)
    else:
        norm = Normalize(*(float(finite.min()), float(finite.max())) if finite.size else (0, 1))
    cmap = colormaps["viridis"].with_extremes(bad=DIVERGED_COLOR)
    fig = Figure(figsize=(4.2 * len(names) + 1.2, 3.8), layout="constrained")
    axes = fig.subplots(1, len(names), squeeze=False)[0]
    mesh = None
    for ax, name in zip(axes, names, strict=True):
        g = np.ma.masked_invalid(grids[name])
        mesh = ax.pcolormesh(_edges(xs), _edges(ys), g, norm=norm, cmap=cmap, shading="flat")
        ax.set_facecolor(DIVERGED_COLOR)
        ax.set_xlabel(x_key)
        ax.set_ylabel(y_key)
        ax.set_title(f"{name}: median {metric}")
        ax.grid(False)
    if mesh is not None:
        fig.colorbar(mesh, ax=list(axes), label=f"{metric} (grey: diverged)")
    return fig


__all__ = ["grid_heatmap", "steady_error_distribution"]
