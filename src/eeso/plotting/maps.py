"""Stability-map heat maps (three outcome classes) and the disturbance-to-error Bode plot.

:func:`draw_outcomes` is the one way a grid of runs is drawn, by ``eeso map`` and by the
sweep heat map alike: x is the first key, y the second; converged cells show their
metric on a log viridis scale, not-converged cells are flat light red, diverged cells
flat dark red with a white cross; the legend sits below the axes, never over the cells.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from eeso._types import FloatArray
from eeso.metrics import CONVERGED, DIVERGED, NOT_CONVERGED, outcomes
from eeso.plotting.style import (
    DIVERGED_COLOR,
    UNCONVERGED_COLOR,
    controller_color,
    key_label,
    metric_label,
    use_style,
)

if TYPE_CHECKING:
    import pandas as pd
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure


def _edges(v: FloatArray) -> FloatArray:
    """Cell edges around sorted centres ``v`` (a single value gets a unit-wide cell)."""
    v = np.asarray(v, dtype=float)
    if v.size == 1:
        half = 0.5 * max(abs(v[0]) * 0.1, 1e-3)
        return np.array([v[0] - half, v[0] + half])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


def outcome_grid(
    df: pd.DataFrame, x_key: str, y_key: str, metric: str, classes: np.ndarray
) -> tuple[FloatArray, FloatArray, FloatArray, np.ndarray]:
    """``(xs, ys, values (ny, nx), class (ny, nx))`` of runs ``df`` with class codes ``classes``.

    A cell with several runs (random samples of a sweep) takes the lower median of its
    runs' classes (a cell is converged when at least half its runs converged) and the
    median of ``metric`` over its converged runs. Cells without runs are ``-1``.

    Examples
    --------
    >>> import pandas as pd
    >>> df = pd.DataFrame({"a": [1, 2, 1, 2], "b": [0, 0, 1, 1], "m": [1.0, 2.0, 3.0, 4.0]})
    >>> outcome_grid(df, "a", "b", "m", np.array([2, 1, 0, 2]))[3].tolist()
    [[2, 1], [0, 2]]
    """
    xs = np.unique(df[x_key].to_numpy(dtype=float))
    ys = np.unique(df[y_key].to_numpy(dtype=float))
    ix = np.searchsorted(xs, df[x_key].to_numpy(dtype=float))
    iy = np.searchsorted(ys, df[y_key].to_numpy(dtype=float))
    vals = df[metric].to_numpy(dtype=float)
    cls = np.asarray(classes, dtype=int)
    values = np.full((ys.size, xs.size), np.nan)
    grid = np.full((ys.size, xs.size), -1, dtype=int)
    cell = iy * xs.size + ix
    order = np.argsort(cell, kind="stable")
    cuts = np.flatnonzero(np.diff(cell[order])) + 1
    for rows in np.split(order, cuts):
        j, i = divmod(int(cell[rows[0]]), xs.size)
        c = np.sort(cls[rows])
        grid[j, i] = int(c[(c.size - 1) // 2])
        ok = vals[rows][cls[rows] == CONVERGED]
        if ok.size:
            values[j, i] = float(np.median(ok))
    return xs, ys, values, grid


def draw_outcomes(
    ax: Axes,
    xs: FloatArray,
    ys: FloatArray,
    values: FloatArray,
    classes: np.ndarray,
    *,
    norm: Any = None,
    tolerance: float | None = None,
) -> tuple[Any, list[Any]]:
    """Draw a class grid on ``ax``; return ``(the metric mesh or None, legend handles)``."""
    import matplotlib
    from matplotlib.colors import LogNorm
    from matplotlib.patches import Patch

    xe, ye = _edges(xs), _edges(ys)
    shown = np.where((classes == CONVERGED) & (values > 0.0), values, np.nan)
    mesh = None
    finite = shown[np.isfinite(shown)]
    if finite.size:
        if norm is None:
            lo, hi = float(finite.min()), float(finite.max())
            norm = LogNorm(lo, hi if hi > lo else lo * 10.0)
        mesh = ax.pcolormesh(xe, ye, np.ma.masked_invalid(shown), norm=norm, cmap="viridis")
    lost = (
        f"not converged (steady max error > {tolerance:g} m, or growing)"
        if tolerance
        else "not converged"
    )
    handles = []
    for code, color, label in (
        (NOT_CONVERGED, UNCONVERGED_COLOR, lost),
        (DIVERGED, DIVERGED_COLOR, "diverged"),
    ):
        mask = classes == code
        if not mask.any():
            continue
        flat = np.ma.masked_where(~mask, np.ones_like(values))
        ax.pcolormesh(xe, ye, flat, cmap=matplotlib.colors.ListedColormap([color]), vmin=0, vmax=1)
        handles.append(Patch(color=color, label=label))
    diverged = classes == DIVERGED
    if diverged.any() and diverged.size <= 2500:
        yy, xx = np.nonzero(diverged)
        ax.scatter(xs[xx], ys[yy], marker="x", s=12, color="white", linewidths=0.8)
    ax.set_xlim(xe[0], xe[-1])
    ax.set_ylim(ye[0], ye[-1])
    ax.grid(False)
    return mesh, handles


def heat_map(
    df: pd.DataFrame,
    x_key: str,
    y_key: str,
    *,
    metric: str = "rms_error",
    title: str | None = None,
    marker: tuple[float, float] | None = None,
    tolerance: float | None = None,
    classes: np.ndarray | None = None,
) -> Figure:
    """Heat map of ``metric`` over the grid with the three outcome classes (:func:`draw_outcomes`).

    Parameters
    ----------
    df : DataFrame
        One row per cell: ``x_key``, ``y_key``, ``diverged``, ``converged``, ``metric``.
    x_key, y_key : str
        Scenario keys of the horizontal and vertical axes (labelled with their units).
    metric : str
        Metric of the converged cells (log colour scale, unit on the colour bar).
    title : str or None
        Figure title.
    marker : (float, float) or None
        Draws a star there (e.g. the scenario's own values).
    tolerance : float or None
        ``simulation.convergence_tolerance`` of the runs [m], named in the legend (a label
        only: the classes come from the runs' ``converged`` metric).
    classes : ndarray or None
        Class codes per row (default :func:`eeso.metrics.outcomes` of ``df``).
    """
    from matplotlib.figure import Figure

    use_style()
    if classes is None:
        classes = outcomes(df)
    xs, ys, values, grid = outcome_grid(df, x_key, y_key, metric, classes)
    fig = Figure(figsize=(6.4, 5.2), layout="constrained")
    ax = fig.add_subplot()
    mesh, handles = draw_outcomes(ax, xs, ys, values, grid, tolerance=tolerance)
    if mesh is not None:
        fig.colorbar(mesh, ax=ax, label=f"{metric_label(metric)}, converged cells (log scale)")
    if marker is not None:
        ax.plot(
            *marker,
            marker="*",
            color="white",
            markeredgecolor="black",
            markersize=14,
            linestyle="none",
            label="the scenario's values",
        )
        handles.append(ax.lines[-1])
    if handles:
        fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=8)
    ax.set_xlabel(key_label(x_key))
    ax.set_ylabel(key_label(y_key))
    ax.set_title(title or f"{metric} over {x_key} x {y_key}")
    return fig


def bode(curves: Mapping[str, tuple[Any, Any, str]], *, title: str = "") -> Figure:
    """Bode plot, magnitude in dB and phase in degrees: ``{label: (omega, G(jw), controller)}``.

    ``G`` is complex (one SISO channel). Curves that coincide in magnitude stay visible:
    each gets its own line style and width, drawn widest first.

    Examples
    --------
    >>> w = np.logspace(-1, 1, 5)
    >>> fig = bode({"1/(s+1)": (w, 1 / (1j * w + 1), "eeso")})
    >>> [ax.get_ylabel() for ax in fig.axes]
    ['magnitude [dB]', 'phase [deg]']
    """
    from matplotlib.figure import Figure

    use_style()
    fig = Figure(figsize=(6.4, 5.6), layout="constrained")
    mag_ax, ph_ax = fig.subplots(2, 1, sharex=True)
    styles = [("-", 3.2), ("--", 1.6), (":", 2.0), ("-.", 1.4)]
    for k, (label, (omega, g, ctrl)) in enumerate(curves.items()):
        ls, lw = styles[k % len(styles)]
        g = np.asarray(g, dtype=complex)
        color = controller_color(ctrl)
        alpha = 0.55 if k == 0 else 1.0
        mag_ax.semilogx(omega, 20.0 * np.log10(np.abs(g)), ls, lw=lw, color=color, alpha=alpha)
        ph_ax.semilogx(
            omega, np.degrees(np.unwrap(np.angle(g))), ls, lw=lw, color=color, alpha=alpha,
            label=label,
        )  # fmt: skip
    mag_ax.set_ylabel("magnitude [dB]")
    ph_ax.set_ylabel("phase [deg]")
    ph_ax.set_xlabel("frequency w [rad/s]")
    mag_ax.set_title(title or "disturbance -> tracking error")
    fig.legend(loc="outside lower center", ncol=2, fontsize=8)
    return fig


def save(fig: Any, path: str | Path) -> None:
    """Save ``fig`` as PNG (and close it when pyplot made it)."""
    fig.savefig(path, format="png")
    if fig.canvas.manager is not None:
        import matplotlib.pyplot as plt

        plt.close(fig)


__all__ = [
    "CONVERGED",
    "DIVERGED",
    "DIVERGED_COLOR",
    "NOT_CONVERGED",
    "UNCONVERGED_COLOR",
    "bode",
    "draw_outcomes",
    "heat_map",
    "outcome_grid",
    "save",
]
