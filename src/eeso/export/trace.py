"""The controller sample traced from the loop itself: whatever method, as sympy expressions.

:func:`trace_method` runs the very kernels every engine runs (:func:`eeso.sim.loop.compose`
for the chosen method: :func:`~eeso.sim.loop.begin` and :func:`~eeso.sim.loop.sample`) on a
symbolic work array (:class:`SymbolicWork`): each read of a parameter row gives a named
constant (its value kept for the constants table), each read of an input row a symbol of the
C interface (pose, reference, wheel speeds), each read of a state row the symbol of that
state in the controller struct, and each write records the new expression. Nothing of the
method's sequence is written here: the order is the kernels' own, so every observer and
law of the families exports with no C written by hand.

The observer update is traced on its own (:attr:`Traced.observer`), so the generated code
can also call it to advance over missed samples.
"""

from __future__ import annotations

import math
import types
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import sympy as sp

from eeso._rows import (
    P_APPLIED,
    P_KD,
    P_KP,
    P_LIMIT,
    P_MODEL,
    P_ROBOT,
    P_SPEED,
    P_STEP,
    P_TS,
    P_WOUT,
    P_Z1,
    P_Z2,
    R_TAU,
    R_U,
    R_UO,
    S_TAU,
    W_M,
    W_OUT,
    W_P,
    W_REF,
    W_S,
)
from eeso.export.symbolic import SYMPY_NP, Sym, _expr


def state_blocks(method: Any) -> dict[str, tuple[int, int]]:
    """The C names of the struct's state arrays of ``method``: name -> (first row of ``W``, size).

    ``z`` is the observer's whole state, ``law`` the law's (:func:`eeso.sim.layout.member_layout`).
    """
    from eeso.sim.layout import member_layout

    lay = member_layout(method)
    return {"z": (lay.obs_z, lay.n_obs_z), "tau_prev": (W_S + S_TAU, 2),
            "law": (lay.law_s, lay.n_law_s)}  # fmt: skip


MODEL_NAMES = ("NOM_M", "NOM_J", "NOM_WHEEL_R", "NOM_HALF_TRACK", "NOM_L")


def _where(cond: Any, a: Any, b: Any) -> Any:
    """``np.where`` on symbols: a ternary (``Piecewise``) that evaluates one branch."""
    if isinstance(cond, bool | np.bool_):
        return a if cond else b
    c = _expr(cond)
    if isinstance(c, sp.Piecewise) and len(c.args) == 2 and c.args[0][0] == 1:
        rel = c.args[0][1]
    else:
        rel = sp.Ne(c, 0)
    return Sym(sp.Piecewise((_expr(a), rel), (_expr(b), True)))


def _logical(op: Callable[..., Any]) -> Callable[..., Any]:
    def fn(*args: Any) -> Any:
        if all(isinstance(a, bool | np.bool_) for a in args):
            return op(*args)
        return Sym(sp.Piecewise((1, op(*(sp.Ne(_expr(a), 0) for a in args))), (0, True)))

    return fn


class Bindings:
    """Named intermediate values of a trace, in the order they were computed.

    ``min``/``max`` of two large expressions make sympy search for relations between them
    (slow, and unreadable C); their arguments are bound to fresh symbols ``b0, b1, ...``
    instead, each printed once as a ``const`` before its first use.
    """

    active: list[tuple[sp.Symbol, sp.Expr]] | None = None
    prefix = "b"

    @classmethod
    def bind(cls, value: Any) -> Any:
        """``value``, or while bindings are active a symbol bound to it (atoms and numbers as they are)."""
        e = _expr(value)
        if cls.active is None or e.is_Atom or isinstance(value, float | int) or e.has(sp.oo):
            return value
        # keep what sympy knows of the value's sign, so that limits fold (oo / positive)
        sign = {"positive": True} if e.is_positive else (
            {"nonnegative": True, "real": True} if e.is_nonnegative else {"real": True}
        )
        sym = sp.Symbol(f"{cls.prefix}{len(cls.active)}", **sign)
        cls.active.append((sym, e))
        return Sym(sym)


