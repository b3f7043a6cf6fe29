"""Notebook-facing result API: short repr, HTML repr, ``.plot()``, ``response_info``, py.typed."""

from __future__ import annotations

import dataclasses
import importlib.resources

import control
import numpy as np
import pandas as pd
import pytest
from matplotlib.colors import to_hex
from matplotlib.figure import Figure

import eeso
from eeso.plotting.result import PANELS
from eeso.plotting.style import controller_color
from eeso.response import signal_info

SHORT = {"simulation.duration": 2.0, "simulation.steady_state_from": 1.0}


@pytest.fixture(scope="module")
def short_run() -> eeso.Result:
    return eeso.simulate(eeso.load_scenario(overrides=SHORT), backend="numpy")


@pytest.fixture(scope="module")
def paper_eeso() -> eeso.Result:
    return eeso.simulate(eeso.load_scenario(), controller="eeso")


@pytest.fixture(scope="module")
def batch() -> eeso.BatchResult:
    sc = eeso.load_scenario(overrides=SHORT)
    return eeso.simulate_batch(
        sc, vary={"initial.x": [-2.0, 0.0, 3.0]}, keep="series", backend="numpy"
    )


def test_repr_is_short_and_names_the_headline(short_run: eeso.Result) -> None:
    text = repr(short_run)
    assert len(text) < 500
    assert text.startswith("Result(controller='eeso', samples=2001, t=[0, 2] s")
    assert f"rms_error={short_run.metrics['rms_error']:.4g}" in text
    assert "diverged=False" in text


def test_full_paper_run_repr_under_500(paper_eeso: eeso.Result) -> None:
    assert paper_eeso.t.size == 20001
    assert len(repr(paper_eeso)) < 500


def test_html_repr_tabulates_metrics(short_run: eeso.Result) -> None:
    page = short_run._repr_html_()
    assert page.count("<tr>") == 7  # header and six metrics
    assert f"<td>rms_error</td><td>{short_run.metrics['rms_error']:.4g}</td><td>m</td>" in page


def test_plot_draws_the_result_data(short_run: eeso.Result) -> None:
    fig = short_run.plot()
    assert isinstance(fig, Figure)
    axes = {ax.get_title(loc="left"): ax for ax in fig.axes}
    assert list(axes) == list(PANELS)
    color = controller_color("eeso")
    px, rx, py, ry = axes["tracking"].get_lines()
    np.testing.assert_array_equal(px.get_xdata(), short_run.t)
    np.testing.assert_array_equal(px.get_ydata(), short_run.heading[:, 0])
    np.testing.assert_array_equal(ry.get_ydata(), short_run.reference[:, 1])
    assert to_hex(px.get_color()) != to_hex(py.get_color()) and to_hex(rx.get_color()) == "#000000"
    assert rx.get_linestyle() == "--" and py.get_linestyle() == "-."
    err = axes["errors"]
    assert err.get_yscale() == "log" and to_hex(err.get_lines()[0].get_color()) == color
    np.testing.assert_allclose(err.get_lines()[0].get_ydata(), short_run.heading_error)
    tau_r, tau_l = axes["torques"].get_lines()
    np.testing.assert_array_equal(tau_l.get_ydata(), short_run.tau[:, 1])
    assert tau_r.get_label() == "$\\tau_r$"
    est = axes["estimates"]
    z3x, target_x = est.get_lines()[:2]
    np.testing.assert_array_equal(z3x.get_ydata(), short_run.disturbance_estimate[:, 0])
    np.testing.assert_array_equal(target_x.get_ydata(), short_run.estimate_target[:, 0])
    # the observer's initial peak is clipped: the range follows the true signal
    lo, hi = est.get_ylim()
    target = short_run.estimate_target
    assert lo <= target.min() and hi >= target.max()
    assert hi < np.abs(short_run.disturbance_estimate).max()


def test_plot_selects_panels(short_run: eeso.Result) -> None:
    fig = short_run.plot(["torques", "errors"])
    assert [ax.get_title(loc="left") for ax in fig.axes] == ["torques", "errors"]
    assert fig.axes[1].get_xlabel() == "t [s]"
    assert [ax.get_title(loc="left") for ax in short_run.plot("errors").axes] == ["errors"]


