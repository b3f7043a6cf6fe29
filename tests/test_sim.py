"""The closed loop against independent solutions (SciPy DOP853) and the paper's claims."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import eeso
from eeso.model import RobotParams, apply_pi_inverse, heading_point, plant_rhs
from eeso.observers import bandwidth_gains
from eeso.sim.kernels import rk4_step

ROBOT = RobotParams(m=10.0, j=0.5, r=0.05, R=0.25, l=1.0)


def _open_loop_rhs(t: float, s: np.ndarray) -> np.ndarray:
    tr, tl = 0.4, 0.3
    return np.array(
        plant_rhs(
            *s, tr, tl, 1.5 * np.sin(t), -1.5 * np.sin(t), (ROBOT.m, ROBOT.j, ROBOT.r, ROBOT.R)
        )
    )


def _rk4_open_loop(s0: np.ndarray, duration: float, h: float) -> np.ndarray:
    s = tuple(s0)
    for k in range(int(round(duration / h))):
        d = np.sin(np.array([k * h, k * h + h / 2, k * h + h]))
        s = rk4_step(
            s, (0.4, 0.3), tuple(1.5 * d), tuple(-1.5 * d), h, (ROBOT.m, ROBOT.j, ROBOT.r, ROBOT.R)
        )
    return np.array(s)


def test_rk4_is_fourth_order_against_dop853() -> None:
    s0 = np.array([0.5, -0.2, 0.3, 0.1, 0.2])
    duration = 2.0
    ref = solve_ivp(_open_loop_rhs, (0, duration), s0, method="DOP853", rtol=1e-13, atol=1e-13).y[
        :, -1
    ]
    steps = np.array([0.1, 0.05, 0.025, 0.0125])
    errs = np.array([np.linalg.norm(_rk4_open_loop(s0, duration, h) - ref) for h in steps])
    order = np.polyfit(np.log(steps), np.log(errs), 1)[0]
    assert 3.7 < order < 4.3, (order, errs)


def test_ideal_controller_tracks_circle(paper_results: dict[str, eeso.Result]) -> None:
    m = paper_results["ideal"].metrics
    assert m["max_error"] < 1e-4
    assert not m["diverged"]


def _continuous_closed_loop(sc: eeso.Scenario):  # type: ignore[no-untyped-def]
    """EESO closed loop as one 11-state ODE, written from the contracts' equations independently of the engine."""
    rb = sc.robot
    b1, b2, b3 = bandwidth_gains(sc.observer.bandwidth or 30.0)
    kp, kd = sc.controller.kp, sc.controller.kd
    rad, om = sc.reference.radius, sc.reference.omega

    def rhs(t: float, q: np.ndarray) -> np.ndarray:
        x, y, phi, v, w = q[:5]
        z1, z2, z3 = q[5:7], q[7:9], q[9:11]
        r = rad * np.array([np.cos(om * t), np.sin(om * t)])
        p = np.array(heading_point(x, y, phi, rb.l))
        u = -kp * (p - r) - kd * z2 - z3
        tr, tl = apply_pi_inverse(phi, u[0], u[1], rb.m, rb.j, rb.r, rb.R, rb.l)
        ds = plant_rhs(
            x, y, phi, v, w, tr, tl, 1.5 * np.sin(t), -1.5 * np.sin(t), (rb.m, rb.j, rb.r, rb.R)
        )
        innov = (p - r) - z1
        return np.concatenate([ds, z2 + b1 * innov, u + z3 + b2 * innov, b3 * innov])

    return rhs


