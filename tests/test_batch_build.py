"""Building a batch fast (eeso.sim.batch_plan / fast_plan.vary_plan) gives the per-scenario Plan.

The reference route is the one simulate_batch used before: one validated scenario per robot
(``expand_vary``, i.e. ``with_overrides``) stacked by ``build_plan``.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pandas as pd
import pytest

import eeso
import eeso.sim
from eeso.observers import bandwidth_gains, check_hurwitz, continuous_matrices, gain_matrix
from eeso.sim import batch_plan, build_plan, expand_vary
from eeso.sim.fast_plan import _CERTIFIED, vary_plan


def _same(a: Any, b: Any, path: str = "plan") -> None:
    """Exact equality: types, array dtypes/shapes, every value and the sign of every zero."""
    if dataclasses.is_dataclass(a):
        assert type(a) is type(b), path
        for f in dataclasses.fields(a):
            if f.init:
                _same(getattr(a, f.name), getattr(b, f.name), f"{path}.{f.name}")
        return
    if isinstance(a, tuple):
        assert isinstance(b, tuple) and len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _same(x, y, f"{path}[{i}]")
        return
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        assert isinstance(a, np.ndarray) and isinstance(b, np.ndarray), path
        assert (a.dtype, a.shape) == (b.dtype, b.shape), path
        assert np.array_equal(a, b), path
        if a.dtype.kind == "f":
            assert np.array_equal(np.signbit(a), np.signbit(b)), path
        return
    assert type(a) is type(b) and a == b, (path, a, b)


def _fast_and_slow(sc: eeso.Scenario, vary: dict[str, Any], controller: str | None = None) -> Any:
    fast = vary_plan(sc, eeso.sim._columns(vary), controller)
    assert fast is not None, "the fast route should take these keys"
    slow = build_plan(expand_vary(sc, vary), controller)
    _same(fast, slow)
    return fast


RNG = np.random.default_rng(7)
N = 40

CASES: dict[str, dict[str, Any]] = {
    "monte-carlo": {
        "initial.x": RNG.uniform(-3, 3, N),
        "initial.y": RNG.uniform(-3, 3, N),
        "initial.phi": RNG.uniform(-3, 3, N),
        "robot.l": RNG.uniform(0.8, 1.2, N),
        "controller.kp": RNG.uniform(80, 120, N),
        "observer.bandwidth": RNG.uniform(20, 40, N),
        "disturbance.v.amplitude": RNG.uniform(0, 2, N),
    },
    "duplicates, ints and floats": {
        "robot.l": [1, 1.0, 2, 2, 1],
        "controller.kd": [20, 20, 20.0, 20, 20],
        "observer.bandwidth": [30, 30.0, 10, 30, 10.0],
        "initial.v": [0, 0, 0, 0, 0],
    },
    "all equal": {"observer.bandwidth": [25.0, 25.0], "robot.m": [3, 3.0]},
    "numpy ints and object arrays": {
        "robot.R": np.array([1, 2, 3]),
        "initial.w": np.array([0.5, np.float32(0.25), 1], dtype=object),
        "sensor.seed": np.array([3, 4, 3]),
    },
    "nominal model": {
        "robot.l": [0.9, 1.1, 1.3],
        "robot.j": [0.4, 0.5, 0.6],
        "controller.model.l": [1.0, 1.0, 1.2],
        "disturbance.w.0.omega": [1.0, 2.0, 3.0],
    },
    "reference": {"reference.radius": [3.0, 4.0], "reference.phase": [0.0, 0.5]},
}


@pytest.mark.parametrize("name", list(CASES))
def test_fast_plan_is_the_per_scenario_plan(paper: eeso.Scenario, name: str) -> None:
    plan = _fast_and_slow(paper, CASES[name])
    assert plan.n == len(next(iter(CASES[name].values())))


def test_values_reach_the_plan(paper: eeso.Scenario) -> None:
    w = np.array([10.0, 20.0, 10.0])
    plan = _fast_and_slow(paper, {"observer.bandwidth": w, "robot.l": [0.5, 1, 2]})
    np.testing.assert_array_equal(plan.robot.l, [0.5, 1.0, 2.0])
    np.testing.assert_array_equal(plan.model.l, [0.5, 1.0, 2.0])  # follows [robot]
    assert plan.robot.m == 10.0
    # beta = (3 w, 3 w^2, w^3) on the diagonal; Euler Ad = I + Ts A, A[4:6, 0:2] = -beta3
    np.testing.assert_array_equal(plan.gains.beta3[:, 0, 0], [1000.0, 8000.0, 1000.0])
    np.testing.assert_array_equal(plan.gains.ad[:, 4, 0], [-1.0, -8.0, -1.0])
    np.testing.assert_array_equal(plan.gains.bd[:, 0, 2], [0.03, 0.06, 0.03])


def test_bandwidth_reaches_a_nonlinear_observers_rows(paper: eeso.Scenario) -> None:
    # nleso keeps its gains in its own parameter rows: they follow the varied bandwidth
    plan = _fast_and_slow(paper, {"observer.bandwidth": [20.0, 60.0]}, "nleso")
    np.testing.assert_array_equal(plan.member_params[0], [60.0, 180.0])  # l1x = 3 w


def test_disturbance_terms_and_seeds() -> None:
    sc = eeso.load_scenario(
        overrides={
            "disturbance.v": [
                {"type": "sine", "amplitude": 1.0},
                {"type": "ou", "std": 0.5, "seed": 3},
                {"type": "slip", "start": 1.0, "stop": 2.0, "fraction": 0.2},
            ],
            "disturbance.w": [
                {"type": "slip", "start": 1.0, "stop": 3.0, "fraction": 0.1},
                {"type": "step", "amplitude": 1.0, "time": 2.0},
                {"type": "constant", "value": 0.3},
            ],
        }
    )
    vary = {
        "disturbance.v.1.seed": [1, 2, 3],
        "disturbance.v.1.std": [0.1, 0.2, 0.2],
        "disturbance.w.0.fraction": [0, 0.5, 1],
        "disturbance.w.1.time": [0.0, 1, 2.5],
        "disturbance.w.2.value": [-1, 0, 1],
        "disturbance.v.0.amplitude": [1, 1, 1],
        "disturbance.v.0.phase": [0.0, 0.1, 0.2],
        "sensor.seed": [4, 5, 6],
    }
    plan = _fast_and_slow(sc, vary)
    np.testing.assert_array_equal(plan.disturbance.slip.terms[1].fraction, [0.0, 0.5, 1.0])
    np.testing.assert_array_equal(plan.disturbance.ou_v.terms[0].seed, [1.0, 2.0, 3.0])


def test_zoh_and_sample_period_and_controller() -> None:
    sc = eeso.load_scenario(
        overrides={"observer.discretisation": "zoh", "controller.sample_period": 0.002}
    )
    _fast_and_slow(sc, {"observer.bandwidth": [10, 20, 10, 40.5], "robot.m": [1, 2, 3, 4]}, "eso")


def test_certified_bandwidths_pass_the_loaders_hurwitz_check() -> None:
    # the fast route skips the eigenvalue computation inside _CERTIFIED: all poles there
    # are computed within a tiny fraction of -w, far from the imaginary axis
    for w in np.geomspace(*_CERTIFIED, 801):
        a, _ = continuous_matrices(*[gain_matrix(b) for b in bandwidth_gains(float(w))])
        eig = check_hurwitz(a, "A_o")
        assert np.all(np.abs(eig.real + w) < 1e-3 * w)


@pytest.mark.parametrize(
    ("vary", "words"),
    [
        ({"robot.l": [1.0, 0.0, -1.0]}, ["robot.l", "greater than 0", "0.0"]),
        ({"initial.x": [0.0, float("nan")], "controller.kp": [1, -2]}, ["initial.x", "kp"]),
        ({"observer.bandwidth": [1.0, True]}, ["observer.bandwidth", "valid number"]),
        ({"observer.bandwidth": [30.0, 1e-300]}, ["observer", "not Hurwitz"]),
        ({"initial.y": [1, "a"]}, ["initial.y", "'a'"]),
        ({"sensor.seed": [1, 2.0]}, ["sensor.seed", "valid integer"]),
        ({"disturbance.v.amplitude": [1.0, float("inf")]}, ["disturbance.v[0].amplitude"]),
    ],
)
def test_bad_values_are_refused_naming_the_key(
    paper: eeso.Scenario, vary: dict[str, Any], words: list[str]
) -> None:
    with pytest.raises(eeso.ScenarioError) as fast:
        batch_plan(paper, vary)
    with pytest.raises(eeso.ScenarioError) as slow:
        expand_vary(paper, vary)
    assert str(fast.value) == str(slow.value)
    assert all(w in str(fast.value) for w in words)


def test_bad_value_deep_in_a_large_batch_names_the_first_bad_run(paper: eeso.Scenario) -> None:
    kp = np.full(5000, 100.0)
    kp[3000] = -1.0
    kp[4000] = 0.0
    with pytest.raises(eeso.ScenarioError, match=r"controller\.kp.*got -1\.0"):
        batch_plan(paper, {"controller.kp": kp, "initial.x": np.zeros(5000)})


@pytest.mark.parametrize(
    "vary",
    [
        {"simulation.duration": [10.0, 10.0]},
        {"sensor.noise_std": [[0.1, 0.0, 0.0], [0.2, 0.0, 0.0]]},
        {"reference.center": [[0.0, 0.0], [1.0, 1.0]]},
        {"disturbance.v.amplitude": [1.0, 2.0], "disturbance.v.0.amplitude": [3.0, 4.0]},
        {"controller.model.l": [None, 1.0]},
    ],
)
def test_other_keys_take_the_per_scenario_route(paper: eeso.Scenario, vary: dict[str, Any]) -> None:
    assert vary_plan(paper, eeso.sim._columns(vary)) is None
    _same(batch_plan(paper, vary), build_plan(expand_vary(paper, vary)))


def test_length_mismatch_is_refused(paper: eeso.Scenario) -> None:
    with pytest.raises(eeso.ScenarioError, match="same length"):
        batch_plan(paper, {"initial.x": [0.0, 1.0], "initial.y": [0.0]})


def test_simulate_batch_results_are_unchanged(
    paper: eeso.Scenario, monkeypatch: pytest.MonkeyPatch
) -> None:
    sc = eeso.with_overrides(
        paper, {"simulation.duration": 0.5, "simulation.steady_state_from": 0.2}
    )
    vary = {k: v[:6] for k, v in CASES["monte-carlo"].items()}
    fast = eeso.simulate_batch(sc, vary, backend="numpy")
    monkeypatch.setattr(eeso.sim, "vary_plan", lambda *a, **k: None)
    slow = eeso.simulate_batch(sc, vary, backend="numpy")
    pd.testing.assert_frame_equal(fast, slow, check_exact=True)
    assert list(fast["robot.l"]) == list(vary["robot.l"])