@pytest.mark.parametrize("bad", ["trajectory", [], ["errors", "errors"]])
def test_plot_refuses_unknown_panels(short_run: eeso.Result, bad: object) -> None:
    with pytest.raises(ValueError, match="panels: each of tracking, errors, torques, estimates"):
        short_run.plot(bad)  # type: ignore[arg-type]


def test_ideal_has_no_estimate_lines() -> None:
    res = eeso.simulate(eeso.load_scenario(overrides=SHORT), controller="ideal", backend="numpy")
    ax = res.plot("estimates").axes[0]
    assert ax.get_lines() == [] and [t.get_text() for t in ax.texts] == ["no observer"]
    assert to_hex(res.plot("errors").axes[0].get_lines()[0].get_color()) == controller_color(
        "ideal"
    )


def test_batch_repr_plot(batch: eeso.BatchResult) -> None:
    text = repr(batch)
    assert len(text) < 500
    assert "robots=3, samples=2001, diverged=0" in text
    assert "<table" in batch._repr_html_()
    fig = batch.plot("errors")
    lines = fig.axes[0].get_lines()
    assert [ln.get_label() for ln in lines] == ["#0", "#1", "#2"]
    np.testing.assert_allclose(lines[2].get_ydata(), batch.result(2).heading_error)
    assert len({to_hex(ln.get_color()) for ln in lines}) == 3  # one shade per robot
    assert len(batch.plot("errors", robots=[1]).axes[0].get_lines()) == 1
    with pytest.raises(ValueError, match=r"robots: at least one index in 0\.\.2"):
        batch.plot(robots=[3])


def test_py_typed_is_shipped() -> None:
    assert (importlib.resources.files("eeso") / "py.typed").is_file()


# --- response_info, against python-control's step_info and closed forms ---------------


def _control_info(t: np.ndarray, e: np.ndarray, e_ss: float) -> dict[str, float]:
    """python-control's step_info of the error read as a step response ``e(0) - e``."""
    return control.step_info(e[0] - e, t, yfinal=e[0] - e_ss)


def test_signal_info_matches_control_step_info_on_a_second_order_error() -> None:
    # underdamped error decay: the step response of w^2 / (s^2 + 2 zeta w s + w^2), subtracted
    sys = control.tf([4.0], [1.0, 2 * 0.3 * 2.0, 4.0])
    t = np.linspace(0.0, 30.0, 30001)
    _, y = control.step_response(sys, t)
    e = 0.8 * (1.0 - y)  # starts at 0.8, decays to 0 with overshoot
    ours = signal_info(t, e, steady_state_from=25.0)
    ref = _control_info(t, e, ours.steady_state_value)
    assert ours.rise_time == pytest.approx(ref["RiseTime"], abs=1e-12)
    assert ours.settling_time == pytest.approx(ref["SettlingTime"], abs=1e-12)
    assert ours.overshoot == pytest.approx(ref["Overshoot"], rel=1e-9)
    # closed form: overshoot exp(-zeta pi / sqrt(1 - zeta^2)), peak at pi / (w sqrt(1 - zeta^2))
    zeta, w = 0.3, 2.0
    assert ours.overshoot == pytest.approx(
        100 * np.exp(-zeta * np.pi / np.sqrt(1 - zeta**2)), rel=1e-3
    )
    assert ours.peak_time == pytest.approx(np.pi / (w * np.sqrt(1 - zeta**2)), abs=2e-3)
    assert ours.initial_error == 0.8 and abs(ours.steady_state_value) < 1e-6


def test_signal_info_first_order_closed_form() -> None:
    t = np.linspace(0.0, 10.0, 100001)
    info = signal_info(t, -2.0 * np.exp(-3.0 * t), steady_state_from=8.0)
    assert info.rise_time == pytest.approx(np.log(9.0) / 3.0, abs=2e-4)
    assert info.settling_time == pytest.approx(np.log(50.0) / 3.0, abs=2e-4)
    assert info.overshoot == pytest.approx(0.0, abs=1e-9)


