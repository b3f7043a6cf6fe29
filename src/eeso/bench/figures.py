"""Figures of a benchmark: heat map, per-family bars, error-energy trade-off, trajectories.

Each function returns a matplotlib :class:`~matplotlib.figure.Figure` (no pyplot, no display).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure

from eeso.bench.criteria import ORACLES, Board
from eeso.bench.score import Score
from eeso.metrics import OUTCOMES
from eeso.plotting.style import (
    CONTROLLER_COLORS,
    DIVERGED_COLOR,
    REFERENCE_COLOR,
    RUN_COLORS,
    UNCONVERGED_COLOR,
    use_style,
)

#: one marker per method in the trade-off panels (two colours of the palette are close)
MARKERS = ("o", "s", "^", "D", "v", "P", "X", "<", ">", "*")
#: the letter a failed cell of the heat map shows
FAILED_MARK = {OUTCOMES[0]: "D", OUTCOMES[1]: "N"}


def method_colors(methods: Sequence[str]) -> dict[str, str]:
    """One colour per method: eeso's controller colours, then the Okabe-Ito palette.

    Examples
    --------
    >>> method_colors(["eeso", "mine"])["eeso"], method_colors(["eeso", "mine"])["mine"]
    ('#1b9e77', '#0072b2')
    """
    spare = [c for c in RUN_COLORS if c not in CONTROLLER_COLORS.values()]
    out: dict[str, str] = {}
    k = 0
    for m in methods:
        if m in CONTROLLER_COLORS:
            out[m] = CONTROLLER_COLORS[m]
        else:
            out[m] = spare[k % len(spare)]
            k += 1
    return out


def heatmap(sc: Score | Board, cases: Sequence[str]) -> Figure:
    """Methods (rows, best overall first) x cases (columns, suite order) as a heat map.

    Each cell shows the ratio ``q`` to the reference error on a log colour scale, labelled
    with its rank; failed cells are drawn in the failure colours with ``D`` (diverged) or
    ``N`` (not converged).

    Examples
    --------
    >>> import pandas as pd
    >>> from eeso.bench.score import score
    >>> df = pd.DataFrame({"case": ["a", "a"], "family": ["f", "f"], "method": ["ideal", "x"],
    ...                    "rms_error": [1e-4, 1e-3], "diverged": [False, False],
    ...                    "converged": [True, True]})
    >>> fig = heatmap(score(df), ["a"])
    >>> [t.get_text() for t in fig.axes[0].get_yticklabels()]
    ['ideal', 'x']
    """
    use_style()
    methods = sc.methods
    table = sc.cases.set_index(["method", "case"])
    q = np.full((len(methods), len(cases)), np.nan)
    for i, m in enumerate(methods):
        for j, c in enumerate(cases):
            if (m, c) in table.index and table.loc[(m, c), "outcome"] == OUTCOMES[-1]:
                q[i, j] = float(table.loc[(m, c), "ratio"])
    fig = Figure(figsize=(max(6.0, 0.32 * len(cases) + 2.5), 0.42 * len(methods) + 2.6))
    fig.set_layout_engine("constrained")
    ax = fig.add_subplot()
    finite = q[np.isfinite(q)]
    lo = max(float(finite.min()), 1e-3) if finite.size else 1.0
    hi = max(float(finite.max()), lo * 10.0) if finite.size else 10.0
    img = ax.imshow(q, aspect="auto", cmap="viridis", norm=LogNorm(lo, hi), interpolation="none")
    for i, m in enumerate(methods):
        for j, c in enumerate(cases):
            if (m, c) not in table.index:
                continue
            row = table.loc[(m, c)]
            outcome = row["outcome"]
            if outcome != OUTCOMES[-1]:
                color = DIVERGED_COLOR if outcome == OUTCOMES[0] else UNCONVERGED_COLOR
                ax.add_patch(_cell(j, i, color))
                ax.text(j, i, FAILED_MARK[outcome], ha="center", va="center", fontsize=7)
            else:
                shade = img.cmap(img.norm(q[i, j]))
                ink = "black" if sum(shade[:3]) > 1.5 else "white"
                label = str(int(row["rank"])) if np.isfinite(row["rank"]) else "-"
                ax.text(j, i, label, ha="center", va="center", fontsize=6, color=ink)
    ax.set_xticks(range(len(cases)), list(cases), rotation=90, fontsize=7)
    ax.set_yticks(range(len(methods)), methods, fontsize=8)
    ax.grid(False)
    ax.set_title(
        "steady RMS error / the case's reference (cell: rank in the case; D diverged, N not "
        "converged)",
        fontsize=9,
    )
    fig.colorbar(img, ax=ax, label="ratio to the reference error", shrink=0.8)
    return fig


def _cell(x: float, y: float, color: str) -> Any:
    from matplotlib.patches import Rectangle

    return Rectangle((x - 0.5, y - 0.5), 1.0, 1.0, facecolor=color, edgecolor="none")


def family_bars(sc: Score | Board, families: Sequence[str]) -> Figure:
    """Each family's score per method (grouped bars, log scale; lower is better).

    The overall score is the last group.

    Examples
    --------
    >>> import pandas as pd
    >>> from eeso.bench.score import score
    >>> df = pd.DataFrame({"case": "a", "family": "f", "method": ["ideal", "x"],
    ...                    "rms_error": [1e-4, 1e-3], "diverged": False, "converged": True})
    >>> family_bars(score(df), ["f"]).axes[0].get_yscale()
    'log'
    """
    use_style()
    methods = sc.methods
    colors = method_colors(methods)
    fam = sc.families.set_index(["family", "method"])["score"]
    overall = sc.overall.set_index("method")["score"]
    groups = [*families, "overall"]
    fig = Figure(figsize=(max(6.4, 1.1 * len(groups) + 2.0), 3.8), layout="constrained")
    ax = fig.add_subplot()
    width = 0.8 / max(1, len(methods))
    for k, m in enumerate(methods):
        values = [float(fam.get((f, m), np.nan)) for f in families] + [float(overall[m])]
        x = np.arange(len(groups)) + (k - (len(methods) - 1) / 2) * width
        ax.bar(x, values, width=width, color=colors[m], label=m)
    ax.set_yscale("log")
    ax.set_xticks(range(len(groups)), groups)
    ax.set_ylabel("score: geometric mean of the ratio (lower is better)")
    ax.axhline(1.0, color=REFERENCE_COLOR, lw=0.8, ls=":")
    ax.legend(ncol=min(5, len(methods)), fontsize=8, loc="upper left", bbox_to_anchor=(0, -0.12))
    return fig


def pareto(points: Sequence[tuple[float, float]]) -> list[int]:
    """Indices of the points no other point beats in both coordinates, by the first one.

    Lower is better in both.

    Examples
    --------
    >>> pareto([(1.0, 3.0), (2.0, 1.0), (2.5, 2.0), (0.5, 4.0)])
    [3, 0, 1]
    """
    keep = [
        i for i, (x, y) in enumerate(points)
        if not any(a <= x and b <= y and (a, b) != (x, y) for a, b in points)
    ]  # fmt: skip
    return sorted(keep, key=lambda i: points[i][0])


def tradeoff(b: Board, families: Sequence[str]) -> Figure:
    """Per family: each method's steady-error score against its control-energy score (log-log).

    The trade-off front (dashed) joins the methods that no other method beats on both. The
    oracle is left out: it reads the true state, so no controller can reach its corner.

    Examples
    --------
    >>> import pandas as pd
    >>> from eeso.bench.criteria import board
    >>> df = pd.DataFrame({"case": ["a"] * 3, "family": ["f"] * 3, "method": ["ideal", "x", "y"],
    ...                    "rms_error": [1e-5, 1e-3, 4e-3], "iae": [1.0, 2.0, 1.0],
    ...                    "control_energy": [9.0, 9.0, 3.0], "max_torque": [5.0] * 3,
    ...                    "diverged": [False] * 3, "converged": [True] * 3})
    >>> fig = tradeoff(board(df), ["f"])
    >>> fig.axes[0].get_xscale(), fig.axes[0].get_title(), len(fig.axes[0].collections)
    ('log', 'f', 2)
    """
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    use_style()
    methods = [m for m in b.methods if m not in ORACLES]
    colors = method_colors(b.methods)
    shown = [f for f in families if (b.families["family"] == f).any()]
    cols = min(3, max(1, len(shown)))
    rows = int(np.ceil(len(shown) / cols)) or 1
    fig = Figure(figsize=(4.0 * cols, 3.4 * rows + 0.6), layout="constrained")
    label = FuncFormatter(lambda v, _pos: f"{v:g}")
    for k, family in enumerate(shown):
        ax = fig.add_subplot(rows, cols, k + 1)
        fam = b.families[b.families["family"] == family].set_index("method")
        points = []
        for n, m in enumerate(methods):
            if m not in fam.index:
                continue
            x, y = float(fam.loc[m, "energy"]), float(fam.loc[m, "steady"])
            ax.scatter([x], [y], s=30, label=m, zorder=3, color=colors[m],
                       marker=MARKERS[n % len(MARKERS)])  # fmt: skip
            if np.isfinite(x) and np.isfinite(y):
                points.append((x, y))
        front = [points[i] for i in pareto(points)]
        if front:
            ax.step(*zip(*front, strict=True), where="post", color=REFERENCE_COLOR, lw=0.8,
                    ls="--", zorder=2)  # fmt: skip
        ax.set_xscale("log")
        ax.set_yscale("log")
        for axis in (ax.xaxis, ax.yaxis):
            axis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
            axis.set_major_formatter(label)
            axis.set_minor_formatter(NullFormatter())
        ax.set_title(family, fontsize=9)
        ax.set_xlabel("control energy / case's best")
        ax.set_ylabel("steady error / case's best")
    if fig.axes:
        handles, labels = fig.axes[0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="outside lower center", ncol=min(8, len(labels)),
                   fontsize=8)  # fmt: skip
    return fig


def trajectories(
    runs: Mapping[str, Mapping[str, Mapping[str, Any]]],
    titles: Mapping[str, str],
    methods: Sequence[str],
) -> Figure:
    """One panel per family: the reference and each method's heading point in one case.

    Parameters
    ----------
    runs : ``{family: {method: {"heading": (T, 2), "reference": (T, 2)}}}``
        (:mod:`eeso.bench.traces`).
    titles : ``{family: panel title}`` (the case id).
    methods : drawing order (and colours).
    """
    use_style()
    colors = method_colors(methods)
    n = len(runs)
    cols = min(3, n)
    rows = int(np.ceil(n / cols))
    fig = Figure(figsize=(4.2 * cols, 3.9 * rows), layout="constrained")
    for k, (family, results) in enumerate(runs.items()):
        ax = fig.add_subplot(rows, cols, k + 1)
        ref = np.asarray(next(iter(results.values()))["reference"])
        ax.plot(ref[:, 0], ref[:, 1], color=REFERENCE_COLOR, lw=1.0, ls="--", label="reference")
        for m in methods:
            if m in results:
                p = np.asarray(results[m]["heading"])
                ax.plot(p[:, 0], p[:, 1], color=colors[m], lw=1.0, label=m)
        ax.set_aspect("equal", adjustable="box")
        ax.set_title(f"{family}: {titles[family]}", fontsize=9)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        # the reference and the start of every run: a run that leaves them leaves the panel
        starts = np.array([np.asarray(r["heading"])[0] for r in results.values()])
        box = np.vstack([ref, starts])
        box = box[np.all(np.isfinite(box), axis=1)]
        lo, hi = box.min(axis=0), box.max(axis=0)
        pad = 0.15 * float(max(hi - lo) or 1.0)
        ax.set_xlim(lo[0] - pad, hi[0] + pad)
        ax.set_ylim(lo[1] - pad, hi[1] + pad)
    handles, labels = fig.axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=min(6, len(labels)), fontsize=8)
    return fig


__all__ = ["family_bars", "heatmap", "method_colors", "pareto", "tradeoff", "trajectories"]
