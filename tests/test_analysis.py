"""Analysis: Lyapunov solutions, the paper's bounds beside the L1 bound, non-Hurwitz gains."""

from __future__ import annotations

import json

import control
import numpy as np
import pytest
from click.testing import CliRunner

import eeso
from eeso.analysis import (
    NotHurwitzError,
    analyze,
    controller_bandwidth,
    controller_gains,
    controller_matrix,
    disturbance_response,
    error_system,
    l1_gains,
    l1_norm,
    lyapunov,
    observer_bandwidth,
    observer_gains,
    observer_matrix,
    paper_bounds,
)
from eeso.analysis.lyapunov import LyapunovSolution, coupling_matrix
from eeso.cli import cli

PAPER_GAINS = (90.0, 2700.0, 27000.0, 103.0, 20.0)


# --- Lyapunov equations (eqs. 24, 36) ---------------------------------------------------


@pytest.mark.parametrize(
    ("a", "weight"),
    [
        (observer_matrix(90.0, 2700.0, 27000.0), 1.0),
        (observer_matrix(*observer_gains(20.0, 0.7)), np.diag([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])),
        (controller_matrix(103.0, 20.0), 1.0),
        (controller_matrix([[50.0, 5.0], [5.0, 80.0]], [12.0, 15.0]), 2.5),
    ],
)
def test_lyapunov_matches_python_control(a: np.ndarray, weight: object) -> None:
    p = np.asarray(weight) * np.eye(a.shape[0]) if np.ndim(weight) == 0 else np.asarray(weight)
    m = lyapunov(a, weight)
    # python-control's lyap(A, Q) solves A X + X A^T + Q = 0; with A^T it is eq. (24).
    ref = control.lyap(a.T, p)
    assert np.allclose(m, ref, rtol=1e-9, atol=1e-12 * np.abs(ref).max())
    residual = np.abs(a.T @ m + m @ a + p).max()
    assert residual < 1e-9
    assert residual < 1e-15 * np.abs(a).max() * np.abs(m).max()  # at rounding level
    assert np.allclose(m, m.T) and np.linalg.eigvalsh(m).min() > 0.0


def test_lyapunov_refuses_non_hurwitz_with_eigenvalue() -> None:
    with pytest.raises(NotHurwitzError, match="eigenvalue"):
        lyapunov(np.array([[0.5, 0.0], [0.0, -1.0]]))


# --- L1 norm against closed forms -------------------------------------------------------


def test_l1_norm_first_and_second_order_closed_forms() -> None:
    assert l1_norm(np.array([[-4.0]]), np.array([[1.0]]), np.array([[1.0]])) == pytest.approx(
        0.25, rel=1e-5
    )
    # g(t) = exp(-a t) sin(b t): int |g| = b / (a^2 + b^2) * coth(pi a / (2 b)).
    a_, b_ = 0.5, 3.0
    a = np.array([[-a_, b_], [-b_, -a_]])
    expected = b_ / (a_**2 + b_**2) / np.tanh(np.pi * a_ / (2 * b_))
    got = l1_norm(a, np.array([[0.0], [1.0]]), np.array([[1.0, 0.0]]))
    assert got == pytest.approx(expected, rel=1e-4)


def test_eeso_error_system_dc_gain() -> None:
    # Constant h: e_o1 = -h/b3, e_o2 = -b1 h/b3, e_o3 = -b2 h/b3, so e = (kd b1 + b2) h / (kp b3).
    b1, b2, b3, kp, kd = PAPER_GAINS
    dc = (kd * b1 + b2) / (kp * b3)
    gains = l1_gains(error_system("eeso", *PAPER_GAINS))
    assert gains["h"] >= dc * (1 - 1e-6)
    assert gains["h"] == pytest.approx(dc, rel=1e-3)  # the impulse response barely changes sign


def test_eso_has_reference_acceleration_input() -> None:
    sys = error_system("eso", *PAPER_GAINS)
    assert sorted(sys.inputs) == ["h", "r_ddot"]
    assert sorted(error_system("eso-ff", *PAPER_GAINS).inputs) == ["h"]
    # r'' -> e is -1/(s^2 + kd s + kp): poles -10 +- 1.732j, impulse response positive up to
    # t = pi/1.732, so the L1 gain is 1/kp to within e^-18.
    assert l1_gains(sys)["r_ddot"] == pytest.approx(1.0 / 103.0, rel=1e-4)


