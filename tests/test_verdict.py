"""The convergence verdict: the steady window's trend, not a label read at the horizon."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from click.testing import CliRunner

import eeso
from eeso.cli import cli
from eeso.metrics import verdict
from eeso.reproduce.conditions import reference_starts
from eeso.sim import streaming as ST


def _on_reference(l: float, duration: float) -> eeso.Scenario:
    base = eeso.load_scenario()
    over = {"robot.l": l, **reference_starts(base, l)["moving"], "simulation.duration": duration}
    return eeso.load_scenario(overrides=over)


def _halves(res: eeso.Result, steady_from: float) -> tuple[float, float, float, float]:
    """Max and RMS error of each half of the steady window, by plain NumPy on the series."""
    df = res.to_pandas()
    t, e = df["t"].to_numpy(), df["heading_error"].to_numpy()
    mid = steady_from + 0.5 * (t[-1] - steady_from)
    first = (t >= steady_from - 1e-12) & (t < mid - 1e-12)
    second = t >= mid - 1e-12
    rms = [math.sqrt(float(np.mean(e[m] ** 2))) for m in (first, second)]
    return float(e[first].max()), float(e[second].max()), rms[0], rms[1]


@pytest.mark.slow
def test_growing_run_at_l_029_is_not_converged_at_20_s() -> None:
    # the old label said converged (steady max 29.8 mm < 0.5 m); the error grows and the
    # 60 s run diverges at 53.2 s
    sc = _on_reference(0.29, 20.0)
    res = eeso.simulate(sc, backend="numpy")
    m = res.metrics
    assert m["diverged"] is False and m["max_error"] < sc.simulation.convergence_tolerance
    assert m["growing"] is True and m["converged"] is False
    assert verdict(m) == "not settled"
    max1, max2, rms1, rms2 = _halves(res, sc.simulation.steady_state_from)
    assert m["late_max_error"] == pytest.approx(max2, rel=1e-12)
    assert max2 > 1.2 * max1 and rms2 > 1.2 * rms1
    assert m["growth_rate"] == pytest.approx(math.log(rms2 / rms1) / 7.5, rel=1e-3)
    assert eeso.simulate(sc, backend="numba").metrics == m  # both engines, bit for bit
    longer = eeso.simulate(_on_reference(0.29, 60.0), backend="numba").metrics
    assert verdict(longer) == "diverged"


def test_l_0295_over_60_s_is_converged() -> None:
    sc = _on_reference(0.295, 60.0)
    m = eeso.simulate(sc, backend="numba").metrics
    assert verdict(m) == "converged" and m["growing"] is False
    assert m["growth_rate"] < 0.0  # still decaying, within the tolerance


@pytest.mark.slow
def test_l_0295_over_60_s_the_engines_agree() -> None:
    sc = _on_reference(0.295, 60.0)
    assert eeso.simulate(sc, backend="numba").metrics == eeso.simulate(sc, backend="numpy").metrics


def test_eeso_run_exits_3_and_prints_the_linearised_decay_rate() -> None:
    sc = _on_reference(0.29, 20.0)
    sets = [
        f"--set={k}={v}" for k, v in reference_starts(eeso.load_scenario(), 0.29)["moving"].items()
    ]
    r = CliRunner().invoke(cli, ["run", "--set", "robot.l=0.29", *sets, "--json"])
    assert r.exit_code == 3 and "not settled: the error is growing" in r.stderr
    doc = json.loads(r.stdout)
    assert doc["growing"] is True and doc["linearised_decay_rate"] < 0.0  # unstable there
    ok = CliRunner().invoke(cli, ["run", "--set", "simulation.duration=8"])
    assert ok.exit_code == 0 and "converged" in ok.stdout and "decay rate" in ok.stdout
    assert sc.simulation.duration == 20.0


def _trend(e: np.ndarray, ts: float, steady_from: float) -> dict[str, float]:
    """The verdict's metrics of a synthetic error series folded by the engines' code."""
    n = e.size
    t = np.arange(n) * ts
    z = np.zeros((n, 1))
    A = ST.new_accumulators(1, steady_from, float(t[-1]))
    e2 = np.ascontiguousarray((e * e)[:, None])
    ST.fold(A, slice(None), e2, z, z, z, z, z, t, np.array([-1]), steady_from)
    out = ST.finalize(A, np.array([-1]), ts, 0.5)
    return {k: float(out[k][0]) for k in ("growing", "growth_rate", "late_max_error", "converged")}


@pytest.mark.parametrize("rate", [0.005, 0.1])
def test_exponential_growth_is_found_with_its_rate(rate: float) -> None:
    ts = 0.01
    t = np.arange(2001) * ts
    m = _trend(1e-3 * np.exp(rate * t) * (1.2 + np.sin(3.0 * t)), ts, 0.0)
    assert m["growing"] == (rate * 10.0 > math.log(1.2))  # above the 20 % margin only
    grown = _trend(1e-3 * np.exp(rate * t), ts, 0.0)
    assert grown["growth_rate"] == pytest.approx(rate, rel=1e-3)  # ln of the halves' RMS


@pytest.mark.slow
def test_periodic_noisy_and_decaying_errors_are_not_growing() -> None:
    ts = 0.001
    t = np.arange(20001) * ts
    rng = np.random.default_rng(0)
    cases = {
        "periodic": 3e-3 * (1.0 + 0.5 * np.sin(2 * np.pi * t / 6.28)),
        "noise": np.abs(1e-3 * rng.standard_normal(t.size)),
        "decaying": 0.4 * np.exp(-0.1 * t) + 1e-3,
        "round-off": 1e-19 * np.exp(t),  # grows, but below ERROR_FLOOR
    }
    for name, e in cases.items():
        m = _trend(e, ts, 5.0)
        assert m["growing"] == 0.0, name
        assert m["converged"] == 1.0, name


def test_a_standing_reference_has_no_linearised_decay_rate() -> None:
    # a circle with omega = 0 stands still: the turning-frame loop is undefined (it divided
    # by the reference's speed and crashed eeso run, found by tests/test_fuzz.py)
    from eeso.analysis.margins import linearised_decay_rate

    sc = eeso.load_scenario(overrides={"reference.omega": 0.0})
    assert linearised_decay_rate(sc, "eeso") is None
    r = CliRunner().invoke(cli, ["run", "--set", "reference.omega=0.0", "--set",
                                 "simulation.duration=6", "--json"])  # fmt: skip
    assert r.exit_code in (0, 3) and r.exception is None or isinstance(r.exception, SystemExit)
    assert json.loads(r.stdout)["linearised_decay_rate"] is None
