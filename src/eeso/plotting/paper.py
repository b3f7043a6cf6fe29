"""The paper's figures (§4, Figs. 2-8) and the ones it leaves out, from :class:`eeso.Result`.

Every function builds and returns a :class:`matplotlib.figure.Figure` (object-oriented API,
no pyplot state), so callers save, show or embed it as they like. One colour per controller
(:func:`eeso.plotting.style.controller_color`) is used in every figure; the reference is
black and dashed.

Which reference is plotted: the controller steers the *heading point*
``p = (x + l cos phi, y + l sin phi)`` onto ``r`` (docs/reference/contracts.md), so the x/y tracking figures
compare ``p`` with ``r``. The body ``(x, y)`` runs on a circle of radius
``sqrt(radius^2 - l^2)`` and its heading settles at ``phi_r - asin(l / radius)``: that
geometric value is drawn beside ``phi_r`` (:func:`heading_offset`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure

from eeso._types import FloatArray
from eeso.model import RobotParams
from eeso.plotting.robot import draw_robot, pose
from eeso.plotting.style import (
    REFERENCE_COLOR,
    RUN_COLORS,
    controller_color,
    controller_style,
    use_style,
)
from eeso.sim.result import Result

#: the dashed reference is drawn above the paths (lines default to zorder 2)
REFERENCE_ZORDER = 4
#: the geometric steady heading ``phi_r - asin(l / radius)`` of the tracking figure
OFFSET_COLOR = "#cc79a7"


def new_figure(width: float = 6.4, height: float = 4.8) -> Figure:
    """A figure with eeso's style and an Agg canvas (no pyplot, no GUI)."""
    use_style()
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save_figure(
    fig: Figure, path: str | Path, fmt: str = "png", *, dpi: float | None = None
) -> None:
    """Save ``fig`` to ``path`` as ``fmt`` at its full size (no ``bbox_inches="tight"`` crop).

    A PNG is drawn once on an Agg canvas and its pixels written with Pillow:
    ``savefig`` would lay the figure out in a dry draw first and draw it again, which
    costs about a quarter more for the same pixels. SVG and PDF go through ``savefig``.

    Parameters
    ----------
    fig : Figure
        The figure (its layout engine, e.g. constrained, runs during the draw).
    path : str or Path
        Output file.
    fmt : str
        ``"png"``, ``"svg"`` or ``"pdf"``.
    dpi : float, optional
        Pixels per inch; default ``savefig.dpi`` of eeso's style (150).

    Examples
    --------
    >>> import tempfile
    >>> fig = new_figure(2.0, 1.0)
    >>> path = Path(tempfile.mkdtemp()) / "f.png"
    >>> save_figure(fig, path, dpi=100)
    >>> from PIL import Image
    >>> Image.open(path).size
    (200, 100)
    """
    import matplotlib
    from PIL import Image

    if fmt not in ("png", "svg", "pdf"):
        raise ValueError(f"fmt: one of ['png', 'svg', 'pdf']; got {fmt!r}")
    if dpi is None:
        rc = matplotlib.rcParams["savefig.dpi"]
        dpi = float(fig.dpi if rc == "figure" else rc)
    if fmt != "png":
        with matplotlib.rc_context({"savefig.bbox": "standard"}):
            fig.savefig(path, format=fmt, dpi=dpi)
        return
    canvas = FigureCanvasAgg(fig)
    fig.set_dpi(dpi)
    canvas.draw()
    Image.fromarray(np.asarray(canvas.buffer_rgba())).save(path, format="PNG", dpi=(dpi, dpi))


def shade(color: str, k: int, n: int) -> tuple[float, float, float]:
    """``k``-th of ``n`` shades of ``color``, from darker to lighter (for several runs)."""
    rgb = np.array(to_rgb(color))
    s = 0.0 if n <= 1 else k / (n - 1)
    # from 50 % darker to 35 % lighter: the lightest shade stays readable on white
    out = rgb * (0.5 + s) if s < 0.5 else rgb + (1.0 - rgb) * 0.35 * (s - 0.5) * 2
    r, g, b = (float(c) for c in np.clip(out, 0.0, 1.0))
    return r, g, b


