"""The observer family: what a member declares and the registry the loop picks it from.

An observer member is a small module that declares

- its parameters: the scenario keys it reads (``observer.*``), each with a unit, a default
  and its allowed range (:class:`Param`);
- the discretisations it supports (``observer.discretisation``);
- ``rows(settings, gains, ts)``: its parameter rows of the work array (at most
  :data:`eeso.sim.layout.N_MEMBER`), read by its kernels from ``W[W_P + P_OBS + q, i]``;
- ``update``: the ``jitable`` kernel of one sample,
  ``update(W, i, z0, z1, z2, z3, z4, z5, u_x, u_y, y_x, y_y) -> (z0', ..., z5')``, with the
  state ``z = (z1x, z1y, z2x, z2y, z3x, z3y)``, the input ``U`` the observer is told and its
  measured output ``y`` (``e = p - r`` for the enhanced observers, ``p`` for the ESO).

Every member has the same start (``z1`` at the first measured output, ``z2`` at zero or at
what the reference tells, ``z3 = 0``) and the law reads the same estimates: ``z2`` the
velocity (error), ``z3`` the disturbance. Members register with :func:`register_observer`;
a method (:mod:`eeso.controllers`) names one. The kernels run in every engine (NumPy,
compiled), in :class:`eeso.Controller` and in the generated C: write them with ``np``
functions only (``abs``, ``sign``, ``where``, ``minimum``, ``maximum``, ``sqrt``, ``**``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from eeso._jit import jitable
from eeso._rows import N_MEMBER, P_AD, P_BD, P_OBS, P_TS, W_P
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
    """No parameter rows (all zero)."""
    return np.zeros(N_MEMBER)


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
        Its ``jitable`` sample kernel,
        ``update(W, i, z0, z1, z2, z3, z4, z5, u_x, u_y, y_x, y_y) -> (z0', ..., z5')``:
        robot ``i``'s observer state ``z`` one sample later, from the input ``U`` the
        observer is told and the measured output ``y``; its parameters are read with
        :func:`member_param` and :func:`sample_period`.
    rows : callable
        ``rows(settings, (beta1, beta2, beta3), ts)`` -> its parameter rows
        (``(N_MEMBER,)`` or ``(N_MEMBER, N)``): ``settings`` maps each key of ``params``
        to its value, the gains are 2x2 (or ``(N, 2, 2)``), ``ts`` is the sample period [s].
    params : tuple of Param
        The scenario keys it reads.
    discretisations : tuple of str
        The ``observer.discretisation`` values it supports.
    linear : bool
        Whether it is the linear ESO (the linear analysis applies).
    doc : str
        One line: what it is.
    """

    name: str
    update: Callable[..., Any]
    rows: Rows = no_rows
    params: tuple[Param, ...] = ()
    discretisations: tuple[str, ...] = ("euler",)
    linear: bool = False
    doc: str = field(default="", compare=False)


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
def linear_row(W, r, i, z0, z1, z2, z3, z4, z5, u0, u1, u2, u3):  # type: ignore[no-untyped-def]
    """Row ``r`` of ``Ad z + Bd [U; y]``, summed left to right in every engine.

    ``Ad``, ``Bd`` are stored row-major in the parameter rows.
    """
    a = W_P + P_AD + 6 * r
    b = W_P + P_BD + 4 * r
    return (
        W[a, i] * z0 + W[a + 1, i] * z1 + W[a + 2, i] * z2 + W[a + 3, i] * z3
        + W[a + 4, i] * z4 + W[a + 5, i] * z5
        + W[b, i] * u0 + W[b + 1, i] * u1 + W[b + 2, i] * u2 + W[b + 3, i] * u3
    )  # fmt: skip


@jitable
def linear_update(W, i, z0, z1, z2, z3, z4, z5, ux, uy, yx, yy):  # type: ignore[no-untyped-def]
    """The linear ESO/EESO: ``z+ = Ad z + Bd [U; y]`` (forward Euler or exact hold)."""
    return (
        linear_row(W, 0, i, z0, z1, z2, z3, z4, z5, ux, uy, yx, yy),
        linear_row(W, 1, i, z0, z1, z2, z3, z4, z5, ux, uy, yx, yy),
        linear_row(W, 2, i, z0, z1, z2, z3, z4, z5, ux, uy, yx, yy),
        linear_row(W, 3, i, z0, z1, z2, z3, z4, z5, ux, uy, yx, yy),
        linear_row(W, 4, i, z0, z1, z2, z3, z4, z5, ux, uy, yx, yy),
        linear_row(W, 5, i, z0, z1, z2, z3, z4, z5, ux, uy, yx, yy),
    )


@jitable
def member_param(W, q, i):  # type: ignore[no-untyped-def]
    """Parameter row ``q`` of the chosen observer member."""
    return W[W_P + P_OBS + q, i]


@jitable
def sample_period(W, i):  # type: ignore[no-untyped-def]
    """The controller's sample period ``Ts`` [s]."""
    return W[W_P + P_TS, i]


LINEAR = register_observer(
    ObserverKind(
        "linear",
        linear_update,
        discretisations=("euler", "zoh"),
        linear=True,
        doc="the paper's linear (extended) state observer, eqs. (16), (20)",
    )
)

__all__ = [
    "LINEAR",
    "OBSERVERS",
    "ObserverKind",
    "Param",
    "axis_gains",
    "linear_row",
    "linear_update",
    "member_param",
    "no_rows",
    "register_observer",
    "sample_period",
]
