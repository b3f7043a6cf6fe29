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
    assert text == "eeso: 3 converged, 2 not converged (> 0.5 m), 1 diverged"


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
