"""A trained policy as a controller: the environment's observation rebuilt from a measurement.

:class:`PolicyController` turns any ``act(observation) -> action`` (a Stable-Baselines3
model's ``predict``, a network, a hand-written law) into the controller interface that
:func:`eeso.sim.external.run_external` steps and ``eeso bench --policy`` evaluates:
``reset(t0, measured_pose, reference)`` and ``controller(t, measured_pose, reference) ->
(tau_r, tau_l)`` (also as ``step``). It builds the observation of ``eeso/Tracking-v0``
element by element from the measured pose and the reference sample (with
``observe_eeso=True`` it runs the EESO on the torques it applies, as the environment
does) and clips the action to the environment's bound, so a policy sees and does the same
in the environment and on the benchmark.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from eeso._types import FloatArray
from eeso.gym.fleet import EESO_OUTPUT_WEIGHT, torque_bound
from eeso.model import apply_pi, heading_point
from eeso.scenario import Scenario
from eeso.sim.plan import build_plan


class PolicyController:
    """``act`` (observation to torques) as a controller of ``scenario``'s loop.

    Parameters
    ----------
    act : callable
        ``act(observation) -> (tau_r, tau_l)`` on the environment's observation
        (:mod:`eeso.gym.env`).
    scenario : Scenario
        The scenario whose nominal robot, observer gains and torque bound the
        environment uses.
    observe_eeso : bool
        Whether the policy was trained with the EESO's state in its observation.

    Examples
    --------
    >>> import eeso
    >>> from eeso.sim.external import run_external
    >>> sc = eeso.load_scenario(overrides={"simulation.duration": 6.0})
    >>> hold = PolicyController(lambda obs: (0.0, 0.0), sc)
    >>> run_external(sc, hold).metrics["max_torque"]
    0.0
    """

    def __init__(
        self, act: Callable[[FloatArray], Any], scenario: Scenario, *, observe_eeso: bool = False
    ) -> None:
        plan = build_plan([scenario])
        self.act = act
        self.observe = bool(observe_eeso)
        self.bound = torque_bound(plan)
        self.model = tuple(
            float(np.asarray(getattr(plan.model, k))) for k in ("m", "j", "r", "R", "l")
        )
        self.ad = np.asarray(plan.gains.ad, dtype=float)
        self.bd = np.asarray(plan.gains.bd, dtype=float)
        self.z1_from_measurement = plan.z1_from_measurement
        self.z = np.zeros(6)

    def _output(self, pose: Sequence[float], ref: Sequence[float]) -> tuple[float, float]:
        px, py = heading_point(pose[0], pose[1], pose[2], self.model[4])
        return float(px - EESO_OUTPUT_WEIGHT * ref[0]), float(py - EESO_OUTPUT_WEIGHT * ref[1])

    def reset(self, t0: float, measured_pose: Sequence[float], reference: Sequence[float]) -> None:
        """Start over: the EESO's ``z1`` at the first measured error, ``z2 = z3 = 0``."""
        self.z = np.zeros(6)
        if self.observe and self.z1_from_measurement:
            self.z[0], self.z[1] = self._output(measured_pose, reference)

    def observation(self, measured_pose: Sequence[float], reference: Sequence[float]) -> FloatArray:
        """The environment's observation for this measurement and reference sample."""
        x, y, phi = (float(v) for v in measured_pose)
        px, py = heading_point(x, y, phi, self.model[4])
        base = [x, y, np.cos(phi), np.sin(phi), *map(float, reference)]
        base += [float(px - reference[0]), float(py - reference[1])]
        return np.array(base + (self.z.tolist() if self.observe else []))

    def __call__(
        self, t: float, measured_pose: Sequence[float], reference: Sequence[float]
    ) -> tuple[float, float]:
        """The torques for this sample, clipped to the bound; the EESO told them."""
        action = np.asarray(self.act(self.observation(measured_pose, reference)), dtype=float)
        tr, tl = (float(np.clip(a, -self.bound, self.bound)) for a in action.reshape(2))
        if self.observe:
            u = np.array(apply_pi(float(measured_pose[2]), tr, tl, *self.model), dtype=float)
            y = np.array(self._output(measured_pose, reference))
            self.z = self.ad @ self.z + self.bd @ np.concatenate([u, y])
        return tr, tl

    step = __call__


__all__ = ["PolicyController"]
