"""The environment's step for any plant member of the loop: its blocks, kept rows and kernels.

The compiled step of :mod:`eeso.gym.kernel` steps the robots' work arrays where they lie, in
blocks of :data:`eeso.gym.kernel.BLOCK` robots. A robot ending its episode keeps the rows the
plant step and the next sample's load change (:data:`eeso.gym.kernel.MOVED`); a plant with
states beyond ``x, y, phi, v, w`` (the motor-driven one) keeps those too, and its own
supervision and step (:func:`eeso.sim.loop.plant_kernels`) replace the rigid plant's in a
copy of the step compiled for it; so do metric members registered after import (the
accumulator rows grow, the observer's rows after them move: the copy binds that layout). A
plant with rows of its own has them last, after the EESO's members (the copy's row count
includes them). The rigid plant with the built-in metrics runs the module's own.
"""

from __future__ import annotations

import types
from typing import Any

import numpy as np

from eeso.controllers import get_controller
from eeso.gym import column as C
from eeso.gym import kernel as K
from eeso.metrics.family import registered
from eeso.observers.family import linear_update
from eeso.plants.rigid import RIGID
from eeso.sim import layout as L
from eeso.sim import loop
from eeso.sim.compiled import compile_cached, kernel_tag
from eeso.sim.jit import scalar
from eeso.sim.streaming import accumulate, composed

#: the per-robot kernels of :mod:`eeso.gym.column` a copy of the step rebinds
COLUMN_PARTS = ("_config", "_update_z", "_reset", "_act", "_observed", "_error")


def moved_rows(plant: Any = RIGID) -> tuple[tuple[int, int], ...]:
    """The rows a robot ending its episode keeps (:data:`eeso.gym.kernel.MOVED`), for ``plant``."""
    extra = plant.n_states
    if not extra:
        return K.MOVED
    lo = layout(plant).plant_s
    return (*K.MOVED, (lo, lo + extra))


def layout(plant: Any) -> L.MemberLayout:
    """The environment's work array layout on ``plant`` (for the EESO it observes with)."""
    return L.member_layout(get_controller("eeso"), plant)


def blocked(W0, n):  # type: ignore[no-untyped-def]
    """``n`` robots' work arrays in blocks, ``(blocks, rows, COLS)``, each at ``W0``.

    Robot ``i`` in column ``i % BLOCK`` of block ``i // BLOCK``; ``W0`` is the template
    (``(rows, 1)``, laid out for the EESO the environment observes with).
    """
    nblocks = (n + K.BLOCK - 1) // K.BLOCK
    shape = (nblocks, W0.shape[0], K.COLS)
    return np.ascontiguousarray(np.broadcast_to(W0[None, :, :1], shape))


def column(F, i):  # type: ignore[no-untyped-def]
    """Robot ``i``'s work-array column (a copy)."""
    return F[i // K.BLOCK, :, i % K.BLOCK].copy()


_PLANT_STEPS: dict[tuple[Any, ...], dict[str, Any]] = {}


def _copies(names: tuple[str, ...], glb: dict[str, Any]) -> None:
    """Copies of the functions ``names`` of ``glb`` over ``glb`` itself, in it (inlined)."""
    for name in names:
        fn = glb[name]
        glb[name] = K._inline(types.FunctionType(fn.__code__, glb, name, fn.__defaults__))


def _plant_step_robots(plant: Any) -> dict[str, Any]:
    """:data:`STEP_ROBOTS` for another plant member or other metric members.

    Its supervision (folding the metrics registered now), step and kept rows, over the work
    array laid out for the EESO with those metrics (the observer's rows follow the
    accumulators: ``W_ROWS``, ``OBS_Z`` and the observer's kernels bound for that layout).
    """
    key = (plant, registered())
    if key not in _PLANT_STEPS:
        lay = layout(plant)
        rows = lay.names
        done: dict[Any, Any] = {}
        sizes = {"W_ROWS": lay.rows, "OBS_Z": lay.obs_z}
        col = {**C._reset.__globals__, **sizes, "_block": C.block_view(lay.rows),
               "_linear": scalar(loop.bind_rows(linear_update, rows, done)),
               "_start": scalar(loop.bind_rows(loop.start, rows, done))}  # fmt: skip
        _copies(COLUMN_PARTS, col)
        sup, adv = (scalar(f) for f in loop.plant_kernels(plant))
        moved = moved_rows(plant)
        glb = {**K._step_robots_py.__globals__, **sizes, "_supervise": sup, "_advance": adv,
               "MOVED": moved, "N_MOVED": sum(hi - lo for lo, hi in moved),
               **{name: col[name] for name in ("_block", *COLUMN_PARTS)}}  # fmt: skip
        _copies(K.PARTS, glb)
        fn = types.FunctionType(K._step_robots_py.__code__, glb, "_step_robots_py")
        where = f"{plant.name}_{lay.obs_z}_{lay.plant_s}_{lay.plant_p}_{lay.rows}"  # compiled in
        tag = kernel_tag(where, loop.plant_kernels(plant)) + K.TAG
        _PLANT_STEPS[key] = {
            "serial": compile_cached(fn, tag=tag),
            "parallel": compile_cached(fn, True, tag + "_par"),
        }
    return _PLANT_STEPS[key]


def step_robots(parallel: bool = False, plant: Any = RIGID):  # type: ignore[no-untyped-def]
    """The compiled step: serial, or parallel over the cores (its ``workers`` argument).

    Parallel is worth it on idle cores only: every step ends at a barrier, which a loaded
    machine makes wait for a time slice. ``plant``: the plant member the robots are.
    """
    default = plant is RIGID and composed() is accumulate  # the metrics of import time
    steps = K.STEP_ROBOTS if default else _plant_step_robots(plant)
    return steps["parallel" if parallel else "serial"]


__all__ = ["blocked", "column", "layout", "moved_rows", "step_robots"]
