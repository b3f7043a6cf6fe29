"""One robot's plant of a scenario, advanced from outside one controller period at a time.

:class:`PlantStepper` is the plant side of the loop for a driver that computes the torques
elsewhere (a ROS 2 simulator node, a hardware-in-the-loop rig): it builds the scenario's
plant member (``plant.type``: the rigid ``ideal`` plant, the ``motor``-driven one, or one
registered), its inputs (disturbances at the stage times, slip, sensor delay and noise)
and advances the state over one sample period with the torques held, through the very
kernels :func:`eeso.simulate` runs.

Examples
--------
>>> import eeso
>>> from eeso.sim.stepper import PlantStepper
>>> sc = eeso.load_scenario(overrides={"plant.type": "motor"})
>>> plant = PlantStepper(sc, backend="numpy")
>>> plant.names
('x', 'y', 'phi', 'v', 'w', 'a_r', 'a_l')
>>> state = plant.step(2.0, 2.0)  # hold 2 N m on both wheels for one sample period
>>> round(plant.t, 6), bool(state[5] > 0.0)  # the drives' torque rises with their lag
(0.001, True)
"""

from __future__ import annotations

from typing import Any

import numpy as np

from eeso._rows import P_ROBOT, S_TAU, W_M, W_P, W_S
from eeso._types import FloatArray
from eeso.scenario import Scenario
from eeso.sim.inputs import Chunk, InputStream, chunk_length
from eeso.sim.layout import member_layout, work_array


class PlantStepper:
    """The plant of ``scenario`` (one robot), stepped one sample period at a time.

    Parameters
    ----------
    scenario : Scenario
        Its ``[plant]``, ``[robot]``, ``[initial]``, ``[disturbance]``, ``[sensor]`` and
        ``controller.sample_period`` / ``simulation.dt`` / ``simulation.substeps`` are used.
    backend : str
        ``"numba"`` (compiled; the default ``"auto"``) or ``"numpy"``: the same bits.

    Attributes
    ----------
    k : int
        The sample the state is at (``t = k Ts``).
    """

    def __init__(self, scenario: Scenario, backend: str = "auto") -> None:
        from eeso.sim import _ideal_plan

        self.plan = _ideal_plan(scenario, None, "PlantStepper")
        self._advance = _advance(self.plan, backend)
        self.reset()

    def reset(self) -> None:
        """Back to ``t = 0``: the initial state, the inputs (noise, random disturbances) anew."""
        plan = self.plan
        self.W = work_array(plan)
        self.k = 0
        self._ring = np.repeat(plan.initial.T[None, :3], plan.delay + 1, axis=0)
        self._stream = InputStream(plan)
        self._chunk: Chunk | None = None
        self._loaded = -1

    @property
    def names(self) -> tuple[str, ...]:
        """The state's components: ``x, y, phi, v, w`` then the plant member's own."""
        return ("x", "y", "phi", "v", "w", *self.plan.plant.states)

    @property
    def t(self) -> float:
        """The time of the state [s]."""
        return self.k * self.plan.ts

    @property
    def state(self) -> FloatArray:
        """A copy of the true state at :attr:`t` (see :attr:`names`)."""
        lay = member_layout(self.plan.controller, self.plan.plant)
        rows = [W_S + q for q in range(5)] + [lay.plant_s + q for q in range(lay.n_plant_s)]
        return self.W[rows, 0].copy()

    def wheel_speeds(self) -> tuple[float, float]:
        """``(omega_r, omega_l)`` [rad/s] of the wheels now (from ``v, w`` and ``r, R``)."""
        v, w = float(self.W[W_S + 3, 0]), float(self.W[W_S + 4, 0])
        r, R = float(self.W[W_P + P_ROBOT + 2, 0]), float(self.W[W_P + P_ROBOT + 3, 0])
        return (v + R * w) / r, (v - R * w) / r

    def measured_pose(self) -> FloatArray:
        """The pose the scenario's sensor reports at :attr:`t` (its delay, noise and bias)."""
        self._load()
        return self.W[W_M : W_M + 3, 0].copy()

    def step(self, tau_r: float, tau_l: float) -> FloatArray:
        """Hold ``tau_r, tau_l`` [N m] for one sample period; return the new :attr:`state`.

        The torques are the controller's command after its own limits; the plant member
        decides what reaches the wheels (all of it on the rigid plant).
        """
        chunk, c = self._load()
        self.W[W_S + S_TAU, 0], self.W[W_S + S_TAU + 1, 0] = float(tau_r), float(tau_l)
        self._advance(self.W, self.plan.h, chunk.table, c, self.plan.plant_steps)
        self.k += 1
        return self.state

    def _load(self) -> tuple[Chunk, int]:
        """Sample ``k``'s inputs into the work array, once per sample (the delay line moves)."""
        chunk = self._chunk
        if chunk is None or self.k >= chunk.k0 + chunk.size:
            size = chunk_length(self.plan, 1)
            chunk = self._chunk = self._stream.chunk(self.k, size)
        c = self.k - chunk.k0
        if self._loaded != self.k:
            chunk.load(self.W, c, self._ring, self.k, self.plan.delay)
            self._loaded = self.k
        return chunk, c


def _advance(plan: Any, backend: str) -> Any:
    """``advance(W, h, table, c, steps)``: one sample of ``plan``'s plant member, robot 0, on ``backend``.

    The ``steps`` plant steps of input table row ``c``, each with its stages' disturbances.
    """
    from eeso.sim.backends import resolve

    if resolve(backend) == "numba":
        from eeso.sim.compiled import plant_shells

        return plant_shells(plan.plant, plan.controller)[1]
    from eeso.sim.loop import load_stage
    from eeso.sim.numpy_engine import plant_kernel

    step, one = plant_kernel(plan.plant, plan.controller), slice(0, 1)

    def advance(W: FloatArray, h: float, table: FloatArray, c: int, steps: int) -> None:
        for p in range(steps):
            load_stage(W, one, table, c, one, p)
            step(W, one, h)

    return advance


__all__ = ["PlantStepper"]
