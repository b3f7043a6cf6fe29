"""Real-world effects (issue 5): saturation, noise, mismatch, sampling, delay, randomness."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import eeso
from eeso.references import Circle, Spline
from eeso.scenario import ScenarioError

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
SHORT = {"simulation.duration": 8.0}


@pytest.fixture(scope="module")
def base() -> eeso.Scenario:
    return eeso.load_scenario(overrides=SHORT)


def run(
    sc: eeso.Scenario, over: dict, controller: str = "eeso", backend: str = "auto"
) -> eeso.Result:  # type: ignore[type-arg]
    return eeso.simulate(eeso.with_overrides(sc, over), controller=controller, backend=backend)


def test_saturation_bounds_torque_and_anti_windup_recovers(base: eeso.Scenario) -> None:
    far = {"initial.x": -2.0, "initial.y": 0.0, "actuator.torque_limit": 10.0}
    free = run(base, {"initial.x": -2.0, "initial.y": 0.0})
    applied = run(base, far)
    commanded = run(base, {**far, "actuator.observer_input": "commanded"})
    assert free.metrics["max_torque"] > 100.0  # the limit really bites
    for res in (applied, commanded):
        assert np.abs(res.tau).max() <= 10.0
    # the applied torque has the commanded direction: tau_r : tau_l preserved when scaled
    cmd = np.array(
        [eeso.model.apply_pi_inverse(*a) for a in zip(
            applied.measurement[:, 2], applied.u[:, 0], applied.u[:, 1],
            *(np.full(applied.t.size, v) for v in (10.0, 0.5, 0.05, 0.25, 1.0)), strict=True,
        )]
    )  # fmt: skip
    cross = cmd[:, 0] * applied.tau[:, 1] - cmd[:, 1] * applied.tau[:, 0]
    assert np.abs(cross).max() < 1e-9 * max(1.0, np.abs(cmd).max() ** 2)
    # with anti-windup the loop recovers to the unsaturated steady error ...
    assert applied.metrics["rms_error"] < 1.05 * free.metrics["rms_error"]
    assert applied.metrics["settling_time"] is not None
    # ... telling the observer the unsaturated U does far worse
    assert commanded.metrics["rms_error"] > 100 * applied.metrics["rms_error"]


def _wheel_speeds(res: eeso.Result) -> np.ndarray:
    v, w = res.state[:, 3], res.state[:, 4]
    return np.stack([(v + 0.25 * w) / 0.05, (v - 0.25 * w) / 0.05], axis=1)


def test_torque_rate_limit(base: eeso.Scenario) -> None:
    res = run(base, {"initial.x": -2.0, "actuator.torque_rate_limit": 500.0})
    steps = np.abs(np.diff(np.vstack([[0.0, 0.0], res.tau]), axis=0))
    assert steps.max() <= 500.0 * 1e-3 * (1 + 1e-12)
    assert steps.max() == pytest.approx(0.5)  # it was active
    assert not res.metrics["diverged"]


def test_wheel_speed_limit(base: eeso.Scenario) -> None:
    free = run(base, {"initial.x": -2.0})
    res = run(base, {"initial.x": -2.0, "actuator.wheel_speed_limit": 120.0})
    speeds = _wheel_speeds(res)
    assert _wheel_speeds(free).max() > 130.0  # the limit matters
    # a wheel at or above the limit never gets torque that would speed it up further
    at_limit = np.abs(speeds) >= 120.0
    assert at_limit.any()
    assert np.all(res.tau[at_limit] * speeds[at_limit] <= 0.0)
    assert speeds.max() < _wheel_speeds(free).max()


def test_noise_raises_error_and_bandwidth_trades_off(base: eeso.Scenario) -> None:
    levels = [0.0, 5e-3, 2e-2]
    rms = [run(base, {"sensor.noise_std": [s, s, s]}).metrics["rms_error"] for s in levels]
    assert rms[0] < rms[1] < rms[2]
    bws = [10.0, 40.0, 400.0]
    noisy = {"sensor.noise_std": [2e-2, 2e-2, 2e-2]}
    by_bw = [run(base, {**noisy, "observer.bandwidth": bw}).metrics["rms_error"] for bw in bws]
    # too low lets the disturbance through, too high amplifies the noise
    assert by_bw[1] < by_bw[0] and by_bw[1] < by_bw[2]


def test_mismatch_enters_the_estimate(base: eeso.Scenario) -> None:
    off = {
        "controller.model.m": 12.0,
        "controller.model.j": 0.4,
        "controller.model.r": 0.06,
        "controller.model.R": 0.2,
    }
    matched = run(base, {})
    wrong = run(base, off)
    assert not wrong.metrics["diverged"]
    assert wrong.metrics["rms_error"] < 2.0 * matched.metrics["rms_error"]
    # the observer's target now holds (Pi - Pi_nominal) tau: it differs from D - r''
    plain = wrong.disturbance - wrong.reference[:, 4:6]
    assert np.abs(wrong.estimate_target - plain).max() > 0.1
    assert wrong.metrics["disturbance_estimate_rms_error"] < 0.5


def test_controller_at_100hz_against_1khz(base: eeso.Scenario) -> None:
    fast = run(base, {})
    slow = run(base, {"controller.sample_period": 0.01})
    assert slow.t.size == 801 and fast.t.size == 8001
    assert np.allclose(np.diff(slow.t), 0.01)
    assert not slow.metrics["diverged"]
    assert slow.metrics["rms_error"] < 3 * fast.metrics["rms_error"]
    # the held torque is constant between controller samples: energy integrates it exactly
    assert slow.metrics["control_energy"] == pytest.approx(
        np.sum(slow.tau[:-1] ** 2) * 0.01, rel=1e-12
    )


def test_delay_shifts_the_measurement(base: eeso.Scenario) -> None:
    res = run(base, {"sensor.delay_samples": 3})
    np.testing.assert_array_equal(res.measurement[3:], res.state[:-3, :3])
    np.testing.assert_array_equal(res.measurement[:3], np.repeat(res.state[:1, :3], 3, axis=0))
    errs = [run(base, {"sensor.delay_samples": d}).metrics["rms_error"] for d in (0, 5)]
    assert errs[1] > 3 * errs[0]


def test_same_seed_same_noise_other_seed_other_noise(base: eeso.Scenario) -> None:
    over = {"sensor.noise_std": [0.01, 0.01, 0.01], "sensor.seed": 5}
    a, b = run(base, over), run(base, over)
    np.testing.assert_array_equal(a.state, b.state)
    np.testing.assert_array_equal(a.measurement, b.measurement)
    c = run(base, {**over, "sensor.seed": 6})
    assert not np.array_equal(a.measurement, c.measurement)
    noise = a.measurement - a.state[:, :3]
    assert np.std(noise, axis=0) == pytest.approx([0.01] * 3, rel=0.05)
    # a robot's noise does not depend on the batch it runs in
    batch = eeso.simulate_batch(
        eeso.with_overrides(base, over), vary={"sensor.seed": [6, 5, 5]}, keep="series"
    )
    np.testing.assert_allclose(batch.result(1).measurement, a.measurement, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(batch.result(0).measurement, c.measurement, rtol=1e-9, atol=1e-12)


def test_ou_disturbance_is_seeded_and_stationary(base: eeso.Scenario) -> None:
    ou = {"disturbance.v": [{"type": "ou", "std": 2.0, "tau": 0.2, "seed": 1}], "disturbance.w": []}
    a, b = run(base, ou), run(base, ou)
    np.testing.assert_array_equal(a.disturbance, b.disturbance)
    c = run(
        base,
        {"disturbance.v": [{"type": "ou", "std": 2.0, "tau": 0.2, "seed": 2}], "disturbance.w": []},
    )
    assert not np.array_equal(a.state, c.state)
    assert not a.metrics["diverged"]
    # the OU path itself: stationary std and lag-one correlation exp(-dt / tau)
    from eeso.disturbances import OUPath

    path = OUPath(seed=11, tau=0.2, spacing=1e-3)
    x = np.concatenate([path.next(100_000), path.next(100_000)])
    assert np.std(x) == pytest.approx(1.0, rel=0.1)
    assert np.corrcoef(x[:-1], x[1:])[0, 1] == pytest.approx(np.exp(-1e-3 / 0.2), abs=2e-3)
    whole = OUPath(seed=11, tau=0.2, spacing=1e-3).next(200_000)
    np.testing.assert_allclose(x, whole, rtol=1e-12, atol=1e-12)


def test_slip_is_absorbed_after_the_window(base: eeso.Scenario) -> None:
    slip = {"type": "slip", "wheel": "left", "start": 5.0, "stop": 6.0, "fraction": 0.8}
    plain = run(base, {})
    res = run(base, {"disturbance.v": [{"type": "sine", "amplitude": 1.5}, slip]})
    window = (res.t >= 5.0) & (res.t < 6.5)
    after = res.t >= 7.0
    assert res.heading_error[window].max() > 10 * plain.heading_error[window].max()
    assert res.heading_error[after].max() < 1.5 * plain.heading_error[after].max()
    # the plant got 20 % of the left torque inside the window: z3's target jumps by that much
    jump = np.abs(res.estimate_target - plain.estimate_target)[window].max()
    assert jump > 1.0


def test_spline_reference_matches_analytic_derivatives() -> None:
    t = np.linspace(0.0, 10.0, 2001)
    circ = Circle(radius=5.0, omega=1.0)
    exact = circ.evaluate(t)
    spline = Spline(t, np.asarray(exact.x), np.asarray(exact.y))
    tt = np.linspace(1.0, 9.0, 333)
    got, want = spline.evaluate(tt), circ.evaluate(tt)
    for a, b, tol in ((got.x, want.x, 1e-9), (got.dx, want.dx, 1e-6), (got.ddy, want.ddy, 1e-3)):
        np.testing.assert_allclose(a, b, atol=tol)
    after = spline.evaluate(12.0)
    assert after.x == pytest.approx(exact.x[-1]) and after.dx == 0.0


def test_csv_reference_tracks(tmp_path: Path) -> None:
    sc = eeso.load_scenario(EXAMPLES / "csv_reference.toml", overrides=SHORT)
    res = eeso.simulate(sc)
    assert not res.metrics["diverged"] and res.metrics["rms_error"] < 0.01
    t, x, y = np.loadtxt(
        EXAMPLES / "data" / "trajectory.csv", delimiter=",", skiprows=1, unpack=True
    )
    np.testing.assert_allclose(res.reference[::100, 0], np.interp(res.t[::100], t, x), atol=5e-3)


@pytest.mark.parametrize(
    ("over", "key"),
    [
        ({"sensor.noise_std": [-0.1, 0.0, 0.0]}, "sensor.noise_std"),
        ({"controller.sample_period": 0.0}, "controller.sample_period"),
        ({"controller.sample_period": 0.0015}, "controller.sample_period"),
        ({"sensor.delay_samples": 1.5}, "sensor.delay_samples"),
        ({"actuator.torque_limit": -5.0}, "actuator.torque_limit"),
        (
            {"reference.type": "waypoints", "reference.points": [[0, 0, 0], [2, 1, 0], [1, 2, 0]]},
            "reference.points",
        ),
        ({"reference.type": "waypoints", "reference.points": [[0, 0, 0]]}, "reference.points"),
        ({"disturbance.v": {"type": "slip", "start": 2.0, "stop": 1.0}}, "slip stop"),
        ({"disturbance.v": {"type": "ou", "tau": 0.0}}, "disturbance.v[0].tau"),
    ],
)
def test_bad_effect_inputs_refused(over: dict, key: str) -> None:  # type: ignore[type-arg]
    with pytest.raises(ScenarioError, match=key.replace("[", r"\[").replace("]", r"\]")):
        eeso.load_scenario(overrides=over)


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("t,x\n0,1\n1,2\n", "missing column"),
        ("t,x,y\n0,0,0\n", "at least 2 points"),
        ("t,x,y\n0,0,0\n2,1,1\n1,2,2\n", "strictly increasing"),
        ("t,x,y\n0,0,0\n1,nan,1\n2,2,2\n", "column x is not finite"),
        ("t,x,y\n0,0,0\n1,abc,1\n2,2,2\n", "column x is not finite"),
    ],
)
def test_malformed_csv_refused(tmp_path: Path, content: str, message: str) -> None:
    f = tmp_path / "bad.csv"
    f.write_text(content)
    with pytest.raises(ScenarioError, match="reference.path") as err:
        eeso.load_scenario(overrides={"reference.type": "csv", "reference.path": str(f)})
    assert message in str(err.value)


@pytest.mark.parametrize(
    "name",
    [
        "noise",
        "sampling",
        "saturation",
        "mismatch",
        "waypoints",
        "csv_reference",
        "random_disturbance",
        "paper",
    ],
)
def test_examples_run(name: str) -> None:
    sc = eeso.load_scenario(EXAMPLES / f"{name}.toml")
    res = eeso.simulate(sc)
    assert not res.metrics["diverged"], name
    assert res.metrics["rms_error"] < 0.05, (name, res.metrics["rms_error"])