def heading_offset(radius: float, l: float) -> float:
    """Steady angle ``phi - phi_r = -asin(l / radius)`` on a circle of ``radius`` (CCW).

    The heading point sits ``l`` ahead of the body on the circle of ``radius``; the body
    runs on the circle of radius ``sqrt(radius^2 - l^2)``, so it points inside the
    reference tangent by ``asin(l / radius)``.

    Examples
    --------
    >>> round(heading_offset(5.0, 1.0), 4)
    -0.2014
    """
    if not 0.0 < l < radius:
        raise ValueError(f"heading_offset: need 0 < l < radius; got l={l}, radius={radius}")
    return -float(np.arcsin(l / radius))


def _in_the_plane(fig: Figure, ax: Axes, title: str, ncol: int) -> Figure:
    """``fig`` with ``ax`` as a map of the plane: equal axes in metres, title, legend below."""
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title)
    fig.legend(loc="outside lower center", ncol=ncol, fontsize=8)
    return fig


def _pose_indices(t: FloatArray, times: Sequence[float]) -> list[int]:
    return sorted({int(np.clip(np.searchsorted(t, tt), 0, t.size - 1)) for tt in times})


def plot_trajectory(
    result: Result,
    robot: RobotParams,
    *,
    body_every: float = 1.0,
    body_until: float = 5.0,
    title: str | None = None,
) -> Figure:
    """Trajectory in the plane (paper Figs. 2 and 6).

    The reference ``r`` (dashed black), the heading point ``p`` and the body ``(x, y)``
    (thin) in the controller's colour, and the robot drawn with its wheels and heading
    point every ``body_every`` seconds from ``t = 0`` to ``body_until`` (after that the
    robot runs over its own path).
    """
    fig = new_figure(5.6, 5.2)
    ax = fig.add_subplot()
    color = controller_color(result.controller)
    # the dashed reference is drawn above the path (zorder) so it stays visible where p tracks it
    ax.plot(
        *result.reference[:, :2].T, "--", color=REFERENCE_COLOR, lw=1.3, label="reference r",
        zorder=REFERENCE_ZORDER,
    )  # fmt: skip
    ax.plot(*result.heading.T, color=color, label="heading point p")
    ax.plot(*result.state[:, :2].T, color=color, lw=0.8, alpha=0.6, label="body (x, y)")
    stop = min(float(result.t[-1]), body_until)
    for i in _pose_indices(result.t, list(np.arange(0.0, stop + 1e-9, body_every))):
        draw_robot(ax, *pose(result, i), robot, color)
    ax.plot(*result.heading[0], "o", color=color, ms=5, mec="k", label="start of p")
    return _in_the_plane(fig, ax, title or f"{result.controller}: trajectory in the plane", ncol=4)


def _unwrapped_pair(result: Result) -> tuple[FloatArray, FloatArray]:
    """``phi`` and ``phi_r`` unwrapped onto the same branch (``phi_r - phi`` starts in (-pi, pi])."""
    phi = np.unwrap(result.state[:, 2])
    phi_r = np.unwrap(result.phi_ref)
    k = np.round((phi_r[0] - phi[0]) / (2 * np.pi))
    return phi, phi_r - 2 * np.pi * k


def wrap_for_plot(angle: FloatArray) -> FloatArray:
    """``angle`` wrapped to ``(-pi, pi]`` with NaN where it wraps (no vertical jump lines).

    Examples
    --------
    >>> np.round(wrap_for_plot(np.array([3.0, 3.2, 3.4])), 3).tolist()
    [3.0, nan, -2.883]
    """
    a = np.asarray(angle, dtype=float)
    w = np.angle(np.exp(1j * a))
    jump = np.abs(np.diff(w)) > np.pi
    w[1:][jump] = np.nan
    return w


