"""Stability-map heat maps and the disturbance-to-error Bode magnitude plot."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from eeso._types import FloatArray
from eeso.plotting.style import controller_color, use_style

if TYPE_CHECKING:
    import pandas as pd
    from matplotlib.figure import Figure

DIVERGED_COLOR = "#b2182b"
UNCONVERGED_COLOR = "#f4a582"


def _edges(v: FloatArray) -> FloatArray:
    """Cell edges around sorted centres ``v`` (a single value gets a unit-wide cell)."""
    v = np.asarray(v, dtype=float)
    if v.size == 1:
        half = 0.5 * max(abs(v[0]) * 0.1, 1e-3)
        return np.array([v[0] - half, v[0] + half])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


def heat_map(
    df: pd.DataFrame,
    x_key: str,
    y_key: str,
    *,
    metric: str = "rms_error",
    title: str | None = None,
    marker: tuple[float, float] | None = None,
    tolerance: float | None = None,
) -> Figure:
    """Heat map of ``metric`` over the grid: log colour scale, diverged cells marked.

    Diverged cells are drawn in flat dark red with a white cross; with ``tolerance``,
    cells that did not diverge but whose steady max error exceeds it (the loop lost the
    reference but had not yet crossed the divergence threshold) in light red.
    ``marker`` (x, y) draws a star (e.g. the scenario's own values).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm
    from matplotlib.patches import Patch

    from eeso.analysis.maps import converged, grid_arrays

    use_style()
    xs, ys, values, diverged = grid_arrays(df, x_key, y_key, metric)
    lost = np.zeros_like(diverged)
    if tolerance is not None:
        lost = grid_arrays(df, x_key, y_key, metric, flag=~converged(df, tolerance))[3] & ~diverged
    shown = np.where(diverged | lost | ~(values > 0.0), np.nan, values)
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    finite = shown[np.isfinite(shown)]
    xe, ye = _edges(xs), _edges(ys)
    if finite.size:
        lo, hi = float(finite.min()), float(finite.max())
        if hi <= lo:
            hi = lo * 10.0
        mesh = ax.pcolormesh(
            xe, ye, np.ma.masked_invalid(shown), norm=LogNorm(lo, hi), cmap="viridis"
        )
        fig.colorbar(mesh, ax=ax, label=f"{metric} (log scale)")
    handles = []
    for mask, color, label in (
        (lost, UNCONVERGED_COLOR, f"steady max error > {tolerance:g} m" if tolerance else ""),
        (diverged, DIVERGED_COLOR, "diverged"),
    ):
        if not mask.any():
            continue
        flat = np.ma.masked_where(~mask, np.ones_like(values))
        cmap = matplotlib.colors.ListedColormap([color])
        ax.pcolormesh(xe, ye, flat, cmap=cmap, vmin=0, vmax=1)
        handles.append(Patch(color=color, label=label))
    if diverged.any() and diverged.size <= 2500:
        yy, xx = np.nonzero(diverged)
        ax.scatter(xs[xx], ys[yy], marker="x", s=12, color="white", linewidths=0.8)
    if handles:
        ax.legend(handles=handles, loc="upper right", frameon=True)
    if marker is not None:
        ax.plot(
            *marker,
            marker="*",
            color="white",
            markeredgecolor="black",
            markersize=14,
            linestyle="none",
        )
    ax.set_xlabel(x_key)
    ax.set_ylabel(y_key)
    ax.set_xlim(xe[0], xe[-1])
    ax.set_ylim(ye[0], ye[-1])
    ax.grid(False)
    ax.set_title(title or f"{metric} over {x_key} x {y_key}")
    return fig


def bode_magnitude(curves: Mapping[str, tuple[Any, Any, str]], *, title: str = "") -> Figure:
    """Bode magnitude plot: ``{label: (omega, magnitude, controller)}`` on log-log axes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    use_style()
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    styles = ["-", "--", ":", "-."]
    for i, (label, (omega, mag, ctrl)) in enumerate(curves.items()):
        ax.loglog(omega, mag, styles[i % len(styles)], color=controller_color(ctrl), label=label)
    ax.set_xlabel("frequency w [rad/s]")
    ax.set_ylabel("|e(jw)| / |input(jw)|  [m / (m/s^2)]")
    ax.set_title(title or "disturbance -> tracking error")
    ax.legend()
    return fig


def save(fig: Any, path: str | Path) -> None:
    """Save ``fig`` as PNG and close it."""
    import matplotlib.pyplot as plt

    fig.savefig(path, format="png")
    plt.close(fig)


__all__ = ["DIVERGED_COLOR", "UNCONVERGED_COLOR", "bode_magnitude", "heat_map", "save"]
