"""N robots of one scenario stepped together: the state behind both environments.

A :class:`Fleet` holds the work arrays of the sampled loop (:func:`eeso.sim.layout.work_array`,
one column per robot, in blocks that the step changes where they lie:
:func:`eeso.gym.plant_steps.blocked`), each
robot's sensor-delay line and the input table its next samples are read from, and calls
the compiled step (:func:`eeso.gym.plant_steps.step_robots`) once per controller sample for the
whole fleet. :class:`eeso.gym.TrackingEnv` is a fleet of one,
:class:`eeso.gym.TrackingVectorEnv` a fleet of ``num_envs``: both run the same code.

Inputs. Without random inputs (no sensor noise, no OU disturbance) every episode sees the
same inputs; they are computed once for the whole horizon and shared. Otherwise each robot
draws its own inputs from an :class:`eeso.sim.inputs.InputStream` seeded for its episode,
a segment of :data:`SEGMENT` samples at a time.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import numba
import numpy as np

from eeso._types import FloatArray
from eeso.controllers import get_controller
from eeso.disturbances import Sum
from eeso.gym import kernel as K
from eeso.gym import plant_steps as PS
from eeso.metrics import metrics_row
from eeso.plants import PLANTS
from eeso.scenario import Scenario, with_overrides
from eeso.sim import layout as L
from eeso.sim import streaming as ST
from eeso.sim.inputs import InputStream
from eeso.sim.plan import Plan, build_plan

#: action bound [N m] when the scenario sets no ``actuator.torque_limit``
DEFAULT_TORQUE_BOUND = 100.0
SEGMENT = 512  # samples of per-robot inputs generated at a time
TABLE_BUDGET = 4_000_000  # floats of a shared whole-horizon input table
EESO_OUTPUT_WEIGHT = 1.0  # the observed EESO's output y = p - 1.0 r
SEED_HIGH = 2**31  # episode seeds are drawn from [0, SEED_HIGH)

Seeds = tuple[int, tuple[int, ...], tuple[int, ...]]
"""An episode's seeds: ``sensor.seed`` and the seed of each OU term of ``d_v`` and ``d_w``."""


def torque_bound(plan: Plan) -> float:
    """The action bound: the scenario's torque limit, else :data:`DEFAULT_TORQUE_BOUND`."""
    limit = float(np.max(plan.torque_limit))
    return limit if math.isfinite(limit) else DEFAULT_TORQUE_BOUND


def table_rows(chunk: Any) -> FloatArray:
    """The input table rows of a one-robot chunk: its own table (``(C, cols, 1)``)."""
    return chunk.table[:, :, :1]  # type: ignore[no-any-return]