def plot_tracking(
    result: Result, *, phi_offset: float | None = None, title: str | None = None
) -> Figure:
    """x, y and phi against their references (paper Figs. 3 and 8).

    x and y are those of the heading point ``p`` (the controlled output) against ``r``;
    phi is the body's heading against ``phi_r = atan2(r_y', r_x')`` and, when
    ``phi_offset`` is given, against the geometric steady value ``phi_r + phi_offset``.
    """
    fig = new_figure(6.4, 6.6)
    axes = fig.subplots(3, 1, sharex=True)
    color = controller_color(result.controller)
    t = result.t
    for k, (ax, name) in enumerate(zip(axes[:2], ("x", "y"), strict=True)):
        ax.plot(
            t, result.reference[:, k], "--", color=REFERENCE_COLOR, label=f"r_{name}",
            zorder=REFERENCE_ZORDER,
        )  # fmt: skip
        ax.plot(t, result.heading[:, k], color=color, label=f"p_{name} (heading point)")
        ax.set_ylabel(f"{name} [m]")
        lo, hi = ax.get_ylim()
        ax.set_ylim(lo, hi + 0.35 * (hi - lo))  # headroom for the legend
        ax.legend(loc="upper right", fontsize=8, ncol=2)
    phi, phi_r = _unwrapped_pair(result)
    ax = axes[2]
    # wrapped to (-pi, pi] (broken at the wrap), so a 0.2 rad offset is readable on a
    # fixed 2 pi scale instead of a ramp that climbs to tens of radians
    ax.plot(
        t, wrap_for_plot(phi_r), "--", color=REFERENCE_COLOR,
        label="phi_r = atan2(r_y', r_x')", zorder=REFERENCE_ZORDER,
    )  # fmt: skip
    ax.plot(t, wrap_for_plot(phi), color=color, label="phi (body)")
    if phi_offset is not None:  # where phi settles: dotted, above the body's curve on it
        ax.plot(
            t,
            wrap_for_plot(phi_r + phi_offset),
            linestyle=":",
            lw=2.2,
            color=OFFSET_COLOR,
            label=f"phi_r - asin(l/radius) ({phi_offset:+.3f})",
            zorder=REFERENCE_ZORDER + 1,
        )
    ax.set_ylim(-np.pi - 0.3, np.pi + 0.3)
    ax.set_yticks([-np.pi, -np.pi / 2, 0.0, np.pi / 2, np.pi], ["-π", "-π/2", "0", "π/2", "π"])
    ax.set_ylabel("phi [rad], wrapped")
    ax.set_xlabel("t [s]")
    # below the panel: phi's sawtooth fills the whole range, so no corner inside is free
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.32), fontsize=8, ncol=3)
    fig.suptitle(title or f"{result.controller}: tracking of x, y, phi")
    return fig


