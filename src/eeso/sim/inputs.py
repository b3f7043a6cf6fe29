"""Exogenous inputs of a run, produced chunk by chunk for every backend.

Reference samples, disturbances at the RK4 stage times, sensor noise and slip factors
are evaluated here, vectorised over a chunk of samples, so that both engines consume
the same numbers. Random streams are keyed by their seed alone: a robot's noise does
not depend on the batch it runs in or on how the horizon is cut into chunks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

from eeso._types import FloatArray
from eeso.disturbances import OUPath, Sine, Sum, slip_factor
from eeso.sim.loop import load, load_stage
from eeso.sim.plan import Plan, per_robot
from eeso.sim.schedule import I_DV, I_NOISE, I_PHIR, I_REF, I_SLIP

MAX_CHUNK = 4096
CHUNK_BUDGET = 4_000_000  # floats per chunk of per-robot inputs


@dataclass(frozen=True)
class Chunk:
    """Inputs for samples ``k0 .. k0 + size - 1``: one table, last axis the batch (N or 1).

    ``table[c, :, j]`` is sample ``k0 + c``'s row for robot ``j`` in the columns of
    :data:`eeso.sim.schedule.I_NOISE` ... (0 for every robot when the batch shares its inputs);
    :func:`eeso.sim.loop.load` writes it into the work array. The named inputs are views of it.
    """

    k0: int
    table: FloatArray  # (C, I_DV + 2 G, n)

    @property
    def size(self) -> int:
        """The number of samples in the chunk."""
        return int(self.table.shape[0])

    @property
    def ref(self) -> FloatArray:
        """``(C, 6, n)``: r_x, r_y, r_x', r_y', r_x'', r_y''."""
        return self.table[:, I_REF : I_REF + 6]

    @property
    def phir(self) -> FloatArray:
        """``(C, n)``: the orientation reference."""
        return self.table[:, I_PHIR]

    @property
    def dv(self) -> FloatArray:
        """``(C, G, n)``: ``d_v`` at the ``G = 2 P + 1`` stage times of each sample."""
        return self.table[:, I_DV : I_DV + self._stages]

    @property
    def dw(self) -> FloatArray:
        """``(C, G, n)``: ``d_w`` at the stage times."""
        return self.table[:, I_DV + self._stages :]

    @property
    def noise(self) -> FloatArray:
        """``(C, 3, n)``: additive pose measurement noise incl. bias."""
        return self.table[:, I_NOISE : I_NOISE + 3]

    @property
    def slip(self) -> FloatArray:
        """``(C, 2, n)``: torque factors of the right and left wheel."""
        return self.table[:, I_SLIP : I_SLIP + 2]

    @property
    def _stages(self) -> int:
        return (self.table.shape[1] - I_DV) // 2

    def load(self, W: FloatArray, c: int, ring: FloatArray, k: int, delay: int) -> None:
        """:func:`eeso.sim.loop.load` of sample ``c`` (global sample ``k``) for every robot of ``W``."""
        everyone = slice(0, W.shape[1])
        load(W, everyone, self.table, c, everyone, ring, everyone, k, delay)

    def load_stage(self, W: FloatArray, c: int, p: int) -> None:
        """:func:`eeso.sim.loop.load_stage`: ``d_v, d_w`` of RK4 step ``p`` of sample ``c``."""
        everyone = slice(0, W.shape[1])
        load_stage(W, everyone, self.table, c, everyone, p)


def _evaluate_pair(v: Sum, w: Sum, times: FloatArray) -> tuple[Any, Any]:
    """``v.evaluate(times)`` and ``w.evaluate(times)``, the same numbers, with fewer sines.

    A :class:`~eeso.disturbances.Sine` term of scalar parameters is ``amplitude *
    sin(omega t + phase)``; each frequency and phase's sine is evaluated once for both
    channels (the paper's ``d_v`` and ``d_w`` share theirs), the rest as their own
    ``evaluate`` does, summed in the same order as :meth:`Sum.evaluate`.
    """
    memo: dict[tuple[float, float, float], Any] = {}

    def value(term: Any) -> Any:
        scalar = type(term) is Sine and not any(np.ndim(a) for a in (term.amplitude, term.omega))
        if not scalar or np.ndim(term.phase):
            return term.evaluate(times)
        key = (float(term.omega), float(term.phase), math.copysign(1.0, float(term.phase)))
        if key not in memo:
            memo[key] = np.sin(term.omega * times + term.phase)
        return term.amplitude * memo[key]

    out = []
    for channel in (v, w):
        total: Any = 0.0 * np.asarray(times, dtype=float)
        for term in channel.terms:
            total = total + value(term)
        out.append(total)
    return out[0], out[1]


def chunk_length(plan: Plan, width: int | None = None) -> int:
    """Samples per chunk: bounded so the inputs stay within ``CHUNK_BUDGET`` floats.

    ``width`` is the inputs' robot axis (1 when the whole batch shares them; default N).
    """
    rows = 6 + 2 * (2 * plan.plant_steps + 1) + 5
    width = plan.n if width is None else width
    return int(np.clip(CHUNK_BUDGET // (width * rows), 8, MAX_CHUNK))


class InputStream:
    """Generates the :class:`Chunk` s of ``plan`` in order."""

    def __init__(self, plan: Plan) -> None:
        self.plan = plan
        p = plan.plant_steps
        self.stage = np.arange(2 * p + 1) * (plan.h / 2.0)
        self._ou = [self._ou_paths(plan.disturbance.ou_v), self._ou_paths(plan.disturbance.ou_w)]
        seeds = per_robot(plan.sensor_seed, plan.n).astype(np.int64)
        self._noise_seeds, self._noise_index = np.unique(seeds, return_inverse=True)
        self._noise_rngs = [np.random.default_rng([int(s), 0x5E55]) for s in self._noise_seeds]
        self._first = True
        self._last_ou: dict[tuple[int, int], float] = {}

    def _ou_paths(self, terms: Sum) -> list[tuple[FloatArray, list[OUPath], NDArray[np.intp]]]:
        out = []
        n, spacing = self.plan.n, self.plan.h / 2.0
        for term in terms.terms:  # OU terms
            term = cast(Any, term)
            keys = np.stack([per_robot(term.seed, n), per_robot(term.tau, n)], axis=1)
            uniq, index = np.unique(keys, axis=0, return_inverse=True)
            paths = [OUPath(int(s), float(tau), spacing) for s, tau in uniq]
            out.append((per_robot(term.std, n), paths, index.ravel()))
        return out

    def _ou_chunk(self, channel: int, size: int) -> FloatArray | float:
        p2 = 2 * self.plan.plant_steps
        total: FloatArray | float = 0.0
        for std, paths, index in self._ou[channel]:
            grids = []
            for path in paths:
                if self._first:
                    values = path.next(p2 * size + 1)
                else:
                    values = np.concatenate(
                        [[self._last_ou[(channel, id(path))]], path.next(p2 * size)]
                    )
                self._last_ou[(channel, id(path))] = values[-1]
                grids.append(np.lib.stride_tricks.sliding_window_view(values, p2 + 1)[::p2])
            stacked = np.stack(grids, axis=-1)  # (C, G, unique)
            total = total + stacked[:, :, index] * std
        return total

    def chunk(self, k0: int, size: int) -> Chunk:
        """The inputs of samples ``k0 .. k0 + size - 1``."""
        plan = self.plan
        t = (np.arange(k0, k0 + size) * plan.ts)[:, None]
        ref = np.broadcast_arrays(*plan.reference.evaluate(t))
        times = (t + self.stage[None, :])[:, :, None]
        d = plan.disturbance
        dv, dw = _evaluate_pair(d.v, d.w, times)
        if self._ou[0]:  # without OU terms nothing is added (the sum is exact as it is)
            dv = dv + self._ou_chunk(0, size)
        if self._ou[1]:
            dw = dw + self._ou_chunk(1, size)

        std = np.asarray(plan.noise_std, dtype=float).reshape(-1, 3)
        bias = np.asarray(plan.bias, dtype=float).reshape(-1, 3)
        if plan.noisy:
            unit = np.stack([rng.standard_normal((size, 3)) for rng in self._noise_rngs], axis=-1)
            noise = unit[:, :, self._noise_index] * std.T[None] + bias.T[None]
        else:
            noise = bias.T[None]

        slip: FloatArray | float = 1.0
        for term in d.slip.terms:  # Slip terms
            term = cast(Any, term)
            f = slip_factor(t, term.start, term.stop, term.fraction)  # (C, 1 or N)
            on_right = np.asarray(term.wheel) == 0
            slip = slip * np.stack(
                [np.where(on_right, f, 1.0), np.where(on_right, 1.0, f)], axis=1
            ).reshape(size, 2, -1)
        self._first = False
        g = self.stage.size
        shapes = [np.shape(a) for a in (ref[0], dv, dw, noise, slip)]
        width = max(shape[-1] if shape else 1 for shape in shapes)
        table = np.empty((size, I_DV + 2 * g, width))
        table[:, I_NOISE : I_NOISE + 3] = noise
        for q in range(6):
            table[:, I_REF + q] = ref[q]
        table[:, I_PHIR] = np.arctan2(table[:, I_REF + 3], table[:, I_REF + 2])
        table[:, I_SLIP : I_SLIP + 2] = slip
        table[:, I_DV : I_DV + g] = dv
        table[:, I_DV + g :] = dw
        return Chunk(k0=k0, table=table)

    def chunks(self):  # type: ignore[no-untyped-def]
        """All chunks covering samples ``0 .. n_steps``."""
        total = self.plan.n_steps + 1
        width = 1
        if self.plan.n > 1:  # a copy: this stream's RNGs stay put
            probe = InputStream(self.plan).chunk(0, 1)
            width = probe.table.shape[-1]
        step = chunk_length(self.plan, width)
        for k0 in range(0, total, step):
            yield self.chunk(k0, min(step, total - k0))
