"""What a plant member of the loop declares: its states, its step, its torque and its options.

A plant member is the robot the sampled loop (:mod:`eeso.sim.loop`) integrates between two
controller samples. Every member's first five states are the rigid body's
``(x, y, phi, v, w)`` (rows ``W_S .. W_S + 4``): the pose ``(x, y, phi)`` is what the
sensors measure, ``v, w`` what the wheel encoders see. A member declares

- ``states``: the names of its further states, as many as it needs (rows ``W_PLANT_S + q``,
  zero at the start), e.g. the torques of its drives;
- ``params``: its ``[plant]`` scenario keys (:class:`~eeso.observers.family.Param`: default,
  unit, allowed range); their values become its parameter rows ``W_PLANT_P + q`` in that
  order through ``rows`` (by default the values themselves; ``n_rows`` says how many rows
  ``rows`` gives when they are not one per key);
- ``step(W, i, h)``: the ``jitable`` kernel of one step of length ``h`` of robot(s) ``i``,
  with the torque the controller holds (``W_S + S_TAU``), the slip factors (``W_SLIP``) and
  ``d_v, d_w`` at the stage times ``t, t + h/2, t + h`` (``W_D``);
- ``torque(W, i) -> (tau_r, tau_l)``: the torque that acts on the wheels now, before slip
  (the held torque for the rigid plant; what the drives deliver for the motor-driven one),
  from which the simulator computes what the disturbance estimate should be.

The work array is laid out from the members chosen: the plant's rows come last, as many as
it declares, and ``W_PLANT_S``, ``W_PLANT_P`` (import them from :mod:`eeso.plants.base` or
:mod:`eeso._rows` and read them as plain names, or use :func:`plant_state` and
:func:`plant_param`) are compile-time constants that the loop binds for each combination of
method and plant (:func:`eeso.sim.loop.plant_kernels`). The kernels run in both engines
(write them with ``np`` functions only, as the observer family's). The rigid plant (:mod:`eeso.plants.rigid`) and the motor-driven plant
(:mod:`eeso.plants.motor`) are the built-in members; :func:`eeso.plants.register_plant`
adds one.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from eeso._jit import jitable
from eeso._rows import W_PLANT_P, W_PLANT_S
from eeso._types import FloatArray
from eeso.observers.family import Param


def value_rows(params: tuple[Param, ...], settings: Mapping[str, Any]) -> FloatArray:
    """The values of ``params`` in ``settings`` as rows, one per key: ``(len(params), ...)``."""
    values = [np.asarray(settings[p.key], dtype=float) for p in params]
    return stack_rows(values)


def stack_rows(values: list[Any]) -> FloatArray:
    """``values`` (numbers or arrays, broadcast together) as the rows of one array."""
    values = [np.asarray(v, dtype=float) for v in values]
    shape = np.broadcast_shapes(*(v.shape for v in values)) if values else ()
    out = np.zeros((len(values), *shape))
    for q, v in enumerate(values):
        out[q] = v
    return out


@dataclass(frozen=True)
class LoopPlant:
    """A plant member of the sampled loop (see the module docstring).

    Parameters
    ----------
    name : str
        The ``plant.type`` users write.
    step : callable
        ``step(W, i, h)``: one integration step of length ``h``.
    torque : callable
        ``torque(W, i) -> (tau_r, tau_l)``: the wheel torques before slip at the state now.
    states : tuple of str
        Its states beyond ``x, y, phi, v, w``.
    params : tuple of Param
        Its ``[plant]`` keys (``plant.<name>``).
    rows : callable, optional
        ``rows(settings) -> (n_params,)`` or ``(n_params, N)`` parameter rows from the values
        of ``params`` (default :func:`value_rows`: the values in order).
    n_rows : int, optional
        How many parameter rows ``rows`` gives (default: one per key of ``params``).
    doc : str
        One line: what it is.
    """

    name: str
    step: Callable[..., Any]
    torque: Callable[..., Any]
    states: tuple[str, ...] = ()
    params: tuple[Param, ...] = ()
    rows: Callable[[Mapping[str, Any]], FloatArray] | None = None
    doc: str = field(default="", compare=False)
    n_rows: int | None = None

    @property
    def n_states(self) -> int:
        """Its state rows beyond ``x, y, phi, v, w`` (from ``W_PLANT_S``)."""
        return len(self.states)

    @property
    def n_params(self) -> int:
        """Its parameter rows (from ``W_PLANT_P``)."""
        return len(self.params) if self.n_rows is None else self.n_rows

    @property
    def keys(self) -> tuple[str, ...]:
        """Its ``[plant]`` keys without the ``plant.`` prefix."""
        return tuple(p.key.split(".")[-1] for p in self.params)

    def param_rows(self, settings: Mapping[str, Any]) -> FloatArray:
        """Its parameter rows for ``settings`` (each key of ``params`` to a value or array)."""
        full = {p.key: settings.get(p.key, p.default) for p in self.params}
        for p in self.params:
            np.vectorize(p.check)(full[p.key])
        rows = (self.rows or (lambda s: value_rows(self.params, s)))(full)
        rows = np.asarray(rows, dtype=float)
        if rows.shape[:1] != (self.n_params,):
            raise ValueError(
                f"plant {self.name!r}: rows must give {self.n_params} rows (n_rows); "
                f"got shape {rows.shape}"
            )
        return rows


@jitable
def plant_param(W, i, q):  # type: ignore[no-untyped-def]
    """Parameter row ``q`` of the plant member (``W[W_PLANT_P + q, i]``)."""
    return W[W_PLANT_P + q, i]


@jitable
def plant_state(W, i, q):  # type: ignore[no-untyped-def]
    """Further state ``q`` of the plant member (``W[W_PLANT_S + q, i]``; 0 is its first beyond ``w``)."""
    return W[W_PLANT_S + q, i]


__all__ = [
    "W_PLANT_P",
    "W_PLANT_S",
    "LoopPlant",
    "plant_param",
    "plant_state",
    "stack_rows",
    "value_rows",
]
