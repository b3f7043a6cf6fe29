"""Quick-look figures behind :meth:`eeso.Result.plot` and :meth:`eeso.BatchResult.plot`.

One figure, one row of axes per selected panel, all sharing the time axis:

``tracking``
    heading point ``p_x`` (solid), ``p_y`` (dash-dot) against the reference ``r_x``, ``r_y``
    (dashed black, in the legend as the reference).
``errors``
    heading-point error ``|p - r|`` on a log scale.
``torques``
    wheel torques ``tau_r`` (solid) and ``tau_l`` (dotted).
``estimates``
    the observer's ``z3`` (x solid, y dash-dot) against what it estimates (dashed black):
    ``D`` for the ESO, ``D - r''`` for the EESO (nothing for ``ideal``, which has no observer).

One run draws its two components (x and y, right and left wheel) in two colours
(:data:`COMPONENT_COLORS`) and its error in its controller's colour
(:func:`eeso.plotting.style.controller_color`); several robots of a batch are drawn in
shades of the controller's colour, the components told apart by line style. Labels are
mathtext. The figure has an Agg canvas and no pyplot state, so it shows in a notebook and
saves with ``fig.savefig(path)``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from eeso._types import FloatArray
from eeso.plotting.style import REFERENCE_COLOR, controller_color

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from eeso.sim.result import BatchResult, Result

#: the panels :func:`plot_result` can draw, in their default order
PANELS: tuple[str, ...] = ("tracking", "errors", "torques", "estimates")

#: robots a batch figure draws by default: more make an unreadable tangle
MAX_DEFAULT_ROBOTS = 20

#: line styles of the x and y components (the reference is always dashed black)
_STYLES = ("-", "-.")
#: colours of the two components of one run (x and y; right and left wheel): Okabe-Ito
COMPONENT_COLORS = ("#0072b2", "#d55e00")
#: legend font size: readable beside the 10 pt axis labels
LEGEND_FONTSIZE = 9

_YLABELS = {
    "tracking": r"$p$, $r$ [m]",
    "errors": r"$|p - r|$ [m]",
    "torques": r"$\tau$ [N m]",
    "estimates": r"$z_3$, target [m/s$^2$]",
}


def check_panels(panels: str | Sequence[str] | None) -> tuple[str, ...]:
    """Validate a panel selection and return it as a tuple.

    Parameters
    ----------
    panels : str or sequence of str or None
        One panel name, several, or ``None`` for all of :data:`PANELS`.

    Returns
    -------
    tuple of str
        The selected panels, in the order given.

    Raises
    ------
    ValueError
        If a name is not one of :data:`PANELS`, or the selection is empty or repeats one.

    Examples
    --------
    >>> check_panels("errors")
    ('errors',)
    >>> check_panels(["tracking", "torques"])
    ('tracking', 'torques')
    """
    if panels is None:
        return PANELS
    chosen = (panels,) if isinstance(panels, str) else tuple(panels)
    bad = [p for p in chosen if p not in PANELS]
    if bad or not chosen or len(set(chosen)) != len(chosen):
        raise ValueError(
            f"panels: each of {', '.join(PANELS)}, at least one, none twice; got {chosen!r}"
        )
    return chosen


def _new_figure(rows: int) -> Figure:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from eeso.plotting.style import use_style

    use_style()
    fig = Figure(figsize=(7.0, 1.2 + 2.0 * rows), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _draw(
    axes: dict[str, Axes],
    res: Result,
    colors: tuple[str | tuple[float, ...], str | tuple[float, ...]],
    label: str,
    *,
    error: tuple[str, str] | None = None,
    reference_label: bool = True,
) -> None:
    """Draw one run.

    ``colors`` are its x and y (right and left wheel) colours, ``label`` ends each legend
    entry, ``error`` is the error line's ``(colour, label)`` (default the x colour and
    ``label``), and the references get a legend entry with ``reference_label``.
    """
    t = res.t
    tail = f" {label}" if label else ""
    if "tracking" in axes:
        ax = axes["tracking"]
        for k, comp in enumerate(("x", "y")):
            ax.plot(t, res.heading[:, k], _STYLES[k], color=colors[k], label=f"$p_{comp}${tail}")
            ref = "reference $r_x$, $r_y$" if reference_label and k == 0 else "_nolegend_"
            ax.plot(t, res.reference[:, k], "--", color=REFERENCE_COLOR, lw=0.9, label=ref)
    if "errors" in axes:
        e = np.maximum(res.heading_error, 1e-12)
        color, name = error or (colors[0], label)
        axes["errors"].semilogy(t, e, color=color, label=name)
    if "torques" in axes:
        ax = axes["torques"]
        ax.plot(t, res.tau[:, 0], color=colors[0], label=rf"$\tau_r${tail}")
        ax.plot(t, res.tau[:, 1], ":", color=colors[1], label=rf"$\tau_l${tail}")
    if "estimates" in axes and np.isfinite(res.disturbance_estimate).any():
        ax = axes["estimates"]
        target = "$D$" if res.controller.startswith("eso") else r"$D - \ddot{r}$"
        for k, comp in enumerate(("x", "y")):
            z3 = res.disturbance_estimate[:, k]
            ax.plot(t, z3, _STYLES[k], color=colors[k], label=f"$z_{{3,{comp}}}${tail}")
            what = f"target {target}" if reference_label and k == 0 else "_nolegend_"
            ax.plot(t, res.estimate_target[:, k], "--", color=REFERENCE_COLOR, lw=0.9, label=what)


def _layout(fig: Figure, chosen: tuple[str, ...]) -> dict[str, Axes]:
    grid = fig.subplots(len(chosen), 1, sharex=True, squeeze=False)[:, 0]
    axes = dict(zip(chosen, grid, strict=True))
    for name, ax in axes.items():
        ax.set_ylabel(_YLABELS[name])
        ax.set_title(name, fontsize=9, loc="left")
    grid[-1].set_xlabel("t [s]")
    return axes


def _robust_ylim(ax: Axes, values: list[FloatArray]) -> None:
    """Clip an observer's first-milliseconds peak: keep the range of the true signal."""
    vals = np.concatenate([v.ravel() for v in values])
    vals = vals[np.isfinite(vals)]
    if vals.size:
        lo, hi = float(vals.min()), float(vals.max())
        pad = 0.2 * max(hi - lo, 1e-9)
        ax.set_ylim(lo - pad, hi + pad)


