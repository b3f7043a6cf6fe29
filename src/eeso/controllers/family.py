"""The law family and the methods users pick by name (``controller.type``).

A **law** is a small module that declares its parameters (scenario keys, :class:`Param`),
its sizes (``n_params`` parameter rows, ``rows(settings)``, read with :func:`law_param`,
``W[LAW_P + q, i]``; ``n_states`` state rows, :func:`law_state`, ``W[LAW_S + q, i]``) and
three ``jitable`` kernels over the work array:

- ``start(W, i, e_x, e_y)``: at the first sample, set the law's own state
  (``W[LAW_S + q, i]``: integrators, filters, the previous error);
- ``control(W, i, e_x, e_y, phi, z0, ..., z5) -> (U_x, U_y, tau_r, tau_l)``: the commanded
  heading-point acceleration and wheel torques from the measured tracking error
  ``e = p_meas - r`` (model ``l``), the measured heading ``phi``, the observer's six
  standard estimates ``z = (z1x, z1y, z2x, z2y, z3x, z3y)`` (NaN without an observer) and whatever else it reads from ``W`` (the reference sample
  ``W_REF``, the parameter rows, the plant state for the ``ideal`` law);
- ``after(W, i, e_x, e_y, tau_r_cmd, tau_l_cmd, tau_r, tau_l)``: after the actuator limits,
  update the law's state knowing the torque that was applied.

A **method** (:class:`Method`) is an observer member (:mod:`eeso.observers.family`, or
none), the output it observes (``y = p - w_out r``) and a law; it registers under the
name users type with :func:`register_method`. The CLI choices, the scenario schema and
the engines' dispatch all read :data:`CONTROLLERS`.

``LAW_S`` and ``LAW_P`` are the first rows of the law's slot in the work array; each
compiled combination binds its own (:func:`eeso.sim.loop.compose`), so a kernel names them
as module globals imported from this module (or :mod:`eeso._rows`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from eeso._jit import jitable
from eeso._rows import LAW_P, LAW_S
from eeso._types import FloatArray
from eeso._user import call_member
from eeso.observers.family import ObserverKind, Param

LawRows = Callable[[Mapping[str, Any]], FloatArray]


@jitable
def law_param(W, q, i):  # type: ignore[no-untyped-def]
    """Parameter row ``q`` of the chosen law (``W[LAW_P + q, i]``)."""
    return W[LAW_P + q, i]


@jitable
def law_state(W, q, i):  # type: ignore[no-untyped-def]
    """State row ``q`` of the chosen law (``W[LAW_S + q, i]``)."""
    return W[LAW_S + q, i]


@jitable
def no_start(W, i, ex, ey):  # type: ignore[no-untyped-def]
    """A law without state: nothing to start."""
    return None


@jitable
def no_after(W, i, ex, ey, trc, tlc, tr, tl):  # type: ignore[no-untyped-def]
    """A law without state: nothing to update."""
    return None


def param_rows(settings: Mapping[str, Any], params: tuple[Param, ...]) -> FloatArray:
    """The values of ``params`` as parameter rows, one each in the declared order.

    ``settings`` maps each key to a float or an ``(N,)`` array.
    """
    if not params:
        return np.zeros(0)
    values = np.broadcast_arrays(*(np.asarray(settings[p.key], dtype=float) for p in params))
    return np.stack(values)


def no_law_rows(settings: Mapping[str, Any]) -> FloatArray:
    """No parameter rows."""
    return np.zeros(0)


@dataclass(frozen=True)
class Law:
    """A member of the law family (see the module docstring).

    Parameters
    ----------
    name : str
        The law's name.
    control : callable
        The ``jitable`` control kernel,
        ``control(W, i, e_x, e_y, phi, z0, ..., z5) -> (U_x, U_y, tau_r, tau_l)``
        (see the module docstring); its parameters are read with :func:`law_param`.
    start, after : callable
        The ``jitable`` state kernels ``start(W, i, e_x, e_y)`` and
        ``after(W, i, e_x, e_y, tau_r_cmd, tau_l_cmd, tau_r, tau_l)``, which write the
        law's state (:func:`law_state`); default: none (:func:`no_start`, :func:`no_after`).
    rows : callable
        ``rows(settings)`` -> parameter rows, ``settings`` mapping each key of ``params``
        to its value (a float, or an ``(N,)`` array over a batch).
    params : tuple of Param
        The scenario keys it reads.
    n_states : int
        Its state rows (default none).
    n_params : int, optional
        Its parameter rows (default one per key of ``params``).
    """

    name: str
    control: Callable[..., Any]
    start: Callable[..., Any] = no_start
    after: Callable[..., Any] = no_after
    rows: LawRows = no_law_rows
    params: tuple[Param, ...] = ()
    n_states: int = 0
    n_params: int = -1

    def __post_init__(self) -> None:
        if self.n_params == -1:
            object.__setattr__(self, "n_params", len(self.params))
        if not (isinstance(self.n_states, int) and isinstance(self.n_params, int)
                and self.n_states >= 0 and self.n_params >= 0):  # fmt: skip
            raise ValueError(
                f"law {self.name!r}: n_states and n_params must be integers >= 0; got "
                f"{self.n_states!r}, {self.n_params!r}"
            )


@dataclass(frozen=True)
class Method:
    """A controller users pick by name: an observer, its measured output and a law.

    Parameters
    ----------
    name : str
        The name users type (``controller.type``, ``--controller``).
    observer : ObserverKind or None
        The observer member; None for a method without an observer.
    output_weight : float
        ``w_out`` of the observer's output ``y = p - w_out r`` (1: the tracking error, the
        enhanced observers; 0: the heading point, the conventional ESO).
    law : Law
        The law member.
    summary : str
        One line: what it is.
    source : str
        Where it comes from.
    linear : bool
        Whether the loop is linear in the heading-point coordinates (the linear bounds,
        certificates and margins apply only then).
    embeddable : bool
        Whether it can run on a real robot (needs no true state or disturbance).
    measures_wheel_speeds : bool
        Whether the law reads the wheel speeds (encoders) besides the pose.
    """

    name: str
    observer: ObserverKind | None
    output_weight: float
    law: Law
    summary: str = ""
    source: str = ""
    linear: bool = True
    embeddable: bool = True
    measures_wheel_speeds: bool = False

    def __reduce_ex__(self, protocol: Any) -> Any:
        """A registered method pickles as its name: its members hold compiled kernels."""
        if CONTROLLERS.get(self.name) is self:
            return (_registered, (self.name,))
        return super().__reduce_ex__(protocol)

    @property
    def params(self) -> tuple[Param, ...]:
        """Every scenario key the method's members read."""
        obs = self.observer.params if self.observer is not None else ()
        return obs + self.law.params

    @property
    def key(self) -> str:
        """The compiled combination: observer and law names (one compiled copy each)."""
        return f"{self.observer.name if self.observer else 'none'}+{self.law.name}"

    def rows(self, settings: Mapping[str, Any], gains: Any, ts: float) -> FloatArray:
        """The observer's then the law's parameter rows, ``(n,)`` or ``(n, N)``.

        ``n`` is the observer's ``n_params`` plus the law's (:func:`eeso.sim.layout.member_layout`).

        Parameters
        ----------
        settings : mapping
            The value of each key of :attr:`params` (float or ``(N,)``).
        gains : ObserverGains
            ``beta1, beta2, beta3`` (2 x 2, or ``(N, 2, 2)``) by iteration, ``ad``, ``bd``.
        ts : float
            The sample period [s].
        """
        values = dict(settings)
        parts = []
        if self.observer is not None:
            where = f"observer {self.observer.name!r}: its rows"
            obs = call_member(self.observer.rows, where, values, gains, ts)
            parts.append((np.asarray(obs, dtype=float), self.observer.n_params, where))
        where = f"law {self.law.name!r}: its rows"
        law = call_member(self.law.rows, where, values)
        parts.append((np.asarray(law, dtype=float), self.law.n_params, where))
        for rows, count, where in parts:
            if rows.ndim not in (1, 2) or rows.shape[0] != count:
                raise ValueError(
                    f"method {self.name!r}: {where} must be {count} rows (its n_params); got "
                    f"shape {rows.shape}"
                )
        n = max([r.shape[1] for r, _, _ in parts if r.ndim == 2], default=0)
        if n == 0:
            return np.concatenate([r for r, _, _ in parts])
        return np.concatenate([np.broadcast_to(r if r.ndim == 2 else r[:, None], (r.shape[0], n))
                               for r, _, _ in parts])  # fmt: skip


