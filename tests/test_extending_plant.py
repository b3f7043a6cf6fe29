"""Extending eeso from outside the package: a plant member defined and registered here.

The plant is the paper's robot whose wheel torques follow the held command through a
first-order lag ``a' = (c - a) / T`` (7 states: the rigid body's five and ``a_r, a_l``),
integrated by classical RK4 written only in this file. Registered through the public API,
it runs in :func:`eeso.simulate` on both engines (bit for bit), in
:func:`eeso.simulate_batch`, under :func:`~eeso.sim.external.run_external` with
:class:`eeso.Controller`, in :class:`~eeso.sim.stepper.PlantStepper` and in the Gymnasium
environments (single, and vector over two blocks of robots); it is checked
against the built-in motor plant with every motor effect but the lag switched off (the same
equations written by someone else).
"""

from __future__ import annotations

import numpy as np
import pytest

import eeso
from eeso._rows import P_ROBOT, S_TAU, W_D, W_P, W_PLANT_S, W_S, W_SLIP
from eeso.model import plant_rhs
from eeso.observers.family import Param
from eeso.plants import PLANTS, LoopPlant, PlantKind, register_plant
from eeso.plants.base import plant_param

LAG = Param("plant.lag_test", 0.01, "s", 0.0, 1.0, doc="drive lag T")


@eeso.jitable
def lag_rhs(W, i, s, dv, dw):  # type: ignore[no-untyped-def]
    """``(x, y, phi, v, w, a_r, a_l)'`` with the drives' lag."""
    q = W_P + P_ROBOT
    d = plant_rhs(
        s[0], s[1], s[2], s[3], s[4], s[5] * W[W_SLIP, i], s[6] * W[W_SLIP + 1, i], dv, dw,
        (W[q, i], W[q + 1, i], W[q + 2, i], W[q + 3, i]),
    )  # fmt: skip
    lag = plant_param(W, i, 0)
    return (d[0], d[1], d[2], d[3], d[4], (W[W_S + S_TAU, i] - s[5]) / lag,
            (W[W_S + S_TAU + 1, i] - s[6]) / lag)  # fmt: skip


@eeso.jitable
def lag_step(W, i, h):  # type: ignore[no-untyped-def]
    """One RK4 step of the lagged plant."""
    e = W_PLANT_S
    rows = (W_S, W_S + 1, W_S + 2, W_S + 3, W_S + 4, e, e + 1)
    x = (W[rows[0], i], W[rows[1], i], W[rows[2], i], W[rows[3], i], W[rows[4], i],
         W[rows[5], i], W[rows[6], i])  # fmt: skip
    a = lag_rhs(W, i, x, W[W_D, i], W[W_D + 3, i])
    xb = (x[0] + 0.5 * h * a[0], x[1] + 0.5 * h * a[1], x[2] + 0.5 * h * a[2],
          x[3] + 0.5 * h * a[3], x[4] + 0.5 * h * a[4], x[5] + 0.5 * h * a[5],
          x[6] + 0.5 * h * a[6])  # fmt: skip
    b = lag_rhs(W, i, xb, W[W_D + 1, i], W[W_D + 4, i])
    xc = (x[0] + 0.5 * h * b[0], x[1] + 0.5 * h * b[1], x[2] + 0.5 * h * b[2],
          x[3] + 0.5 * h * b[3], x[4] + 0.5 * h * b[4], x[5] + 0.5 * h * b[5],
          x[6] + 0.5 * h * b[6])  # fmt: skip
    c = lag_rhs(W, i, xc, W[W_D + 1, i], W[W_D + 4, i])
    xd = (x[0] + h * c[0], x[1] + h * c[1], x[2] + h * c[2], x[3] + h * c[3],
          x[4] + h * c[4], x[5] + h * c[5], x[6] + h * c[6])  # fmt: skip
    d = lag_rhs(W, i, xd, W[W_D + 2, i], W[W_D + 5, i])
    for q in range(7):
        W[rows[q], i] = x[q] + h / 6.0 * (a[q] + 2.0 * (b[q] + c[q]) + d[q])


@eeso.jitable
def lag_torque(W, i):  # type: ignore[no-untyped-def]
    """What the drives deliver now."""
    return W[W_PLANT_S, i], W[W_PLANT_S + 1, i]


@pytest.fixture(scope="module", autouse=True)
def registered():  # type: ignore[no-untyped-def]
    member = LoopPlant("lagged-test", lag_step, lag_torque, ("a_r", "a_l"), (LAG,))
    register_plant(PlantKind("lagged-test", "eeso.sim:simulate", "test", backends=True,
                             member=member))  # fmt: skip
    yield member
    PLANTS.pop("lagged-test")


def _scenario(**over: object) -> eeso.Scenario:
    return eeso.load_scenario(
        overrides={
            "plant.type": "lagged-test",
            "simulation.duration": 3.0,
            "simulation.steady_state_from": 1.0,
            **over,
        }  # fmt: skip
    )