@pytest.mark.slow
def test_small_dt_loop_agrees_with_solve_ivp(paper: eeso.Scenario) -> None:
    duration = 2.0
    rhs = _continuous_closed_loop(paper)
    s0 = np.array([3.0, 1.0, 0.0, 0.0, 0.0])
    p0 = np.array(heading_point(3.0, 1.0, 0.0, paper.robot.l)) - np.array([5.0, 0.0])
    q0 = np.concatenate([s0, p0, np.zeros(4)])
    t_eval = np.linspace(0, duration, 201)
    ref = solve_ivp(rhs, (0, duration), q0, method="DOP853", rtol=1e-11, atol=1e-11, t_eval=t_eval)
    sims = []
    for dt in (5e-4, 2.5e-4):
        sc = eeso.with_overrides(
            paper,
            {
                "simulation.duration": duration,
                "simulation.dt": dt,
                "simulation.steady_state_from": 1.0,
            },
        )
        res = eeso.simulate(sc, controller="eeso", backend="numpy")
        idx = np.searchsorted(res.t, t_eval - 1e-12)
        sims.append(np.concatenate([res.state[idx], res.observer[idx]], axis=1))
    errors = [np.abs(sim - ref.y.T).max(axis=0) for sim in sims]
    # the sampled loop converges to the continuous one at first order in dt ...
    np.testing.assert_allclose(errors[0] / errors[1], 2.0, rtol=0.1)
    assert errors[1][:3].max() < 1e-3  # pose within 1 mm at dt = 0.25 ms
    # ... and Richardson extrapolation removes that first-order term
    extrapolated = np.abs(2 * sims[1] - sims[0] - ref.y.T).max(axis=0)
    assert np.all(extrapolated < 0.05 * errors[1])


def test_paper_eeso_beats_eso(paper_results: dict[str, eeso.Result]) -> None:
    rms = {c: r.metrics["rms_error"] for c, r in paper_results.items()}
    assert rms["eeso"] * 5 <= rms["eso"]
    assert rms["eeso"] < rms["eso-ff"]
    assert not any(r.metrics["diverged"] for r in paper_results.values())


def test_eeso_z3_tracks_negative_disturbance(paper_results: dict[str, eeso.Result]) -> None:
    from scipy import signal

    res = paper_results["eeso"]
    # what z3 should estimate, recomputed here from the true D and r'' of the run
    target = res.disturbance - res.reference[:, 4:6]
    np.testing.assert_allclose(res.estimate_target, target, rtol=1e-12, atol=1e-12)
    steady = res.t >= 5.0
    err = np.linalg.norm(res.disturbance_estimate[steady] - target[steady], axis=1)
    rms_err = np.sqrt(np.mean(err**2))
    assert rms_err == pytest.approx(res.metrics["disturbance_estimate_rms_error"], rel=1e-9)
    size = np.sqrt(np.mean(np.sum(target[steady] ** 2, axis=1)))
    assert rms_err < 0.2 * size  # the estimate lags by about 3 / w_o rad at 1 rad/s
    # linear ESO theory: z3 is the target filtered by w_o^3 / (s + w_o)^3 (eq. 23)
    w = 30.0
    filt = signal.lti([w**3], [1, 3 * w, 3 * w**2, w**3])
    for ax in (0, 1):
        _, expected, _ = signal.lsim(filt, target[:, ax], res.t)
        gap = np.sqrt(np.mean((expected[steady] - res.disturbance_estimate[steady, ax]) ** 2))
        assert gap < 0.01 * size


@pytest.mark.slow
def test_estimation_error_shrinks_with_bandwidth(paper: eeso.Scenario) -> None:
    errs = []
    for bw in (20.0, 40.0, 80.0):
        sc = eeso.with_overrides(paper, {"observer.bandwidth": bw, "simulation.duration": 8.0})
        errs.append(eeso.simulate(sc, backend="numpy").metrics["disturbance_estimate_rms_error"])
    assert errs[0] > errs[1] > errs[2]


@pytest.mark.slow
def test_zoh_discretisation_close_to_euler(paper: eeso.Scenario) -> None:
    base = {"simulation.duration": 8.0}
    euler = eeso.simulate(eeso.with_overrides(paper, base), backend="numpy")
    zoh = eeso.simulate(
        eeso.with_overrides(paper, {**base, "observer.discretisation": "zoh"}), backend="numpy"
    )
    assert zoh.metrics["rms_error"] == pytest.approx(euler.metrics["rms_error"], rel=0.2)
    assert not np.array_equal(zoh.observer, euler.observer)