def _bound(fn: Callable[..., Any]) -> Callable[..., Any]:
    return lambda *args: fn(*(Bindings.bind(a) for a in args))


def _cut(fn: Callable[..., Any]) -> Callable[..., Any]:
    """``fn`` whose results are bound (:class:`Bindings`).

    A kernel's outputs are then printed once, not repeated inside every expression that
    uses them.
    """

    def call(*args: Any) -> Any:
        out = fn(*args)
        return tuple(Bindings.bind(v) for v in out) if isinstance(out, tuple) else out

    return call


#: Kernels of the sample whose outputs are cut points of the trace.
CUTS = ("measured_errors", "law_control", "actuate", "observer_input")


#: The ``np`` of the traced kernels: :data:`eeso.export.symbolic.SYMPY_NP` and selects.
TRACE_NP = types.SimpleNamespace(
    **{**vars(SYMPY_NP), "minimum": _bound(SYMPY_NP.minimum), "maximum": _bound(SYMPY_NP.maximum)},
    where=_where,
    sign=lambda x: Sym(sp.sign(_expr(x))),
    nan=math.nan,
    inf=math.inf,
    logical_and=_logical(sp.And),
    logical_or=_logical(sp.Or),
    logical_not=lambda x: not x if isinstance(x, bool) else Sym(1 - _expr(x)),
)


class SymbolicWork:
    """A work array whose cells are numbers or :class:`Sym` expressions, row by row.

    Parameters
    ----------
    cells : dict
        The initial value of every row the kernels may read.
    """

    def __init__(self, cells: dict[int, Any]) -> None:
        self.cells = dict(cells)
        self.written: set[int] = set()

    def __getitem__(self, key: tuple[int, Any]) -> Any:
        row = key[0]
        if row not in self.cells:
            raise KeyError(f"the traced kernels read work-array row {row}, which has no symbol")
        return self.cells[row]

    def __setitem__(self, key: tuple[int, Any], value: Any) -> None:
        self.cells[key[0]] = value
        self.written.add(key[0])


def _copy(fn: Any, done: dict[Any, Any], replace: dict[str, Any]) -> Any:
    """``fn`` (a kernel) and every kernel it calls, with ``np`` = :data:`TRACE_NP`."""
    from eeso._jit import is_kernel

    if fn in done:
        return done[fn]
    glb = dict(fn.__globals__)
    glb["np"] = TRACE_NP
    glb.update({k: v for k, v in replace.items() if k in glb})
    new = types.FunctionType(fn.__code__, glb, fn.__name__, fn.__defaults__, fn.__closure__)
    done[fn] = new
    for name in fn.__code__.co_names:
        obj = glb.get(name)
        if isinstance(obj, types.FunctionType) and is_kernel(obj) and name not in replace:
            glb[name] = _copy(obj, done, replace)
    return new


@dataclass(frozen=True)
class Traced:
    """One method's controller sample as expressions (see :func:`trace_method`).

    Parameters
    ----------
    start : dict
        State symbol name -> its value after the first sample's start.
    step : dict
        State symbol name -> its value after the sample (the observer's ``z`` excluded:
        see ``observer``), and ``tau_r``, ``tau_l``, ``u_obs_x``, ``u_obs_y``, ``y_x``,
        ``y_y``: the torques and the observer's input and output.
    observer : dict
        ``z[q]`` -> its update from ``z``, ``u_obs`` and ``y`` (empty without an observer).
    constants : dict
        Constant name -> (value, comment) for every constant the expressions use.
    state : dict
        State array name -> the number of its entries the expressions use.
    bindings : dict
        ``"start"``, ``"step"``, ``"observer"`` -> the intermediate values each group's
        expressions use (:class:`Bindings`), in order.
    """

    start: dict[str, Sym]
    step: dict[str, Sym]
    observer: dict[str, Sym]
    constants: dict[str, tuple[float, str]]
    state: dict[str, int] = field(default_factory=dict)
    bindings: dict[str, list[tuple[sp.Symbol, sp.Expr]]] = field(default_factory=dict)


