"""Printing C from sympy expressions: the printer, the precision ranges, ``const`` blocks.

The C exporter (:mod:`eeso.export.codegen`) prints every expression the trace gives with one
C99 printer whose ``sin``/``cos`` are the generated file's own and whose ternaries, min/max
and small powers need nothing beyond libm's ``sin``, ``cos``, ``sqrt``, ``fabs`` (and
``pow`` for non-integer powers). Every number it prints is checked against the range of the
chosen precision (:func:`check_range`, :func:`check_literals`).
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from typing import Any

import sympy as sp
from sympy.codegen.ast import float32, real
from sympy.printing.c import C99CodePrinter

from eeso.export import templates as T
from eeso.export.symbolic import Sym

RANGES = {
    "double": (2.2250738585072014e-308, 1.7976931348623157e308),
    "single": (1.1754943508222875e-38, 3.4028234663852886e38),
}


_LEADING = re.compile(r"[A-Za-z_]\w*(?!\w|\()|\d+\.?\d*(?:[eE][-+]?\d+)?F?(?![\w.])")


class Printer(C99CodePrinter):
    """C99 printer whose min/max, ternaries and small powers need no libm beyond sin/cos.

    ``sin``/``cos`` go through ``eeso_sin``/``eeso_cos`` (see ``templates.TRIG``).
    """

    def _print_sin(self, expr: Any) -> str:
        return f"eeso_sin({self._print(expr.args[0])})"

    def _print_cos(self, expr: Any) -> str:
        return f"eeso_cos({self._print(expr.args[0])})"

    def _print_Min(self, expr: Any) -> str:
        return self._nest("eeso_min", expr.args)

    def _print_Max(self, expr: Any) -> str:
        return self._nest("eeso_max", expr.args)

    def _nest(self, fn: str, args: Sequence[Any]) -> str:
        head = self._print(args[0])
        if len(args) == 1:
            return head
        return f"{fn}({head}, {self._nest(fn, args[1:])})"

    def _print_Piecewise(self, expr: Any) -> str:
        (value, cond), *rest = expr.args
        if cond == sp.true or not rest:
            return self._print(value)
        other = sp.Piecewise(*rest)
        return f"(({self._print(cond)}) ? ({self._print(value)}) : ({self._print(other)}))"

    # MISRA C:2012 rule 12.1 (precedence made explicit) and 10.3 (no integer value in a
    # real object): every product or quotient inside a sum, a comparison or a negation is
    # parenthesised and every number is a real literal. The order of evaluation is the
    # same as without the parentheses, so the rounding is too.
    def _print_Add(self, expr: Any) -> str:
        out = ""
        for term in expr.as_ordered_terms():
            neg = term.could_extract_minus_sign()
            if not out:  # a leading minus stays on the first factor, as sympy prints it
                out = self._term(term)
            else:
                out += f" - {self._term(-term)}" if neg else f" + {self._term(term)}"
        return out

    def _term(self, expr: Any) -> str:
        text = self._print(expr)
        return text if expr.is_Atom or expr.is_Function or expr.is_Piecewise else f"({text})"

    def _print_Mul(self, expr: Any) -> str:
        if expr.could_extract_minus_sign():  # -a*b as (-a)*b: the same value and rounding
            text = str(super()._print_Mul(-expr))
            if expr.as_coeff_Mul()[0].is_Float and float(expr.as_coeff_Mul()[0]) == -1.0:
                return f"-{text}"  # -1.0*x as sympy prints it (eeso.analysis.operations reads it)
            m = _LEADING.match(text)
            return f"(-{m.group(0)}){text[m.end():]}" if m else f"-({text})"
        return str(super()._print_Mul(expr))

    def _print_Relational(self, expr: Any) -> str:
        return f"{self._term(expr.lhs)} {expr.rel_op} {self._term(expr.rhs)}"

    def _print_sign(self, expr: Any) -> str:
        x = self._term(expr.args[0])
        one, zero = self._print(sp.Integer(1)), self._print(sp.Integer(0))
        return f"(({x} > {zero}) ? {one} : (({x} < {zero}) ? -{one} : {zero}))"

    def _print_Integer(self, expr: Any) -> str:
        return self._print_Float(sp.Float(int(expr)))

    def _print_Rational(self, expr: Any) -> str:
        return self._print_Float(sp.Float(expr, 17))

    def _print_Pow(self, expr: Any) -> str:
        base, exp = expr.args
        if exp.is_Integer and 2 <= int(exp) <= 4:
            b = self.parenthesize(base, 100)
            return "(" + "*".join([b] * int(exp)) + ")"
        return str(super()._print_Pow(expr))


def printer(precision: str) -> Printer:
    """The C99 printer for ``precision`` (``"double"`` or ``"single"``)."""
    settings = {"type_aliases": {real: float32}} if precision == "single" else {}
    return Printer(settings)


def check_range(value: float, precision: str, key: str) -> float:
    """``value`` if the C type of ``precision`` holds it, else ``ValueError`` naming ``key``.

    The type holds zero and the normal finite numbers of its range; ``key`` is the scenario
    key the value comes from.

    Examples
    --------
    >>> check_range(1e-300, "double", "controller.model.m")
    1e-300
    >>> check_range(1e-300, "single", "controller.model.m")
    Traceback (most recent call last):
    ...
    ValueError: controller.model.m = 1e-300 is outside the range of precision 'single' (float: zero or 1.2e-38 to 3.4e+38 in magnitude); use precision 'double' or a value in that range
    """
    lo, hi = RANGES[precision]
    v = float(value)
    if v == 0.0 or (math.isfinite(v) and lo <= abs(v) <= hi):
        return v
    ctype = "float" if precision == "single" else "double"
    other = "; use precision 'double' or a value in that range" if precision == "single" else ""
    raise ValueError(
        f"{key} = {v!r} is outside the range of precision {precision!r} ({ctype}: zero or "
        f"{lo:.2g} to {hi:.2g} in magnitude){other or '; use a value in that range'}"
    )


def literal(value: float, precision: str, key: str) -> str:
    """A C literal of ``value`` in ``precision``, range-checked (``key`` names its source)."""
    text = repr(check_range(value, precision, key))
    return text + ("F" if precision == "single" else "")


_FLOAT_LITERAL = re.compile(
    r"(?<![A-Za-z0-9_.])((?:\d+\.\d*|\.\d+|\d+)(?:[eE][+-]?\d+)?)([fF]?)(?![A-Za-z0-9_.])"
)
_COMMENT = re.compile(r"/\*.*?\*/|\"(?:[^\"\\\n]|\\.)*\"", re.S)


def check_literals(text: str, precision: str) -> None:
    """``ValueError`` if a number in the C ``text`` is outside the range of ``precision``.

    Comments and strings are skipped. This is the last check, whatever printed the code.
    """
    for m in _FLOAT_LITERAL.finditer(_COMMENT.sub(" ", text)):
        number = m.group(1)
        if not any(c in number for c in ".eE"):
            continue  # an integer: array sizes, indices, codes
        check_range(float(number), precision, f"the generated constant {number}")


def block(
    outputs: Sequence[tuple[str, Any]], printer: Printer, indent: str, prefix: str
) -> list[str]:
    """``const eeso_real`` lines computing ``outputs``; shared subexpressions ``prefix0, ...``."""
    names = [n for n, _ in outputs]
    exprs = [e.e if isinstance(e, Sym) else sp.sympify(e) for _, e in outputs]
    temps, reduced = sp.cse(exprs, symbols=sp.numbered_symbols(prefix), optimizations=None)
    lines = [f"{indent}const eeso_real {s} = {printer.doprint(_real(v))};" for s, v in temps]
    lines += [
        f"{indent}const eeso_real {n} = {printer.doprint(_real(v))};"
        for n, v in zip(names, reduced, strict=True)
    ]
    return lines


def _real(expr: Any) -> Any:
    """A truth value as the real 1 or 0 it stands for (MISRA C:2012 rule 10.3)."""
    if isinstance(expr, sp.logic.boolalg.Boolean) and not expr.is_Atom:
        return sp.Piecewise((1, expr), (0, True))
    return expr


def inputs(indent: str) -> list[str]:
    """Declarations of the pose and reference a block may read (:func:`prune` drops the unused)."""
    sources = {
        **{n: f"pose[{i}]" for i, n in enumerate(("mx", "my", "mphi"))},
        **{n: f"ref[{i}]" for i, n in enumerate(("rx", "ry", "rdx", "rdy", "rddx", "rddy"))},
    }
    return [f"{indent}const eeso_real {n} = {src};" for n, src in sources.items()]


_DECL = re.compile(r"^\s*const eeso_real ([A-Za-z_][A-Za-z0-9_]*) = (.*);$")


def prune(lines: list[str], keep: set[str]) -> list[str]:
    """Drop declarations nothing reads (``-Wunused-variable`` is an error under -Werror)."""
    lines = list(lines)
    while True:
        reads: set[str] = set(keep)
        for line in lines:
            if line.lstrip().startswith(("/*", "*")):
                continue  # a comment reads nothing
            m = _DECL.match(line)
            reads |= identifiers(m.group(2) if m else line)
        kept = [ln for ln in lines if not ((m := _DECL.match(ln)) and m.group(1) not in reads)]
        if len(kept) == len(lines):
            return kept
        lines = kept


def identifiers(text: str) -> set[str]:
    """The C identifiers in ``text``."""
    return set(re.findall(r"[A-Za-z_][A-Za-z0-9_]*", text))


def bound(
    bindings: Sequence[tuple[Any, Any]], subs: dict[Any, Any], printer: Printer, indent: str
) -> list[str]:
    """The trace's bound intermediate values as ``const`` lines, each after those it reads."""
    lines: list[str] = []
    for sym, expr in bindings:
        lines += block([(str(sym), expr.subs(subs) if subs else expr)], printer, indent, f"{sym}_")
    return lines


def zero(precision: str) -> str:
    """Zero as a literal of ``precision``."""
    return "0.0F" if precision == "single" else "0.0"


def constants(
    values: dict[str, tuple[float, str, str]], used: set[str], precision: str
) -> list[str]:
    """``static const`` lines of the named constants ``values`` that ``used`` names."""
    return [
        f"static const eeso_real {name} = {literal(v, precision, key)}; /* {T.c_text(comment)} */"
        for name, (v, comment, key) in values.items()
        if name in used
    ]


__all__ = [
    "RANGES",
    "Printer",
    "block",
    "bound",
    "check_literals",
    "check_range",
    "constants",
    "identifiers",
    "inputs",
    "literal",
    "printer",
    "prune",
    "zero",
]
