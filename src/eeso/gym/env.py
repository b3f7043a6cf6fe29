"""``eeso/Tracking-v0``: the sampled closed loop of ``eeso run`` with the policy as controller.

One step is one controller sample (period ``controller.sample_period``, default
``simulation.dt``). The plant, its disturbances, the sensor's noise, bias and delay, and the
metrics are those of ``eeso run``; the controller is the agent.

Action
    The wheel torques ``(tau_r, tau_l)`` [N m], held over the sample, each clipped to
    ``[-b, b]`` with ``b = actuator.torque_limit`` (or :data:`DEFAULT_TORQUE_BOUND` when the
    scenario sets none); then the scenario's ``actuator.torque_rate_limit`` (against the
    torque held over the last sample), as ``eeso bench --policy`` applies it to a policy.
    The wheel-speed limit is not applied: a pose measurement does not tell the wheel speeds.

Observation (``float64``), from what a controller measures at the sample
    ====  ===========================================================================
    0-1   measured position ``x, y`` [m] (noise, bias and delay included)
    2-3   ``cos(phi), sin(phi)`` of the measured heading
    4-9   the reference ``r_x, r_y, r_x', r_y', r_x'', r_y''`` [m, m/s, m/s^2]
    10-11 measured tracking error ``e = p_meas - r`` [m] (heading point of the
          measured pose at the controller model's look-ahead ``l``)
    12-17 with ``observe_eeso=True``: the EESO's state ``z1x, z1y, z2x, z2y, z3x, z3y``
          that its law would use at this sample (the scenario's observer gains, told
          the applied torques; ``z1`` starts at the first measured error)
    ====  ===========================================================================

Reward
    ``-|p - r| - torque_penalty (tau_r^2 + tau_l^2)`` with ``|p - r|`` the true tracking
    error (the quantity the metrics score) at the next sample, or at this sample on the
    last step; on the step that diverges ``|p - r|`` counts as the divergence threshold and
    ``divergence_penalty`` is subtracted as well.

Episode end
    ``terminated`` when the run diverges (``|p - r|`` reaches
    ``simulation.divergence_threshold``), ``truncated`` at the sample ``t = duration``
    (``duration / Ts + 1`` steps, as many samples as ``eeso run`` records).

``info`` (at the reset and after every step)
    ``t``, ``measured_pose`` (``x, y, phi``) and ``reference`` (6, in the order above) of
    the sample the next action is for (of the last sample once the episode has ended);
    at the end also ``metrics``: what ``eeso run --json`` prints for the same run (the
    disturbance-estimate error is ``None`` unless ``observe_eeso``).

Seeding
    Until the environment is first seeded, episodes use the scenario's own seeds
    (``sensor.seed`` and the OU disturbances' ``seed``): an episode is then exactly
    ``eeso run`` on the scenario with the policy as controller. ``reset(seed=s)`` draws the
    episode's seeds from a generator seeded with ``s``, and each later ``reset()`` draws
    fresh ones from it: one seed, one sequence of episodes.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from eeso._types import FloatArray
from eeso.gym import kernel as K
from eeso.gym.fleet import DEFAULT_TORQUE_BOUND, Fleet
from eeso.scenario import Scenario, load_scenario


def resolve_scenario(scenario: Any) -> Scenario:
    """The scenario the environment runs.

    ``None`` (the paper scenario), a TOML path, a mapping of dotted overrides on the paper
    scenario, or a :class:`Scenario`.
    """
    if scenario is None:
        return load_scenario()
    if isinstance(scenario, Scenario):
        return scenario
    if isinstance(scenario, (str, os.PathLike)):
        return load_scenario(Path(scenario))
    if isinstance(scenario, Mapping):
        return load_scenario(overrides=dict(scenario))
    raise ValueError(
        "scenario must be None (the paper scenario), a TOML path, a mapping of dotted "
        f"overrides or a Scenario; got {type(scenario).__name__}"
    )


def observation_space(observe_eeso: bool) -> spaces.Box:
    """The observation space (elements as in the module docstring)."""
    n = K.N_OBS_BASE + (6 if observe_eeso else 0)
    low = np.full(n, -np.inf)
    high = np.full(n, np.inf)
    low[2:4], high[2:4] = -1.0, 1.0
    return spaces.Box(low, high, dtype=np.float64)


def action_space(bound: float) -> spaces.Box:
    """The action space: both wheel torques in ``[-bound, bound]`` [N m]."""
    return spaces.Box(-bound, bound, shape=(2,), dtype=np.float64)


def check_action(action: Any, shape: tuple[int, ...]) -> FloatArray:
    """``action`` as a C-ordered float64 array of ``shape``; ValueError naming it otherwise.

    Finiteness is checked by the compiled step before it changes anything
    (:meth:`eeso.gym.fleet.Fleet.advance`). Only real numbers are taken: strings, complex
    numbers, booleans and objects are refused rather than converted.
    """
    try:
        raw = action if isinstance(action, np.ndarray) else np.asarray(action)
    except (TypeError, ValueError):
        raw = np.asarray(None)
    mixed = isinstance(action, list | tuple) and any(
        isinstance(v, str | bytes | bool | np.bool_) for v in action
    )  # NumPy would read [1.0, True] as two numbers
    if mixed or raw.dtype.kind not in "iuf":
        raise ValueError(
            f"action must be {shape} real numbers (tau_r, tau_l per robot); got "
            f"{type(action).__name__} of {raw.dtype}"
        )
    a = np.ascontiguousarray(raw, dtype=np.float64)
    if a.shape != shape:
        raise ValueError(f"action must have shape {shape} (tau_r, tau_l per robot); got {a.shape}")
    return a


class TrackingEnv(gym.Env[FloatArray, FloatArray]):
    """Track the scenario's reference with the wheel torques (see the module docstring).

    Parameters
    ----------
    scenario : None, str, os.PathLike, mapping or Scenario
        The paper scenario (None), a TOML file, dotted overrides on the paper scenario
        (``{"sensor.noise_std": [0.01, 0.01, 0.0]}``) or a validated scenario; ideal plant.
    observe_eeso : bool
        Add the EESO's state to the observation.
    torque_penalty : float
        Weight of ``tau_r^2 + tau_l^2`` in the reward [1/(N m)^2 per m], >= 0.
    divergence_penalty : float
        Subtracted from the reward of the step that diverges, >= 0.
    render_mode : {None, "rgb_array"}
        ``"rgb_array"``: :meth:`render` returns the robot and the reference as an image.

    Examples
    --------
    >>> import gymnasium, eeso.gym
    >>> env = gymnasium.make("eeso/Tracking-v0", scenario={"simulation.duration": 6.0})
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, info["t"], info["reference"][:2].tolist()
    ((12,), 0.0, [5.0, 0.0])
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(
        self,
        scenario: Any = None,
        *,
        observe_eeso: bool = False,
        torque_penalty: float = 0.0,
        divergence_penalty: float = 0.0,
        render_mode: str | None = None,
    ) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array'; got {render_mode!r}")
        self.scenario = resolve_scenario(scenario)
        self.fleet = Fleet(
            self.scenario,
            1,
            observe_eeso=observe_eeso,
            torque_penalty=torque_penalty,
            divergence_penalty=divergence_penalty,
        )
        self.render_mode = render_mode
        self.action_space = action_space(self.fleet.bound)  # type: ignore[assignment]
        self.observation_space = observation_space(self.fleet.observe)  # type: ignore[assignment]
        self._seeded = False
        self._ended = True
        self._started = False
        self.renderer: Any = None
        self._trail: list[tuple[float, float]] = []

    @property
    def episode_scenario(self) -> Scenario:
        """The scenario of the current episode with its seeds written in."""
        return self.fleet.episode_scenario(0)

    def _info(self) -> dict[str, Any]:
        f = self.fleet
        return {
            "t": float(f.times[0]),
            "measured_pose": f.pose[0].copy(),
            "reference": f.ref[0].copy(),
        }

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[FloatArray, dict[str, Any]]:
        """Start an episode at ``t = 0``; returns the first observation and ``info``."""
        super().reset(seed=seed)
        self._seeded = self._seeded or seed is not None
        seeds = self.fleet.draw_seeds(self.np_random) if self._seeded else None
        self.fleet.start([0], [seeds])
        self.fleet.advance(np.zeros((1, 2)), fresh=False)
        self._ended, self._started = False, True
        self._trail = [self._heading_point()]
        return self.fleet.obs[0].copy(), self._info()

    def step(self, action: Any) -> tuple[FloatArray, float, bool, bool, dict[str, Any]]:
        """Apply ``action`` over one sample; returns ``obs, reward, terminated, truncated, info``."""
        if self._ended:
            raise RuntimeError(
                "step() after the episode ended (or before the first reset): call reset()"
            )
        f = self.fleet
        f.advance(check_action(action, (2,))[None], fresh=False)  # its values are copied
        terminated, truncated = bool(f.terminated[0]), bool(f.truncated[0])
        info = self._info()
        if terminated or truncated:
            info["metrics"] = f.metrics(0)
            self._ended = True
        elif self.render_mode is not None:
            self._trail.append(self._heading_point())
        return f.obs[0].copy(), float(f.reward[0]), terminated, truncated, info

    def _heading_point(self) -> tuple[float, float]:
        from eeso.model import heading_point

        x, y, phi = self.fleet.true_pose(0)
        px, py = heading_point(x, y, phi, float(self.fleet.plan.robot.l))
        return float(px), float(py)

    def render(self) -> FloatArray | None:  # type: ignore[override]
        """The robot at its true pose, its path so far and the reference, as an image.

        An ``(H, W, 3)`` ``uint8`` array (``render_mode="rgb_array"``; None otherwise).
        """
        if self.render_mode is None:
            return None
        from eeso.gym.render import Renderer

        if self.renderer is None:
            self.renderer = Renderer(self.fleet.plan, self.scenario.robot.build())
        pose = self.fleet.true_pose(0) if self._started else self._initial_pose()
        t = float(self.fleet.times[0])
        return self.renderer.frame(t, pose, self._trail, self.fleet.ref[0])  # type: ignore[no-any-return]

    def _initial_pose(self) -> tuple[float, float, float]:
        x, y, phi = (float(v) for v in self.fleet.plan.initial[0, :3])
        return x, y, phi

    def close(self) -> None:
        """Release the figure of :meth:`render`."""
        if self.renderer is not None:
            self.renderer.close()
            self.renderer = None


__all__ = [
    "DEFAULT_TORQUE_BOUND",
    "TrackingEnv",
    "action_space",
    "check_action",
    "observation_space",
    "resolve_scenario",
]
