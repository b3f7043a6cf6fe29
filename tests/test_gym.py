"""eeso/Tracking-v0: the Gymnasium environment and its vector form against the simulator."""

from __future__ import annotations

import math

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

import eeso  # noqa: E402
import eeso.gym  # noqa: E402
from eeso.gym import DEFAULT_TORQUE_BOUND, PolicyController, TrackingEnv, TrackingVectorEnv  # noqa: E402
from eeso.gym.fleet import Fleet  # noqa: E402
from eeso.model import apply_pi_inverse, heading_point  # noqa: E402
from eeso.sim.external import run_external  # noqa: E402

SHORT = {"simulation.duration": 0.3, "simulation.steady_state_from": 0.1}
# sensor noise, bias and delay, a random (OU) disturbance and two RK4 steps per sample
RANDOM = {
    "simulation.duration": 2.0,
    "simulation.steady_state_from": 1.0,
    "simulation.dt": 0.0005,
    "controller.sample_period": 0.001,
    "sensor.noise_std": [0.01, 0.01, 0.005],
    "sensor.bias": [0.002, 0.0, 0.001],
    "sensor.delay_samples": 2,
    "disturbance.v": [{"type": "sine", "amplitude": 1.5}, {"type": "ou", "std": 0.5, "tau": 0.3}],
    "disturbance.w": [{"type": "ou", "std": 0.3, "tau": 0.2, "seed": 7}],
}


def drive(env, ctrl, info):  # type: ignore[no-untyped-def]
    """Run an episode with ``eeso.Controller`` fed from ``info``; returns the last info."""
    ctrl.reset(info["t"], info["measured_pose"], info["reference"])
    while True:
        tau = ctrl.step(info["t"], info["measured_pose"], info["reference"])
        _, _, terminated, truncated, info = env.step(np.array(tau))
        if terminated or truncated:
            return info


def close(a, b, rel=1e-9):  # type: ignore[no-untyped-def]
    if a is None or b is None or isinstance(a, bool):
        return a == b
    return math.isclose(a, b, rel_tol=rel, abs_tol=1e-15)


def test_registered_and_checked() -> None:
    from gymnasium.utils.env_checker import check_env

    env = gymnasium.make("eeso/Tracking-v0", scenario=SHORT, render_mode="rgb_array")
    assert isinstance(env.unwrapped, TrackingEnv)
    check_env(env.unwrapped)
    check_env(gymnasium.make("eeso/Tracking-v0", scenario=RANDOM, observe_eeso=True).unwrapped)


@pytest.mark.slow
def test_controller_through_info_reproduces_eeso_run() -> None:
    """The paper episode driven by eeso.Controller gives eeso run's metrics (rms to 1e-9)."""
    sc = eeso.load_scenario()
    env = gymnasium.make("eeso/Tracking-v0")
    _, info = env.reset()
    assert info["t"] == 0.0
    np.testing.assert_array_equal(info["measured_pose"], [3.0, 1.0, 0.0])
    np.testing.assert_allclose(info["reference"], [5.0, 0.0, 0.0, 5.0, -5.0, 0.0], atol=1e-12)
    last = drive(env, eeso.Controller.from_scenario(sc), info)
    expected = eeso.simulate(sc).metrics
    got = last["metrics"]
    assert abs(got["rms_error"] / expected["rms_error"] - 1.0) < 1e-9
    for name, value in expected.items():
        if name != "disturbance_estimate_rms_error":  # the env's controller reports no estimate
            assert close(got[name], value), name
    assert got["disturbance_estimate_rms_error"] is None
    assert last["t"] == pytest.approx(20.0)


def test_observed_eeso_with_noise_delay_and_random_disturbances() -> None:
    """Seeded episode on a noisy, delayed scenario: every metric of eeso.simulate on the
    episode's scenario, the observed state equal to the Controller's."""
    env = TrackingEnv(RANDOM, observe_eeso=True)
    obs, info = env.reset(seed=11)
    sc = env.episode_scenario
    assert sc.sensor.seed != 0 and sc.disturbance.w[0].seed != 7  # seeds from reset's seed
    ctrl = eeso.Controller.from_scenario(sc)
    ctrl.reset(info["t"], info["measured_pose"], info["reference"])
    gap = 0.0
    while True:
        gap = max(gap, float(np.max(np.abs(obs[12:] - ctrl.z))))
        tau = ctrl.step(info["t"], info["measured_pose"], info["reference"])
        obs, _, terminated, truncated, info = env.step(np.array(tau))
        if terminated or truncated:
            break
    assert gap < 1e-12
    expected = eeso.simulate(sc).metrics
    for name, value in expected.items():
        assert close(info["metrics"][name], value), name


