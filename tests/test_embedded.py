"""The embeddable Controller: same law as the simulator, state exposed, inputs refused by name."""

from __future__ import annotations

import math

import numpy as np
import pytest

import eeso
from eeso.embedded import Controller
from eeso.model import apply_pi, heading_point
from eeso.sim import kernels as K
from eeso.sim.inputs import InputStream
from eeso.sim.plan import build_plan

SHORT = {"simulation.duration": 1.5, "simulation.steady_state_from": 1.0}


def _by_hand(sc: eeso.Scenario, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Step Controller against the built-in plant: RK4 with the held torque, same d."""
    plan = build_plan([sc], name)
    ctrl = Controller.from_scenario(sc, name)
    rob = plan.robot
    s = tuple(float(a) for a in plan.initial[0])
    states, taus, zs = [], [], []
    ctrl.reset(0.0, s[:3])
    for chunk in InputStream(plan).chunks():
        for c in range(chunk.size):
            k = chunk.k0 + c
            states.append(s)
            tr, tl = ctrl.step(k * plan.ts, s[:3])
            taus.append((tr, tl))
            assert ctrl.last is not None
            zs.append(ctrl.last.z)
            if k == plan.n_steps:
                break
            dv, dw = chunk.dv[c, :, 0], chunk.dw[c, :, 0]
            s = K.rk4_step(
                s, (tr, tl), (dv[0], dv[1], dv[2]), (dw[0], dw[1], dw[2]), plan.h,
                (rob.m, rob.j, rob.r, rob.R),
            )  # fmt: skip
    return np.array(states), np.array(taus), np.array(zs)


@pytest.mark.parametrize("name", ["eeso", "eso", "eso-ff"])
def test_stepping_by_hand_reproduces_simulate(name: str) -> None:
    sc = eeso.load_scenario(overrides=SHORT)
    res = eeso.simulate(sc, controller=name, backend="numpy")
    states, taus, zs = _by_hand(sc, name)
    assert states.shape == res.state.shape == (1501, 5)
    np.testing.assert_allclose(taus, res.tau, rtol=0, atol=1e-12)
    np.testing.assert_allclose(states, res.state, rtol=0, atol=1e-12)
    np.testing.assert_allclose(zs, res.observer, rtol=0, atol=1e-12)


def test_actuator_limits_reproduce_simulate() -> None:
    over = {**SHORT, "actuator.torque_limit": 2.0, "actuator.torque_rate_limit": 500.0}
    sc = eeso.load_scenario(overrides=over)
    res = eeso.simulate(sc, backend="numpy")
    states, taus, _ = _by_hand(sc, "eeso")
    assert np.abs(taus).max() == pytest.approx(2.0)  # the limit binds
    assert np.abs(np.diff(taus, axis=0)).max() <= 500.0 * 1e-3 + 1e-12
    np.testing.assert_allclose(taus, res.tau, rtol=0, atol=1e-12)
    np.testing.assert_allclose(states, res.state, rtol=0, atol=1e-12)


def test_first_step_by_hand() -> None:
    """Independent arithmetic of the control law (eq. 32) at t = 0 (EESO, z1 from the measurement)."""
    sc = eeso.load_scenario()
    ctrl = eeso.Controller.from_scenario(sc)
    ctrl.reset(0.0, (3.0, 1.0, 0.0))
    assert ctrl.z.tolist() == [-1.0, 1.0, 0.0, 0.0, 0.0, 0.0]  # p - r = (4, 1) - (5, 0)
    tau = ctrl.step(0.0, (3.0, 1.0, 0.0))
    # z2 = z3 = 0 and the EESO law has no feed-forward: U = -kp (p - r) = (103, -103)
    u = np.array([103.0, -103.0])
    assert ctrl.u is not None
    np.testing.assert_allclose(ctrl.u, u, atol=1e-12)
    # tau = Pi^-1 U: u_f = U_x, u_n = U_y at phi = 0; m r u_f / 2 +- j r u_n / (2 l R)
    common, diff = 0.5 * 10 * 0.05 * 103.0, 0.5 * 0.5 * 0.05 * -103.0 / 0.25
    np.testing.assert_allclose(tau, (common + diff, common - diff), atol=1e-12)
    np.testing.assert_allclose(apply_pi(0.0, *tau, 10.0, 0.5, 0.05, 0.25, 1.0), u, atol=1e-12)


def test_state_and_estimate_exposed() -> None:
    sc = eeso.load_scenario()
    ctrl = eeso.Controller.from_scenario(sc, "eso")
    pose = (3.0, 1.0, 0.0)
    ctrl.reset(0.0, pose)
    px, py = heading_point(*pose, 1.0)
    np.testing.assert_allclose(ctrl.z[:2], (px, py))  # ESO: z1 = p
    for k in range(3):
        ctrl.step(k * 1e-3, pose)
    assert ctrl.disturbance_estimate.shape == (2,)
    np.testing.assert_array_equal(ctrl.disturbance_estimate, ctrl.z[4:6])
    assert ctrl.last is not None and ctrl.last.t == pytest.approx(2e-3)
    with pytest.raises(ValueError):
        ctrl.last.tau[0] = 1.0  # read-only record


def test_reference_per_step_equals_scenario_reference() -> None:
    sc = eeso.load_scenario()
    a, b = Controller.from_scenario(sc), Controller.from_scenario(sc)
    pose = (3.0, 1.0, 0.0)
    a.reset(0.0, pose)
    b.reset(0.0, pose, reference=(5.0, 0.0, 0.0, 5.0, -5.0, 0.0))
    for k in range(5):
        t = k * 1e-3
        ref = (5 * math.cos(t), 5 * math.sin(t), -5 * math.sin(t), 5 * math.cos(t),
               -5 * math.cos(t), -5 * math.sin(t))  # fmt: skip
        np.testing.assert_allclose(a.step(t, pose), b.step(t, pose, ref), rtol=0, atol=1e-12)


def test_no_global_state_two_controllers_agree() -> None:
    sc = eeso.load_scenario()
    a, b = Controller.from_scenario(sc), Controller.from_scenario(sc)
    a.reset(0.0, (3.0, 1.0, 0.0))
    a.step(0.0, (3.0, 1.0, 0.0))
    b.reset(0.0, (3.0, 1.0, 0.0))  # a's history does not leak into b
    fresh = Controller.from_scenario(sc)
    fresh.reset(0.0, (3.0, 1.0, 0.0))
    assert b.step(0.0, (3.0, 1.0, 0.0)) == fresh.step(0.0, (3.0, 1.0, 0.0))


def test_wheel_speed_limit_only_with_wheel_speeds() -> None:
    sc = eeso.load_scenario(overrides={"actuator.wheel_speed_limit": 10.0})
    pose = (3.0, 1.0, 0.0)
    free = Controller.from_scenario(sc)
    free.reset(0.0, pose)
    tr, tl = free.step(0.0, pose)
    assert tr > 0 and tl > 0
    fast = Controller.from_scenario(sc)
    fast.reset(0.0, pose)
    # both wheels at the limit, turning forward: no torque that speeds them up
    assert fast.step(0.0, pose, wheel_speeds=(10.0, 10.0)) == (0.0, 0.0)


@pytest.mark.parametrize(
    ("call", "key"),
    [
        (lambda c: c.step(0.0, (1.0, 2.0)), "measurement"),
        (lambda c: c.step(0.0, (1.0, float("nan"), 0.0)), "measurement"),
        (lambda c: c.step(0.0, (1.0, 2.0, 0.0), (1.0, 2.0)), "reference"),
        (lambda c: c.step(float("inf"), (1.0, 2.0, 0.0)), "t"),
        (lambda c: c.step(0.0, (1.0, 2.0, 0.0), wheel_speeds=(1.0,)), "wheel_speeds"),
    ],
)
def test_bad_inputs_refused_by_name(call, key: str) -> None:  # type: ignore[no-untyped-def]
    ctrl = Controller.from_scenario(eeso.load_scenario())
    ctrl.reset(0.0, (1.0, 2.0, 0.0))
    with pytest.raises(ValueError, match=key):
        call(ctrl)


def test_time_must_increase() -> None:
    ctrl = Controller.from_scenario(eeso.load_scenario())
    ctrl.reset(0.0, (3.0, 1.0, 0.0))
    ctrl.step(0.0, (3.0, 1.0, 0.0))
    with pytest.raises(ValueError, match="t must increase"):
        ctrl.step(0.0, (3.0, 1.0, 0.0))


def test_ideal_refused() -> None:
    with pytest.raises(ValueError, match=r"controller\.type.*'ideal'"):
        Controller.from_scenario(eeso.load_scenario(), "ideal")