def test_frequency_response_low_frequency_limits() -> None:
    b1, b2, b3, kp, kd = PAPER_GAINS
    w = np.array([1e-3])
    dc = (kd * b1 + b2) / (kp * b3)
    eso = disturbance_response("eso", *PAPER_GAINS, w)
    eeso_r = disturbance_response("eeso", *PAPER_GAINS, w)
    assert eso["r_ddot"][0] == pytest.approx(1.0 / kp, rel=1e-4)  # no feed-forward: flat 1/kp
    assert eeso_r["r_ddot"][0] == pytest.approx(dc * 1e-3, rel=1e-3)  # EESO: |s T(s)|, -> 0
    assert eeso_r["D"][0] == pytest.approx(eso["D"][0], rel=1e-12)
    assert "r_ddot" not in disturbance_response("eso-ff", *PAPER_GAINS, w)


# --- non-Hurwitz gains ------------------------------------------------------------------


def test_non_hurwitz_controller_names_eigenvalue() -> None:
    # s^2 + s - 4: roots (-1 +- sqrt(17)) / 2, the unstable one 1.5616.
    with pytest.raises(NotHurwitzError) as info:
        error_system("eeso", 90.0, 2700.0, 27000.0, -4.0, 1.0)
    assert info.value.eigenvalue.real == pytest.approx((-1 + np.sqrt(17)) / 2, rel=1e-9)
    assert "A_c" in str(info.value) and "1.56" in str(info.value)


def test_analyze_exit_2_for_non_hurwitz_observer() -> None:
    # s^3 - s^2 + s + 1 has roots 0.7718 +- 1.1151j and -0.5437.
    args = [
        "analyze",
        "--set",
        "observer.beta1=-1",
        "--set",
        "observer.beta2=1",
        "--set",
        "observer.beta3=1",
    ]
    res = CliRunner().invoke(cli, args)
    assert res.exit_code == 2
    assert "not Hurwitz" in res.output and "0.771845" in res.output


def test_analyze_exit_2_for_unstable_sampled_loop() -> None:
    # w_o dt = 2.5: the forward-Euler observer leaves the unit circle.
    args = ["analyze", "--set", "observer.bandwidth=2500", "--no-sim", "--h-bar", "1"]
    res = CliRunner().invoke(cli, args)
    assert res.exit_code == 2
    assert "sampled loop" in res.output and "|z| >= 1" in res.output


def test_analyze_bad_a_b_exit_2() -> None:
    res = CliRunner().invoke(cli, ["analyze", "--no-sim", "--h-bar", "1", "--a", "1.5"])
    assert res.exit_code == 2 and "(0, 1)" in res.output


# --- bounds -----------------------------------------------------------------------------


def test_paper_bound_formula_by_hand() -> None:
    b1, b2, b3, kp, kd = PAPER_GAINS
    a_o, a_c = observer_matrix(b1, b2, b3), controller_matrix(kp, kd)
    m_ref = control.lyap(a_o.T, np.eye(6))
    n_ref = control.lyap(a_c.T, np.eye(4))
    lm, ln = np.linalg.eigvalsh(m_ref), np.linalg.eigvalsh(n_ref)
    h, a, b = 2.0, 0.4, 0.7
    eo = np.sqrt(lm[-1] / lm[0]) * 4 * h * lm[-1] / a  # |M| = lambda_max(M) for M > 0
    bu = np.zeros((4, 6))
    bu[2:, 2:4], bu[2:, 4:6] = -kd * np.eye(2), -np.eye(2)
    ec = np.sqrt(ln[-1] / ln[0]) * np.linalg.norm(n_ref @ bu, 2) * eo / b
    pb = paper_bounds(
        LyapunovSolution.solve(a_o), LyapunovSolution.solve(a_c), coupling_matrix(kd), h, a=a, b=b
    )
    assert pb.observer_error == pytest.approx(eo, rel=1e-9)
    assert pb.tracking_error == pytest.approx(ec, rel=1e-9)
    assert pb.gamma1 == pytest.approx((1 - a) / lm[-1], rel=1e-9)


