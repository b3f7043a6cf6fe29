"""The sampled-loop bound (``l1_bound``): its matrices, its gains, its assumptions, its output."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from click.testing import CliRunner
from scipy.signal import cont2discrete

import eeso
from eeso.analysis import analyze
from eeso.analysis.sampled import SignalBounds, channel_gains, sampled_bound, sampled_loop
from eeso.cli import cli

PAPER = (90.0, 2700.0, 27000.0, 103.0, 20.0)


def _independent_loop(b1: float, b2: float, b3: float, kp: float, kd: float, ts: float, m: str):
    """The sampled loop built with scipy's cont2discrete, in the original coordinates
    ``(p, p', z)`` of one axis: ZOH double integrator, observer discretised by ``m``."""
    plant = cont2discrete((np.array([[0, 1], [0, 0.0]]), np.array([[0], [1.0]]), np.eye(2), 0), ts)
    ap, bp = plant[0], plant[1]
    a_o = np.array([[-b1, 1, 0], [-b2, 0, 1], [-b3, 0, 0.0]])
    b_o = np.array([[0, b1], [1, b2], [0, b3]])
    method = "zoh" if m == "zoh" else "euler"
    obs = cont2discrete((a_o, b_o, np.eye(3), np.zeros((3, 2))), ts, method=method)
    ao, bo = obs[0], obs[1]
    k = np.array([[-kp, 0.0, 0.0, -kd, -1.0]])  # U = -kp p - kd z2 - z3 (reference zero)
    phi = np.zeros((5, 5))
    phi[:2, :2] = ap
    phi[2:, 2:] = ao
    phi[2:, 0] += bo[:, 1]
    phi += np.vstack([bp, bo[:, :1]]) @ k
    return phi


@pytest.mark.parametrize("method", ["euler", "zoh"])
@pytest.mark.parametrize("ts", [1e-3, 5e-3])
def test_sampled_loop_eigenvalues_match_scipy_cont2discrete(method: str, ts: float) -> None:
    loop = sampled_loop("eso", *PAPER, ts, method)
    ref = _independent_loop(*PAPER, ts, method)
    # one axis of the (decoupled, isotropic) loop: the characteristic polynomial is the
    # square of the one-axis one (coefficients, not the repeated observer eigenvalues,
    # are well conditioned)
    one = np.poly(ref)
    assert np.allclose(np.poly(loop.phi), np.convolve(one, one), rtol=0.0, atol=1e-10)


def test_eeso_disturbance_slope_gain_is_the_closed_form() -> None:
    # Under forward Euler a ramp in D - r'' leaves the continuous-time steady error
    # (kd b1 + b2) / (kp b3) per unit slope (positive gains); the kernel is one-signed,
    # so its L1 norm is that DC value.
    loop = sampled_loop("eeso", *PAPER, 1e-3, "euler")
    g = channel_gains(loop, "disturbance")
    assert g.slope == pytest.approx((20.0 * 90.0 + 2700.0) / (103.0 * 27000.0), rel=1e-9)
    assert g.dc < 1e-12  # the observer's integral action rejects a constant disturbance


def test_eso_r_ddot_dc_gain_is_one_over_kp() -> None:
    # e'' + kd e' + kp e = -r'' at DC: |e| = |r''| / kp; a ZOH observer is exact for a
    # held acceleration, so the sampled loop keeps it (forward Euler adds its own bias)
    loop = sampled_loop("eso", *PAPER, 1e-3, "zoh")
    assert channel_gains(loop, "r_ddot").dc == pytest.approx(1.0 / 103.0, rel=1e-5)
    euler = channel_gains(sampled_loop("eso", *PAPER, 1e-3, "euler"), "r_ddot").dc
    assert 1.0 / 103.0 < euler < 1.02 / 103.0


def _line(method: str, controller: str, bandwidth: float, ts: float) -> eeso.Scenario:
    return eeso.load_scenario(
        overrides={
            "reference": {"type": "line", "start": [0.0, 0.0], "heading": 0.0, "speed": 2.0},
            "disturbance.v": [],
            "disturbance.w": [],
            "initial.x": -1.0,
            "initial.y": 0.0,
            "initial.phi": 0.0,
            "initial.v": 2.0,
            "observer.bandwidth": bandwidth,
            "observer.discretisation": method,
            "controller.sample_period": ts,
            "controller.type": controller,
            "simulation.duration": 6.0,
            "simulation.steady_state_from": 4.0,
        }
    )


def test_zoh_eso_velocity_bias_matches_the_nonlinear_simulator() -> None:
    # A ZOH observer assumes y held over the sample while p moves: on a straight line at
    # 2 m/s without disturbance the ESO-ff keeps a constant error, which the r_dot
    # channel's DC gain predicts. The simulator (RK4 plant, nonlinear model) is the
    # independent reference.
    sc = _line("zoh", "eso-ff", 100.0, 5e-3)
    res = eeso.simulate(sc)
    observed = res.metrics["max_error"]
    loop = sampled_loop("eso-ff", *sc.observer.gains(), sc.controller.kp, sc.controller.kd,
                        5e-3, "zoh")  # fmt: skip
    predicted = channel_gains(loop, "r_dot").dc * 2.0
    assert observed > 1e-2  # a real effect: centimetres
    assert predicted == pytest.approx(observed, rel=1e-3)
    # forward Euler has no such bias: the same run tracks the line exactly
    euler = eeso.simulate(_line("euler", "eso-ff", 100.0, 5e-3))
    assert euler.metrics["max_error"] < 1e-9
    assert "r_dot" not in sampled_loop("eso-ff", *PAPER, 5e-3, "euler").channels


def test_sampled_bound_holds_where_the_continuous_one_fails() -> None:
    sc = eeso.load_scenario(
        overrides={
            "observer.bandwidth": 100.0,
            "controller.sample_period": 5e-3,
            "simulation.duration": 10.0,
        }
    )
    an = analyze(sc, controller="eso-ff")
    observed = an.simulated["max_error"]
    assert an.l1_bound_continuous < observed  # the finding: 0.69 of the observed
    assert observed <= an.l1_bound <= 1.6 * observed
    assert an.bound_holds and an.violations == ()


def test_bound_parts_add_up_and_scale_with_the_signals() -> None:
    loop = sampled_loop("eeso", *PAPER, 1e-3)
    one = sampled_bound(loop, SignalBounds(h=1.0, h_dot=1.0, hold=1.0))
    two = sampled_bound(loop, SignalBounds(h=2.0, h_dot=2.0, hold=2.0))
    assert one.bound == pytest.approx(sum(one.parts.values()))
    assert two.bound == pytest.approx(2.0 * one.bound, rel=1e-12)


def test_violations_named_for_model_mismatch_and_binding_limit() -> None:
    base = {"simulation.duration": 7.0}
    mismatch = analyze(eeso.load_scenario(overrides={**base, "controller.model.m": 12.0}))
    assert any("[controller.model]" in v and "m = 12" in v for v in mismatch.violations)
    assert not mismatch.bound_holds
    limited = analyze(eeso.load_scenario(overrides={**base, "actuator.torque_limit": 1.0}))
    assert any("torque_limit binds" in v for v in limited.violations)
    loose = analyze(eeso.load_scenario(overrides={**base, "actuator.torque_limit": 1e4}))
    assert loose.violations == ()


def test_analyze_output_has_no_placeholder_and_both_bounds() -> None:
    runner = CliRunner()
    args = ["analyze", "--set", "simulation.duration=7"]
    text = runner.invoke(cli, args)
    assert text.exit_code == 0, text.output
    js = runner.invoke(cli, [*args, "--json"])
    assert js.exit_code == 0, js.output
    for out in (text.output, js.output):
        assert not re.search(r"\{[a-z_0-9]+(:[^}]*)?\}", out), "unformatted placeholder"
    d = json.loads(js.output)
    assert "t >= 5 s" in d["h_bar_source"]
    assert d["l1_bound"] >= d["simulated"]["max_error"]
    assert d["l1_bound_continuous"] > 0.0
    assert d["assumptions"]["holds"] is True and d["assumptions"]["violations"] == []
    assert any("controller.model" in a for a in d["assumptions"]["l1_bound"])
    assert "L1 bound, loop as simulated" in text.output
    assert "L1 bound, continuous time" in text.output
