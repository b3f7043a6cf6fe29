"""Exogenous inputs of a run, produced chunk by chunk for every backend.

Reference samples, disturbances at the RK4 stage times, sensor noise and slip factors
are evaluated here, vectorised over a chunk of samples, so that both engines consume
the same numbers. Random streams are keyed by their seed alone: a robot's noise does
not depend on the batch it runs in or on how the horizon is cut into chunks.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, cast

import numpy as np

from eeso._types import FloatArray
from eeso.disturbances import OUPath, Sum, slip_factor
from eeso.sim.plan import Plan, per_robot

MAX_CHUNK = 4096
CHUNK_BUDGET = 4_000_000  # floats per chunk of per-robot inputs


@dataclass(frozen=True)
class Chunk:
    """Inputs for samples ``k0 .. k0 + size - 1``; last axis is the batch (size N or 1)."""

    k0: int
    ref: FloatArray  # (C, 6, n): r_x, r_y, r_x', r_y', r_x'', r_y''
    dv: FloatArray  # (C, G, n): d_v at the G = 2 P + 1 stage times of each sample
    dw: FloatArray  # (C, G, n)
    noise: FloatArray  # (C, 3, n): additive pose measurement noise incl. bias
    slip: FloatArray  # (C, 2, n): torque factors of the right and left wheel

    @property
    def size(self) -> int:
        """The number of samples in the chunk."""
        return int(self.ref.shape[0])

    def load(self, W: FloatArray, c: int, ring: FloatArray, k: int, delay: int) -> None:
        """Write sample ``c`` (global sample ``k``) of this chunk into the input rows of ``W``.

        ``W`` is the work array (``(W_ROWS, N)``, :mod:`eeso.sim.layout`); every Python
        shell of the loop loads it so: the true pose enters the delay line ``ring``
        (``(delay + 1, 3, N)``) and the measured pose is the one ``delay`` samples back plus
        noise; then the reference, its orientation, the slip factors and the disturbances of
        the first RK4 step's stages.
        """
        from eeso.sim import layout as L

        d1 = delay + 1
        ring[k % d1] = W[L.W_S : L.W_S + 3]
        W[L.W_M : L.W_M + 3] = ring[(k - delay) % d1 if k >= delay else 0]
        W[L.W_M : L.W_M + 3] += self.noise[c]
        W[L.W_REF : L.W_REF + 6] = self.ref[c]
        W[L.W_PHIR] = np.arctan2(self.ref[c, 3], self.ref[c, 2])
        W[L.W_SLIP : L.W_SLIP + 2] = self.slip[c]
        self.load_stage(W, c, 0)

    def load_stage(self, W: FloatArray, c: int, p: int) -> None:
        """``d_v, d_w`` at the three stage times of RK4 step ``p`` of sample ``c`` into ``W``."""
        from eeso.sim import layout as L

        W[L.W_D : L.W_D + 3] = self.dv[c, 2 * p : 2 * p + 3]
        W[L.W_D + 3 : L.W_D + 6] = self.dw[c, 2 * p : 2 * p + 3]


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

    def _ou_paths(self, terms: Sum) -> list[tuple[FloatArray, list[OUPath], FloatArray]]:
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
        ref = np.stack(np.broadcast_arrays(*plan.reference.evaluate(t)), axis=1)
        times = (t + self.stage[None, :])[:, :, None]
        d = plan.disturbance
        dv, dw = d.v.evaluate(times), d.w.evaluate(times)
        if self._ou[0]:  # without OU terms nothing is added (the sum is exact as it is)
            dv = dv + self._ou_chunk(0, size)
        if self._ou[1]:
            dw = dw + self._ou_chunk(1, size)
        g = self.stage.size
        dv = np.broadcast_to(dv, (size, g, np.shape(dv)[-1]))
        dw = np.broadcast_to(dw, (size, g, np.shape(dw)[-1]))

        std = np.asarray(plan.noise_std, dtype=float).reshape(-1, 3)
        bias = np.asarray(plan.bias, dtype=float).reshape(-1, 3)
        if plan.noisy:
            unit = np.stack([rng.standard_normal((size, 3)) for rng in self._noise_rngs], axis=-1)
            noise = unit[:, :, self._noise_index] * std.T[None] + bias.T[None]
        else:
            noise = np.broadcast_to(bias.T[None], (size, 3, bias.shape[0]))

        slip = np.ones((size, 2, 1))
        for term in d.slip.terms:  # Slip terms
            term = cast(Any, term)
            f = slip_factor(t, term.start, term.stop, term.fraction)  # (C, 1 or N)
            on_right = np.asarray(term.wheel) == 0
            slip = slip * np.stack(
                [np.where(on_right, f, 1.0), np.where(on_right, 1.0, f)], axis=1
            ).reshape(size, 2, -1)
        self._first = False
        return Chunk(k0=k0, ref=ref, dv=dv, dw=dw, noise=noise, slip=slip)

    def chunks(self):  # type: ignore[no-untyped-def]
        """All chunks covering samples ``0 .. n_steps``."""
        total = self.plan.n_steps + 1
        width = 1
        if self.plan.n > 1:  # a copy: this stream's RNGs stay put
            probe = InputStream(self.plan).chunk(0, 1)
            width = max(
                a.shape[-1] for a in (probe.ref, probe.dv, probe.dw, probe.noise, probe.slip)
            )
        step = chunk_length(self.plan, width)
        for k0 in range(0, total, step):
            yield self.chunk(k0, min(step, total - k0))
