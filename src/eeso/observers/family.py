"""The observer family: what a member declares and the registry the loop picks it from.

An observer member is a small module that declares

- its parameters: the scenario keys it reads (``observer.*``), each with a unit, a default
  and its allowed range (:class:`Param`);
- the discretisations it supports (``observer.discretisation``);
- its sizes: ``n_states`` state rows and ``n_params`` parameter rows of the work array, and
  which of its states are the six standard estimates ``(z1x, z1y, z2x, z2y, z3x, z3y)``
  (``estimates``: position, velocity and disturbance estimate per axis, what every law reads
  as ``z0 .. z5`` and the record keeps as ``observer``);
- ``rows(settings, gains, ts)``: its ``n_params`` parameter rows, read by its kernels with
  :func:`member_param` (``W[OBS_P + q, i]``);
- ``update``: the ``jitable`` kernel of one sample, ``update(W, i, u_x, u_y, y_x, y_y)``,
  which reads its state (:func:`observer_state`, ``W[OBS_Z + q, i]``) and writes the state
  of the next sample in place (``W[OBS_Z + q, i] = ...``, every read before the first
  write) from the input ``U`` the observer is told and its measured output ``y``
  (``e = p - r`` for the enhanced observers, ``p`` for the ESO).

``OBS_Z`` and ``OBS_P`` are the first state and parameter row of the observer's slot: the
loop lays the work array out from the chosen members (:func:`eeso.sim.layout.member_layout`)
and binds each combination's own values into a copy of the member's kernels (and of the
kernels they call) as compile-time constants, so a kernel names them as module globals,
imported from this module (or :mod:`eeso._rows`), never as ``module.OBS_Z``.

Every member has the same start (the estimate ``z1`` at the first measured output, ``z2``
at zero or at what the reference tells, every other state zero) and the law reads the same
estimates: ``z2`` the velocity (error), ``z3`` the disturbance. Members register with
:func:`register_observer`; a method (:mod:`eeso.controllers`) names one. The kernels run in
every engine (NumPy, compiled), in :class:`eeso.Controller` and in the generated C: write
them with ``np`` functions only (``abs``, ``sign``, ``where``, ``minimum``, ``maximum``,
``sqrt``, ``**``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from eeso._jit import jitable
from eeso._rows import OBS_P, OBS_Z, P_TS, W_P
from eeso._types import FloatArray


@dataclass(frozen=True)
class Param:
    """A scenario key a family member reads.

    Parameters
    ----------
    key : str
        The dotted scenario key, e.g. ``"observer.delta"``.
    default : float
        Its default value.
    unit : str
        Its unit (``"m"``, ``"1/s"``, ``""``).
    low, high : float
        The allowed range.
    low_open, high_open : bool
        Whether the range excludes its ends.
    doc : str
        One line: what it does.
    """

    key: str
    default: float
    unit: str
    low: float
    high: float
    low_open: bool = True
    high_open: bool = False
    doc: str = ""

    def check(self, value: float) -> float:
        """``value`` as a float, or ``ValueError`` naming the key and the range."""
        v = float(value)
        lo_ok = v > self.low if self.low_open else v >= self.low
        hi_ok = v < self.high if self.high_open else v <= self.high
        if not (np.isfinite(v) and lo_ok and hi_ok):
            raise ValueError(f"{self.key} must be in {self.range_text()}; got {value!r}")
        return v

    def range_text(self) -> str:
        """The allowed range as an interval, e.g. ``(2/3, 1]`` written with numbers."""
        return (
            f"{'(' if self.low_open else '['}{self.low:g}, {self.high:g}"
            f"{')' if self.high_open else ']'}"
        )


Rows = Callable[[Mapping[str, Any], tuple[FloatArray, FloatArray, FloatArray], float], FloatArray]


def no_rows(settings: Mapping[str, Any], gains: Any, ts: float) -> FloatArray:
    """No parameter rows."""
    return np.zeros(0)


@dataclass(frozen=True)
class ObserverKind:
    """A member of the observer family (see the module docstring).

    The family's protocol is documented here once; a member's kernels carry a one-line
    docstring saying what they compute.

    Parameters
    ----------
    name : str
        The member's name.
    update : callable
        Its ``jitable`` sample kernel, ``update(W, i, u_x, u_y, y_x, y_y)``: robot ``i``'s
        observer state one sample later, written in place, from the input ``U`` the
        observer is told and the measured output ``y``; its state is read with
        :func:`observer_state`, its parameters with :func:`member_param` and
        :func:`sample_period`.
    rows : callable
        ``rows(settings, gains, ts)`` -> its ``n_params`` parameter rows (``(n_params,)`` or
        ``(n_params, N)``): ``settings`` maps each key of ``params`` to its value, ``gains``
        gives ``beta1, beta2, beta3`` by iteration (2x2 each, or ``(N, 2, 2)``) and the
        discrete ``ad``, ``bd`` as attributes (:class:`~eeso.observers.ObserverGains`),
        ``ts`` is the sample period [s].
    params : tuple of Param
        The scenario keys it reads.
    discretisations : tuple of str
        The ``observer.discretisation`` values it supports.
    linear : bool
        Whether it is the linear ESO (the linear analysis applies).
    doc : str
        One line: what it is.
    n_states : int
        Its state rows (at least 6).
    n_params : int
        Its parameter rows.
    estimates : tuple of int
        Which of its states are ``z1x, z1y, z2x, z2y, z3x, z3y`` (default the first six).
    """

    name: str
    update: Callable[..., Any]
    rows: Rows = no_rows
    params: tuple[Param, ...] = ()
    discretisations: tuple[str, ...] = ("euler",)
    linear: bool = False
    doc: str = field(default="", compare=False)
    n_states: int = 6
    n_params: int = 0
    estimates: tuple[int, ...] = (0, 1, 2, 3, 4, 5)

    def __post_init__(self) -> None:
        est = tuple(self.estimates)
        if not (isinstance(self.n_states, int) and isinstance(self.n_params, int)
                and self.n_states >= 1 and self.n_params >= 0):  # fmt: skip
            raise ValueError(
                f"observer {self.name!r}: n_states must be an integer >= 1 and n_params >= 0; "
                f"got {self.n_states!r}, {self.n_params!r}"
            )
        if (
            len(est) != 6
            or len(set(est)) != 6
            or not all(isinstance(e, int) and 0 <= e < self.n_states for e in est)
        ):
            raise ValueError(
                f"observer {self.name!r}: estimates must be 6 distinct state indices in "
                f"[0, {self.n_states}); got {self.estimates!r}"
            )


OBSERVERS: dict[str, ObserverKind] = {}


def register_observer(kind: ObserverKind) -> ObserverKind:
    """Add ``kind`` to the family (by its name) and return it.

    Examples
    --------
    >>> OBSERVERS["linear"].discretisations
    ('euler', 'zoh')
    """
    if not kind.name or kind.name in OBSERVERS and OBSERVERS[kind.name] is not kind:
        raise ValueError(f"observer name must be new and non-empty; got {kind.name!r}")
    if not getattr(kind.update, "__code__", None):
        raise ValueError(f"observer {kind.name!r}: update must be a jitable Python function")
    OBSERVERS[kind.name] = kind
    return kind


def axis_gains(gains: tuple[FloatArray, FloatArray, FloatArray], name: str) -> FloatArray:
    """The per-axis gains ``(l1x, l1y, l2x, l2y, l3x, l3y)`` of diagonal gain matrices.

    Parameters
    ----------
    gains : tuple of ndarray
        ``beta1, beta2, beta3``, each 2x2 (or ``(N, 2, 2)`` for a batch).
    name : str
        The observer's name, for the error message.

    Returns
    -------
    ndarray
        ``(6,)``, or ``(6, N)`` for a batch.

    Raises
    ------
    ValueError
        If a gain matrix couples the axes.
    """
    out = []
    for b in gains:
        b = np.asarray(b, dtype=float)
        off = b[..., 0, 1], b[..., 1, 0]
        if np.any(off[0] != 0.0) or np.any(off[1] != 0.0):
            raise ValueError(
                f"observer.beta1..beta3 must be diagonal for the {name} observer (it is per axis)"
            )
        out += [b[..., 0, 0], b[..., 1, 1]]
    return np.stack(out)


@jitable
def observer_state(W, q, i):  # type: ignore[no-untyped-def]
    """State row ``q`` of the chosen observer member (``W[OBS_Z + q, i]``)."""
    return W[OBS_Z + q, i]


@jitable
def member_param(W, q, i):  # type: ignore[no-untyped-def]
    """Parameter row ``q`` of the chosen observer member (``W[OBS_P + q, i]``)."""
    return W[OBS_P + q, i]


@jitable
def sample_period(W, i):  # type: ignore[no-untyped-def]
    """The controller's sample period ``Ts`` [s]."""
    return W[W_P + P_TS, i]