CONTROLLERS: dict[str, Method] = {}


def _registered(name: str) -> Method:
    """The registered method ``name`` (unpickling: it must be registered here too)."""
    if name not in CONTROLLERS:
        raise ValueError(
            f"controller {name!r} is not registered in this process; register it before "
            "unpickling what uses it"
        )
    return CONTROLLERS[name]


def register_method(method: Method) -> Method:
    """Make ``method`` selectable by its name everywhere a controller is chosen.

    Parameters
    ----------
    method : Method
        The method; its name must be new.

    Returns
    -------
    Method
        ``method`` itself.

    Examples
    --------
    >>> sorted(CONTROLLERS)[:3]
    ['eeso', 'eso', 'eso-ff']
    """
    if not method.name or method.name in CONTROLLERS and CONTROLLERS[method.name] is not method:
        raise ValueError(f"controller name must be new and non-empty; got {method.name!r}")
    for fn in (method.law.control, method.law.start, method.law.after):
        if not getattr(fn, "__code__", None):
            raise ValueError(f"method {method.name!r}: law kernels must be Python functions")
    CONTROLLERS[method.name] = method
    return method


def get_controller(name: str) -> Method:
    """The method called ``name`` (see :data:`CONTROLLERS`).

    Examples
    --------
    >>> get_controller("eeso").observer.name
    'linear'
    """
    try:
        return CONTROLLERS[name]
    except KeyError:
        raise ValueError(
            f"controller.type must be one of {sorted(CONTROLLERS)}; got {name!r}"
        ) from None


__all__ = [
    "CONTROLLERS",
    "Law",
    "Method",
    "get_controller",
    "law_param",
    "law_state",
    "no_after",
    "no_law_rows",
    "no_start",
    "param_rows",
    "register_method",
]