def plot_errors(
    result: Result,
    *,
    phi_offset: float | None = None,
    steady_from: float | None = 5.0,
    title: str | None = None,
) -> Figure:
    """Tracking errors ``x_e = p_x - r_x``, ``y_e = p_y - r_y``, ``phi_e`` (paper Figs. 4 and 7).

    ``phi_e`` is wrapped to ``(-pi, pi]``; ``phi_offset`` adds its geometric steady value.
    An inset magnifies x_e and y_e from ``steady_from`` on, where they are millimetres.
    """
    fig = new_figure(6.4, 6.0)
    axes = fig.subplots(3, 1, sharex=True)
    color = controller_color(result.controller)
    t = result.t
    for k, (ax, name) in enumerate(zip(axes[:2], ("x_e", "y_e"), strict=True)):
        ax.axhline(0.0, color=REFERENCE_COLOR, lw=0.8, ls="--")
        ax.plot(t, result.error[:, k], color=color, label=name)
        ax.set_ylabel(f"{name} [m]")
        if steady_from is not None and t[-1] > steady_from:
            sel = t >= steady_from
            # the curve spends most of the run near 0: put the inset on the other side
            bottom = 0.1 if result.error[0, k] <= 0 else 0.4
            ins = ax.inset_axes((0.45, bottom, 0.52, 0.5))
            ins.plot(t[sel], 1e3 * result.error[sel, k], color=color, lw=1.0)
            ins.set_title(f"{name} [mm], t >= {steady_from:g} s", fontsize=7, pad=2)
            ins.tick_params(labelsize=6)
    ax = axes[2]
    if phi_offset is not None:
        ax.axhline(phi_offset, color="0.4", ls=":", label=f"-asin(l/radius) = {phi_offset:.3f}")
    ax.axhline(0.0, color=REFERENCE_COLOR, lw=0.8, ls="--")
    ax.plot(t, result.orientation_error, color=color, label="phi_e = phi - phi_r")
    ax.set_ylabel("phi_e [rad]")
    ax.set_xlabel("t [s]")
    ax.legend(loc="lower right", fontsize=8)
    fig.suptitle(title or f"{result.controller}: tracking errors")
    return fig


def plot_initial_conditions(
    results: Sequence[Result],
    labels: Sequence[str],
    robot: RobotParams,
    *,
    title: str | None = None,
) -> Figure:
    """Heading-point paths from several initial conditions (paper Fig. 5).

    Each run gets its own colour (:data:`~eeso.plotting.style.RUN_COLORS`, colour-blind
    safe); the robot is drawn at its start in that colour; the reference is on top.
    """
    if len(results) != len(labels):
        raise ValueError(f"labels: need one per result ({len(results)}); got {len(labels)}")
    fig = new_figure(5.6, 5.2)
    ax = fig.add_subplot()
    ref = results[0].reference
    ax.plot(
        *ref[:, :2].T, "--", color=REFERENCE_COLOR, lw=1.3, label="reference r",
        zorder=REFERENCE_ZORDER,
    )  # fmt: skip
    for k, (res, lab) in enumerate(zip(results, labels, strict=True)):
        c = RUN_COLORS[k % len(RUN_COLORS)]
        ax.plot(*res.heading.T, color=c, lw=1.3, label=lab)
        draw_robot(ax, *pose(res, 0), robot, c)
        ax.annotate(
            lab.split()[0],
            (float(res.state[0, 0]), float(res.state[0, 1])),
            textcoords="offset points",
            xytext=(-14, -14),
            fontsize=8,
        )
    return _in_the_plane(
        fig, ax, title or f"{results[0].controller}: five initial conditions", ncol=3
    )


def plot_torques(
    results: Mapping[str, Result], *, steady_from: float = 1.0, title: str | None = None
) -> Figure:
    """Wheel torques ``tau_r``, ``tau_l`` of each controller (not in the paper).

    The vertical range follows the torques from ``steady_from`` [s] on: the start-up
    peak (tens of N m for the paper's gains, against about 0.3 N m in steady state) is
    clipped, and its value is written in the panel.
    """
    fig = new_figure(6.4, 4.8)
    axes = fig.subplots(2, 1, sharex=True)
    for name, res in results.items():
        for k, ax in enumerate(axes):
            ax.plot(res.t, res.tau[:, k], lw=1.3, label=name, **controller_style(name))
    wheels = (r"$\tau_r$ (right)", r"$\tau_l$ (left)")
    for k, (ax, wheel) in enumerate(zip(axes, wheels, strict=True)):
        ax.set_ylabel(f"{wheel} [N m]")
        series = [r.tau[:, k][r.t >= steady_from] for r in results.values()]
        if any(s.size for s in series):
            lo, hi = _robust_limits(*series)
            ax.set_ylim(lo, hi + 0.3 * (hi - lo))  # headroom for the legend
            peak = max(float(np.nanmax(np.abs(r.tau[:, k]))) for r in results.values())
            if peak > max(abs(lo), abs(hi)):
                ax.text(
                    0.1, 0.03, f"start-up peak {peak:.3g} N m clipped (t < {steady_from:g} s)",
                    transform=ax.transAxes, fontsize=7, color="0.35",
                )  # fmt: skip
        ax.legend(loc="upper right", fontsize=8, ncol=len(results))
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(title or "wheel torques")
    return fig


