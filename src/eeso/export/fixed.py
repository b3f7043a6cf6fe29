"""Integer-only C for ``precision="fixed"``: Q formats from a run, saturating, with an error bound.

The traced expressions of a sample (:mod:`eeso.export.trace`), with every scenario constant
put in as its number, become a graph of integer operations (:class:`Graph`): one ``int32_t``
per node, in the Q format ``value = integer / 2^F`` whose ``F`` leaves :data:`MARGIN` times
the largest magnitude the node took over a run of the scenario (the ranges). Sums and
products go through 64 bits and are rounded to nearest and saturated back to 32 bits;
``sin``/``cos`` read a 1024-segment table of one turn with linear interpolation.

Each node also carries an a-priori bound on its error against exact arithmetic, as a
function of the errors of the state it reads (:attr:`Node.err`: ``g . E + h`` with the
state's errors ``E``): rounding of each operation, quantisation of constants and inputs,
the table's interpolation error. Iterated over the samples of a run (``E(k+1) = G E(k) +
H``) it bounds the torque error at every sample (:func:`torque_bound`). The bound holds
while no node leaves its range (nothing saturates), every comparison decides as in exact
arithmetic, and every node's error stays under the cap assumed for the products' second-order
terms (``2^CAP_BITS`` units in its last place, or the errors of a first pass: checked;
otherwise no bound is given).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import sympy as sp

#: Headroom of every Q format: a node holds ``MARGIN`` times the largest value it took.
MARGIN = 4.0
#: Guard bits of a sum before it is rounded to its own format.
GUARD = 8
#: The error bound assumes every node's error is under ``2^CAP_BITS`` units in its last place.
CAP_BITS = 24
F_TRIG = 30  # sin and cos are Q30
#: Entries of the sine table over one turn; sin between them by a second-order Taylor step.
TABLE_BITS = 10
_H = 2 * math.pi / 2**TABLE_BITS
#: ``2 pi / 2^TABLE_BITS`` in Q30 (the table's step in radians).
TABLE_STEP = round(_H * 2**F_TRIG)
#: Bound of |eeso_sin_turn(u) - sin(2 pi u / 2^32)|: Taylor remainder, the step's and the
#: entries' rounding, and the four rounded shifts.
TABLE_ERROR = _H**3 / 6 + _H**4 / 24 + abs(TABLE_STEP * 2.0**-F_TRIG - _H) + 6 * 2.0**-F_TRIG
#: ``round(2^33 / (2 pi))``: radians to turns in Q33.
INV_TWO_PI = round(2**33 / (2 * math.pi))
F_MIN, F_MAX = -16, 60


def frac_bits(values: Any, margin: float = MARGIN) -> int:
    """``F`` of the Q format for ``values``: ``margin * max|values| < 2^(31 - F)``."""
    m = float(np.nanmax(np.abs(values))) if np.size(values) else 0.0
    if not math.isfinite(m):
        raise ValueError("precision 'fixed': a value of the law is not finite over the run")
    if m == 0.0:
        return F_TRIG
    return int(min(F_MAX, max(F_MIN, 31 - math.ceil(math.log2(margin * m)))))


@dataclass(eq=False)
class Node:
    """One integer operation: its kind, operands, values over the run, format and error.

    ``err`` is ``(g, h)``: the error bound is ``g . E + h`` for state errors ``E``.
    """

    op: str
    args: tuple[Node, ...]
    val: Any
    f: int = F_TRIG
    err: tuple[Any, float] = (None, 0.0)
    extra: dict[str, Any] = field(default_factory=dict)
    name: str = ""

    @property
    def big(self) -> float:
        """Largest magnitude over the run (the ``M`` of the error rules)."""
        return float(np.max(np.abs(self.val))) if np.size(self.val) else 0.0

    @property
    def lsb(self) -> float:
        """One unit in the last place, ``2^-f``."""
        return 2.0 ** (-self.f)


def _half(f: int) -> float:
    return 0.5 * 2.0 ** (-f)


class Graph:
    """Integer operations built from sympy expressions over sampled inputs.

    Parameters
    ----------
    n_state : int
        Length of the state error vector ``E``.
    n : int
        Samples of the run.
    """

    def __init__(self, n_state: int, n: int, caps: dict[str, float] | None = None) -> None:
        self.caps = caps or {}
        self.nodes: list[Node] = []
        self.memo: dict[Any, Node] = {}
        self.symbols: dict[str, Node] = {}
        self.consts: dict[str, float] = {}
        self.n_state, self.n = n_state, n

    def cap(self, node: Node) -> float:
        """The error ``node`` is assumed to stay under: given, or ``2^CAP_BITS`` units in its last place."""
        return self.caps.get(node.name, 2.0**CAP_BITS * node.lsb)

    def _zero(self) -> Any:
        return np.zeros(self.n_state)

    def add_node(self, node: Node) -> Node:
        """Keep ``node`` (named ``q<index>``) and return it."""
        node.name = f"q{len(self.nodes)}"
        self.nodes.append(node)
        return node

    def input(self, sym: str, val: Any, f: int, err: tuple[Any, float] | None = None) -> Node:
        """An input read from the interface or the state (its format is given)."""
        node = self.add_node(Node("in", (), np.asarray(val, float), f, err or (self._zero(), 0.0)))
        self.symbols[sym] = node
        node.name = sym
        return node

    def const(self, c: float) -> Node:
        """The constant ``c``, in the format that keeps 30 significant bits of it."""
        key = ("const", float(c))
        if key not in self.memo:
            f = F_TRIG if c == 0 else int(min(F_MAX, 29 - math.floor(math.log2(abs(c)))))
            q = round(c * 2.0**f)
            node = Node(
                "const", (), np.full(self.n, float(c)), f, (self._zero(), abs(q * 2.0**-f - c))
            )
            node.extra["int"] = q
            self.memo[key] = self.add_node(node)
        return self.memo[key]

    def bind(self, sym: sp.Symbol, expr: Any) -> Node:
        """Name ``sym`` for the node of ``expr`` (a binding of the trace)."""
        node = self.build(expr)
        self.symbols[sym.name] = node
        return node

    # -- building ---------------------------------------------------------------------
    def build(self, expr: Any) -> Node:
        """The node computing ``expr`` (shared with every equal subexpression)."""
        expr = sp.sympify(expr)
        rep = {s: sp.Float(self.consts[s.name]) for s in expr.free_symbols if s.name in self.consts}
        return self._node(expr.xreplace(rep) if rep else expr)

    def _node(self, expr: Any) -> Node:
        if expr in self.memo:
            return self.memo[expr]
        node = self._build(expr)
        self.memo[expr] = node
        return node

    def _build(self, e: Any) -> Node:
        if e.is_Symbol:
            if e.name in self.symbols:
                return self.symbols[e.name]
            if e.name in self.consts:
                return self.const(self.consts[e.name])
            raise ValueError(f"precision 'fixed': no value for {e.name}")
        if e.is_Number:
            return self.const(float(e))
        if e.is_Add:
            return self._sum([self._node(a) for a in e.args])
        if e.is_Mul:
            coeff, rest = e.as_coeff_Mul()
            factors = [self._node(a) for a in sp.Mul.make_args(rest)]
            if coeff == -1:
                return self._neg(self._product(factors))
            return self._product([*factors, self.const(float(coeff))] if coeff != 1 else factors)
        if e.is_Pow and e.exp.is_Number and float(e.exp) in (1.0, 2.0, 3.0, 4.0):
            return self._product([self._node(e.base)] * int(float(e.exp)))
        if isinstance(e, sp.sin | sp.cos):
            return self._trig(e.func.__name__, self._node(e.args[0]))
        if isinstance(e, sp.Abs):
            return self._unary("abs", self._node(e.args[0]), np.abs)
        if isinstance(e, sp.sign):
            a = self._node(e.args[0])
            node = Node("sign", (a,), np.sign(a.val), F_TRIG, (self._zero(), 0.0))
            return self.add_node(node)
        if isinstance(e, sp.Min | sp.Max):
            return self._minmax(
                "min" if isinstance(e, sp.Min) else "max", [self._node(a) for a in e.args]
            )
        if isinstance(e, sp.Piecewise):
            return self._piecewise(list(e.args))
        raise ValueError(
            f"precision 'fixed': {type(e).__name__} ({sp.sstr(e)[:60]}) has no integer form; "
            "use precision 'double' or 'single' for this law"
        )

    def _sum(self, terms: list[Node]) -> Node:
        val = np.sum([t.val for t in terms], axis=0)
        f = frac_bits(val)
        n_bits = math.ceil(math.log2(len(terms))) if len(terms) > 1 else 0
        fw = min(f + GUARD, min(t.f for t in terms) + 31 - n_bits)
        g, h = self._zero(), 0.0
        for t in terms:
            g, h = g + t.err[0], h + t.err[1] + (_half(fw) if fw < t.f else 0.0)
        h += _half(f) if fw > f else 0.0
        node = Node("add", tuple(terms), val, f, (g, h))
        node.extra["fw"] = fw
        return self.add_node(node)

    def _product(self, factors: list[Node]) -> Node:
        out = factors[0]
        for b in factors[1:]:
            out = self._mul(out, b)
        return out

    def _mul(self, a: Node, b: Node) -> Node:
        val = a.val * b.val
        f = frac_bits(val)
        ma, mb = a.big + self.cap(a), b.big + self.cap(b)
        with np.errstate(over="ignore", invalid="ignore"):
            g = ma * b.err[0] + mb * a.err[0]
        h = ma * b.err[1] + mb * a.err[1] + (_half(f) if a.f + b.f > f else 0.0)
        return self.add_node(Node("mul", (a, b), val, f, (g, h)))

    def _neg(self, a: Node) -> Node:
        return self.add_node(Node("neg", (a,), -a.val, a.f, a.err))

    def _unary(self, op: str, a: Node, fn: Callable[[Any], Any]) -> Node:
        return self.add_node(Node(op, (a,), fn(a.val), a.f, a.err))

    def _trig(self, fn: str, a: Node) -> Node:
        val = np.sin(a.val) if fn == "sin" else np.cos(a.val)
        reduce = 2 * math.pi * (a.big * abs(INV_TWO_PI * 2.0**-33 - 1 / (2 * math.pi)) + 2.0**-32)
        h = a.err[1] + reduce + TABLE_ERROR
        return self.add_node(Node(fn, (a,), val, F_TRIG, (a.err[0], h)))

    def _minmax(self, op: str, args: list[Node]) -> Node:
        val = (np.minimum if op == "min" else np.maximum).reduce([x.val for x in args])
        f = frac_bits(val)
        g = np.max([x.err[0] for x in args], axis=0)
        h = max(x.err[1] + (_half(f) if x.f > f else 0.0) for x in args)
        return self.add_node(Node(op, tuple(args), val, f, (g, h)))

    def _piecewise(self, pieces: list[tuple[Any, Any]]) -> Node:
        (value, cond), *rest = pieces
        if cond == sp.true or not rest:
            return self._node(value)
        a, b = self._node(value), self._piecewise(rest)
        c = self.condition(cond)
        val = np.where(c.val, a.val, b.val)
        f = frac_bits(val)
        g = np.maximum(a.err[0], b.err[0])
        h = max(x.err[1] + (_half(f) if x.f > f else 0.0) for x in (a, b))
        return self.add_node(Node("sel", (c, a, b), val, f, (g, h)))

    def condition(self, c: Any) -> Node:
        """A truth value (no format, no error: it is assumed to decide as in exact arithmetic)."""
        if isinstance(c, sp.logic.boolalg.BooleanTrue | sp.logic.boolalg.BooleanFalse):
            return Node("bool", (), np.full(self.n, bool(c)))
        if isinstance(c, sp.And | sp.Or):
            parts = [self.condition(x) for x in c.args]
            val = (np.logical_and if isinstance(c, sp.And) else np.logical_or).reduce(
                [p.val for p in parts]
            )
            return Node("and" if isinstance(c, sp.And) else "or", tuple(parts), val)
        if isinstance(c, sp.Not):
            inner = self.condition(c.args[0])
            return Node("not", (inner,), ~inner.val)
        if isinstance(c, sp.core.relational.Relational):
            a, b = self._node(c.lhs), self._node(c.rhs)
            ops = {"<": np.less, "<=": np.less_equal, ">": np.greater, ">=": np.greater_equal,
                   "==": np.equal, "!=": np.not_equal}  # fmt: skip
            node = Node("cmp", (a, b), ops[c.rel_op](a.val, b.val))
            node.extra["rel"] = c.rel_op
            return node
        raise ValueError(f"precision 'fixed': condition {c} has no integer form")


def reachable(outputs: list[Node]) -> list[Node]:
    """The nodes the outputs read, in the order they can be computed (operands first)."""
    seen: set[int] = set()
    order: list[Node] = []

    def visit(n: Node) -> None:
        if id(n) in seen:
            return
        seen.add(id(n))
        for a in n.args:
            visit(a)
        if n.name:
            order.append(n)

    for n in outputs:
        visit(n)
    return order


def torque_bound(
    G: Any, H: Any, torque: tuple[Any, Any], e0: Any, n: int, M: Any = None
) -> tuple[Any, Any]:
    """The bound of each sample's torque error over ``n`` samples, and the largest state error.

    The state error after sample ``k`` is ``e(k+1) = J e(k) + r(k)`` with ``|r| <= H``
    (the rounding of one sample from an exact state). With ``M``, the exact state map's
    Jacobian where it is the same at every sample (an affine law whose ``Pi(phi)`` cancels),
    ``|e(k)| <= |M^k| e0 + sum_j<k |M^j| H``; without it, ``|e(k+1)| <= G |e(k)| + H``
    with ``G`` the absolute sensitivities (looser, and it may grow without bound). The
    torque's error is ``g . |e(k)| + h`` with ``torque = (g, h)``, both wheels' rows.
    """
    gt, ht = torque
    e0 = np.asarray(e0, float)
    out = np.empty(n)
    worst = e0.copy()
    if M is None:
        e = e0
        with np.errstate(over="ignore", invalid="ignore"):  # a recursion that grows: inf
            for k in range(n):
                out[k] = float(np.max(gt @ e + ht))
                worst = np.maximum(worst, e)
                e = np.nan_to_num(G @ e + H, nan=math.inf)
        return np.nan_to_num(out, nan=math.inf), worst
    P = np.eye(len(H))
    S = np.zeros(len(H))
    for k in range(n):
        A = np.abs(P)
        e = A @ e0 + S
        out[k] = float(np.max(gt @ e + ht))
        worst = np.maximum(worst, e)
        S = S + A @ H
        P = M @ P
    return out, worst


__all__ = [
    "CAP_BITS",
    "F_TRIG",
    "GUARD",
    "INV_TWO_PI",
    "MARGIN",
    "TABLE_BITS",
    "TABLE_ERROR",
    "TABLE_STEP",
    "Graph",
    "Node",
    "frac_bits",
    "reachable",
    "torque_bound",
]
