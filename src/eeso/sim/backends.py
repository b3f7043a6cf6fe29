"""Registry of simulation backends: name -> function ``Plan -> Trace``."""

from __future__ import annotations

from collections.abc import Callable

from eeso.sim.numpy_engine import run_numpy
from eeso.sim.plan import Plan
from eeso.sim.trace import Trace

Backend = Callable[[Plan], Trace]

BACKENDS: dict[str, Backend] = {"numpy": run_numpy}
PREFERENCE = ("numpy",)  # fastest first; "auto" takes the first registered


def get_backend(name: str) -> Backend:
    """The backend called ``name``, or the fastest available for ``"auto"``."""
    if name == "auto":
        name = next(b for b in PREFERENCE if b in BACKENDS)
    try:
        return BACKENDS[name]
    except KeyError:
        raise ValueError(f"backend must be one of {['auto', *BACKENDS]}; got {name!r}") from None