def _robust_limits(*series: FloatArray, skip: int = 0) -> tuple[float, float]:
    vals = np.concatenate([np.asarray(s[skip:]).ravel() for s in series])
    vals = vals[np.isfinite(vals)]
    lo, hi = float(vals.min()), float(vals.max())
    pad = 0.15 * max(hi - lo, 1e-9)
    return lo - pad, hi + pad


def plot_disturbance_estimates(
    eeso_result: Result, eso_result: Result, *, title: str | None = None
) -> Figure:
    """Observer estimates ``z3`` against what they estimate (not in the paper).

    Left: the EESO's ``z3`` against the negative disturbance ``D - r''``; right: the ESO's
    ``z3`` against the total disturbance ``D``. The vertical range follows the true signal;
    the observers' first-milliseconds peak is clipped (noted in the panel).
    """
    fig = new_figure(8.0, 5.2)
    axes = fig.subplots(2, 2, sharex=True)
    cols = (
        (eeso_result, "EESO: z3 vs negative disturbance D - r''", "D - r''"),
        (eso_result, "ESO: z3 vs total disturbance D", "D"),
    )
    for j, (res, head, target) in enumerate(cols):
        color = controller_color(res.controller)
        for k, comp in enumerate(("x", "y")):
            ax = axes[k, j]
            true, est = res.estimate_target[:, k], res.disturbance_estimate[:, k]
            ax.plot(res.t, true, "--", color=REFERENCE_COLOR, label=f"true {target}")
            ax.plot(res.t, est, color=color, lw=1.1, label=f"z3 ({res.controller})")
            lo, hi = _robust_limits(true)
            ax.set_ylim(lo, hi)
            if np.nanmax(np.abs(est)) > max(abs(lo), abs(hi)):
                ax.text(
                    0.99,
                    0.02,
                    "initial peak clipped",
                    transform=ax.transAxes,
                    ha="right",
                    va="bottom",
                    fontsize=7,
                    color="0.35",
                )
            ax.set_ylabel(f"{comp} component of {target} [m/s²]", fontsize=8)
            if k == 0:
                ax.set_title(head, fontsize=9)
                ax.legend(loc="upper right", fontsize=7)
        axes[1, j].set_xlabel("t [s]")
    fig.suptitle(title or "disturbance estimation")
    return fig


def plot_error_comparison(results: Mapping[str, Result], *, title: str | None = None) -> Figure:
    """Heading-point error ``|p - r|`` of every controller on one log-scale plot."""
    fig = new_figure(6.4, 4.0)
    ax = fig.add_subplot()
    for name, res in results.items():
        e = np.maximum(res.heading_error, 1e-12)
        style = "--" if name == "ideal" else "-"
        ax.semilogy(res.t, e, style, color=controller_color(name), lw=1.1, label=name)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("|p - r| [m]")
    ax.legend(loc="upper right", fontsize=8, ncol=len(results))
    ax.set_title(title or "heading-point error, log scale")
    return fig


__all__ = [
    "heading_offset",
    "new_figure",
    "plot_disturbance_estimates",
    "plot_error_comparison",
    "plot_errors",
    "plot_initial_conditions",
    "plot_torques",
    "plot_tracking",
    "plot_trajectory",
    "save_figure",
    "shade",
    "wrap_for_plot",
]