def test_response_info_of_a_run_matches_control_step_info(paper_eeso: eeso.Result) -> None:
    res = paper_eeso
    info = eeso.response_info(res)
    signals = {"x": res.error[:, 0], "y": res.error[:, 1], "phi": res.orientation_error}
    for axis, e in signals.items():
        ours = info[axis]
        steady = e[res.t >= 5.0]
        assert ours.steady_state_value == pytest.approx(steady.mean(), rel=1e-12)
        assert ours.steady_error == pytest.approx(np.sqrt(np.mean(steady**2)), rel=1e-12)
        ref = _control_info(res.t, e, ours.steady_state_value)
        assert ours.rise_time == pytest.approx(ref["RiseTime"], abs=1e-12)
        assert ours.settling_time == pytest.approx(ref["SettlingTime"], abs=1e-12)
        assert ours.overshoot == pytest.approx(ref["Overshoot"], rel=1e-9)
    # phi settles at the geometric offset -asin(l / radius), not at 0 (docs/reference/contracts.md)
    assert info["phi"].steady_state_value == pytest.approx(-np.arcsin(1.0 / 5.0), abs=5e-3)
    # the EESO's steady error is millimetres (README: 3.3 mm RMS of |p - r|)
    assert np.hypot(info["x"].steady_error, info["y"].steady_error) == pytest.approx(
        res.metrics["rms_error"], rel=1e-9
    )


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"steady_state_from": 99.0}, "steady_state_from"),
        ({"steady_state_from": 1.0, "settling_threshold": 1.5}, "settling_threshold"),
    ],
)
def test_response_info_refuses_bad_options(
    short_run: eeso.Result, kwargs: dict[str, float], field: str
) -> None:
    with pytest.raises(ValueError, match=field):
        eeso.response_info(short_run, **kwargs)


# --- eeso run --plot --------------------------------------------------------------------


def test_run_plot_writes_the_standard_figures(tmp_path: pytest.TempPathFactory) -> None:
    from click.testing import CliRunner
    from PIL import Image

    from eeso.cli import cli

    out = tmp_path / "run"  # type: ignore[operator]
    sets = ["--set", "simulation.duration=1.0", "--set", "simulation.steady_state_from=0.5"]
    args = ["run", *sets, "--backend", "numpy", "--out", str(out), "--plot"]
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 0, result.output
    names = sorted(p.name for p in (out / "figures").iterdir())
    assert names == sorted(["overview.png", *(f"{p}.png" for p in PANELS)])
    with Image.open(out / "figures" / "overview.png") as im:
        overview_height = im.size[1]
    with Image.open(out / "figures" / "errors.png") as im:
        assert im.format == "PNG" and im.size[1] < overview_height  # one panel against four


def test_run_plot_needs_out(tmp_path: pytest.TempPathFactory) -> None:
    from click.testing import CliRunner

    from eeso.cli import cli

    result = CliRunner().invoke(cli, ["run", "--plot", "--set", "simulation.duration=6.0"])
    assert result.exit_code == 2
    assert "--plot: needs --out" in result.output


@pytest.mark.slow
def test_response_info_defaults_to_the_run_s_own_window() -> None:
    # a 4 s run with its steady state from 2 s: a fixed 5 s default would lie outside it
    sc = eeso.load_scenario(
        overrides={"simulation.duration": 4.0, "simulation.steady_state_from": 2.0}
    )
    res = eeso.simulate(sc, backend="numpy")
    assert res.steady_state_from == 2.0
    info = eeso.response_info(res)
    assert info == eeso.response_info(res, steady_state_from=2.0)
    # its steady error is the mean error over that window, as a hand computation gives
    window = res.t >= 2.0
    mean = float(res.error[window, 0].mean())
    assert info["x"].steady_state_value == pytest.approx(mean, rel=1e-12)
    with pytest.raises(ValueError, match="steady_state_from"):
        eeso.response_info(res, steady_state_from=5.0)  # given: used as given
    # a Result that does not know its window (built by hand) takes the scenario default
    six = eeso.simulate(eeso.load_scenario(overrides={"simulation.duration": 6.0}), backend="numpy")
    bare = dataclasses.replace(six, steady_state_from=None)
    assert eeso.response_info(bare) == eeso.response_info(bare, steady_state_from=5.0)


def test_batch_result_reads_like_the_metrics_frame(batch: eeso.BatchResult) -> None:
    sc_window = batch.steady_state_from
    df = batch.metrics
    assert len(batch) == len(df) == 3
    pd.testing.assert_series_equal(batch["rms_error"], df["rms_error"])
    pd.testing.assert_frame_equal(batch[["rms_error", "diverged"]], df[["rms_error", "diverged"]])
    assert batch.result(1).steady_state_from == sc_window is not None
