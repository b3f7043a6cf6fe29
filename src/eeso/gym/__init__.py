"""Gymnasium environments on eeso's sampled loop (``pip install "eeso[gym]"``).

Importing this package registers ``eeso/Tracking-v0``::

    import gymnasium, eeso.gym
    env = gymnasium.make("eeso/Tracking-v0", scenario=None)          # the paper scenario
    envs = gymnasium.make_vec("eeso/Tracking-v0", num_envs=1024,
                              vectorization_mode="vector_entry_point")

:class:`TrackingEnv` documents the action, observation, reward, ending, ``info`` and
seeding; :class:`TrackingVectorEnv` steps many robots by one call of compiled code;
:class:`PolicyController` runs a trained policy as a controller (``eeso bench --policy``).
"""

from __future__ import annotations

import gymnasium

from eeso.gym.env import TrackingEnv
from eeso.gym.fleet import DEFAULT_TORQUE_BOUND
from eeso.gym.policy import PolicyController
from eeso.gym.vector import TrackingVectorEnv

ENV_ID = "eeso/Tracking-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(
        id=ENV_ID,
        entry_point="eeso.gym.env:TrackingEnv",
        vector_entry_point="eeso.gym.vector:TrackingVectorEnv",
    )

__all__ = ["DEFAULT_TORQUE_BOUND", "ENV_ID", "PolicyController", "TrackingEnv", "TrackingVectorEnv"]
