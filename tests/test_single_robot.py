"""One robot of the compiled engine against the same robot in a batch and the NumPy engine.

A run of one robot is a block of one lane of the compiled shell; the same robot twice in
a batch fills two lanes. Both, and the NumPy engine, run the same kernels in the same
order, so every metric and every recorded value agrees bit for bit, with zero-order hold
between samples, a sensor delay with noise and bias, actuator limits and a divergence.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import eeso
from eeso.sim.backends import BACKENDS
from eeso.sim.plan import build_plan

pytest.importorskip("numba")

CASES = {
    "paper": {},
    "zoh": {"controller.sample_period": 0.004, "simulation.substeps": 2},
    "delay_noise": {
        "sensor.delay_samples": 3,
        "sensor.noise_std": [0.01, 0.01, 0.005],
        "sensor.bias": [0.001, 0.0, 0.0],
        "sensor.seed": 4,
    },  # fmt: skip
    "limits": {
        "actuator.torque_limit": 2.0,
        "actuator.torque_rate_limit": 50.0,
        "actuator.wheel_speed_limit": 30.0,
    },  # fmt: skip
    "diverges": {"initial.x": 4.8, "simulation.divergence_threshold": 0.5},
}


def _scenario(overrides: dict) -> eeso.Scenario:
    base = {"simulation.duration": 1.0, "simulation.steady_state_from": 0.25}
    return eeso.load_scenario(overrides={**base, **overrides})


def _twice(plan):  # type: ignore[no-untyped-def]
    return dataclasses.replace(plan, n=2, initial=np.repeat(plan.initial, 2, axis=0))


def _same(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


@pytest.mark.slow
@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("controller", ["eeso", "ideal"])
def test_one_robot_matches_the_batch_lane_and_numpy(case: str, controller: str) -> None:
    plan = build_plan([_scenario(CASES[case])], controller)
    one_trace, one = BACKENDS["numba"](plan, 1, True)
    _, one_metrics_only = BACKENDS["numba"](plan, 1, False)
    batch_trace, batch = BACKENDS["numba"](_twice(plan), 1, True)
    np_trace, np_metrics = BACKENDS["numpy"](plan, 1, True)
    _same(one, one_metrics_only)
    _same(one, {k: v[:1] for k, v in batch.items()})
    _same(one, np_metrics)
    for f in dataclasses.fields(one_trace):
        got = getattr(one_trace, f.name)
        lane = getattr(batch_trace, f.name)
        lane = lane[:1] if f.name == "diverged_step" else lane if lane.ndim == 1 else lane[:, :1]
        np.testing.assert_array_equal(got, lane, err_msg=f.name)
        np.testing.assert_array_equal(got, getattr(np_trace, f.name), err_msg=f.name)
    if case == "diverges":
        assert one["diverged"][0] == 1.0
