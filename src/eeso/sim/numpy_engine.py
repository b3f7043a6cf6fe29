"""The NumPy engine: the sampled loop of :mod:`eeso.sim.loop` stepped for a whole batch at once.

A thin shell: per sample it fills the input rows of the work array (measured pose through
the sensor delay and noise, reference, disturbances, slip), calls :func:`~eeso.sim.loop.sample`
and :func:`~eeso.sim.loop.supervise` on every robot at once (``i`` is a slice), copies the
record out and calls :func:`~eeso.sim.loop.advance` per RK4 step. The kernels run against
:func:`numpy_namespace`, so their trigonometry is the compiled engine's.
"""

from __future__ import annotations

import functools
import types
from collections.abc import Callable
from typing import Any

import numpy as np

from eeso._jit import rebind
from eeso._types import FloatArray
from eeso.controllers import Method, get_controller
from eeso.metrics.family import registered
from eeso.plants.base import LoopPlant
from eeso.sim import loop
from eeso.sim import streaming as ST
from eeso.sim.inputs import InputStream
from eeso.sim.layout import W_DIV, work_array
from eeso.sim.loop import clock, finished
from eeso.sim.loop import record as record_row
from eeso.sim.plan import Plan
from eeso.sim.trace import Trace
from eeso.sim.trace_build import Recorder
from eeso.sim.trig import PLAIN_NAMES, fast_cos, fast_mod, fast_sin


@functools.cache
def numpy_namespace() -> types.ModuleType:
    """The ``np`` the NumPy engine runs the shared kernels against (see the module docstring).

    Examples
    --------
    >>> ns = numpy_namespace()
    >>> bool(ns.sin(np.array([1.0]))[0] == fast_sin(1.0))
    True
    """
    ns = types.ModuleType("eeso_numpy_engine_np")
    for name in PLAIN_NAMES:
        setattr(ns, name, getattr(np, name))
    ns.where = np.where  # type: ignore[attr-defined]
    ns.sin, ns.cos = _ufuncs()  # type: ignore[attr-defined]
    ns.mod = fast_mod  # type: ignore[attr-defined]
    return ns


def _ufuncs() -> tuple[Any, Any]:
    """``fast_sin``/``fast_cos`` over arrays: compiled by Numba when installed, else NumPy.

    The compiled ones (:func:`eeso.sim.compiled.sin_array`) are one call instead of some
    thirty array operations of the NumPy polynomial. Both give the same bits.
    """
    try:
        from eeso.sim.compiled import cos_array, sin_array
    except ImportError:  # pragma: no cover - numba is a dependency
        return fast_sin, fast_cos

    def over(compiled: Any) -> Any:
        def call(x: Any) -> Any:
            a = np.asarray(x, dtype=float)
            return compiled(a) if a.ndim == 1 else compiled(a.ravel()).reshape(a.shape)

        return call

    return over(sin_array), over(cos_array)


_KERNELS: dict[tuple[Any, ...], tuple[Any, Any, Any]] = {}


def _kernels(method: Method, plant: LoopPlant) -> tuple[Any, Any, Any]:
    """The loop's kernels for ``method`` on ``plant`` against the NumPy engine's namespace.

    One set per observer, law and plant combination.
    """
    key = (method.key, plant, registered())  # and the metric members registered now
    if key not in _KERNELS:
        cache: dict[Any, Any] = {}
        ns = numpy_namespace()
        supervise, advance = loop.plant_kernels(plant, method)
        _KERNELS[key] = (
            rebind(loop.compose(method), ns, cache),
            rebind(supervise, ns, cache),
            rebind(advance, ns, cache),
        )
    return _KERNELS[key]


def plant_kernel(plant: LoopPlant, method: Method | None = None) -> Any:
    """``advance(W, i, h)`` of ``plant`` against the NumPy engine's namespace.

    For the work array laid out for ``method`` (default the paper's EESO) on that plant.
    """
    return _kernels(method or get_controller("eeso"), plant)[2]


def run_numpy_full(
    plan: Plan,
    every: int = 1,
    record: bool = True,
    sink: Callable[[Trace], None] | None = None,
) -> tuple[Trace | None, dict[str, FloatArray]]:
    """Simulate ``plan``: its :class:`Trace` and the streamed metrics of the full-rate run.

    The trace holds every ``every``-th sample; it is None when not ``record`` or when each
    chunk's trace goes to ``sink`` (see :class:`~eeso.sim.trace_build.Recorder`).
    """
    sample, supervise, advance = _kernels(plan.controller, plan.plant)
    n, h = plan.n, plan.h
    w_out = plan.controller.output_weight
    thr2 = plan.divergence_threshold**2
    W = work_array(plan)
    recorder = Recorder(plan, every, record, sink)
    ring = np.repeat(plan.initial.T[None, :3], plan.delay + 1, axis=0)
    batch = slice(0, n)  # every robot at once
    done = False
    with np.errstate(all="ignore"):
        for chunk in InputStream(plan).chunks():
            rec, rows = recorder.chunk(chunk.k0, chunk.ref)
            for c in range(chunk.size):
                k = chunk.k0 + c
                tk, steady = clock(k, plan.ts, plan.steady_state_from)
                chunk.load(W, c, ring, k, plan.delay)
                sample(W, batch, k == 0)
                supervise(W, batch, k, tk, steady, thr2, w_out)
                record_row(W, batch, rec, rows[c], batch)
                if np.all(finished(W, batch, k, plan.n_steps)):
                    done = True
                    break
                for p in range(plan.plant_steps):
                    chunk.load_stage(W, c, p)
                    advance(W, batch, h)
            recorder.flush(W[W_DIV].astype(np.int64))
            if done:
                break
    div = W[W_DIV].astype(np.int64)
    metrics = ST.finalize(ST.metric_block(W), div, plan.ts, plan.convergence_tolerance)
    return recorder.trace(div), metrics


def run_numpy(plan: Plan) -> Trace:
    """Simulate ``plan`` and return its :class:`Trace`."""
    trace, _ = run_numpy_full(plan)
    assert trace is not None
    return trace


__all__ = ["numpy_namespace", "plant_kernel", "run_numpy", "run_numpy_full"]