class Fleet:
    """``n`` robots running ``scenario`` (see the module docstring).

    Parameters
    ----------
    scenario : Scenario
        A validated scenario on the ideal plant.
    n : int
        Number of robots.
    observe_eeso : bool
        Run the scenario's linear observer (as the EESO: ``y = p - r``) on the applied
        torques and add its state to the observation.
    torque_penalty, divergence_penalty : float
        Reward weights (see :mod:`eeso.gym.env`).
    parallel : bool or None
        Step the robots in parallel over the cores (see :func:`eeso.gym.plant_steps.step_robots`);
        None: when there are more robots than one block, as :func:`eeso.simulate_batch`.
    """

    def __init__(
        self,
        scenario: Scenario,
        n: int,
        *,
        observe_eeso: bool = False,
        torque_penalty: float = 0.0,
        divergence_penalty: float = 0.0,
        parallel: bool | None = None,
    ) -> None:
        if PLANTS[scenario.plant.type].member is None:
            loops = [n for n, p in PLANTS.items() if p.member is not None]
            raise ValueError(
                f"plant.type must be one of {loops} for the environment (a plant of eeso's own "
                f"loop); got {scenario.plant.type!r}"
            )
        for name, value in (
            ("torque_penalty", torque_penalty),
            ("divergence_penalty", divergence_penalty),
        ):
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0; got {value!r}")
        self.scenario = scenario
        self.plan = plan = build_plan([scenario])
        self.n = n
        self.observe = bool(observe_eeso)
        self.torque_penalty = float(torque_penalty)
        self.divergence_penalty = float(divergence_penalty)
        self.bound = torque_bound(plan)
        self.n_obs = K.N_OBS_BASE + (6 if self.observe else 0)
        # laid out for the EESO the environment observes with (whatever the scenario's method)
        self.W0 = np.ascontiguousarray(L.work_array(plan, method=get_controller("eeso")))
        self.F = PS.blocked(self.W0, n)  # the work arrays, robots in blocks
        self.ring = np.zeros((plan.delay + 1, 3, n))  # the schedule's delay lines
        d = plan.disturbance
        self.n_ou = (len(d.ou_v.terms), len(d.ou_w.terms))
        self.random = bool(plan.noisy or sum(self.n_ou))
        cols = K.n_columns(plan.plant_steps)
        total = plan.n_steps + 1
        self.shared = not self.random and total * cols <= TABLE_BUDGET
        if self.shared:
            self.table = np.concatenate([table_rows(c) for c in InputStream(plan).chunks()])
        else:
            self.table = np.zeros((n * SEGMENT, cols, 1))
            self._streams: list[InputStream | None] = [None] * n
        self.seg_end = np.zeros(n, dtype=np.int64)
        self.rows = np.zeros(n, dtype=np.int64)
        self.ks = np.zeros(n, dtype=np.int64)
        self.mode = np.full(n, K.IDLE, dtype=np.int8)
        self.seeds: list[Seeds | None] = [None] * n
        # samples until a robot's input segment may run out (0: look at every step)
        self._refill_in = 0
        # what the last sample shows, each robot a row: new arrays at every advance(), written
        # by the compiled step (the time too: ks * ts there costs nothing, in NumPy 2 us)
        self.obs = np.zeros((n, self.n_obs))
        self.pose = np.zeros((n, 3))
        self.ref = np.zeros((n, 6))
        self.times = np.zeros(n)
        self.reward = np.zeros(n)
        self.terminated = np.zeros(n, dtype=np.bool_)
        self.truncated = np.zeros(n, dtype=np.bool_)
        # robots neither stepping nor marked to start, counted (start, advance) so that a step
        # with none, every step of the vector env, scans no modes: 2-3 us a step, measured
        self.n_idle = n
        if parallel is None:
            parallel = n > K.BLOCK
        self.parallel = bool(parallel)
        self._step = PS.step_robots(self.parallel, plan.plant)
        self._workers = min(numba.get_num_threads(), len(self.F)) if self.parallel else 1
        self._robots = (self.ring, self.table, self.rows, self.ks, self.mode)  # kernel.Robots
        self.spec = np.zeros(1, dtype=K.FLEET)  # the step's constants
        self.spec[0] = (
            self.bound, plan.n_steps, plan.ts, plan.h, plan.plant_steps, plan.delay,
            plan.divergence_threshold**2, plan.steady_state_from, self.observe,
            plan.z1_from_measurement, EESO_OUTPUT_WEIGHT if self.observe else 0.0,
            self.torque_penalty, self.divergence_penalty,
        )  # fmt: skip

    # -- episodes ---------------------------------------------------------------------

    def draw_seeds(self, rng: np.random.Generator) -> Seeds:
        """An episode's seeds drawn from ``rng``."""
        nv, nw = self.n_ou
        s = [int(x) for x in rng.integers(0, SEED_HIGH, size=1 + nv + nw)]
        return s[0], tuple(s[1 : 1 + nv]), tuple(s[1 + nv :])

    def _seeded_plan(self, seeds: Seeds | None) -> Plan:
        if seeds is None:
            return self.plan
        sensor, sv, sw = seeds
        d = self.plan.disturbance

        def reseed(terms: Sum, values: Sequence[int]) -> Sum:
            pairs = zip(terms.terms, values, strict=True)
            return Sum(tuple(dataclasses.replace(t, seed=s) for t, s in pairs))  # type: ignore[type-var]

        d = dataclasses.replace(d, ou_v=reseed(d.ou_v, sv), ou_w=reseed(d.ou_w, sw))
        return dataclasses.replace(self.plan, sensor_seed=float(sensor), disturbance=d)

    def start(self, robots: Sequence[int], seeds: Sequence[Seeds | None]) -> None:
        """Mark ``robots`` to start a new episode at the next :meth:`advance`.

        With these seeds (None: the scenario's).
        """
        for i, s in zip(robots, seeds, strict=True):
            self.seeds[i] = s
            self.n_idle -= self.mode[i] == K.IDLE
            self.mode[i] = K.RESET
            if self.shared:
                self.rows[i] = 0
                continue
            self._streams[i] = InputStream(self._seeded_plan(s))
            self._fill(i, 0)
            self.rows[i] = i * SEGMENT
            self._refill_in = 0

    def _fill(self, i: int, k0: int, keep: int = 0) -> None:
        """Robot ``i``'s segment of the table: its stream's next samples from ``k0`` on.

        They go after the ``keep`` rows already there (a stream yields each sample once, in
        order).
        """
        stream = self._streams[i]
        assert stream is not None
        start = i * SEGMENT + keep
        size = min(SEGMENT - keep, self.plan.n_steps + 1 - k0)
        self.table[start : start + size] = table_rows(stream.chunk(k0, size))
        self.seg_end[i] = start + size

    def advance(self, actions: FloatArray, fresh: bool = True) -> int:
        """One controller sample of every robot.

        Those marked by :meth:`start` start their episode (their action is unused), the
        others apply ``actions`` (``(n, 2)`` float64, C order); a robot whose episode ends
        stays idle until started again. What the sample shows (:attr:`obs`, :attr:`pose`,
        :attr:`ref`, :attr:`times`, :attr:`reward`, :attr:`terminated`, :attr:`truncated`)
        is in new arrays (``fresh``), so those handed out earlier stay as they were, or
        overwrites the last ones (``fresh=False``: for a caller that copies what it hands
        out). Returns the number of robots whose episode ended; ValueError (nothing done)
        when an action is not finite.
        """
        if not self.shared:
            self._refill()
        before = (self.obs, self.pose, self.ref, self.times, self.reward, self.terminated,
                  self.truncated)  # fmt: skip
        out: tuple[Any, ...] = self._new_outputs() if fresh else before
        idle = np.flatnonzero(self.mode == K.IDLE) if fresh and self.n_idle else None
        ended = self._step(self.F, self.W0, self._robots, actions, out, self.spec, self._workers)
        if ended < 0:
            raise ValueError("action must be finite (wheel torques in N m)")
        if fresh:
            if idle is not None:  # the kernel leaves an idle robot's entries: as they were
                for new, old in zip(out, before, strict=True):
                    new[idle] = old[idle]
            (self.obs, self.pose, self.ref, self.times, self.reward, self.terminated,
             self.truncated) = out  # fmt: skip
        self.n_idle += ended
        return int(ended)

    def _new_outputs(self) -> tuple[Any, ...]:
        """New arrays for what a sample shows, in :attr:`obs` ... :attr:`truncated`'s order.

        Written out (0.7 us a step; ``np.empty_like`` in a loop over the old ones 1.5 us).
        """
        e, n = np.empty, self.n
        return (e((n, self.n_obs)), e((n, 3)), e((n, 6)), e(n), e(n), e(n, np.bool_),
                e(n, np.bool_))  # fmt: skip

    def _refill(self) -> None:
        """New input segments for the stepping robots whose segment runs out at this step.

        A stepping robot moves one row a step, so no robot needs one for as many steps as the
        fewest rows left to any: only then are the robots looked at.
        """
        self._refill_in -= 1
        if self._refill_in > 0:
            return
        live = (self.mode != K.IDLE) & (self.ks < self.plan.n_steps)
        need = live & (self.mode == K.STEP) & (self.rows + 1 >= self.seg_end)
        for i in np.flatnonzero(need):  # the segment restarts at the loaded sample
            self.table[i * SEGMENT] = self.table[self.rows[i]]
            self._fill(int(i), int(self.ks[i]) + 1, keep=1)
            self.rows[i] = i * SEGMENT
        left = self.seg_end[live] - self.rows[live] - 1
        self._refill_in = int(left.min()) if left.size else 0

    # -- what a robot shows -------------------------------------------------------------

    def column(self, i: int) -> FloatArray:
        """Robot ``i``'s column of the work array (a copy)."""
        return PS.column(self.F, i)  # type: ignore[no-any-return]

    def metrics(self, i: int) -> dict[str, Any]:
        """Robot ``i``'s metrics so far, as ``eeso run --json`` prints them."""
        col = self.column(i)[:, None]
        arrays = ST.finalize(
            ST.metric_block(col),
            col[L.W_DIV].astype(np.int64),
            self.plan.ts,
            self.plan.convergence_tolerance,
        )
        return metrics_row(arrays, 0)

    def true_pose(self, i: int) -> tuple[float, float, float]:
        """Robot ``i``'s true pose ``(x, y, phi)`` (NaN once diverged)."""
        x, y, phi = (float(v) for v in self.column(i)[L.W_S : L.W_S + 3])
        return x, y, phi

    def episode_scenario(self, i: int) -> Scenario:
        """The scenario robot ``i``'s episode runs, its seeds written in.

        ``eeso run`` on it sees the same noise and disturbances.
        """
        seeds = self.seeds[i]
        if seeds is None:
            return self.scenario
        sensor, sv, sw = seeds
        over: dict[str, Any] = {"sensor.seed": sensor}
        for channel, values in (("v", sv), ("w", sw)):
            terms = getattr(self.scenario.disturbance, channel)
            slots = [j for j, term in enumerate(terms) if term.type == "ou"]
            for j, s in zip(slots, values, strict=True):
                over[f"disturbance.{channel}.{j}.seed"] = s
        return with_overrides(self.scenario, over)


__all__ = ["DEFAULT_TORQUE_BOUND", "Fleet", "Seeds", "torque_bound"]
