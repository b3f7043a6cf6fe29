"""The compiled engine (issue 7) against the NumPy engine, single runs and metric streaming."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numba
import numpy as np
import pytest

import eeso
from eeso.metrics import METRIC_NAMES, metric_arrays
from eeso.sim.numba_engine import fast_cos, fast_sin, run_numba, run_numba_metrics
from eeso.sim.numpy_engine import run_numpy
from eeso.sim.plan import build_plan

RTOL = 1e-9
SHORT = {"simulation.duration": 1.5, "simulation.steady_state_from": 0.5}
SERIES = ("state", "measurement", "u", "u_observer", "tau", "observer", "disturbance",
          "estimate_target", "heading", "reference")  # fmt: skip


def assert_traces_close(a: Any, b: Any) -> None:
    """Series equal to ``RTOL`` of each series' magnitude on the samples before divergence."""
    np.testing.assert_array_equal(a.diverged_step, b.diverged_step)
    np.testing.assert_array_equal(a.t, b.t)
    valid = b.valid
    for name in SERIES:
        x, y = getattr(a, name)[valid], getattr(b, name)[valid]
        scale = max(1.0, float(np.nanmax(np.abs(y)))) if np.isfinite(y).any() else 1.0
        np.testing.assert_allclose(x, y, rtol=RTOL, atol=RTOL * scale, err_msg=name)