@jitable
def linear_row(W, r, i, z, u):  # type: ignore[no-untyped-def]
    """Row ``r`` of ``Ad z + Bd [U; y]``, summed left to right in every engine.

    ``z`` is the state (6 values), ``u`` the input ``(U_x, U_y, y_x, y_y)``. ``Ad`` (6 x 6,
    row-major) and ``Bd`` (6 x 4) are the linear observer's 60 parameter rows.
    """
    z0, z1, z2, z3, z4, z5 = z
    u0, u1, u2, u3 = u
    a = OBS_P + 6 * r
    b = OBS_P + 36 + 4 * r
    return (
        W[a, i] * z0 + W[a + 1, i] * z1 + W[a + 2, i] * z2 + W[a + 3, i] * z3
        + W[a + 4, i] * z4 + W[a + 5, i] * z5
        + W[b, i] * u0 + W[b + 1, i] * u1 + W[b + 2, i] * u2 + W[b + 3, i] * u3
    )  # fmt: skip


@jitable
def linear_update(W, i, ux, uy, yx, yy):  # type: ignore[no-untyped-def]
    """The linear ESO/EESO: ``z+ = Ad z + Bd [U; y]`` (forward Euler or exact hold)."""
    z0, z1, z2 = observer_state(W, 0, i), observer_state(W, 1, i), observer_state(W, 2, i)
    z3, z4, z5 = observer_state(W, 3, i), observer_state(W, 4, i), observer_state(W, 5, i)
    z, u = (z0, z1, z2, z3, z4, z5), (ux, uy, yx, yy)
    n0 = linear_row(W, 0, i, z, u)
    n1 = linear_row(W, 1, i, z, u)
    n2 = linear_row(W, 2, i, z, u)
    n3 = linear_row(W, 3, i, z, u)
    n4 = linear_row(W, 4, i, z, u)
    n5 = linear_row(W, 5, i, z, u)
    W[OBS_Z, i] = n0
    W[OBS_Z + 1, i] = n1
    W[OBS_Z + 2, i] = n2
    W[OBS_Z + 3, i] = n3
    W[OBS_Z + 4, i] = n4
    W[OBS_Z + 5, i] = n5


def linear_rows(settings: Mapping[str, Any], gains: Any, ts: float) -> FloatArray:
    """Rows: ``Ad`` (36, row-major) then ``Bd`` (24), shared or one column per robot."""
    ad, bd = np.asarray(gains.ad, dtype=float), np.asarray(gains.bd, dtype=float)
    if ad.ndim == 2:
        return np.concatenate([ad.reshape(36), bd.reshape(24)])
    n = ad.shape[0]
    return np.concatenate([ad.reshape(n, 36).T, bd.reshape(n, 24).T])


LINEAR = register_observer(
    ObserverKind(
        "linear",
        linear_update,
        linear_rows,
        discretisations=("euler", "zoh"),
        linear=True,
        doc="the paper's linear (extended) state observer, eqs. (16), (20)",
        n_params=60,
    )
)

__all__ = [
    "LINEAR",
    "OBSERVERS",
    "ObserverKind",
    "Param",
    "axis_gains",
    "linear_row",
    "linear_rows",
    "linear_update",
    "member_param",
    "observer_state",
    "no_rows",
    "register_observer",
    "sample_period",
]
