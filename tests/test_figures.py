"""Figures: each fix checked on the data drawn (limits, colours, labels, z-order), not the PNG."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from matplotlib.colors import to_hex

import eeso
from eeso.plotting import paper as pp
from eeso.plotting.maps import bode, heat_map
from eeso.plotting.style import DIVERGED_COLOR, UNCONVERGED_COLOR
from eeso.plotting.sweeps import grid_heatmap, steady_error_distribution


@pytest.fixture(scope="module")
def runs() -> dict[str, eeso.Result]:
    sc = eeso.load_scenario(overrides={"simulation.duration": 8.0})
    return {c: eeso.simulate(sc, controller=c) for c in ("eeso", "eso", "eso-ff")}


@pytest.fixture(scope="module")
def robot():  # type: ignore[no-untyped-def]
    return eeso.load_scenario().robot.build()


def _dashed(ax):  # type: ignore[no-untyped-def]
    return [ln for ln in ax.get_lines() if ln.get_linestyle() == "--"]


def test_trajectory_reference_above_the_path(runs, robot) -> None:  # type: ignore[no-untyped-def]
    ax = pp.plot_trajectory(runs["eeso"], robot).axes[0]
    ref = next(ln for ln in ax.get_lines() if ln.get_label() == "reference r")
    path = next(ln for ln in ax.get_lines() if ln.get_label() == "heading point p")
    assert ref.get_linestyle() == "--" and ref.get_zorder() > path.get_zorder()


def test_tracking_phi_is_wrapped(runs) -> None:  # type: ignore[no-untyped-def]
    fig = pp.plot_tracking(runs["eeso"], phi_offset=-0.2014)
    ax = fig.axes[2]
    for ln in ax.get_lines():
        y = np.asarray(ln.get_ydata(), dtype=float)
        assert np.nanmax(np.abs(y)) <= math.pi + 1e-9  # unwrapped phi reaches ~8 rad in 8 s
    lo, hi = ax.get_ylim()
    assert lo >= -math.pi - 0.5 and hi <= math.pi + 2.0
    # the steady 0.2 rad offset between phi_r and phi is what the panel shows
    phi = next(ln for ln in ax.get_lines() if ln.get_label() == "phi (body)")
    ref = next(ln for ln in ax.get_lines() if ln.get_label().startswith("phi_r ="))
    d = np.asarray(phi.get_ydata()) - np.asarray(ref.get_ydata())
    late = np.asarray(phi.get_xdata()) > 5.0
    d = d[late & np.isfinite(d) & (np.abs(d) < 1.0)]
    assert np.median(d) == pytest.approx(-math.asin(1.0 / 5.0), abs=0.01)


def test_initial_conditions_five_distinct_colours(robot) -> None:  # type: ignore[no-untyped-def]
    from eeso.reproduce import PAPER_INITIAL_CONDITIONS

    sc = eeso.load_scenario(overrides={"simulation.duration": 6.0})
    res = [
        eeso.simulate(eeso.load_scenario(overrides={
            "simulation.duration": 6.0, "initial.x": x, "initial.y": y, "initial.phi": p}))
        for _, x, y, p in PAPER_INITIAL_CONDITIONS
    ]  # fmt: skip
    assert sc.simulation.duration == 6.0
    labels = [ic[0] for ic in PAPER_INITIAL_CONDITIONS]
    ax = pp.plot_initial_conditions(res, labels, robot).axes[0]
    colours = {to_hex(ln.get_color()) for ln in ax.get_lines() if ln.get_label() in labels}
    assert len(colours) == 5
    # distinct hues, not shades of one: pairwise RGB distance well above a shade step
    rgb = np.array([[int(c[i : i + 2], 16) for i in (1, 3, 5)] for c in colours]) / 255
    dist = np.linalg.norm(rgb[:, None] - rgb[None], axis=2)[np.triu_indices(5, 1)]
    assert dist.min() > 0.25


def test_torques_scaled_to_steady_part(runs) -> None:  # type: ignore[no-untyped-def]
    fig = pp.plot_torques(runs)
    for k, ax in enumerate(fig.axes[:2]):
        steady = max(float(np.abs(r.tau[r.t >= 1.0, k]).max()) for r in runs.values())
        peak = max(float(np.abs(r.tau[:, k]).max()) for r in runs.values())
        lo, hi = ax.get_ylim()
        assert peak > 10 * steady  # the paper's gains: tens of N m at t = 0
        assert max(abs(lo), abs(hi)) < 3 * steady
        assert any("clipped" in t.get_text() and f"{peak:.3g}" in t.get_text() for t in ax.texts)


def test_disturbance_estimate_labels_name_the_signal(runs) -> None:  # type: ignore[no-untyped-def]
    fig = pp.plot_disturbance_estimates(runs["eeso"], runs["eso"])
    labels = [ax.get_ylabel() for ax in fig.axes]
    assert "x component of D - r'' [m/s²]" in labels and "y component of D [m/s²]" in labels


def _map_frame() -> pd.DataFrame:
    xs, ys = np.meshgrid([0.2, 0.5, 1.0], [10.0, 30.0])
    return pd.DataFrame(
        {
            "robot.l": xs.ravel(),
            "observer.bandwidth": ys.ravel(),
            "controller": "eeso",
            "rms_error": [np.nan, 2.0, 1e-3, 5.0, 2e-3, 5e-4],
            "max_error": [np.nan, 235.0, 2e-3, 9.0, 3e-3, 1e-3],
            "diverged": [True, False, False, False, False, False],
            "converged": [False, False, True, False, True, True],  # tolerance 0.5 m
        }
    )


def _cell_colours(ax) -> dict[tuple[int, int], str]:  # type: ignore[no-untyped-def]
    """(row, col) -> hex colour of the flat class meshes drawn on ``ax``."""
    out = {}
    for mesh in ax.collections:
        arr = mesh.get_array()
        if arr is None or mesh.cmap.N != 1:
            continue
        colour = to_hex(mesh.cmap(0))
        a = np.ma.asarray(arr).reshape(2, 3)
        for j, i in zip(*np.nonzero(~np.ma.getmaskarray(a)), strict=True):
            out[(int(j), int(i))] = colour
    return out


def test_map_and_sweep_heat_map_drawn_alike() -> None:
    df = _map_frame()
    m = heat_map(df, "robot.l", "observer.bandwidth", tolerance=0.5)
    s = grid_heatmap(df, "robot.l", "observer.bandwidth", tolerance=0.5)
    for fig in (m, s):
        ax = fig.axes[0]
        assert ax.get_xlabel() == "robot.l [m]" and ax.get_ylabel() == "observer.bandwidth [rad/s]"
        cells = _cell_colours(ax)
        # row 0 = bandwidth 10: l = 0.2 diverged, l = 0.5 lost (235 m); row 1: l = 0.2 lost (9 m)
        assert cells == {
            (0, 0): DIVERGED_COLOR,
            (0, 1): UNCONVERGED_COLOR,
            (1, 0): UNCONVERGED_COLOR,
        }
        assert "[m]" in fig.axes[-1].get_ylabel()  # the colour bar has the metric's unit
        # the legend is outside the axes (below), so it covers no cell
        leg = fig.legends[0]
        fig.canvas.draw()
        assert leg.get_window_extent().y1 <= ax.get_window_extent().y0


def test_histogram_integer_ticks_and_three_classes() -> None:
    df = _map_frame()
    fig = steady_error_distribution(df, tolerance=0.5)
    ax = fig.axes[0]
    fig.canvas.draw()
    ticks = [t for t in ax.get_yticks() if ax.get_ylim()[0] <= t <= ax.get_ylim()[1]]
    assert ticks and all(float(t).is_integer() for t in ticks)
    (text,) = [t.get_text() for t in ax.get_legend().get_texts()]
    assert text == "eeso: 3 converged, 2 not converged (> 0.5 m, or growing), 1 diverged"


def test_bode_in_db_with_phase_and_overlapping_curves_visible() -> None:
    w = np.logspace(-2, 2, 50)
    g = 1.0 / (1j * w + 1.0)
    fig = bode({"G": (w, g, "eeso"), "-G": (w, -g, "eeso"), "other": (w, 2 * g, "eso")})
    mag, ph = fig.axes
    assert mag.get_ylabel() == "magnitude [dB]" and ph.get_ylabel() == "phase [deg]"
    y = mag.get_lines()[0].get_ydata()
    assert y[0] == pytest.approx(20 * math.log10(abs(g[0])))  # dB, not a log-scaled ratio
    a, b = ph.get_lines()[0].get_ydata(), ph.get_lines()[1].get_ydata()
    assert abs(abs(a[0] - b[0]) - 180.0) < 1e-6  # same magnitude, told apart by the phase
    styles = {(ln.get_linestyle(), ln.get_linewidth()) for ln in mag.get_lines()}
    assert len(styles) == 3


def test_gif_size_legend_and_mode(tmp_path, runs, robot) -> None:  # type: ignore[no-untyped-def]
    from PIL import Image

    from eeso.plotting.animation import animate

    seen = []
    path = tmp_path / "a.gif"
    n = animate(runs["eeso"], path, robot, fps=5, seconds=1.0, progress=lambda k, t: seen.append(k))
    assert n == 5 and seen == [1, 2, 3, 4, 5]
    with Image.open(path) as im:
        assert im.size[0] >= 600 and im.size[1] >= 600 and im.n_frames == 5
    assert path.stat().st_mode & 0o777 == 0o644
    assert not list(tmp_path.glob(".*"))


# -- overlapping curves, legends, mathtext ----------------------------------------------------


def test_torques_eso_not_hidden_under_eso_ff(runs) -> None:  # type: ignore[no-untyped-def]
    ax = pp.plot_torques(runs).axes[0]
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    eso, ff = lines["eso"], lines["eso-ff"]
    # the two nearly coincide: eso-ff is dashed and drawn above, so eso shows in its gaps
    d = np.abs(np.asarray(eso.get_ydata()) - np.asarray(ff.get_ydata()))[runs["eso"].t > 1.0]
    assert np.median(d) < 0.1 * np.abs(runs["eso"].tau[runs["eso"].t > 1.0, 0]).max()
    assert eso.get_linestyle() == "-" and ff.get_linestyle() == "--"
    assert ff.get_zorder() > eso.get_zorder()
    assert "$\\tau_r$" in ax.get_ylabel()


def test_tracking_phi_legend_outside_and_target_visible(runs) -> None:  # type: ignore[no-untyped-def]
    fig = pp.plot_tracking(runs["eeso"], phi_offset=-0.2014)
    fig.canvas.draw()
    ax = fig.axes[2]
    legend = ax.get_legend().get_window_extent()
    frame = ax.get_window_extent()
    assert legend.y1 <= frame.y0  # below the panel: it covers no data, the first second included
    figure = fig.bbox
    assert legend.y0 >= figure.y0 and legend.x0 >= figure.x0 and legend.x1 <= figure.x1
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    target = next(ln for k, ln in lines.items() if k.startswith("phi_r - asin"))
    body = lines["phi (body)"]
    assert target.get_zorder() > body.get_zorder()  # above the curve that settles on it
    assert target.get_linestyle() == ":" and to_hex(target.get_color()) != to_hex(body.get_color())
    assert target.get_linewidth() > body.get_linewidth()
    names = [t.get_text() for t in ax.get_legend().get_texts()]
    assert len(names) == 3 and any(n.startswith("phi_r - asin") for n in names)


def test_matched_performance_points_on_a_log_axis_with_the_eeso_at_1() -> None:
    from types import SimpleNamespace

    from matplotlib.patches import Rectangle

    from eeso.analysis.matching import plot_matched

    rows = [
        {"controller": "eeso", "knob": "-", "reached": True, "energy_ratio": 1.0, "torque_ratio": 1.0},
        {"controller": "eso", "knob": "observer", "reached": True, "energy_ratio": 81.0, "torque_ratio": 9.0},
        {"controller": "eso-ff", "knob": "observer", "reached": True, "energy_ratio": 0.86, "torque_ratio": 0.8},
        {"controller": "eso", "knob": "controller", "reached": False, "energy_ratio": 3.0, "torque_ratio": 2.0},
    ]  # fmt: skip
    fake = SimpleNamespace(table=lambda: rows, metric="max_error", target=3.28e-3)
    ax = plot_matched(fake).axes[0]  # type: ignore[arg-type]
    assert ax.get_yscale() == "log"
    assert not [p for p in ax.patches if isinstance(p, Rectangle)]  # no bars from a log bottom
    one = [ln for ln in ax.get_lines() if set(ln.get_ydata()) == {1.0}]
    assert len(one) == 1 and one[0].get_linestyle() == "--"
    points = [ln for ln in ax.get_lines() if ln.get_marker() in ("o", "s")]
    drawn = sorted(float(ln.get_ydata()[0]) for ln in points)
    assert drawn == sorted(r[k] for r in rows[1:] for k in ("energy_ratio", "torque_ratio"))
    lo, hi = ax.get_ylim()
    assert lo < 0.8 and hi > 81.0  # every ratio on the axis, those below 1 too
    hollow = [ln for ln in points if ln.get_markerfacecolor() == "white"]
    assert len(hollow) == 2  # the search that did not reach the target, both of its ratios


def test_result_plot_components_reference_legend_and_mathtext(runs) -> None:  # type: ignore[no-untyped-def]
    from eeso.plotting.result import COMPONENT_COLORS, LEGEND_FONTSIZE

    fig = runs["eeso"].plot()
    axes = {ax.get_title(loc="left"): ax for ax in fig.axes}
    tracking = axes["tracking"]
    px, rx, py, ry = tracking.get_lines()
    assert (to_hex(px.get_color()), to_hex(py.get_color())) == COMPONENT_COLORS  # x, y apart
    legend = tracking.get_legend()
    names = [t.get_text() for t in legend.get_texts()]
    assert names == ["$p_x$", "reference $r_x$, $r_y$", "$p_y$"]
    assert all(t.get_fontsize() == LEGEND_FONTSIZE >= 9 for t in legend.get_texts())
    torques = axes["torques"]
    tau_r, tau_l = torques.get_lines()
    assert to_hex(tau_r.get_color()) != to_hex(tau_l.get_color())
    assert [t.get_text() for t in torques.get_legend().get_texts()] == ["$\\tau_r$", "$\\tau_l$"]
    estimates = [t.get_text() for t in axes["estimates"].get_legend().get_texts()]
    assert "target $D - \\ddot{r}$" in estimates  # the EESO estimates the negative disturbance
    eso = [t.get_text() for t in runs["eso"].plot("estimates").axes[0].get_legend().get_texts()]
    assert "target $D$" in eso
    # mathtext: every label parses (a bad one would raise here) and is math, not plain text
    fig.canvas.draw()
    for ax in fig.axes:
        assert ax.get_ylabel().count("$") >= 2


@pytest.mark.parametrize("styled", [False, True])
def test_matched_performance_labels_clear_of_the_line_at_1(styled: bool) -> None:
    """Each factor label (0.84x, 0.8x: just below 1) is off the dashed line, its marker, the others.

    With matplotlib's rc settings and with eeso's (``eeso reproduce`` draws with those).
    """
    import matplotlib

    from eeso.plotting.style import use_style

    with matplotlib.rc_context():
        if styled:
            use_style()
        _matched_labels_clear()


def _matched_labels_clear() -> None:
    from types import SimpleNamespace

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.text import Annotation

    from eeso.analysis.matching import plot_matched

    rows = [
        {"controller": "eeso", "knob": "-", "reached": True, "energy_ratio": 1.0, "torque_ratio": 1.0},
        {"controller": "eso", "knob": "observer", "reached": True, "energy_ratio": 81.0, "torque_ratio": 9.0},
        {"controller": "eso-ff", "knob": "observer", "reached": True, "energy_ratio": 0.84, "torque_ratio": 0.8},
        {"controller": "eso", "knob": "controller", "reached": True, "energy_ratio": 1.1, "torque_ratio": 0.95},
    ]  # fmt: skip
    fake = SimpleNamespace(table=lambda: rows, metric="max_error", target=3.28e-3)
    fig = plot_matched(fake)  # type: ignore[arg-type]
    ax = fig.axes[0]
    canvas = FigureCanvasAgg(fig)
    canvas.draw()  # the layout as saved
    renderer = canvas.get_renderer()
    (one,) = [ln for ln in ax.get_lines() if set(ln.get_ydata()) == {1.0}]
    line_y = ax.transData.transform((0.0, 1.0))[1]
    gap = one.get_linewidth() * fig.dpi / 72.0  # the line's full width in pixels
    labels = [a for a in ax.texts if isinstance(a, Annotation)]
    assert sorted(a.get_text() for a in labels) == sorted(
        f"{r[k]:.2g}x" for r in rows[1:] for k in ("energy_ratio", "torque_ratio")
    )
    points = {
        (round(float(ln.get_xdata()[0]), 6), float(ln.get_ydata()[0])): ln
        for ln in ax.get_lines()
        if ln.get_marker() in ("o", "s")
    }
    boxes = []
    for a in labels:
        box = a.get_window_extent(renderer)
        assert box.y0 > line_y + gap or box.y1 < line_y - gap, (a.get_text(), box, line_y)
        marker = points[(round(float(a.xy[0]), 6), float(a.xy[1]))].get_window_extent(renderer)
        assert not box.overlaps(marker), a.get_text()
        assert ax.get_window_extent(renderer).contains(box.x0, box.y0), a.get_text()
        assert ax.get_window_extent(renderer).contains(box.x1, box.y1), a.get_text()
        boxes.append(box)
    for i, b in enumerate(boxes):
        assert not any(b.overlaps(c) for c in boxes[i + 1 :])