def assert_metrics_close(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> None:
    for name in METRIC_NAMES:
        np.testing.assert_allclose(a[name], b[name], rtol=RTOL, atol=1e-12, err_msg=name)


def _ulps(x: np.ndarray, ref: np.ndarray) -> np.ndarray:
    return np.abs(x - ref) / np.spacing(np.maximum(np.abs(ref), 1e-300))


@numba.njit
def _trig(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    s, c = np.empty_like(x), np.empty_like(x)
    for i in range(x.size):
        s[i], c[i] = fast_sin(x[i]), fast_cos(x[i])
    return s, c


def test_fast_trig_within_two_ulps_of_numpy() -> None:
    rng = np.random.default_rng(7)
    x = np.concatenate([rng.uniform(-1e4, 1e4, 200_000), rng.uniform(-4.0, 4.0, 200_000),
                        np.arange(-64, 65) * (np.pi / 4)])  # fmt: skip
    s, c = _trig(x)
    ref_s, ref_c = np.sin(x), np.cos(x)
    away_s, away_c = np.abs(ref_s) > 1e-6, np.abs(ref_c) > 1e-6  # relative ulps near zeros blow up
    assert _ulps(s, ref_s)[away_s].max() <= 2.0
    assert _ulps(c, ref_c)[away_c].max() <= 2.0
    assert np.abs(s - ref_s).max() < 1e-15 * 1e4 and np.abs(c - ref_c).max() < 1e-15 * 1e4
    s, c = _trig(np.array([np.nan, np.inf, -np.inf]))
    assert np.isnan(s).all() and np.isnan(c).all()


@pytest.mark.slow
@pytest.mark.parametrize("controller", eeso.CONTROLLERS)
def test_paper_scenario_matches_numpy(
    paper: eeso.Scenario, paper_numpy: Mapping[str, eeso.Result], controller: str
) -> None:
    if controller not in paper_numpy:  # the methods beyond the paper's: the first 5 s
        paper = eeso.load_scenario(
            overrides={"simulation.duration": 5.0, "simulation.steady_state_from": 2.5}
        )
    fast = eeso.simulate(paper, controller=controller, backend="numba")
    if controller in paper_numpy:
        ref = paper_numpy[controller]
    else:
        ref = eeso.simulate(paper, controller=controller, backend="numpy")
    for name in ("state", "observer", "tau", "u", "estimate_target", "heading_error"):
        y = getattr(ref, name)
        x = getattr(fast, name)
        scale = max(1.0, float(np.nanmax(np.abs(y))))
        np.testing.assert_allclose(x, y, rtol=RTOL, atol=RTOL * scale, err_msg=name)
    for name, value in ref.metrics.items():
        if value is None or isinstance(value, bool):
            assert fast.metrics[name] == value, name
        else:
            assert fast.metrics[name] == pytest.approx(value, rel=RTOL, abs=1e-12), name


@pytest.fixture(scope="module")
def random_batch() -> tuple[eeso.Scenario, dict[str, np.ndarray]]:
    rng = np.random.default_rng(3)
    n = 6
    vary = {
        "initial.x": rng.uniform(-3, 3, n),
        "initial.y": rng.uniform(-3, 3, n),
        "initial.phi": rng.uniform(-np.pi, np.pi, n),
        "controller.kp": rng.uniform(50, 150, n),
        "controller.kd": rng.uniform(10, 30, n),
        "observer.bandwidth": rng.uniform(20, 60, n),
        "robot.l": rng.uniform(0.3, 1.5, n),
    }
    return eeso.load_scenario(overrides=SHORT), vary


@pytest.mark.parametrize("controller", ["eeso", "eso-ff", "ideal"])
def test_random_batch_matches_numpy(random_batch: Any, controller: str) -> None:
    sc, vary = random_batch
    plan = build_plan(eeso.sim.expand_vary(sc, vary), controller)
    fast, ref = run_numba(plan), run_numpy(plan)
    assert_traces_close(fast, ref)
    assert_metrics_close(metric_arrays(fast, plan.steady_state_from),
                         metric_arrays(ref, plan.steady_state_from))  # fmt: skip
    assert_metrics_close(run_numba_metrics(plan), metric_arrays(ref, plan.steady_state_from))


def test_batch_equals_single_runs(random_batch: Any) -> None:
    sc, vary = random_batch
    batch = eeso.simulate_batch(sc, vary, backend="numba", keep="series")
    for i in range(len(vary["initial.x"])):
        one = eeso.simulate(
            eeso.with_overrides(sc, {k: float(v[i]) for k, v in vary.items()}), backend="numba"
        )
        res = batch.result(i)
        np.testing.assert_array_equal(res.state, one.state)
        np.testing.assert_array_equal(res.observer, one.observer)
        for name, value in one.metrics.items():  # streamed vs from the series: rounding only
            if value is None or isinstance(value, bool):
                assert res.metrics[name] == value, name
            else:
                assert res.metrics[name] == pytest.approx(value, rel=1e-12, abs=1e-15), name


def test_metrics_only_equals_metrics_of_the_series(random_batch: Any) -> None:
    sc, vary = random_batch
    streamed = eeso.simulate_batch(sc, vary, backend="numba", keep="metrics")
    series = eeso.simulate_batch(sc, vary, backend="numba", keep="series")
    plan = build_plan(eeso.sim.expand_vary(sc, vary))
    full = metric_arrays(series.trace, plan.steady_state_from)
    for name in METRIC_NAMES:
        np.testing.assert_allclose(streamed[name].to_numpy(float), full[name], rtol=RTOL,
                                   atol=1e-12, err_msg=name)  # fmt: skip


def test_decimated_series_keeps_every_kth_sample(random_batch: Any) -> None:
    sc, vary = random_batch
    full = eeso.simulate_batch(sc, vary, backend="numba", keep="series")
    dec = eeso.simulate_batch(sc, vary, backend="numba", keep="series", every=7)
    assert dec.trace.t.size == (full.trace.t.size - 1) // 7 + 1
    np.testing.assert_array_equal(dec.trace.state, full.trace.state[::7])
    np.testing.assert_array_equal(dec.trace.t, full.trace.t[::7])
    np.testing.assert_array_equal(dec.metrics["rms_error"], full.metrics["rms_error"])
    with pytest.raises(ValueError, match="every"):
        eeso.simulate_batch(sc, vary, keep="series", every=0)


FEATURES = {
    "noise_and_delay": {"sensor.noise_std": [0.01, 0.01, 0.005], "sensor.bias": [0.0, 0.02, 0.0],
                        "sensor.delay_samples": 3, "sensor.seed": 5},
    "actuator_limits": {"initial.x": -2.0, "actuator.torque_limit": 10.0,
                        "actuator.torque_rate_limit": 2000.0, "actuator.wheel_speed_limit": 30.0},
    "commanded_input": {"initial.x": -2.0, "actuator.torque_limit": 10.0,
                        "actuator.observer_input": "commanded"},
    "sample_period": {"controller.sample_period": 0.005},
    "substeps": {"simulation.substeps": 3},
    "model_mismatch": {"controller.model.m": 12.0, "controller.model.j": 0.4,
                       "controller.model.l": 0.9},
    "ou": {"disturbance.v": [{"type": "ou", "std": 2.0, "tau": 0.2, "seed": 1}],
           "disturbance.w": [{"type": "ou", "std": 1.0, "tau": 0.1, "seed": 2}]},
    "slip": {"disturbance.v": [{"type": "sine", "amplitude": 1.5},
                               {"type": "slip", "wheel": "left", "start": 0.3, "stop": 0.9,
                                "fraction": 0.8}]},
    "waypoints": {"reference.type": "waypoints",
                  "reference.points": [[0, 5, 0], [0.7, 5, 2], [1.6, 3, 4]]},
    "zoh_zero_init": {"observer.discretisation": "zoh", "observer.z1_init": "zero"},
    "diverges": {"sensor.delay_samples": 200, "simulation.divergence_threshold": 3.0},
}  # fmt: skip


@pytest.mark.parametrize("feature", sorted(FEATURES))
def test_feature_matches_numpy(feature: str) -> None:
    sc = eeso.load_scenario(overrides={**SHORT, **FEATURES[feature]})
    plan = build_plan([sc])
    fast, ref = run_numba(plan), run_numpy(plan)
    assert_traces_close(fast, ref)
    expected = metric_arrays(ref, plan.steady_state_from)
    assert_metrics_close(metric_arrays(fast, plan.steady_state_from), expected)
    assert_metrics_close(run_numba_metrics(plan), expected)
    if feature == "diverges":
        assert ref.diverged_step[0] > 0


def test_auto_picks_numba_and_bad_backend_is_refused(paper: eeso.Scenario) -> None:
    from eeso.sim.backends import resolve

    assert resolve("auto") == "numba"
    with pytest.raises(ValueError, match="backend must be one of"):
        eeso.simulate(paper, backend="fortran")