def test_observation_reward_and_clipping_by_hand() -> None:
    """Observation elements, the reward of one step and the action bound, against the trace
    of run_external with the same constant torques and the model's formulas."""
    sc = eeso.load_scenario(overrides=SHORT)
    env = TrackingEnv(SHORT, torque_penalty=0.01)
    assert env.action_space.high.tolist() == [DEFAULT_TORQUE_BOUND] * 2
    obs, info = env.reset()
    x, y, phi = 3.0, 1.0, 0.0
    px, py = heading_point(x, y, phi, 1.0)
    np.testing.assert_allclose(obs[:4], [x, y, math.cos(phi), math.sin(phi)])
    np.testing.assert_allclose(obs[4:10], info["reference"])
    np.testing.assert_allclose(obs[10:], [px - 5.0, py - 0.0], atol=1e-12)

    class Const:
        def reset(self, *a):  # type: ignore[no-untyped-def]
            pass

        def step(self, *a):  # type: ignore[no-untyped-def]
            return DEFAULT_TORQUE_BOUND, -DEFAULT_TORQUE_BOUND

    trace = run_external(sc, Const())
    _, reward, _, _, info = env.step(np.array([1e6, -1e6]))  # clipped to the bound
    hx, hy = heading_point(*trace.state[1, :3], 1.0)
    e1 = math.hypot(hx - trace.reference[1, 0], hy - trace.reference[1, 1])
    assert reward == pytest.approx(-e1 - 0.01 * 2 * DEFAULT_TORQUE_BOUND**2, rel=1e-12)
    assert info["t"] == pytest.approx(sc.sample_period)
    while True:
        _, _, terminated, truncated, info = env.step(np.array([1e6, -1e6]))
        if terminated or truncated:
            break
    assert truncated and not terminated
    assert info["metrics"]["max_torque"] == DEFAULT_TORQUE_BOUND
    assert close(info["metrics"]["rms_error"], trace.metrics["rms_error"])
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(2))


def test_scenario_torque_limit_is_the_action_bound_and_the_rate_limit_applies() -> None:
    env = TrackingEnv({**SHORT, "actuator.torque_limit": 7.5})
    assert env.action_space.low.tolist() == [-7.5, -7.5]
    # rate limit 1000 N m/s at Ts = 1 ms: at most 1 N m per sample, both wheels scaled alike
    env = TrackingEnv({**SHORT, "actuator.torque_rate_limit": 1000.0})
    env.reset()
    env.step(np.array([4.0, -2.0]))  # applied: (1, -0.5)
    env.step(np.array([4.0, -2.0]))  # applied: (2, -1)
    while True:
        _, _, terminated, truncated, info = env.step(np.array([4.0, -2.0]))
        if terminated or truncated:
            break
    assert info["metrics"]["max_torque"] == pytest.approx(4.0)
    assert info["metrics"]["control_energy"] == pytest.approx(
        0.001 * (1.25 + 5.0 + 11.25 + 20.0 * (300 - 3)), rel=1e-12
    )


def test_divergence_terminates() -> None:
    keys = {**SHORT, "simulation.divergence_threshold": 2.3}
    env = TrackingEnv(keys, divergence_penalty=5.0)
    env.reset()
    steps = 0
    while True:
        _, reward, terminated, truncated, info = env.step(np.array([-100.0, 100.0]))
        steps += 1
        if terminated or truncated:
            break
    assert terminated and not truncated
    assert reward == pytest.approx(-2.3 - 5.0)
    assert info["metrics"]["diverged"] is True
    assert info["metrics"]["diverged_at"] == pytest.approx((steps - 1) * 0.001)


def test_seeding_is_deterministic() -> None:
    def run(seed):  # type: ignore[no-untyped-def]
        env = TrackingEnv(RANDOM)
        rng = np.random.default_rng(0)
        out = [env.reset(seed=seed)[0]]
        for _ in range(300):
            out.append(env.step(rng.uniform(-20, 20, 2))[0])
        out.append(env.reset()[0])  # the next episode's seeds come from the same generator
        for _ in range(50):
            out.append(env.step(np.zeros(2))[0])
        return np.array(out)

    a, b, c = run(4), run(4), run(5)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a[:300], c[:300])
    assert not np.array_equal(a[1:51], a[302:352])  # a new episode, new noise
    # never seeded: the scenario's own seeds, as eeso run
    env = TrackingEnv(RANDOM)
    env.reset()
    assert env.episode_scenario == eeso.load_scenario(overrides=RANDOM)


