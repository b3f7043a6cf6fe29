"""Registry of simulation engines: name -> ``engine(plan, every, record) -> (trace, metrics)``.

Every engine runs the same sampled loop (:mod:`eeso.sim.loop`) and returns the trace at
every ``every``-th sample (None when ``record`` is false: metrics only, memory independent
of the number of steps; None too when a ``sink`` receives the trace chunk by chunk) and the
metrics streamed over every sample. ``"numba"`` (the
compiled engine, :mod:`eeso.sim.numba_engine`, imported on first use) is registered when
Numba is installed; ``"auto"`` takes the first registered name of :data:`PREFERENCE`.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Callable

from eeso._types import FloatArray
from eeso.sim.numpy_engine import run_numpy_full
from eeso.sim.plan import Plan
from eeso.sim.trace import Trace

Engine = Callable[..., tuple[Trace | None, dict[str, FloatArray]]]
"""``engine(plan, every, record, sink=None)``: see :func:`eeso.sim.numpy_engine.run_numpy_full`."""

BACKENDS: dict[str, Engine] = {"numpy": run_numpy_full}
if importlib.util.find_spec("numba") is not None:
    # imported on first use: Numba and the engine's kernel set-up take a second or two

    def _run_numba(
        plan: Plan, every: int, record: bool, sink: Callable[[Trace], None] | None = None
    ) -> tuple[Trace | None, dict[str, FloatArray]]:
        from eeso.sim.numba_engine import run

        return run(plan, every, record, sink)

    BACKENDS["numba"] = _run_numba
PREFERENCE = ("numba", "numpy")  # fastest first; "auto" takes the first registered


def resolve(name: str) -> str:
    """The backend name ``name`` stands for (``"auto"``: the fastest registered).

    Examples
    --------
    >>> resolve("numpy")
    'numpy'
    """
    if name == "auto":
        return next(b for b in PREFERENCE if b in BACKENDS)
    if name not in BACKENDS:
        raise ValueError(f"backend must be one of {['auto', *BACKENDS]}; got {name!r}")
    return name


def get_backend(name: str) -> Engine:
    """The engine called ``name``, or the fastest available for ``"auto"``."""
    return BACKENDS[resolve(name)]