def _state_name(row: int, blocks: dict[str, tuple[int, int]]) -> str:
    for name, (first, size) in blocks.items():
        if first <= row < first + size:
            return f"{name}[{row - first}]"
    raise KeyError(row)


def _work(W0: Any, constants: dict[str, tuple[float, str]], method: Any) -> dict[int, Any]:
    """Symbols for the rows of the controller's work array ``W0`` (one robot)."""
    cells: dict[int, Any] = {}

    def const(row: int, name: str, comment: str, fold: bool = False) -> None:
        value = float(W0[row, 0])
        if math.isinf(value):
            cells[row] = Sym(sp.oo if value > 0 else -sp.oo)
            return
        if fold and value in (0.0, 1.0):  # a switch of a member: folded into the code
            cells[row] = value
            return
        constants[name] = (value, comment)
        cells[row] = Sym(sp.Symbol(name, positive=True) if value > 0 else sp.Symbol(name, real=True))

    p = W_P
    const(p + P_KP, "KP", "proportional gain k_p")
    const(p + P_KD, "KD", "derivative gain k_d")
    for q, name in enumerate(MODEL_NAMES):
        const(p + P_MODEL + q, name, "nominal robot ([controller.model])")
        cells[p + P_ROBOT + q] = cells[p + P_MODEL + q]  # the controller knows only the model
    const(p + P_STEP, "TORQUE_STEP", "torque_rate_limit * Ts [N m]")
    const(p + P_LIMIT, "TORQUE_LIMIT", "actuator.torque_limit [N m]")
    const(p + P_SPEED, "WHEEL_SPEED_LIMIT", "actuator.wheel_speed_limit [rad/s]")
    const(p + P_TS, "TS", "sample period Ts [s]")
    for row in (P_WOUT, P_APPLIED, P_Z1, P_Z2):  # switches: folded into the expressions
        cells[p + row] = float(W0[p + row, 0])
    from eeso.sim.layout import member_layout

    lay = member_layout(method)
    obs = method.observer
    for q in range(lay.n_obs_p):
        if obs is not None and obs.linear:  # the linear observer's Ad, Bd: numbers (zeros fold)
            cells[lay.obs_p + q] = float(W0[lay.obs_p + q, 0])
        else:
            const(lay.obs_p + q, f"OBS_P{q}", f"observer parameter {q} of {obs.name}", fold=True)  # type: ignore[union-attr]
    for q in range(lay.n_law_p):
        const(lay.law_p + q, f"LAW_P{q}", f"law parameter {q} of {method.law.name}", fold=True)
    for q, name in enumerate(("mx", "my", "mphi")):
        cells[W_M + q] = Sym(sp.Symbol(name, real=True))
    for q, name in enumerate(("rx", "ry", "rdx", "rdy", "rddx", "rddy")):
        cells[W_REF + q] = Sym(sp.Symbol(name, real=True))
    cells[W_S + 3] = Sym(sp.Symbol("v", real=True))
    cells[W_S + 4] = Sym(sp.Symbol("w", real=True))
    blocks = state_blocks(method)
    for first, size in blocks.values():
        for q in range(size):
            row = first + q
            name = _state_name(row, blocks).replace("[", "_").replace("]", "")
            cells[row] = Sym(sp.Symbol(name, real=True))
    return cells