@pytest.mark.slow
def test_z1_init_measurement_avoids_observer_peak(paper: eeso.Scenario) -> None:
    base = {"simulation.duration": 6.0}
    meas = eeso.simulate(eeso.with_overrides(paper, base), backend="numpy")
    zero = eeso.simulate(
        eeso.with_overrides(paper, {**base, "observer.z1_init": "zero"}), backend="numpy"
    )
    np.testing.assert_allclose(meas.observer[0, :2], meas.error[0])
    np.testing.assert_array_equal(zero.observer[0], np.zeros(6))
    assert zero.metrics["max_torque"] > 2 * meas.metrics["max_torque"]


@pytest.mark.slow
def test_divergence_is_reported(paper: eeso.Scenario) -> None:
    res = eeso.simulate(eeso.with_overrides(paper, {"robot.l": 0.2}), backend="numpy")
    m = res.metrics
    assert m["diverged"] is True
    assert 0.0 < m["diverged_at"] < 20.0
    assert all(v is None or np.isfinite(v) for v in m.values() if not isinstance(v, bool))
    assert np.all(np.isfinite(res.state))
    assert res.t[-1] < m["diverged_at"]


@pytest.mark.slow
def test_same_scenario_same_result(paper: eeso.Scenario) -> None:
    sc = eeso.with_overrides(paper, {"simulation.duration": 6.0})
    a = eeso.simulate(sc, backend="numpy")
    b = eeso.simulate(sc, backend="numpy")
    np.testing.assert_array_equal(a.state, b.state)
    np.testing.assert_array_equal(a.tau, b.tau)
    assert dict(a.metrics) == dict(b.metrics)


@pytest.mark.slow
def test_batch_equals_single_runs(paper: eeso.Scenario) -> None:
    sc = eeso.with_overrides(paper, {"simulation.duration": 6.0})
    xs, ls = [-2.0, 0.0, 3.0], [1.0, 0.8, 1.2]
    batch = eeso.simulate_batch(
        sc, vary={"initial.x": xs, "robot.l": ls}, backend="numpy", keep="series"
    )
    for i, (x0, l0) in enumerate(zip(xs, ls, strict=True)):
        single = eeso.simulate(
            eeso.with_overrides(sc, {"initial.x": x0, "robot.l": l0}), backend="numpy"
        )
        np.testing.assert_allclose(batch.result(i).state, single.state, rtol=1e-12, atol=1e-12)
        for k, v in single.metrics.items():
            got = batch.metrics.iloc[i][k]
            if v is None:
                assert got is None or np.isnan(got)
            else:
                assert got == pytest.approx(v, rel=1e-9, abs=1e-15)


def test_result_is_frozen_and_exports(paper_results: dict[str, eeso.Result], tmp_path) -> None:  # type: ignore[no-untyped-def]
    res = paper_results["eeso"]
    with pytest.raises(ValueError):
        res.state[0, 0] = 1.0
    with pytest.raises(AttributeError):
        res.t = np.zeros(3)  # type: ignore[misc]
    with pytest.raises(TypeError):
        res.metrics["rms_error"] = 0.0  # type: ignore[index]
    df = res.to_pandas()
    assert len(df) == res.t.size and {"t", "x", "tau_r", "z3x", "heading_error"} <= set(df.columns)
    path = tmp_path / "s.csv"
    res.to_csv(path)
    import pandas as pd

    back = pd.read_csv(path)
    np.testing.assert_allclose(back["heading_error"], res.heading_error, rtol=1e-8, atol=1e-12)


def test_metrics_match_series(paper_results: dict[str, eeso.Result]) -> None:
    res = paper_results["eso"]
    steady = res.t >= 5.0
    e = res.heading_error
    assert res.metrics["rms_error"] == pytest.approx(np.sqrt(np.mean(e[steady] ** 2)), rel=1e-12)
    assert res.metrics["max_error"] == pytest.approx(e[steady].max(), rel=1e-12)
    assert res.metrics["iae"] == pytest.approx(np.trapezoid(e, res.t), rel=1e-12)
    energy = np.sum(res.tau[:-1] ** 2) * 1e-3
    assert res.metrics["control_energy"] == pytest.approx(energy, rel=1e-12)
    assert res.metrics["max_torque"] == pytest.approx(np.abs(res.tau).max(), rel=1e-12)