@pytest.mark.parametrize("controller", ["eeso", "eso", "eso-ff"])
def test_bounds_ordering_paper_scenario(
    paper: eeso.Scenario, paper_results: dict[str, eeso.Result], controller: str
) -> None:
    an = analyze(paper, controller=controller, result=paper_results[controller])
    sim = an.simulated["max_error"]
    assert an.h_bar_source.startswith("estimated from a simulation")
    assert sim <= an.l1_bound <= an.paper.tracking_error
    assert an.l1_bound <= 3.0 * sim
    if controller == "eeso":
        assert sim == pytest.approx(3.28e-3, rel=0.02)
        assert an.paper.tracking_error / sim > 1e8


OTHER_SCENARIOS = {
    "lemniscate, w_o = 60": {"reference.type": "lemniscate", "observer.bandwidth": 60.0},
    "line, constant + sine disturbance, kp = 64, kd = 16": {
        "reference.type": "line",
        "reference.speed": 2.0,
        "disturbance.v": [
            {"type": "constant", "value": 0.5},
            {"type": "sine", "amplitude": 1.0, "omega": 2.0},
        ],
        "controller.kp": 64.0,
        "controller.kd": 16.0,
    },
    "fast small circle, l = 0.8, w_o = 45": {
        "reference.omega": 1.5,
        "reference.radius": 3.0,
        "robot.l": 0.8,
        "observer.bandwidth": 45.0,
    },
}


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(OTHER_SCENARIOS))
def test_bounds_ordering_other_scenarios(name: str) -> None:
    sc = eeso.load_scenario(overrides={**OTHER_SCENARIOS[name], "simulation.duration": 10.0})
    an = analyze(sc, controller="eeso")
    sim = an.simulated["max_error"]
    assert not an.simulated["diverged"]
    assert sim <= an.l1_bound <= an.paper.tracking_error
    assert an.l1_bound <= 3.0 * sim


def test_analyze_cli_json_and_out(tmp_path) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "an"
    res = CliRunner().invoke(
        cli, ["analyze", "--no-sim", "--h-bar", "2", "--json", "--out", str(out)]
    )
    assert res.exit_code == 0, res.output
    d = json.loads(res.stdout)
    assert d["h_bar_source"] == "given by the user"
    closed_form = 2 * 4500 / (103 * 27000)  # h_bar (kd b1 + b2) / (kp b3)
    assert d["l1_bound_continuous"] == pytest.approx(closed_form, rel=1e-3)
    # the sampled loop (forward Euler, 1 ms) has the same slope gain and adds the error
    # between samples; without a run the hold term is left out, and the output says so
    assert closed_form < d["l1_bound"] < 1.01 * closed_form
    assert any("no simulation" in v for v in d["assumptions"]["violations"])
    eig_c = sorted(complex(*z).imag for z in d["A_c"]["eigenvalues"])
    assert eig_c[-1] == pytest.approx(np.sqrt(3.0), rel=1e-9)  # s^2 + 20 s + 103
    assert d["M"]["identity_residual"] < 1e-9
    assert (out / "analysis.json").exists() and (out / "bode.png").stat().st_size > 1000


# --- bandwidth parameterisation ---------------------------------------------------------


def test_bandwidth_parameterisation_both_ways() -> None:
    assert observer_gains(30.0) == (90.0, 2700.0, 27000.0)
    b = observer_gains(40.0, 0.6)
    roots = np.sort_complex(np.roots([1.0, *b]))
    expected = np.sort_complex(np.array([-40.0, 40.0 * (-0.6 + 0.8j), 40.0 * (-0.6 - 0.8j)]))
    assert np.allclose(roots, expected, atol=1e-6)
    assert observer_bandwidth(*b) == pytest.approx((40.0, 0.6))
    kp, kd = controller_gains(12.0, 0.8)
    assert (kp, kd) == pytest.approx((144.0, 19.2))
    assert controller_bandwidth(kp, kd) == pytest.approx((12.0, 0.8))
    w, z = controller_bandwidth(103.0, 20.0)
    assert w == pytest.approx(np.sqrt(103.0)) and z == pytest.approx(10.0 / np.sqrt(103.0))
    with pytest.raises(ValueError, match="not of the form"):
        observer_bandwidth(90.0, 2000.0, 27000.0)