def trace_method(method: Any, W0: Any, replace: dict[str, Any] | None = None) -> Traced:
    """Trace ``method``'s controller sample on the controller work array ``W0``.

    Parameters
    ----------
    method : eeso.controllers.Method
        The method (an embeddable one: it reads no true state).
    W0 : numpy.ndarray
        The one-robot work array of the controller (:class:`eeso.Controller`'s), whose
        parameter rows give the constants.
    replace : dict, optional
        Module globals of the kernels to replace (e.g. ``TINY`` by a named constant).

    Returns
    -------
    Traced
        The start, the step and the observer update as expressions.

    Examples
    --------
    >>> import eeso
    >>> ctrl = eeso.Controller.from_scenario(eeso.load_scenario())
    >>> t = trace_method(ctrl.law, ctrl._W)
    >>> sorted(k for k in t.step if k.startswith("tau"))
    ['tau_l', 'tau_prev[0]', 'tau_prev[1]', 'tau_r']
    """
    from eeso.sim import loop

    constants: dict[str, tuple[float, str]] = {}
    cells = _work(W0, constants, method)
    blocks = state_blocks(method)
    z_first, n_z = blocks["z"]
    captured: dict[str, Any] = {}

    def observer_stub(W, i, ux, uy, yx, yy):  # type: ignore[no-untyped-def]
        captured.update(u_obs_x=ux, u_obs_y=uy, y_x=yx, y_y=yy)

    composed = loop.compose(method)
    glb = composed.__globals__
    cuts = {name: _cut(_copy(glb[name], {}, dict(replace or {}))) for name in CUTS}
    replace = {**(replace or {}), **cuts}
    done: dict[Any, Any] = {}
    bindings: dict[str, list[tuple[sp.Symbol, sp.Expr]]] = {"start": [], "step": [], "observer": []}
    begin = _copy(composed.__globals__["begin"], done, dict(replace or {}))
    W = SymbolicWork(cells)
    Bindings.active, Bindings.prefix = bindings["start"], "bi"
    try:
        begin(W, 0)
        start = {_state_name(r, blocks): W.cells[r] for r in sorted(W.written)}
        W = SymbolicWork(cells)
        sample = _copy(composed, {}, {**(replace or {}), "observer_update": observer_stub})
        Bindings.active, Bindings.prefix = bindings["step"], "bs"
        sample(W, 0, False)
    finally:
        Bindings.active = None
    step = {
        _state_name(r, blocks): W.cells[r]
        for r in sorted(W.written)
        if (W_S <= r < W_OUT or r >= z_first) and not (z_first <= r < z_first + n_z)
    }
    step["tau_r"], step["tau_l"] = W.cells[W_OUT + R_TAU], W.cells[W_OUT + R_TAU + 1]
    step["u_x"], step["u_y"] = W.cells[W_OUT + R_U], W.cells[W_OUT + R_U + 1]
    observer: dict[str, Sym] = {}
    if method.observer is not None:
        step["u_obs_x"], step["u_obs_y"] = W.cells[W_OUT + R_UO], W.cells[W_OUT + R_UO + 1]
        step.update({k: captured[k] for k in ("y_x", "y_y")})
        u = [Sym(sp.Symbol(n, real=True)) for n in ("u_obs_x", "u_obs_y", "y_x", "y_y")]
        update = _copy(glb["observer_update"], {}, {})
        Bindings.active, Bindings.prefix = bindings["observer"], "bo"
        Wz = SymbolicWork(cells)
        try:
            update(Wz, 0, *u)
        finally:
            Bindings.active = None
        observer = {f"z[{q}]": Sym(_expr(Wz.cells[z_first + q])) for q in range(n_z)}
    used = set()
    for group in (start, step, observer):
        for e in group.values():
            used |= {s.name for s in _expr(e).free_symbols}
    for bound in bindings.values():
        for _, e in bound:
            used |= {s.name for s in e.free_symbols}
    state = {
        name: max((q + 1 for q in range(size) if f"{name}_{q}" in used or f"{name}[{q}]" in
                   {*start, *step, *observer}), default=0)
        for name, (_, size) in blocks.items()
    }  # fmt: skip
    return Traced(
        {k: Sym(_expr(v)) for k, v in start.items()},
        {k: Sym(_expr(v)) for k, v in step.items()},
        observer,
        {k: v for k, v in constants.items() if k in used},
        state,
        bindings,
    )


__all__ = [
    "TRACE_NP", "Bindings", "SymbolicWork", "Traced", "state_blocks", "trace_method",
]  # fmt: skip
