"""The motor-driven plant (``plant.type = "motor"``) against an independent solution.

``eeso run --set plant.type=motor ... --json`` is compared with a reference written from the
contract's equations with NumPy and SciPy only: the sampled EESO controller (forward-Euler observer on ``y = p - r``, ``U = -k_p e - k_d z2 -
z3``, ``tau = Pi^-1 U`` held over the sample) and the motor-driven robot integrated over
each sample by ``solve_ivp`` (DOP853, ``rtol = 1e-11``), not by eeso's RK4. The engine's
steady RMS error must agree to 1e-6 relative (measured: 7e-13 on the paper scenario, 1e-8
and 3e-9 on the two others: RK4's error over the drive lag is what remains).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import eeso
from eeso.sim import batch_plan
from eeso.sim.numba_engine import run as run_compiled
from eeso.sim.numpy_engine import run_numpy_full

DEFAULTS = {"k": 0.25, "Ra": 0.4, "V": 48.0, "Ta": 0.005, "b": 0.02, "tc": 0.1, "oms": 0.1}
KEYS = {"k": "torque_constant", "Ra": "resistance", "V": "voltage", "Ta": "lag",
        "b": "viscous", "tc": "coulomb", "oms": "coulomb_speed"}  # fmt: skip


def _independent_rms(
    duration: float, steady: float, x0: tuple[float, float, float], radius: float,
    omega: float, motor: dict[str, float], ts: float = 1e-3,
) -> float:  # fmt: skip
    """Steady RMS of ``|p - r|`` at the samples: the sampled EESO loop on the motor plant."""
    m, j, r, R, l = 10.0, 0.5, 0.05, 0.25, 1.0
    kp, kd, wo, amp = 103.0, 20.0, 30.0, 1.5
    b1, b2, b3 = 3 * wo, 3 * wo**2, wo**3
    k, Ra, V, Ta, b, tc, oms = (motor[n] for n in ("k", "Ra", "V", "Ta", "b", "tc", "oms"))

    def rhs(t: float, s: np.ndarray, c: np.ndarray) -> list[float]:
        x, y, phi, v, w = s[:5]
        om = np.array([(v + R * w) / r, (v - R * w) / r])
        clipped = np.clip(c, k * (-V - k * om) / Ra, k * (V - k * om) / Ra)
        drive = clipped if Ta == 0 else s[5:7]
        da = np.zeros(2) if Ta == 0 else (clipped - s[5:7]) / Ta
        tau = drive - b * om - tc * np.tanh(om / oms)
        d = amp * math.sin(t)
        return [v * math.cos(phi), v * math.sin(phi), w, (tau[0] + tau[1]) / (m * r) + d,
                R * (tau[0] - tau[1]) / (j * r) - d, da[0], da[1]]  # fmt: skip

    s = np.array([*x0, 0.0, 0.0, 0.0, 0.0])
    z = np.zeros(6)
    e2 = []
    n = int(round(duration / ts))
    for kk in range(n + 1):
        t = kk * ts
        x, y, phi = s[:3]
        e = np.array([x + l * math.cos(phi), y + l * math.sin(phi)])
        e -= radius * np.array([math.cos(omega * t), math.sin(omega * t)])
        if t >= steady - 1e-12:
            e2.append(e @ e)
        if kk == 0:
            z[:2] = e
        u = -kp * e - kd * z[2:4] - z[4:6]
        c, sn = math.cos(phi), math.sin(phi)
        pi = np.array([[c / m - l * R * sn / j, c / m + l * R * sn / j],
                       [sn / m + l * R * c / j, sn / m - l * R * c / j]]) / r  # fmt: skip
        tau = np.linalg.solve(pi, u)
        inn = e - z[:2]
        z = np.concatenate(
            [z[:2] + ts * (z[2:4] + b1 * inn), z[2:4] + ts * (u + z[4:6] + b2 * inn),
             z[4:6] + ts * b3 * inn]
        )  # fmt: skip
        if kk < n:
            sol = solve_ivp(rhs, (t, t + ts), s, method="DOP853", rtol=1e-11, atol=1e-12,
                            args=(tau,))  # fmt: skip
            s = sol.y[:, -1]
    return math.sqrt(float(np.mean(e2)))


def _motor(duration: float, steady: float, **over: float) -> eeso.Scenario:
    sets = {KEYS[n]: v for n, v in over.items() if n in KEYS}
    rest = {n: v for n, v in over.items() if n not in KEYS}
    return eeso.load_scenario(
        overrides={
            "plant.type": "motor",
            "simulation.duration": duration,
            "simulation.steady_state_from": steady,
            **{f"plant.{k}": v for k, v in sets.items()},
            **rest,
        }  # fmt: skip
    )


CASES = {
    "paper": (20.0, 5.0, (3.0, 1.0, 0.0), 5.0, 1.0, {}),
    "60V-from-below": (8.0, 4.0, (0.0, -2.0, math.pi / 2), 5.0, 1.0, {"V": 60.0}),
    "slow-circle-sticky": (
        8.0, 4.0, (3.0, 1.0, 0.0), 3.0, 0.5, {"Ta": 0.02, "b": 0.05, "tc": 0.3},
    ),
}  # fmt: skip


@pytest.mark.slow
@pytest.mark.parametrize("case", sorted(CASES))
def test_motor_plant_matches_an_independent_solution(case: str) -> None:
    duration, steady, x0, radius, omega, motor = CASES[case]
    from click.testing import CliRunner

    from eeso.cli import cli

    sets = {"plant.type": "motor", "simulation.duration": duration,
            "simulation.steady_state_from": steady, "initial.x": x0[0], "initial.y": x0[1],
            "initial.phi": x0[2], "reference.radius": radius, "reference.omega": omega,
            **{f"plant.{KEYS[n]}": v for n, v in motor.items()}}  # fmt: skip
    args = ["run", "--json"] + [a for k, v in sets.items() for a in ("--set", f"{k}={v!r}")]
    out = CliRunner().invoke(cli, [a.replace("'", '"') for a in args])
    assert out.exit_code == 0, out.output
    metrics = json.loads(out.stdout)  # eeso run --set plant.type=motor ... --json
    ref = _independent_rms(duration, steady, x0, radius, omega, {**DEFAULTS, **motor})
    assert not metrics["diverged"]
    assert metrics["rms_error"] == pytest.approx(ref, rel=1e-6)
    if case == "paper":  # the figure quoted for the defaults: viscous friction is most of it
        assert metrics["rms_error"] == pytest.approx(0.0144, abs=0.00005)


@pytest.mark.slow
def test_without_lag_friction_or_voltage_limit_it_is_the_rigid_plant_bit_for_bit() -> None:
    rigid = eeso.load_scenario(overrides={"simulation.duration": 6.0})
    motor = _motor(6.0, 5.0, Ta=0.0, b=0.0, tc=0.0, V=1e6)
    for backend in ("numpy", "numba"):
        a, b = eeso.simulate(rigid, backend=backend), eeso.simulate(motor, backend=backend)
        np.testing.assert_array_equal(a.state, b.state)
        assert a.metrics == b.metrics
    full = eeso.simulate(_motor(20.0, 5.0, Ta=0.0, b=0.0, tc=0.0, V=1e6))
    assert full.metrics["rms_error"] == pytest.approx(0.00328, abs=0.000005)


def test_at_12_volts_the_robot_cannot_reach_the_circle_speed() -> None:
    # the circle needs v = 5 m/s, a wheel speed of 100 rad/s: 25 V of back-EMF alone
    res = eeso.simulate(_motor(20.0, 5.0, V=12.0))
    assert res.metrics["rms_error"] > 1.0  # lost: metres behind, not millimetres
    assert np.max(np.abs(res.state[:, 3])) < 12.0 / 0.25 * 0.05  # never above k omega = V


def test_both_engines_bit_for_bit_on_a_motor_batch() -> None:
    sc = _motor(3.0, 1.0, **{"sensor.noise_std": [1e-3, 1e-3, 1e-3]})
    vary = {"plant.voltage": np.array([12.0, 30.0, 48.0, 200.0] * 9),
            "plant.lag": np.repeat([0.0, 0.005, 0.05], 12)}  # fmt: skip
    plan = batch_plan(sc, vary, "eeso")
    (ta, ma), (tb, mb) = run_numpy_full(plan), run_compiled(plan)
    assert ta is not None and tb is not None
    np.testing.assert_array_equal(ta.state, tb.state)
    for key in ma:
        np.testing.assert_array_equal(ma[key], mb[key])
    one = eeso.simulate(eeso.with_overrides(sc, {"plant.voltage": 30.0, "plant.lag": 0.005}))
    np.testing.assert_array_equal(one.state, ta.state[:, 13])


def test_plant_keys_are_checked() -> None:
    with pytest.raises(ValueError, match=r"plant.voltage: only for plant.type = 'motor'"):
        eeso.load_scenario(overrides={"plant.voltage": 12.0})
    with pytest.raises(ValueError, match=r"plant.lag"):
        eeso.load_scenario(overrides={"plant.type": "motor", "plant.lag": -1.0})
    with pytest.raises(ValueError, match=r"plant.resistance"):
        eeso.load_scenario(overrides={"plant.type": "motor", "plant.resistance": 0.0})


@pytest.mark.parametrize("plant", ["ideal", "motor"])
@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_plant_stepper_replays_a_run_bit_for_bit(plant: str, backend: str) -> None:
    from eeso.sim.stepper import PlantStepper

    sc = eeso.load_scenario(
        overrides={
            "plant.type": plant,
            "simulation.duration": 0.5,
            "simulation.substeps": 2,
            "sensor.delay_samples": 3,
            "simulation.steady_state_from": 0.1,
            "sensor.noise_std": [1e-3, 1e-3, 1e-3],
        }  # fmt: skip
    )
    res = eeso.simulate(sc, backend=backend)
    stepper = PlantStepper(sc, backend=backend)
    assert stepper.names[:5] == ("x", "y", "phi", "v", "w")
    for k in range(res.t.size - 1):
        np.testing.assert_array_equal(stepper.measured_pose(), res.measurement[k])
        state = stepper.step(*res.tau[k])
        np.testing.assert_array_equal(state[:5], res.state[k + 1])
    assert stepper.t == pytest.approx(0.5)
    stepper.reset()  # the same run again, from the start
    np.testing.assert_array_equal(stepper.measured_pose(), res.measurement[0])
    np.testing.assert_array_equal(stepper.step(*res.tau[0])[:5], res.state[1])