def plot_result(result: Result, panels: str | Sequence[str] | None = None) -> Figure:
    """Draw one run: tracking, errors, torques and observer estimates against time.

    Parameters
    ----------
    result : Result
        The run to draw.
    panels : str or sequence of str, optional
        Which of :data:`PANELS` to draw, top to bottom; default all four.

    Returns
    -------
    matplotlib.figure.Figure
        One axes per panel, top to bottom, sharing the time axis.

    Raises
    ------
    ValueError
        If ``panels`` names a panel not in :data:`PANELS`.

    Examples
    --------
    >>> import eeso
    >>> sc = eeso.load_scenario(overrides={"simulation.duration": 0.5,
    ...                                    "simulation.steady_state_from": 0.1})
    >>> fig = plot_result(eeso.simulate(sc), panels=("tracking", "errors"))
    >>> [ax.get_title(loc="left") for ax in fig.axes]
    ['tracking', 'errors']
    """
    chosen = check_panels(panels)
    fig = _new_figure(len(chosen))
    axes = _layout(fig, chosen)
    color = controller_color(result.controller)
    _draw(axes, result, COMPONENT_COLORS, "", error=(color, result.controller))
    if "estimates" in axes:
        _robust_ylim(axes["estimates"], [result.estimate_target])
    for ax in axes.values():
        if ax.get_lines():
            ax.legend(loc="upper right", fontsize=LEGEND_FONTSIZE, ncol=3)
        else:
            ax.text(0.5, 0.5, "no observer", transform=ax.transAxes, ha="center", color="0.4")
    fig.suptitle(f"{result.controller}: {_headline(result)}", fontsize=10)
    return fig


def plot_batch(
    batch: BatchResult,
    panels: str | Sequence[str] | None = None,
    *,
    robots: Sequence[int] | None = None,
) -> Figure:
    """Draw several robots of a batch on shared axes, one shade of the controller colour each.

    Parameters
    ----------
    batch : BatchResult
        A batch run with its time series (``simulate_batch(..., keep="series")``).
    panels : str or sequence of str, optional
        Which of :data:`PANELS` to draw; default all four.
    robots : sequence of int, optional
        Indices of the robots to draw; default the first :data:`MAX_DEFAULT_ROBOTS`.

    Returns
    -------
    matplotlib.figure.Figure
        One axes per panel; robot ``i`` is labelled ``#i``.

    Raises
    ------
    ValueError
        If ``panels`` names an unknown panel or ``robots`` is empty or out of range.
    """
    from eeso.plotting.paper import shade

    chosen = check_panels(panels)
    n = int(batch.trace.state.shape[1])
    idx = list(range(min(n, MAX_DEFAULT_ROBOTS))) if robots is None else [int(i) for i in robots]
    if not idx or any(i < 0 or i >= n for i in idx):
        raise ValueError(f"robots: at least one index in 0..{n - 1}; got {idx!r}")
    fig = _new_figure(len(chosen))
    axes = _layout(fig, chosen)
    base = controller_color(batch.controller)
    targets = []
    for k, i in enumerate(idx):
        res = batch.result(i)
        color = shade(base, k, len(idx))
        _draw(axes, res, (color, color), f"#{i}", reference_label=k == 0)
        targets.append(res.estimate_target)
    if "estimates" in axes:
        _robust_ylim(axes["estimates"], targets)
    if len(idx) <= 4:
        for ax in axes.values():
            if ax.get_lines():
                ax.legend(loc="upper right", fontsize=LEGEND_FONTSIZE, ncol=2)
    fig.suptitle(f"{batch.controller}: {len(idx)} of {n} robots", fontsize=10)
    return fig


def _headline(result: Result) -> str:
    m = result.metrics
    if m.get("diverged"):
        return f"diverged at t = {m.get('diverged_at')} s"
    rms = m.get("rms_error")
    return "steady RMS error n/a" if rms is None else f"steady RMS error {rms:.3g} m"


__all__ = [
    "COMPONENT_COLORS",
    "MAX_DEFAULT_ROBOTS",
    "PANELS",
    "check_panels",
    "plot_batch",
    "plot_result",
]
