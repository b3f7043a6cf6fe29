"""The environment's step for any plant member of the loop: its blocks, kept rows and kernels.

The compiled step of :mod:`eeso.gym.kernel` steps the robots' work arrays where they lie, in
blocks of :data:`eeso.gym.kernel.BLOCK` robots. A robot ending its episode keeps the rows the
plant step and the next sample's load change (:data:`eeso.gym.kernel.MOVED`); a plant with
states beyond ``x, y, phi, v, w`` (the motor-driven one) keeps those too, and its own
supervision and step (:func:`eeso.sim.loop.plant_kernels`) replace the rigid plant's in a
copy of the step compiled for it; the rigid plant runs the module's own.
"""

from __future__ import annotations

import types
from typing import Any

import numpy as np

from eeso.gym import kernel as K
from eeso.plants.rigid import RIGID
from eeso.sim import layout as L
from eeso.sim import loop
from eeso.sim.compiled import compile_cached, kernel_tag
from eeso.sim.jit import scalar


def moved_rows(plant: Any = RIGID) -> tuple[tuple[int, int], ...]:
    """The rows a robot ending its episode keeps (:data:`eeso.gym.kernel.MOVED`), for ``plant``."""
    extra = len(plant.states)
    if not extra:
        return K.MOVED
    lo = L.W_PLANT_S
    return (*K.MOVED, (lo, lo + extra))


def blocked(W0, n):  # type: ignore[no-untyped-def]
    """``n`` robots' work arrays in blocks, ``(blocks, W_ROWS, COLS)``, each at ``W0``.

    Robot ``i`` in column ``i % BLOCK`` of block ``i // BLOCK``; ``W0`` is the template
    (``(W_ROWS, 1)``).
    """
    nblocks = (n + K.BLOCK - 1) // K.BLOCK
    return np.ascontiguousarray(np.broadcast_to(W0[None, :, :1], (nblocks, L.W_ROWS, K.COLS)))


def column(F, i):  # type: ignore[no-untyped-def]
    """Robot ``i``'s work-array column (a copy)."""
    return F[i // K.BLOCK, :, i % K.BLOCK].copy()


_PLANT_STEPS: dict[Any, dict[str, Any]] = {}


def _plant_step_robots(plant: Any) -> dict[str, Any]:
    """:data:`STEP_ROBOTS` for another plant member: its supervision, step and kept rows."""
    if plant not in _PLANT_STEPS:
        sup, adv = (scalar(f) for f in loop.plant_kernels(plant))
        moved = moved_rows(plant)
        glb = {**K._step_robots_py.__globals__, "_supervise": sup, "_advance": adv,
               "MOVED": moved, "N_MOVED": sum(hi - lo for lo, hi in moved)}  # fmt: skip
        for name in K.PARTS:
            fn = glb[name]
            glb[name] = K._inline(types.FunctionType(fn.__code__, glb, name, fn.__defaults__))
        fn = types.FunctionType(K._step_robots_py.__code__, glb, "_step_robots_py")
        tag = kernel_tag(plant.name, loop.plant_kernels(plant)) + K.TAG
        _PLANT_STEPS[plant] = {
            "serial": compile_cached(fn, tag=tag),
            "parallel": compile_cached(fn, True, tag + "_par"),
        }
    return _PLANT_STEPS[plant]


def step_robots(parallel: bool = False, plant: Any = RIGID):  # type: ignore[no-untyped-def]
    """The compiled step: serial, or parallel over the cores (its ``workers`` argument).

    Parallel is worth it on idle cores only: every step ends at a barrier, which a loaded
    machine makes wait for a time slice. ``plant``: the plant member the robots are.
    """
    steps = K.STEP_ROBOTS if plant is RIGID else _plant_step_robots(plant)
    return steps["parallel" if parallel else "serial"]


__all__ = ["blocked", "column", "moved_rows", "step_robots"]
