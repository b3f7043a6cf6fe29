"""The environment's step for any plant member of the loop: its changing rows and kernels.

The compiled step of :mod:`eeso.gym.kernel` copies, per robot block, only the rows of the work
array that change from sample to sample (:data:`eeso.gym.kernel.DYNAMIC`, ``MOVED``). A plant
with states beyond ``x, y, phi, v, w`` (the motor-driven one) keeps those among them, and
its own supervision and step (:func:`eeso.sim.loop.plant_kernels`) replace the rigid
plant's in a copy of that step compiled for it; the rigid plant runs the module's own. A
plant with rows of its own has them after the EESO's members (the environment's work array
is laid out for the EESO it observes with), so that copy reads the work array's row count,
and the template's parameter rows, of that layout.
"""

from __future__ import annotations

import types
from typing import Any

import numpy as np

from eeso.controllers import get_controller
from eeso.gym import kernel as K
from eeso.metrics.family import registered
from eeso.plants.rigid import RIGID
from eeso.sim import layout as L
from eeso.sim import loop
from eeso.sim.compiled import compile_cached, kernel_tag
from eeso.sim.jit import scalar
from eeso.sim.streaming import accumulate, composed

Ranges = tuple[tuple[int, int], ...]


def dynamic_rows(plant: Any = RIGID) -> tuple[Ranges, Ranges]:
    """``(dynamic, moved)``: the changing rows and those an ending robot keeps, for ``plant``.

    ``dynamic`` (:data:`eeso.gym.kernel.DYNAMIC`): ranges ``(lo, hi)`` of rows; ``moved`` the
    rows a robot ending its episode keeps (:data:`eeso.gym.kernel.MOVED`).

    A plant with states beyond ``x, y, phi, v, w`` (the motor-driven one) keeps them among
    the changing rows, one range more.
    """
    extra = plant.n_states
    if not extra:
        return K.DYNAMIC, K.MOVED
    lo = layout(plant).plant_s
    return (*K.DYNAMIC, (lo, lo + extra)), (*K.MOVED, (lo, lo + extra))


def layout(plant: Any) -> L.MemberLayout:
    """The environment's work array layout on ``plant`` (for the EESO it observes with)."""
    return L.member_layout(get_controller("eeso"), plant)


def _rows_module(lay: L.MemberLayout) -> types.ModuleType:
    """:mod:`eeso.sim.layout` with the row count and the plant's rows of ``lay`` (the copies' ``L``)."""
    mod = types.ModuleType(L.__name__)
    mod.__dict__.update(vars(L))
    mod.__dict__.update(W_ROWS=lay.rows, W_PLANT_S=lay.plant_s, W_PLANT_P=lay.plant_p)
    return mod


def blocked(W0, n, plant=RIGID):  # type: ignore[no-untyped-def]
    """The changing rows of ``n`` robots' work arrays, ``(blocks, N_DYNAMIC, COLS)``.

    Robot ``i`` in column ``i % BLOCK`` of block ``i // BLOCK``, every robot at the
    template ``W0`` (``(W_ROWS, 1)``).
    """
    dynamic, _ = dynamic_rows(plant)
    nblocks = (n + K.BLOCK - 1) // K.BLOCK
    rows = np.concatenate([W0[lo:hi, 0] for lo, hi in dynamic])
    return np.ascontiguousarray(np.broadcast_to(rows[None, :, None], (nblocks, rows.size, K.COLS)))


def column(D, W0, i, plant=RIGID):  # type: ignore[no-untyped-def]
    """Robot ``i``'s whole work-array column (a copy): the template with ``D``'s rows in."""
    dynamic, _ = dynamic_rows(plant)
    col = W0[:, 0].copy()
    d = D[i // K.BLOCK, :, i % K.BLOCK]
    q = 0
    for lo, hi in dynamic:
        col[lo:hi] = d[q : q + hi - lo]
        q += hi - lo
    return col


_PLANT_STEPS: dict[tuple[Any, ...], dict[str, Any]] = {}


def _plant_step_robots(plant: Any) -> dict[str, Any]:
    """:data:`STEP_ROBOTS` for another plant member (or other metric members).

    Its supervision (folding the metrics registered now), step and changing rows.
    """
    key = (plant, registered())
    if key not in _PLANT_STEPS:
        sup, adv = (scalar(f) for f in loop.plant_kernels(plant))
        dynamic, moved = dynamic_rows(plant)
        lay = layout(plant)
        glb = {**K._step_robots_py.__globals__, "_supervise": sup, "_advance": adv,
               "MOVED": moved, "N_MOVED": sum(hi - lo for lo, hi in moved),
               "DYNAMIC": dynamic, "N_DYNAMIC": sum(hi - lo for lo, hi in dynamic),
               "L": _rows_module(lay), "PARAMETERS": (*K.PARAMETERS, (lay.plant_p, lay.rows))}  # fmt: skip
        for name in ("_moved", "_step_block", "_reset"):
            fn = glb[name]
            glb[name] = K._inline(types.FunctionType(fn.__code__, glb, name, fn.__defaults__))
        fn = types.FunctionType(K._step_robots_py.__code__, glb, "_step_robots_py")
        where = f"{plant.name}_{lay.plant_s}_{lay.plant_p}_{lay.rows}"  # constants compiled in
        tag = kernel_tag(where, loop.plant_kernels(plant))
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


__all__ = ["blocked", "column", "dynamic_rows", "layout", "step_robots"]
