"""One sampled loop: every shell (NumPy engine, compiled engine, Controller, MuJoCo,
run_external) runs :mod:`eeso.sim.loop`, so their outputs agree.

These are consistency checks between shells of the same code; the independent references
(solve_ivp, sympy, python-control, the hand-written anchors in benchmarks/anchors) live in
test_sim.py, test_model.py, test_analysis*.py and test_anchors.py.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import eeso
from eeso.sim import batch_plan
from eeso.sim.external import run_external
from eeso.sim.numba_engine import run as run_compiled
from eeso.sim.numpy_engine import run_numpy_full

# a 10 x 8 map across the stability edge (the default `eeso map` axes)
L_AXIS = np.linspace(0.15, 0.6, 10)
WO_AXIS = np.linspace(10.0, 80.0, 8)


@pytest.fixture(scope="module")
def edge_map() -> dict[str, tuple[dict, dict]]:
    sc = eeso.load_scenario(
        overrides={"simulation.duration": 8.0, "simulation.steady_state_from": 4.0}
    )
    vary = {
        "robot.l": np.repeat(L_AXIS, WO_AXIS.size),
        "observer.bandwidth": np.tile(WO_AXIS, L_AXIS.size),
    }
    out = {}
    for ctrl in ("eeso", "eso"):
        plan = batch_plan(sc, vary, ctrl)
        out[ctrl] = (run_numpy_full(plan, 1, False)[1], run_compiled(plan, 1, False)[1])
    return out


@pytest.mark.slow
@pytest.mark.parametrize("ctrl", ["eeso", "eso"])
def test_map_across_the_edge_same_classes_and_rms(edge_map, ctrl: str) -> None:  # type: ignore[no-untyped-def]
    a, b = edge_map[ctrl]
    conv = a["converged"] > 0
    # the map really crosses the edge: some cells diverge or fail to converge, some converge
    assert 0 < conv.sum() < conv.size
    np.testing.assert_array_equal(a["converged"], b["converged"])
    np.testing.assert_array_equal(a["diverged"], b["diverged"])
    np.testing.assert_allclose(a["rms_error"][conv], b["rms_error"][conv], rtol=1e-9, atol=0)


def test_engines_bit_identical_on_paper_scenario() -> None:
    # same operation order, trigonometry and inputs: the same bits, diverged runs included
    sc = eeso.load_scenario(
        overrides={"simulation.duration": 6.0, "simulation.divergence_threshold": 20.0}
    )
    plan = batch_plan(sc, {"robot.l": [0.15, 1.0], "initial.x": [-2.0, 3.0]}, "eeso")
    (ta, ma), (tb, mb) = run_numpy_full(plan), run_compiled(plan)
    assert ma["diverged"].tolist() == [1.0, 0.0]  # l = 0.15 loses the reference
    for field in ("state", "observer", "tau", "u", "measurement"):
        np.testing.assert_array_equal(getattr(ta, field), getattr(tb, field))
    for name in ma:
        np.testing.assert_array_equal(ma[name], mb[name])


def test_stored_trace_metrics_equal_streamed() -> None:
    # metric_arrays folds a stored trace through the same accumulator the engines stream
    sc = eeso.load_scenario(overrides={"simulation.duration": 6.0, "sensor.noise_std": [1e-3] * 3})
    plan = batch_plan(sc, {"initial.y": [0.0, 1.0]}, "eso")
    trace, streamed = run_compiled(plan)
    stored = eeso.metrics.metric_arrays(trace, plan.steady_state_from)
    for name in streamed:
        np.testing.assert_allclose(stored[name], streamed[name], rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("ctrl", ["eeso", "eso", "eso-ff"])
def test_controller_in_the_loop_equals_the_engine(ctrl: str) -> None:
    # eeso.Controller stepped by run_external (the plant and inputs of the engines)
    sc = eeso.load_scenario(
        overrides={
            "simulation.duration": 6.0,
            "controller.sample_period": 0.005,
            "actuator.torque_limit": 15.0,
            "sensor.delay_samples": 2,
        }
    )
    ext = run_external(sc, eeso.Controller.from_scenario(sc, ctrl), name=ctrl)
    ref = eeso.simulate(sc, controller=ctrl)
    assert math.isclose(ext.metrics["rms_error"], ref.metrics["rms_error"], rel_tol=1e-12)
    np.testing.assert_array_equal(ext.tau, ref.tau)


def test_controller_refuses_off_period_and_non_finite() -> None:
    ctrl = eeso.Controller.from_scenario(eeso.load_scenario())
    ctrl.reset(10.0, (3.0, 1.0, 0.0))
    with pytest.raises(ValueError, match="reset time"):
        ctrl.step(5.0, (3.0, 1.0, 0.0))
    ctrl.step(10.0, (3.0, 1.0, 0.0))
    with pytest.raises(ValueError, match="sample period"):
        ctrl.step(1e6, (3.0, 1.0, 0.0))
    z = ctrl.z
    with pytest.raises(ValueError, match="magnitude at most"):  # refused before any torque
        ctrl.step(10.001, (1e308, 1e308, 0.0))
    np.testing.assert_array_equal(ctrl.z, z)  # state unchanged
    with pytest.raises(ValueError, match="reference"):
        ctrl.step(10.001, (3.0, 1.0, 0.0), (math.nan,) * 6)


def test_controller_rediscretise_matches_a_controller_built_for_that_period() -> None:
    # B (Ts = 1 ms) stepped 2 ms later with rediscretise=True observes as A (Ts = 2 ms) does
    a = eeso.Controller.from_scenario(
        eeso.load_scenario(overrides={"controller.sample_period": 0.002})
    )
    b = eeso.Controller.from_scenario(eeso.load_scenario())
    pose, ref = (3.0, 1.0, 0.0), (5.0, 0.0, 0.0, 5.0, -5.0, 0.0)
    for c in (a, b):
        c.reset(0.0, pose, ref)
        c.step(0.0, pose, ref)
    pose2 = (3.01, 1.0, 0.02)
    tau_a = a.step(0.002, pose2, ref)
    tau_b = b.step(0.002, pose2, ref, rediscretise=True)
    np.testing.assert_allclose(tau_b, tau_a, rtol=1e-12)
    np.testing.assert_allclose(b.last.z, a.last.z, rtol=1e-12)


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_ideal_first_torque_from_the_spec_formulas(backend: str) -> None:
    # independent: the plant and the law (docs/reference/contracts.md) by hand at t = 0 (v = w = 0, d = 0, so D = 0), Pi solved by LAPACK
    sc = eeso.load_scenario(overrides={"simulation.duration": 6.0})
    res = eeso.simulate(sc, controller="ideal", backend=backend)
    rb = sc.robot
    x, y, l = sc.initial.x, sc.initial.y, rb.l
    e = np.array([x + l - 5.0, y - 0.0])  # p - r, phi = 0
    de = np.array([0.0, 0.0]) - np.array([0.0, 5.0])  # p' - r'
    u = np.array([-5.0, 0.0]) - sc.controller.kp * e - sc.controller.kd * de
    pi = np.array([[1 / rb.m, 1 / rb.m], [l * rb.R / rb.j, -l * rb.R / rb.j]]) / rb.r
    np.testing.assert_allclose(res.tau[0], np.linalg.solve(pi, u), rtol=1e-12)
    assert np.isfinite(res.tau).all() and res.metrics["max_torque"] > 0


def test_layers_point_down() -> None:
    # the loop and its engines import neither the plants with their own physics (MuJoCo)
    # nor anything above; the plant members the loop integrates (eeso.plants.base, rigid,
    # motor) sit below it
    import ast
    from pathlib import Path

    import eeso.sim

    above = (
        "eeso.plants.mujoco",
        "eeso.plants.mjcf",
        "eeso.api",
        "eeso.cli",
        "eeso.embedded",
        "eeso.export",
        "eeso.explore",
    )
    for path in Path(eeso.sim.__file__).parent.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module:
                assert not node.module.startswith(above), f"{path.name} imports {node.module}"
            if isinstance(node, ast.Import):
                for alias in node.names:
                    assert not alias.name.startswith(above), f"{path.name} imports {alias.name}"


@pytest.mark.slow
def test_eeso_map_numpy_and_numba_write_the_same_cells(tmp_path) -> None:  # type: ignore[no-untyped-def]
    import pandas as pd
    from click.testing import CliRunner

    from eeso.cli import cli

    args = ["map", "--x", "robot.l=0.15:0.6:4", "--y", "observer.bandwidth=10:80:3",
            "--set", "simulation.duration=6", "--set", "simulation.steady_state_from=3"]  # fmt: skip
    maps = {}
    for backend in ("numpy", "numba"):
        out = tmp_path / backend
        r = CliRunner().invoke(cli, [*args, "--backend", backend, "--out", str(out)])
        assert r.exit_code == 0, r.output
        maps[backend] = pd.read_csv(out / "map.csv")
    a, b = maps["numpy"], maps["numba"]
    assert 0 < a["converged"].sum() < len(a)  # the grid crosses the edge
    assert a["converged"].tolist() == b["converged"].tolist()
    assert a["diverged"].tolist() == b["diverged"].tolist()
    pd.testing.assert_series_equal(a["rms_error"], b["rms_error"], rtol=1e-9)
