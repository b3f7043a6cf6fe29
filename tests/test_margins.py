"""Margins of the linearised loop, confirmed by simulating just inside and just outside each."""

from __future__ import annotations

import math

import numpy as np
import pytest

import eeso
from eeso.analysis.margins import margins

#: on the reference, 20 s: the residual oscillation's growth from t = 8-12 s to 16-20 s
BASE = {
    "initial.x": 5.0,
    "initial.y": -1.0,
    "initial.phi": math.pi / 2,
    "initial.v": 5.0,
    "simulation.duration": 20.0,
}


def growth(overrides: dict) -> float:
    """Peak-to-peak error in [16, 20) s over that in [8, 12) s (diverged: inf)."""
    res = eeso.simulate(eeso.load_scenario(overrides={**BASE, **overrides}), controller="eeso")
    if res.metrics["diverged"]:
        return math.inf
    t, e = np.asarray(res.t), np.asarray(res.heading_error)
    early, late = (t >= 8) & (t < 12), (t >= 16) & (t < 20)
    return float(np.ptp(e[late]) / np.ptp(e[early]))


@pytest.fixture(scope="module")
def found() -> object:
    return margins(eeso.load_scenario(overrides=BASE), "eeso")


def test_margins_bracket_the_nominal_loop(found) -> None:  # type: ignore[no-untyped-def]
    assert found.delay_margin_samples >= 1
    low, high = found.gain_margin
    assert 0.0 < low < 1.0 < high
    d = found.to_dict()
    assert set(d) >= {"delay_margin_samples", "gain_margin"}


@pytest.mark.slow
def test_delay_margin_confirmed_by_simulation(found) -> None:  # type: ignore[no-untyped-def]
    d = found.delay_margin_samples
    assert growth({"sensor.delay_samples": d}) < 1.1  # stable: the oscillation does not grow
    assert growth({"sensor.delay_samples": d + 1}) > 1.5  # unstable: it grows


@pytest.mark.slow
@pytest.mark.parametrize(("edge", "inside", "outside"), [(0, 1.03, 0.97), (1, 0.97, 1.03)])
def test_gain_margin_confirmed_by_simulation(found, edge, inside, outside) -> None:  # type: ignore[no-untyped-def]
    """A wheel radius the controller does not know scales the applied torque by model.r / r."""
    g = found.gain_margin[edge]
    r = float(eeso.load_scenario().robot.r)
    model = {"controller.model.r": r}
    assert growth({**model, "robot.r": r / (g * inside)}) < 1.1
    assert growth({**model, "robot.r": r / (g * outside)}) > 1.5


def test_non_linear_methods_have_no_margins() -> None:
    m = margins(eeso.load_scenario(), "smc")
    assert m.delay_margin_samples is None and "not a linear method" in m.reason
