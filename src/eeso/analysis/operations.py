"""Floating-point operations per sample in the generated C, counted for one method.

The paper says that "the ESO-based controller will consume more computing resources"
than the EESO. :func:`operation_counts` judges that by the code a controller really
runs: it generates the C of :func:`eeso.export.codegen.generate_c` and counts, in one
ordinary sample (``eeso_controller_step`` without missed samples, and the one
``eeso_observer_update`` it calls), the arithmetic of its expression statements two ways:

``as written``
    every binary ``+ - * /``, every negation and every ``eeso_sin``/``eeso_cos`` call of
    the source text (the trigonometric calls go through a ``volatile`` and are not merged
    by a compiler, so each one written is one executed);
``folded``
    what the sample needs: constants (gains, nominal robot) folded, ``1.0 * x`` dropped,
    and every common subexpression, the repeated ``sin`` and ``cos`` of the measured
    heading included, computed once; no reassociation (:class:`_Folder`).

It also lists the reference components the sample reads (``r``, ``r'``, ``r''``).
"""

from __future__ import annotations

import ast
import re
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from eeso.scenario import Scenario

_DECL = re.compile(r"const eeso_real (\w+) = ([^;]+);")
_TOKEN = re.compile(r"\s*(?:(\d+\.?\d*(?:[eE][-+]?\d+)?)|(\w+)|(.))")
_REF = re.compile(r"\bref\[(\d)\]")
_READ = re.compile(r"^\w+\[\d+\]$")
REFERENCE_PARTS = {0: "r", 1: "r", 2: "r'", 3: "r'", 4: "r''", 5: "r''"}


def _function_body(source: str, name: str) -> str:
    """The text between the braces of C function ``name`` (its definition, not a call)."""
    m = re.search(rf"^\S.*\b{name}\([^;{{]*\)\s*\{{", source, re.M)
    if m is None:
        raise ValueError(f"the generated C has no function {name!r}")
    depth, i = 1, m.end()
    while depth:
        depth += {"{": 1, "}": -1}.get(source[i], 0)
        i += 1
    return source[m.end() : i - 1]


def _sample_block(step_body: str) -> str:
    """The block of ``eeso_controller_step`` that runs one sample (after the catch-up loop)."""
    start = step_body.index("eeso_observer_update(z, obs_in);\n    }")  # the end of the loop
    return step_body[start:]


def written_ops(expr: str) -> dict[str, int]:
    """Operations of one C expression as written: ``add`` (+, -), ``mul``, ``div``, ``neg``, ``call``.

    Examples
    --------
    >>> written_ops("-KD*(-1.0*rdx + z_2) - KP*bs0 - z_4")
    {'add': 3, 'mul': 3, 'div': 0, 'neg': 2, 'call': 0}
    >>> written_ops("NOM_L*eeso_cos(mphi) + mx")
    {'add': 1, 'mul': 1, 'div': 0, 'neg': 0, 'call': 1}
    """
    out = dict.fromkeys(("add", "mul", "div", "neg", "call"), 0)
    operand = False  # whether the previous token ends an operand
    tokens = [m.groups() for m in _TOKEN.finditer(expr) if m.group(0).strip()]
    for k, (num, ident, op) in enumerate(tokens):
        if num or ident:
            nxt = tokens[k + 1][2] if k + 1 < len(tokens) else None
            if ident and nxt == "(":
                out["call"] += 1
                operand = False
                continue
            operand = True
        elif op in "+-":
            out["add" if operand else "neg"] += 1 if (operand or op == "-") else 0
            operand = False
        elif op in "*/":
            out["mul" if op == "*" else "div"] += 1
            operand = False
        elif op == ")":
            operand = True
        elif op == "(":
            operand = False
    return out


class _Folder:
    """Hash-consing over the expression trees: what a compiler keeps without reassociating.

    A node whose operands are all constants is folded (no operation), ``1.0 * x`` is
    ``x``, and a node met again with the same operator and operands (a common
    subexpression) costs nothing the second time; ``-1.0 * a + b`` is ``b - a``. Floating-point addition is not
    associative, so ``a + b - c`` and ``a + (b - c)`` stay different, as they do for a
    compiler that keeps IEEE semantics.
    """

    def __init__(self, constants: dict[str, float]) -> None:
        self.constants = constants
        self.names: dict[str, tuple[str, bool]] = {}
        self.seen: set[str] = set()
        self.ops = 0

    def node(self, n: ast.AST) -> tuple[str, bool]:
        """``(key, constant)`` of ``n``; counts the operation the first time a key appears."""
        if isinstance(n, ast.Constant) and isinstance(n.value, (int, float)):
            return repr(float(n.value)), True
        if isinstance(n, ast.Name):
            if n.id in self.constants:
                return repr(self.constants[n.id]), True
            return self.names.get(n.id, (n.id, False))
        if isinstance(n, ast.UnaryOp) and isinstance(n.op, ast.USub):
            key, const = self.node(n.operand)
            return self._op(f"-({key})", const)
        if isinstance(n, ast.BinOp) and isinstance(n.op, ast.Add):
            for neg, other in ((n.left, n.right), (n.right, n.left)):  # -a + b is b - a
                if isinstance(neg, ast.UnaryOp) and isinstance(neg.op, ast.USub):
                    return self.node(ast.BinOp(other, ast.Sub(), neg.operand))
        if isinstance(n, ast.BinOp):
            (a, ca), (b, cb) = self.node(n.left), self.node(n.right)
            if isinstance(n.op, ast.Mult) and (a == "1.0" or b == "1.0"):
                return (b, cb) if a == "1.0" else (a, ca)
            sym = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/"}[type(n.op)]
            return self._op(f"({a}){sym}({b})", ca and cb)
        if isinstance(n, ast.Call) and isinstance(n.func, ast.Name):
            key, const = self.node(n.args[0])
            return self._op(f"{n.func.id}({key})", const)
        raise ValueError(f"unexpected C expression {ast.dump(n)}")

    def _op(self, key: str, const: bool) -> tuple[str, bool]:
        if not const and key not in self.seen:
            self.seen.add(key)
            self.ops += 1
        return key, const