@pytest.mark.slow
def test_it_is_the_motor_plant_with_only_its_lag() -> None:
    motor = eeso.load_scenario(
        overrides={
            "plant.type": "motor",
            "plant.lag": 0.01,
            "plant.viscous": 0.0,
            "plant.coulomb": 0.0,
            "plant.voltage": 1e6,
            "simulation.duration": 3.0,
            "simulation.steady_state_from": 1.0,
        }  # fmt: skip
    )
    a, b = eeso.simulate(_scenario(), backend="numpy"), eeso.simulate(motor, backend="numpy")
    # (c - a) / T here, (c - a) * (1 / T) there: rounding apart, the same plant
    np.testing.assert_allclose(a.state, b.state, rtol=0, atol=1e-9)
    assert a.metrics["rms_error"] == pytest.approx(b.metrics["rms_error"], rel=1e-9)
    rigid = eeso.simulate(eeso.load_scenario(
        overrides={"simulation.duration": 3.0, "simulation.steady_state_from": 1.0}
    ), backend="numpy")  # fmt: skip
    assert np.abs(a.state - rigid.state).max() > 1e-3  # the lag shows: the plant really ran


def test_every_driver_runs_it() -> None:
    sc = _scenario(**{"sensor.noise_std": [1e-3, 1e-3, 1e-3]})
    a, b = eeso.simulate(sc, backend="numpy"), eeso.simulate(sc, backend="numba")
    np.testing.assert_array_equal(a.state, b.state)
    assert a.metrics == b.metrics
    batch = eeso.simulate_batch(sc, vary={"initial.x": [3.0, 2.0]}, keep="metrics")
    assert batch["rms_error"].iloc[0] == a.metrics["rms_error"]
    from eeso.sim.external import run_external

    ext = run_external(sc, eeso.Controller.from_scenario(sc))
    assert ext.metrics["rms_error"] == pytest.approx(a.metrics["rms_error"], rel=1e-9)
    from eeso.sim.stepper import PlantStepper

    stepper = PlantStepper(sc)
    assert stepper.names == ("x", "y", "phi", "v", "w", "a_r", "a_l")
    for k in range(50):
        stepper.step(*a.tau[k])
    np.testing.assert_array_equal(stepper.state[:5], a.state[50])


def test_the_gymnasium_env_runs_it() -> None:
    pytest.importorskip("gymnasium")
    from eeso.gym import TrackingEnv, TrackingVectorEnv
    from eeso.sim.external import run_external

    keys = {"plant.type": "lagged-test", "simulation.duration": 0.5,
            "simulation.steady_state_from": 0.2}  # fmt: skip
    env = TrackingEnv(keys)
    _, info = env.reset(seed=1)
    sc = env.episode_scenario
    ctrl = eeso.Controller.from_scenario(sc)
    ctrl.reset(info["t"], info["measured_pose"], info["reference"])
    while True:
        tau = ctrl.step(info["t"], info["measured_pose"], info["reference"])
        _, _, terminated, truncated, info = env.step(np.array(tau))
        if terminated or truncated:
            break
    expected = run_external(sc, eeso.Controller.from_scenario(sc)).metrics
    assert info["metrics"] == expected
    vec = TrackingVectorEnv(40, keys)  # two blocks of robots, stepped in parallel
    vec.reset(seed=1)
    obs, *_ = vec.step(np.zeros((40, 2)))
    assert np.isfinite(obs).all()


def test_process_workers_run_it(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """A sweep and `eeso bench` on worker processes, which never imported this module: the
    plant travels with the tasks and gives what this process computes."""
    pytest.importorskip("distributed")
    from eeso.bench import load_suite, run_bench
    from eeso.sweep import build_sweep, load_results, run_sweep

    suite = tmp_path / "suite.toml"
    suite.write_text(
        '[suite]\nname = "lag"\nversion = "0.1"\n\n[[case]]\nid = "lag"\nfamily = "plain"\n'
        'description = "the lagged plant, 3 s"\noverrides = { "plant.type" = "lagged-test", '
        '"simulation.duration" = 3.0, "simulation.steady_state_from" = 1.0 }\n'
    )
    report = run_bench(load_suite(suite), tmp_path / "out", methods=["eeso"], workers=1,
                       backend="numpy", traces=False)  # fmt: skip
    row = report.results.set_index("method").loc["eeso"]
    assert row["rms_error"] == eeso.simulate(_scenario(), backend="numpy").metrics["rms_error"]

    sc = _scenario()
    sweep = build_sweep(sc, grid={"initial.x": [3.0, 2.0]}, controllers=("eeso",))
    run_sweep(sweep, tmp_path / "sweep", workers=1, backend="numpy", processes=True)
    got = load_results(tmp_path / "sweep").sort_values("run_id")["rms_error"].tolist()
    here = eeso.simulate_batch(sc, vary={"initial.x": [3.0, 2.0]}, backend="numpy")
    assert got == here["rms_error"].tolist()
