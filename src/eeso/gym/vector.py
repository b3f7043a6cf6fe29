"""``num_envs`` copies of ``eeso/Tracking-v0`` stepped by one call of compiled code per step.

``gymnasium.make_vec("eeso/Tracking-v0", num_envs=N, vectorization_mode="vector_entry_point")``
builds a :class:`TrackingVectorEnv`: the robots are the columns of the sampled loop's work
arrays (in blocks, stepped where they lie) and every :meth:`~TrackingVectorEnv.step` is one call of
:func:`eeso.gym.plant_steps.step_robots` (over the cores when there are more robots than one
block, as :func:`eeso.simulate_batch` does; ``parallel=False`` keeps it on one core). Each robot
is exactly :class:`eeso.gym.TrackingEnv` (same observation, reward, ending, ``info``),
with Gymnasium's default autoreset: the step after an episode ends resets that robot (its
action is ignored; reward 0, not terminated, not truncated).

Seeding follows Gymnasium's vector convention: ``reset(seed=s)`` seeds robot ``i`` with
``s + i`` (or ``seed[i]`` for a list), so robot ``i`` sees the episodes of a single
environment reset with ``seed=s + i``; never seeded, every robot uses the scenario's seeds.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from eeso._types import FloatArray
from eeso.gym.env import action_space, check_action, observation_space, resolve_scenario
from eeso.gym.fleet import Fleet
from eeso.metrics import BOOL_METRICS, METRIC_NAMES
from eeso.scenario import Scenario

MAX_ENVS = 10**6
"""Most robots of one vector environment.