@pytest.mark.parametrize(
    ("n", "plant"), [(4, "ideal"), (40, "ideal"), (40, "motor")]
)  # 40: two blocks of robots, stepped in parallel; the motor plant keeps its drives' states
def test_vector_env_matches_single_envs(n: int, plant: str) -> None:
    """Gymnasium's make_vec route, next-step autoreset and the metrics of ended robots,
    against single environments stepped by hand (a consistency check; the single env is
    checked against the simulator above)."""
    keys = {**RANDOM, "simulation.duration": 0.2, "simulation.steady_state_from": 0.1,
            "simulation.divergence_threshold": 2.3, "plant.type": plant}  # fmt: skip
    envs = gymnasium.make_vec(
        "eeso/Tracking-v0", num_envs=n, vectorization_mode="vector_entry_point",
        scenario=keys, observe_eeso=True,
    )  # fmt: skip
    assert isinstance(envs, TrackingVectorEnv)
    singles = [TrackingEnv(keys, observe_eeso=True) for _ in range(n)]
    obs, info = envs.reset(seed=20)
    for i, env in enumerate(singles):
        o, inf = env.reset(seed=20 + i)
        np.testing.assert_array_equal(obs[i], o)
        np.testing.assert_array_equal(info["reference"][i], inf["reference"])
    rng = np.random.default_rng(2)
    pending = [False] * n
    ended = terminated_seen = 0
    for _ in range(450):
        actions = rng.uniform(-60.0, 60.0, (n, 2))
        actions[0] = [-100.0, 100.0]  # robot 0 spins until its heading point diverges
        actions[n - 1] = [100.0, -100.0]  # and the last (of the second block)
        obs, reward, term, trunc, info = envs.step(actions)
        for i, env in enumerate(singles):
            if pending[i]:
                o, inf = env.reset()
                r, te, tr = 0.0, False, False
                pending[i] = False
            else:
                o, r, te, tr, inf = env.step(actions[i])
            np.testing.assert_array_equal(obs[i], o)
            assert (reward[i], term[i], trunc[i]) == (r, te, tr)
            assert info["t"][i] == inf["t"]
            np.testing.assert_array_equal(info["measured_pose"][i], inf["measured_pose"])
            if te or tr:
                pending[i] = True
                ended += 1
                terminated_seen += te
                assert info["_metrics"][i]
                for name, value in inf["metrics"].items():
                    got = info["metrics"][name][i]
                    assert (value is None and np.isnan(got)) or got == value, name
            else:
                assert "_metrics" not in info or not info["_metrics"][i]
    assert ended >= n and terminated_seen >= 2


def test_motor_plant_episode_is_run_external_bit_for_bit() -> None:
    """The motor-driven plant in the environment: eeso.Controller's episode has the metrics
    and the poses of run_external on the same scenario (the same torques, the same plant)."""
    keys = {**RANDOM, "plant.type": "motor", "plant.voltage": 30.0}
    env = TrackingEnv(keys)
    _, info = env.reset(seed=3)
    sc = env.episode_scenario
    last = drive(env, eeso.Controller.from_scenario(sc), info)
    expected = run_external(sc, eeso.Controller.from_scenario(sc)).metrics
    for name, value in expected.items():
        assert last["metrics"][name] == value, name
    rigid = run_external(eeso.with_overrides(sc, {"plant.type": "ideal", "plant.voltage": None}),
                         eeso.Controller.from_scenario(sc)).metrics  # fmt: skip
    assert last["metrics"]["rms_error"] != rigid["rms_error"]  # the drives were there


@pytest.mark.parametrize("fresh", [True, False])  # new output arrays, or overwritten
def test_fleet_leaves_an_ended_robot_as_it_was(fresh: bool) -> None:
    """A robot whose episode ended and that is not started again is not touched by the
    steps of the others (its block is computed whole; its column is put back)."""
    keys = {"simulation.duration": 0.05, "simulation.steady_state_from": 0.0,
            "simulation.divergence_threshold": 2.3}  # fmt: skip
    n = 40
    fleet = Fleet(eeso.load_scenario(overrides=keys), n)
    fleet.start(range(n), [None] * n)
    fleet.advance(np.zeros((n, 2)))
    spin = np.zeros((n, 2))
    spin[3] = [-100.0, 100.0]
    while not fleet.terminated[3]:
        assert fleet.advance(spin) in (0, 1)
    column, obs, reward = fleet.column(3), fleet.obs[3].copy(), fleet.reward[3]
    others = [i for i in range(n) if i != 3]
    for _ in range(5):
        fleet.start(others[:1], [None])  # robots start and step around it
        fleet.advance(np.ones((n, 2)), fresh=fresh)
        np.testing.assert_array_equal(fleet.column(3), column)
        np.testing.assert_array_equal(fleet.obs[3], obs)
        assert fleet.reward[3] == reward and fleet.terminated[3]
    with pytest.raises(ValueError, match="action must be finite"):
        fleet.advance(np.full((n, 2), np.nan))
    np.testing.assert_array_equal(fleet.column(3), column)


