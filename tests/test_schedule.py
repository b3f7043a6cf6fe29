"""The shells' shared schedule: the input table and its shared sines, the lone-trace result."""

from __future__ import annotations

import numpy as np

import eeso
from eeso.disturbances import Constant, Sine, Sum
from eeso.sim.inputs import InputStream, _evaluate_pair
from eeso.sim.plan import build_plan


def test_shared_sines_give_what_each_sum_evaluates() -> None:
    t = (np.arange(3000) * 1e-3)[:, None, None] + np.array([0.0, 5e-4, 1e-3])[None, :, None]
    v = Sum((Sine(1.5, 1.0, 0.0), Constant(0.3), Sine(0.2, 3.0, -0.0)))
    w = Sum((Sine(-1.5, 1.0, 0.0), Sine(0.7, 3.0, 0.0), Sine(np.array([0.1, 0.2]), 2.0)))
    dv, dw = _evaluate_pair(v, w, t)
    np.testing.assert_array_equal(dv, v.evaluate(t))
    np.testing.assert_array_equal(dw, w.evaluate(t))
    assert np.array_equal(np.signbit(dv), np.signbit(v.evaluate(t)))


def test_the_input_table_holds_the_scenario_inputs() -> None:
    sc = eeso.load_scenario(
        overrides={"simulation.duration": 0.5, "simulation.steady_state_from": 0.1}
    )
    plan = build_plan([sc], None)
    chunk = next(InputStream(plan).chunks())
    t = (np.arange(chunk.size) * plan.ts)[:, None]
    ref = np.stack(np.broadcast_arrays(*plan.reference.evaluate(t)), axis=1)
    np.testing.assert_array_equal(chunk.ref, ref)
    np.testing.assert_array_equal(chunk.phir, np.arctan2(ref[:, 3], ref[:, 2]))
    stages = t[:, :, None] + np.array([0.0, plan.h / 2, plan.h])[None, :, None]
    np.testing.assert_array_equal(chunk.dv, plan.disturbance.v.evaluate(stages))
    np.testing.assert_array_equal(chunk.dw, plan.disturbance.w.evaluate(stages))
    np.testing.assert_array_equal(chunk.slip, np.ones_like(chunk.slip))


def test_a_single_run_holds_read_only_series() -> None:
    sc = eeso.load_scenario(
        overrides={"simulation.duration": 0.2, "simulation.steady_state_from": 0.1}
    )
    res = eeso.simulate(sc, backend="numpy")
    for name in ("t", "state", "tau", "observer", "error", "heading_error"):
        assert not getattr(res, name).flags.writeable, name