Its work arrays take about 2 kB per robot (2 GB at the limit); random inputs (sensor noise,
OU disturbances) add each robot's input segment, about 75 kB at one RK4 step per sample.
"""


class TrackingVectorEnv(VectorEnv[FloatArray, FloatArray, FloatArray]):
    """``num_envs`` robots tracking the scenario's reference (see the module docstring).

    Parameters
    ----------
    num_envs : int
        Number of robots, >= 1.
    scenario, observe_eeso, torque_penalty, divergence_penalty
        As for :class:`eeso.gym.TrackingEnv`.
    parallel : bool or None
        Step the robots in parallel over the cores. Each step ends at a barrier, so this
        pays when cores are idle and costs when other processes hold them. None (the
        default): parallel for more than one block of robots (32), as
        :func:`eeso.simulate_batch`.
    render_mode : None
        The vector environment does not render (render one robot with a
        :class:`~eeso.gym.TrackingEnv`).

    Examples
    --------
    >>> import gymnasium, numpy as np, eeso.gym
    >>> envs = gymnasium.make_vec("eeso/Tracking-v0", num_envs=4,
    ...     vectorization_mode="vector_entry_point", scenario={"simulation.duration": 6.0})
    >>> obs, info = envs.reset(seed=0)
    >>> obs.shape, info["reference"].shape
    ((4, 12), (4, 6))
    >>> obs, reward, terminated, truncated, info = envs.step(np.zeros((4, 2)))
    >>> info["t"].tolist()
    [0.001, 0.001, 0.001, 0.001]
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int = 1,
        scenario: Any = None,
        *,
        observe_eeso: bool = False,
        torque_penalty: float = 0.0,
        divergence_penalty: float = 0.0,
        parallel: bool | None = None,
        render_mode: str | None = None,
    ) -> None:
        if (
            isinstance(num_envs, bool)
            or not isinstance(num_envs, (int, np.integer))
            or not 1 <= num_envs <= MAX_ENVS
        ):
            raise ValueError(f"num_envs must be an integer in [1, {MAX_ENVS}]; got {num_envs!r}")
        if render_mode is not None:
            raise ValueError(
                f"render_mode must be None for the vector environment; got {render_mode!r} "
                "(render one robot with gymnasium.make('eeso/Tracking-v0', render_mode='rgb_array'))"
            )
        self.num_envs = int(num_envs)
        self.render_mode = None
        self.scenario = resolve_scenario(scenario)
        self.fleet = Fleet(
            self.scenario,
            self.num_envs,
            observe_eeso=observe_eeso,
            torque_penalty=torque_penalty,
            divergence_penalty=divergence_penalty,
            parallel=parallel,
        )
        self.single_action_space = action_space(self.fleet.bound)
        self.single_observation_space = observation_space(self.fleet.observe)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self._rngs: list[np.random.Generator | None] = [None] * self.num_envs
        self._autoreset = np.zeros(self.num_envs, dtype=np.bool_)  # ended at the last step
        self._n_ended = 0  # how many
        self._every = np.ones(self.num_envs, dtype=np.bool_)
        self._started = False

    def episode_scenario(self, i: int) -> Scenario:
        """The scenario of robot ``i``'s current episode with its seeds written in."""
        return self.fleet.episode_scenario(i)

    def _seeds(self, robots: Any) -> list[Any]:
        return [
            None if self._rngs[i] is None else self.fleet.draw_seeds(self._rngs[i])  # type: ignore[arg-type]
            for i in robots
        ]

    def _infos(self) -> dict[str, Any]:
        f = self.fleet  # its arrays are new at every sample: no copies needed
        every = self._every.copy()  # one mask for the three (all set)
        return {
            "t": f.times,
            "_t": every,
            "measured_pose": f.pose,
            "_measured_pose": every,
            "reference": f.ref,
            "_reference": every,
        }

    def reset(
        self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[FloatArray, dict[str, Any]]:
        """Start every robot's episode.

        ``seed`` is an int (robot ``i`` gets ``seed + i``), a list of ``num_envs`` ints or
        None (keep each robot's generator).
        """
        if isinstance(seed, (list, tuple)):
            if len(seed) != self.num_envs:
                raise ValueError(
                    f"seed: a list needs num_envs = {self.num_envs} seeds; got {len(seed)}"
                )
            seeds: list[int | None] = list(seed)
        else:
            seeds = [None if seed is None else seed + i for i in range(self.num_envs)]
        super().reset(seed=seeds[0] if seed is not None else None)
        for i, s in enumerate(seeds):
            if s is not None:
                self._rngs[i] = seeding.np_random(int(s))[0]
        robots = range(self.num_envs)
        self.fleet.start(robots, self._seeds(robots))
        self.fleet.advance(np.zeros((self.num_envs, 2)))
        self._n_ended = 0
        self._started = True
        return self.fleet.obs, self._infos()

    def step(
        self, actions: Any
    ) -> tuple[FloatArray, FloatArray, np.ndarray, np.ndarray, dict[str, Any]]:
        """One sample of every robot; the robots whose episode ended last step start over."""
        if not self._started:
            raise RuntimeError("step() before the first reset(): call reset()")
        a = check_action(actions, (self.num_envs, 2))
        f = self.fleet
        if self._n_ended:
            again = np.flatnonzero(self._autoreset)
            f.start(again.tolist(), self._seeds(again))
        self._n_ended = f.advance(a)
        infos = self._infos()
        if self._n_ended:  # those restarted above are not among them: reset clears the flags
            self._autoreset = f.terminated | f.truncated
            infos["metrics"] = self._metrics(np.flatnonzero(self._autoreset))
            infos["_metrics"] = self._autoreset.copy()
        return f.obs, f.reward, f.terminated, f.truncated, infos

    def _metrics(self, robots: np.ndarray) -> dict[str, np.ndarray]:
        """The ended robots' metrics as Gymnasium's vector ``info`` arrays.

        One per metric (NaN where undefined or not ended) with its ``_name`` mask.
        """
        out: dict[str, np.ndarray] = {}
        mask = np.zeros(self.num_envs, dtype=np.bool_)
        mask[robots] = True
        for name in METRIC_NAMES:
            dtype = np.bool_ if name in BOOL_METRICS else np.float64
            out[name] = np.zeros(self.num_envs, dtype=dtype)
            if dtype is np.float64:
                out[name][:] = np.nan
            out["_" + name] = mask.copy()
        for i in robots:
            for name, value in self.fleet.metrics(int(i)).items():
                if name in out and value is not None:
                    out[name][i] = value
        return out


__all__ = ["TrackingVectorEnv"]
