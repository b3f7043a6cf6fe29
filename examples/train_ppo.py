"""Train a small PPO policy on eeso/Tracking-v0 and evaluate it on the paper scenario.

Needs the ``rl`` extra (``pip install "eeso[rl]"``: Gymnasium, Stable-Baselines3, PyTorch);
not run by the test suite.

    python examples/train_ppo.py --minutes 5 --out ppo_tracking.zip   # train, then evaluate
    python examples/train_ppo.py --evaluate ppo_tracking.zip          # evaluate a saved model

Training runs on episodes of ``--train-duration`` seconds of the paper scenario (the
robot starts from a random pose near the reference each episode), with the EESO's
estimates in the observation and the actions scaled to ``[-1, 1]``. The evaluation is
the full paper episode (20 s from (3, 1, 0)) through :class:`eeso.gym.PolicyController`
on :func:`eeso.sim.external.run_external`: the same loop ``eeso run`` simulates, printed
beside the EESO's metrics.

The module's :data:`policy` is the trained controller with the signature that
``eeso bench --policy examples/train_ppo.py:policy`` evaluates: ``policy(t, measured_pose,
reference) -> (tau_r, tau_l)`` with ``policy.reset(t0, measured_pose, reference)``; it loads
the model named by the environment variable ``EESO_PPO_MODEL`` (default
``ppo_tracking.zip``) at its first reset.
"""

from __future__ import annotations

import argparse
import os
import time
from typing import Any

import gymnasium
import numpy as np

import eeso
import eeso.gym
from eeso.gym import PolicyController
from eeso.sim.external import run_external

OBSERVE_EESO = True
MODEL_ENV = "EESO_PPO_MODEL"


class RandomStart(gymnasium.Wrapper):  # type: ignore[type-arg]
    """Each episode a new scenario: the paper's, from a start drawn near the reference."""

    def __init__(self, duration: float, seed: int) -> None:
        self.duration = duration
        self.rng = np.random.default_rng(seed)
        super().__init__(self._make())

    def _make(self) -> gymnasium.Env:  # type: ignore[type-arg]
        x, y = self.rng.uniform(3.0, 6.0), self.rng.uniform(-1.5, 1.5)
        keys = {
            "simulation.duration": self.duration,
            "simulation.steady_state_from": self.duration / 2,
            "initial.x": x,
            "initial.y": y,
            "initial.phi": self.rng.uniform(-0.5, 2.0),
        }
        return gymnasium.make(
            "eeso/Tracking-v0", scenario=keys, observe_eeso=OBSERVE_EESO, divergence_penalty=100.0
        )

    def reset(self, **kwargs: Any) -> Any:
        self.env = self._make()
        return self.env.reset(**kwargs)


def scaled(env: gymnasium.Env) -> gymnasium.Env:  # type: ignore[type-arg]
    """Actions in [-1, 1] (PPO's Gaussian starts at unit scale)."""
    return gymnasium.wrappers.RescaleAction(env, -1.0, 1.0)


def train(minutes: float, duration: float, out: str, n_envs: int) -> Any:
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    class Deadline(BaseCallback):
        def __init__(self, seconds: float) -> None:
            super().__init__()
            self.end = time.monotonic() + seconds

        def _on_step(self) -> bool:
            return time.monotonic() < self.end

    venv = DummyVecEnv(
        [lambda rank=rank: scaled(RandomStart(duration, rank)) for rank in range(n_envs)]
    )
    venv = VecNormalize(venv, norm_obs=True, norm_reward=True, gamma=0.995)
    model = PPO(
        "MlpPolicy", venv, n_steps=1024, batch_size=256, gamma=0.995, learning_rate=3e-4,
        policy_kwargs={"net_arch": [64, 64]}, verbose=0, seed=0,
    )  # fmt: skip
    t0 = time.monotonic()
    model.learn(total_timesteps=10**9, callback=Deadline(60.0 * minutes))
    print(f"trained {model.num_timesteps} steps in {time.monotonic() - t0:.0f} s")
    model.save(out)
    venv.save(out + ".norm.pkl")
    return model


class TrainedPolicy:
    """A saved PPO model (and its observation normalisation) as a controller."""

    def __init__(self, path: str | None = None, scenario: Any = None) -> None:
        self.path = path
        self.scenario = scenario or eeso.load_scenario()
        self._controller: PolicyController | None = None

    def _load(self) -> PolicyController:
        import pickle

        from stable_baselines3 import PPO

        path = self.path or os.environ.get(MODEL_ENV, "ppo_tracking.zip")
        model = PPO.load(path, device="cpu")
        with open(path + ".norm.pkl", "rb") as fh:
            norm = pickle.load(fh)
        controller = PolicyController(lambda obs: obs, self.scenario, observe_eeso=OBSERVE_EESO)

        def act(obs: np.ndarray) -> np.ndarray:
            a, _ = model.predict(norm.normalize_obs(obs[None]), deterministic=True)
            return np.clip(a[0], -1.0, 1.0) * controller.bound  # from [-1, 1] back to N m

        controller.act = act
        return controller

    def reset(self, t0: float, measured_pose: Any, reference: Any) -> None:
        if self._controller is None:
            self._controller = self._load()
        self._controller.reset(t0, measured_pose, reference)

    def __call__(self, t: float, measured_pose: Any, reference: Any) -> tuple[float, float]:
        if self._controller is None:
            self.reset(t, measured_pose, reference)
        assert self._controller is not None
        return self._controller(t, measured_pose, reference)

    step = __call__


#: the trained policy, for ``eeso bench --policy examples/train_ppo.py:policy``
policy = TrainedPolicy()


def evaluate(path: str) -> None:
    sc = eeso.load_scenario()
    learned = run_external(sc, TrainedPolicy(path, sc)).metrics
    reference = eeso.simulate(sc).metrics
    print(f"{'metric':<22} {'PPO':>12} {'EESO':>12}")
    for name in ("rms_error", "max_error", "final_error", "max_torque", "diverged", "converged"):
        print(f"{name:<22} {learned[name]!s:>12.12} {reference[name]!s:>12.12}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--minutes", type=float, default=5.0, help="training wall time")
    parser.add_argument("--train-duration", type=float, default=2.0, help="episode length [s]")
    parser.add_argument("--n-envs", type=int, default=4)
    parser.add_argument("--out", default="ppo_tracking.zip")
    parser.add_argument("--evaluate", default=None, metavar="MODEL", help="only evaluate MODEL")
    args = parser.parse_args()
    if args.evaluate is None:
        train(args.minutes, args.train_duration, args.out, args.n_envs)
    evaluate(args.evaluate or args.out)


if __name__ == "__main__":
    main()
