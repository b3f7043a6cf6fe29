"""Extending eeso from outside the package: plant members defined and registered here.

Two plants, each integrated by classical RK4 written only in this file and registered
through the public API:

- ``lagged-test``: the paper's robot whose wheel torques follow the held command through a
  first-order lag ``a' = (c - a) / T`` (7 states: the rigid body's five and ``a_r, a_l``);
  checked against the built-in motor plant with every motor effect but the lag switched
  off (the same equations written by someone else);
- ``chain-test``: each wheel's torque the last of a chain of five first-order lags, each
  with its own time constant (15 states: ten beyond the rigid body's five, and ten
  parameters, more than any fixed slot of eight held). The chain does not see the robot's
  motion, so under a held command its last link is the closed-form response of five lags
  in series (Erlang for equal lags, hypoexponential for distinct ones), the reference here.
  It runs in :func:`eeso.simulate` on both engines (bit for bit), in
  :func:`eeso.simulate_batch`, under :func:`~eeso.sim.external.run_external` with
  :class:`eeso.Controller`, in :class:`~eeso.sim.stepper.PlantStepper` and in the Gymnasium
  environments (single, and vector over two blocks of robots).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import eeso
from eeso._rows import P_ROBOT, S_TAU, W_D, W_P, W_S, W_SLIP
from eeso.model import plant_rhs
from eeso.observers.family import Param
from eeso.plants import PLANTS, LoopPlant, PlantKind, register_plant
from eeso.plants.base import W_PLANT_S, plant_param, plant_state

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


STAGES = 5  # lags in series per wheel
RIGHT, LEFT = (0.002, 0.003, 0.004, 0.005, 0.006), (0.004,) * STAGES  # their time constants [s]
CHAIN = tuple(
    Param(f"plant.lag_{side}{q + 1}", t, "s", 0.0, 1.0, doc=f"lag {q + 1} of the {side} drive")
    for side, lags in (("r", RIGHT), ("l", LEFT))
    for q, t in enumerate(lags)
)  # fmt: skip


@eeso.jitable
def chain(W, i, c, first, h):  # type: ignore[no-untyped-def]
    """One RK4 step of the lags ``first .. first + STAGES`` driven by ``c``; the last's stage values.

    Link ``q`` follows link ``q - 1`` (the command for the first): ``a_q' = (a_(q-1) - a_q) / T_q``.
    The chain does not depend on the robot, so stepping it link by link is the whole
    system's RK4; the robot's stages then take the last link's stage values.
    """
    y1, y2, y3, y4 = c, c, c, c  # the previous link's values at the four RK4 stages
    for q in range(first, first + STAGES):
        a = plant_state(W, i, q) * 1.0  # a copy: in the NumPy engine W[q, i] is a view
        inv = 1.0 / plant_param(W, i, q)
        k1 = (y1 - a) * inv
        b = a + 0.5 * h * k1
        k2 = (y2 - b) * inv
        e = a + 0.5 * h * k2
        k3 = (y3 - e) * inv
        d = a + h * k3
        k4 = (y4 - d) * inv
        W[W_PLANT_S + q, i] = a + h / 6.0 * (k1 + 2.0 * (k2 + k3) + k4)
        y1, y2, y3, y4 = a, b, e, d
    return y1, y2, y3, y4


@eeso.jitable
def _rhs(W, i, x, tr, tl, k):  # type: ignore[no-untyped-def]
    """The robot's ``(x, y, phi, v, w)'`` at stage ``k`` (0 .. 2: ``t, t + h/2, t + h``)."""
    q = W_P + P_ROBOT
    return plant_rhs(
        x[0], x[1], x[2], x[3], x[4], tr * W[W_SLIP, i], tl * W[W_SLIP + 1, i], W[W_D + k, i],
        W[W_D + 3 + k, i], (W[q, i], W[q + 1, i], W[q + 2, i], W[q + 3, i]),
    )  # fmt: skip


@eeso.jitable
def _along(x, h, d):  # type: ignore[no-untyped-def]
    return (x[0] + h * d[0], x[1] + h * d[1], x[2] + h * d[2], x[3] + h * d[3], x[4] + h * d[4])


@eeso.jitable
def chain_step(W, i, h):  # type: ignore[no-untyped-def]
    """One RK4 step of the robot on its two chains of lags."""
    r = chain(W, i, W[W_S + S_TAU, i], 0, h)
    l = chain(W, i, W[W_S + S_TAU + 1, i], STAGES, h)  # noqa: E741
    x = (W[W_S, i], W[W_S + 1, i], W[W_S + 2, i], W[W_S + 3, i], W[W_S + 4, i])
    a = _rhs(W, i, x, r[0], l[0], 0)
    b = _rhs(W, i, _along(x, 0.5 * h, a), r[1], l[1], 1)
    c = _rhs(W, i, _along(x, 0.5 * h, b), r[2], l[2], 1)
    d = _rhs(W, i, _along(x, h, c), r[3], l[3], 2)
    for q in range(5):
        W[W_S + q, i] = x[q] + h / 6.0 * (a[q] + 2.0 * (b[q] + c[q]) + d[q])


@eeso.jitable
def chain_torque(W, i):  # type: ignore[no-untyped-def]
    """What the chains deliver now: their last links."""
    return plant_state(W, i, STAGES - 1), plant_state(W, i, 2 * STAGES - 1)


NAMES = tuple(f"{side}{q + 1}" for side in "rl" for q in range(STAGES))


@pytest.fixture(scope="module", autouse=True)
def registered():  # type: ignore[no-untyped-def]
    member = LoopPlant("lagged-test", lag_step, lag_torque, ("a_r", "a_l"), (LAG,))
    register_plant(PlantKind("lagged-test", "eeso.sim:simulate", "test", backends=True,
                             member=member))  # fmt: skip
    chained = LoopPlant("chain-test", chain_step, chain_torque, NAMES, CHAIN)
    register_plant(PlantKind("chain-test", "eeso.sim:simulate", "test", backends=True,
                             member=chained))  # fmt: skip
    yield member
    PLANTS.pop("lagged-test")
    PLANTS.pop("chain-test")


def _scenario(plant: str = "lagged-test", **over: object) -> eeso.Scenario:
    return eeso.load_scenario(
        overrides={
            "plant.type": plant,
            "simulation.duration": 3.0,
            "simulation.steady_state_from": 1.0,
            **over,
        }  # fmt: skip
    )


def _series(t: np.ndarray, lags: tuple[float, ...]) -> np.ndarray:
    """Unit-step response of first-order lags in series (independent of the code under test)."""
    rates = [1.0 / T for T in lags]
    if len(set(lags)) == 1:  # Erlang
        x = t * rates[0]
        return 1.0 - np.exp(-x) * sum(x**k / math.factorial(k) for k in range(len(lags)))
    out = np.ones_like(t)  # hypoexponential (distinct rates)
    for j, lj in enumerate(rates):
        w = np.prod([lk / (lk - lj) for k, lk in enumerate(rates) if k != j])
        out -= w * np.exp(-lj * t)
    return out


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


def test_its_chains_are_lags_in_series() -> None:
    from eeso.sim.stepper import PlantStepper

    fine = {"simulation.substeps": 10}  # h = Ts / 10: RK4's own error far below the tolerance
    stepper = PlantStepper(_scenario("chain-test", **fine), backend="numpy")
    assert stepper.names == ("x", "y", "phi", "v", "w", *NAMES)
    c_r, c_l = 0.3, -0.2
    states = np.array([stepper.step(c_r, c_l) for _ in range(300)])
    t = stepper.plan.ts * np.arange(1, 301)
    tol = 3e-8  # RK4 at h / T = 0.05 on the fastest lag: 6e-9 of the command
    for q in range(STAGES):  # link q: the first q + 1 lags in series, each its own parameter
        right, left = c_r * _series(t, RIGHT[: q + 1]), c_l * _series(t, LEFT[: q + 1])
        np.testing.assert_allclose(states[:, 5 + q], right, rtol=0, atol=tol)
        np.testing.assert_allclose(states[:, 5 + STAGES + q], left, rtol=0, atol=tol)
    assert abs(states[-1, 5 + STAGES - 1] - c_r) < 0.01  # (near the end of its rise)


def test_every_driver_runs_it() -> None:
    sc = _scenario("chain-test", **{"sensor.noise_std": [1e-3, 1e-3, 1e-3]})
    a, b = eeso.simulate(sc, backend="numpy"), eeso.simulate(sc, backend="numba")
    np.testing.assert_array_equal(a.state, b.state)
    assert a.metrics == b.metrics
    rigid = eeso.simulate(_scenario("ideal", **{"sensor.noise_std": [1e-3, 1e-3, 1e-3]}))
    assert np.abs(a.state - rigid.state).max() > 1e-3  # the chains show: the plant really ran
    batch = eeso.simulate_batch(sc, vary={"initial.x": [3.0, 2.0]}, keep="metrics")
    assert batch["rms_error"].iloc[0] == a.metrics["rms_error"]
    from eeso.sim.external import run_external

    ext = run_external(sc, eeso.Controller.from_scenario(sc))
    assert ext.metrics["rms_error"] == pytest.approx(a.metrics["rms_error"], rel=1e-9)
    from eeso.sim.stepper import PlantStepper

    for backend in ("numpy", "numba"):
        stepper = PlantStepper(sc, backend=backend)
        for k in range(50):
            stepper.step(*a.tau[k])
        np.testing.assert_array_equal(stepper.state[:5], a.state[50])
    # another method lays its members out otherwise: the plant's rows move with them
    pid = {"controller.type": "pid"}
    c, d = (eeso.simulate(_scenario("chain-test", **pid), backend=be) for be in ("numpy", "numba"))
    np.testing.assert_array_equal(c.state, d.state)
    stepper = PlantStepper(_scenario("chain-test", **pid))
    for k in range(50):
        stepper.step(*c.tau[k])
    np.testing.assert_array_equal(stepper.state[:5], c.state[50])


def test_the_gymnasium_env_runs_it() -> None:
    pytest.importorskip("gymnasium")
    from eeso.gym import TrackingEnv, TrackingVectorEnv
    from eeso.sim.external import run_external

    keys = {"plant.type": "chain-test", "simulation.duration": 0.5,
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