def _folded(decls: list[tuple[str, str]], outputs: list[str], constants: dict[str, float]) -> int:
    """Operations needed for ``outputs`` (and only them) after folding and sharing."""
    trees: dict[str, ast.AST] = {}
    for name, rhs in decls:
        text = "_read" if _READ.match(rhs.strip()) else rhs.strip().replace("-1.0*", "-")
        trees[name] = ast.parse(text, mode="eval").body  # C arithmetic parses as Python
    needed: set[str] = set()
    todo = list(outputs)
    while todo:  # the declarations the outputs depend on
        name = todo.pop()
        if name in needed or name not in trees:
            continue
        needed.add(name)
        todo += [x.id for x in ast.walk(trees[name]) if isinstance(x, ast.Name)]
    f = _Folder(constants)
    for name, _ in decls:
        if name not in needed:
            continue
        tree = trees[name]
        is_read = isinstance(tree, ast.Name) and tree.id == "_read"
        f.names[name] = (name, False) if is_read else f.node(tree)
    return f.ops


def _constants(source: str) -> dict[str, float]:
    out = {}
    for m in re.finditer(r"static const eeso_real (\w+) = ([-+0-9.eE]+);", source):
        out[m.group(1)] = float(m.group(2))
    return out


@dataclass(frozen=True)
class OperationCount:
    """Operations per sample of one method's generated C (see the module text)."""

    controller: str
    observer_written: int
    law_written: int
    trig_calls_written: int
    observer_folded: int
    law_folded: int
    reference_parts: tuple[str, ...]

    @property
    def written(self) -> int:
        """Every operation of one sample as written (law, observer, trigonometric calls)."""
        return self.observer_written + self.law_written

    @property
    def folded(self) -> int:
        """Every operation of one sample after constant folding and shared subexpressions."""
        return self.observer_folded + self.law_folded

    def to_dict(self) -> dict[str, Any]:
        """The counts as a JSON-ready dict (totals included)."""
        return {
            **self.__dict__,
            "reference_parts": list(self.reference_parts),
            "written": self.written,
            "folded": self.folded,
        }


def operation_counts(scenario: Scenario, controller: str) -> OperationCount:
    """Count the floating-point operations of one sample of ``controller`` on ``scenario``.

    Parameters
    ----------
    scenario : Scenario
        The scenario whose gains and limits the C is generated for.
    controller : str
        An exportable method (``"eeso"``, ``"eso"``, ``"eso-ff"``, ...).

    Returns
    -------
    OperationCount
        As written and folded, for the law sample and the observer update separately.
    """
    from eeso.export.codegen import generate_c

    source = generate_c(scenario, controller).source
    consts = _constants(source)
    obs_body = _function_body(source, "eeso_observer_update")
    obs = _DECL.findall(obs_body)
    sample = _sample_block(_function_body(source, "eeso_controller_step"))
    law = _DECL.findall(sample)

    def total(decls: list[tuple[str, str]]) -> tuple[int, int]:
        ops = [written_ops(rhs) for _, rhs in decls]
        return sum(sum(o.values()) for o in ops), sum(o["call"] for o in ops)

    obs_w, _ = total(obs)
    law_w, trig = total(law)
    obs_out = [n for n, _ in obs if n.startswith("z_next_")]
    law_out = [n for n in ("tau_r", "tau_l", "uox", "uoy", "y_x", "y_y") if n in dict(law)]
    # the observer reads its state and inputs as plain symbols
    parts = sorted({REFERENCE_PARTS[int(i)] for i in _REF.findall(sample)}, key=len)
    return OperationCount(
        controller=controller,
        observer_written=obs_w,
        law_written=law_w,
        trig_calls_written=trig,
        observer_folded=_folded(obs, obs_out, consts),
        law_folded=_folded(law, law_out, consts),
        reference_parts=tuple(parts),
    )


__all__ = ["REFERENCE_PARTS", "OperationCount", "operation_counts", "written_ops"]