def test_vector_env_hands_out_new_arrays() -> None:
    """What a step returns is not changed by the next step (Gymnasium's copy convention)."""
    envs = TrackingVectorEnv(40, SHORT)
    first = envs.reset(seed=0)
    kept = [first[0].copy(), {k: v.copy() for k, v in first[1].items()}]
    out = envs.step(np.ones((40, 2)))
    outs = [out[0].copy(), out[1].copy(), out[2].copy(), out[3].copy()]
    infos = {k: v.copy() for k, v in out[4].items()}
    again = envs.step(np.full((40, 2), 2.0))
    np.testing.assert_array_equal(first[0], kept[0])
    for k, v in kept[1].items():
        np.testing.assert_array_equal(first[1][k], v)
    for got, was in zip(out[:4], outs, strict=True):
        np.testing.assert_array_equal(got, was)
    for k, v in infos.items():
        np.testing.assert_array_equal(out[4][k], v)
    assert not np.array_equal(again[0], out[0]) and again[4]["t"][0] > out[4]["t"][0]


def test_render_draws_robot_and_reference() -> None:
    from matplotlib.colors import to_rgb

    from eeso.gym.render import REFERENCE_COLOR, ROBOT_COLOR, SIZE_PX

    env = gymnasium.make("eeso/Tracking-v0", scenario=SHORT, render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(50):
        env.step(np.array([5.0, 4.0]))
    frame = env.render()
    assert frame.shape == (SIZE_PX, SIZE_PX, 3) and frame.dtype == np.uint8
    renderer = env.unwrapped.renderer
    trail = np.asarray(renderer.trail.get_xydata())
    assert trail.shape == (51, 2)
    x, y, phi = env.unwrapped.fleet.true_pose(0)
    np.testing.assert_allclose(trail[-1], heading_point(x, y, phi, 1.0))
    for color in (ROBOT_COLOR, REFERENCE_COLOR):
        rgb = np.round(np.array(to_rgb(color)) * 255)
        assert np.any(np.all(np.abs(frame.astype(float) - rgb) <= 2, axis=-1)), color
    env.close()


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="scenario"):
        TrackingEnv(42)
    with pytest.raises(ValueError, match="torque_penalty"):
        TrackingEnv(SHORT, torque_penalty=-1.0)
    with pytest.raises(ValueError, match="render_mode"):
        TrackingEnv(SHORT, render_mode="human")
    with pytest.raises(ValueError, match="num_envs"):
        TrackingVectorEnv(0, SHORT)
    env = TrackingEnv(SHORT)
    env.reset()
    with pytest.raises(ValueError, match="action"):
        env.step(np.zeros(3))
    with pytest.raises(ValueError, match="action"):
        env.step(np.array([np.nan, 0.0]))


def eeso_law(sc):  # type: ignore[no-untyped-def]
    """The EESO's law written on the observation (U = -k_p e - k_d z2 - z3, tau = Pi^-1 U)."""
    kp, kd = sc.controller.kp, sc.controller.kd
    m, j, r, R, l = (getattr(sc.robot, k) for k in ("m", "j", "r", "R", "l"))

    def act(obs):  # type: ignore[no-untyped-def]
        ux = -kp * obs[10] - kd * obs[14] - obs[16]
        uy = -kp * obs[11] - kd * obs[15] - obs[17]
        return apply_pi_inverse(math.atan2(obs[3], obs[2]), ux, uy, m, j, r, R, l)

    return act


def test_policy_controller_is_the_env_seen_from_a_controller() -> None:
    """The EESO's law as a policy on the observation: in the environment it tracks as the
    built-in EESO does; as a PolicyController on run_external it gives the env's metrics."""
    keys = {"simulation.duration": 6.0}
    sc = eeso.load_scenario(overrides=keys)
    act = eeso_law(sc)
    env = TrackingEnv(keys, observe_eeso=True)
    obs, _ = env.reset()
    while True:
        obs, _, terminated, truncated, info = env.step(np.array(act(obs)))
        if terminated or truncated:
            break
    in_env = info["metrics"]["rms_error"]
    assert in_env == pytest.approx(eeso.simulate(sc).metrics["rms_error"], rel=1e-9)
    outside = run_external(sc, PolicyController(act, sc, observe_eeso=True)).metrics
    assert outside["rms_error"] == pytest.approx(in_env, rel=1e-9)
