"""The trade-off front: its numbers against separate runs, its figure's data, the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest

import eeso
from eeso.analysis.tradeoff import plot_tradeoff, tradeoff_front, tradeoff_markdown

NOISE = (1e-3, 1e-3, 1e-3)


@pytest.fixture(scope="module")
def short() -> eeso.Scenario:
    return eeso.load_scenario(overrides={"simulation.duration": 7.0})


@pytest.fixture(scope="module")
def front(short):  # type: ignore[no-untyped-def]
    return tradeoff_front(short, controllers=("eeso", "eso"), factors=(1.0, 2.0), noise_std=NOISE)


def _steady(res: eeso.Result, t_ss: float) -> np.ndarray:
    tau = np.asarray(res.tau)[:-1]
    return tau[np.asarray(res.t)[:-1] >= t_ss - 1e-12]


def test_points_match_separate_runs(short, front) -> None:  # type: ignore[no-untyped-def]
    p = next(
        q for q in front.points if (q.controller, q.knob, q.factor) == ("eeso", "observer", 2.0)
    )
    over = {"observer.bandwidth": 60.0}
    clean = eeso.simulate(eeso.with_overrides(short, over), controller="eeso")
    noisy = eeso.simulate(
        eeso.with_overrides(short, {**over, "sensor.noise_std": list(NOISE)}), controller="eeso"
    )
    assert p.steady_error == pytest.approx(clean.metrics["rms_error"], rel=1e-9)
    assert p.noisy_error == pytest.approx(noisy.metrics["rms_error"], rel=1e-9)
    tc, tn = _steady(clean, 5.0), _steady(noisy, 5.0)
    assert p.torque_rms == pytest.approx(np.sqrt((tn**2).sum(axis=1).mean()), rel=1e-9)
    assert p.noise_gain == pytest.approx(
        np.sqrt(((tn - tc) ** 2).sum(axis=1).mean()) / 1e-3, rel=1e-9
    )


def test_noise_gain_is_the_bandwidths_not_the_method(front) -> None:  # type: ignore[no-untyped-def]
    by = {(p.controller, p.knob, p.factor): p for p in front.points}
    for knob in ("observer", "controller"):
        # the reference enters the EESO and the ESO as a known signal: the path from the
        # measured pose to the torque is the same linear filter, so the same noise gain
        assert by[("eso", knob, 2.0)].noise_gain == pytest.approx(
            by[("eeso", knob, 2.0)].noise_gain, rel=0.02
        )
        # a faster loop passes more noise and tracks better
        assert by[("eeso", knob, 2.0)].noise_gain > by[("eeso", knob, 1.0)].noise_gain
        assert by[("eeso", knob, 2.0)].steady_error < by[("eeso", knob, 1.0)].steady_error
    # at the same gains (the same noise gain) the EESO's steady error is the lower
    assert by[("eeso", "observer", 1.0)].steady_error < by[("eso", "observer", 1.0)].steady_error


def test_figure_draws_the_points(front) -> None:  # type: ignore[no-untyped-def]
    fig = plot_tradeoff(front)
    ax_gain, ax_tau = fig.axes[:2]
    for ax, key in ((ax_gain, "noise_gain"), (ax_tau, "torque_rms")):
        lines = {ln.get_label(): ln for ln in ax.get_lines() if not ln.get_label().startswith("_")}
        for c in ("eeso", "eso"):
            for knob in ("observer", "controller"):
                pts = [p for p in front.points if p.controller == c and p.knob == knob]
                ln = lines[f"{c}, {knob} bandwidth"]
                assert np.allclose(ln.get_xdata(), [getattr(p, key) for p in pts])
                assert np.allclose(ln.get_ydata(), [p.steady_error for p in pts])
    assert tradeoff_markdown(front).count("\n") == 1 + len(front.points)


def test_bad_noise_is_refused(short) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ValueError, match="noise_std"):
        tradeoff_front(short, noise_std=(0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="factors"):
        tradeoff_front(short, factors=(0.0,))


@pytest.mark.slow
def test_cli_tradeoff_json(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from click.testing import CliRunner

    from eeso.cli import cli

    r = CliRunner().invoke(
        cli,
        [
            "analyze",
            "--set",
            "simulation.duration=6",
            "--tradeoff",
            "--json",
            "--out",
            str(tmp_path),
        ],
    )
    assert r.exit_code == 0, r.output
    d = json.loads(r.output)
    assert len(d["tradeoff"]["points"]) == 3 * 2 * 4
    assert (tmp_path / "tradeoff.png").stat().st_size > 1000
