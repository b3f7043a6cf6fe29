"""C99 source for one scenario's controller, printed from the loop's kernels (issue 17).

:func:`generate_c` takes the :class:`eeso.Controller` of a scenario (its gains, nominal
robot, limits and discretised observer), evaluates the kernels of one sample on sympy
symbols (:mod:`eeso.export.symbolic`) block by block (law, actuator limits, observer
input), eliminates common subexpressions and prints each block with sympy's C99 printer.
Scenario numbers become ``static const`` values; an infinite limit is ``oo``, which sympy
folds away, so an unlimited controller has no limit code at all.

Every number printed is checked against the range of the chosen precision
(:func:`check_range`, naming the scenario key it comes from, then :func:`check_literals`
over the finished text, whatever printed it), and every piece of text goes through
:func:`eeso.export.templates.c_text`.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import sympy as sp
from sympy.codegen.ast import float32, real
from sympy.printing.c import C99CodePrinter

from eeso.embedded import Controller
from eeso.export import templates as T
from eeso.export.symbolic import Sym, symbolic
from eeso.model import heading_point
from eeso.scenario import Scenario
from eeso.sim import kernels as K

Precision = Literal["double", "single"]
PRECISIONS: tuple[str, ...] = ("double", "single")
NAME = "eeso_controller"
#: Default EESO_TIME_TOLERANCE as a fraction of Ts (the C macro can override it).
TIME_TOLERANCE_FRACTION = 0.1
#: The ``TINY`` of :func:`eeso.sim.kernels.actuate` per precision (1e-300 underflows a float).
TINY = {"double": K.TINY, "single": 1e-30}
LIBM = {"double": ("sin", "cos", "sqrt", "fabs"), "single": ("sinf", "cosf", "sqrtf", "fabsf")}
#: ``(smallest normal, largest)`` magnitude a constant may have per precision (a smaller
#: nonzero one would be a subnormal or zero in the C type, a larger one infinite).
RANGES = {
    "double": (2.2250738585072014e-308, 1.7976931348623157e308),
    "single": (1.1754943508222875e-38, 3.4028234663852886e38),
}


class _Printer(C99CodePrinter):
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

    def _print_Pow(self, expr: Any) -> str:
        base, exp = expr.args
        if exp.is_Integer and 2 <= int(exp) <= 4:
            b = self.parenthesize(base, 100)
            return "(" + "*".join([b] * int(exp)) + ")"
        return str(super()._print_Pow(expr))


def _printer(precision: str) -> _Printer:
    settings = {"type_aliases": {real: float32}} if precision == "single" else {}
    return _Printer(settings)


def check_range(value: float, precision: str, key: str) -> float:
    """``value`` if the C type of ``precision`` holds it (zero, or a normal finite number),
    else ``ValueError`` naming ``key`` (the scenario key the value comes from).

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


def _literal(value: float, precision: str, key: str) -> str:
    text = repr(check_range(value, precision, key))
    return text + ("F" if precision == "single" else "")


_FLOAT_LITERAL = re.compile(
    r"(?<![A-Za-z0-9_.])((?:\d+\.\d*|\.\d+|\d+)(?:[eE][+-]?\d+)?)([fF]?)(?![A-Za-z0-9_.])"
)
_COMMENT = re.compile(r"/\*.*?\*/|\"(?:[^\"\\\n]|\\.)*\"", re.S)


def check_literals(text: str, precision: str) -> None:
    """``ValueError`` if a number in the C ``text`` (outside comments and strings) is outside
    the range of ``precision``: the last check, whatever printed the code."""
    for m in _FLOAT_LITERAL.finditer(_COMMENT.sub(" ", text)):
        number = m.group(1)
        if not any(c in number for c in ".eE"):
            continue  # an integer: array sizes, indices, codes
        check_range(float(number), precision, f"the generated constant {number}")


@dataclass(frozen=True)
class CCode:
    """Generated ``eeso_controller.h`` and ``eeso_controller.c`` (text) and what they hold.

    Parameters
    ----------
    header : str
        Text of ``eeso_controller.h``.
    source : str
        Text of ``eeso_controller.c``.
    controller : str
        ``"eeso"``, ``"eso"`` or ``"eso-ff"``.
    precision : str
        ``"double"`` or ``"single"``.
    sample_period : float
        ``Ts`` [s] the code must be stepped at.
    libm : tuple of str
        The libm functions the code may call.
    """

    header: str
    source: str
    controller: str
    precision: str
    sample_period: float
    libm: tuple[str, ...]

    @property
    def files(self) -> dict[str, str]:
        """``{file name: text}`` of the two files."""
        return {f"{NAME}.h": self.header, f"{NAME}.c": self.source}

    def write(self, folder: str | Path) -> list[Path]:
        """Write both files into ``folder`` (created if needed); return their paths."""
        out = Path(folder)
        out.mkdir(parents=True, exist_ok=True)
        paths = []
        for fname, text in self.files.items():
            (out / fname).write_text(text)
            paths.append(out / fname)
        return paths


class _Symbols:
    """Real symbols for inputs and named constants; records the constants' values."""

    def __init__(self) -> None:
        self.values: dict[str, tuple[float, str, str]] = {}

    def var(self, name: str) -> Sym:
        return Sym(sp.Symbol(name, real=True))

    def const(self, name: str, value: float, comment: str, key: str) -> Sym | float:
        """A named positive constant, or ``inf`` itself (sympy folds it away).

        ``key`` names the scenario key(s) the value comes from (for a range error)."""
        if math.isinf(value):
            return math.inf
        self.values[name] = (float(value), comment, key)
        return Sym(sp.Symbol(name, positive=True))


def _block(
    outputs: Sequence[tuple[str, Any]], printer: _Printer, indent: str, prefix: str
) -> list[str]:
    """``const eeso_real`` lines computing ``outputs``; shared subexpressions ``prefix0, ...``."""
    names = [n for n, _ in outputs]
    exprs = [e.e if isinstance(e, Sym) else sp.sympify(e) for _, e in outputs]
    temps, reduced = sp.cse(exprs, symbols=sp.numbered_symbols(prefix), optimizations=None)
    lines = [f"{indent}const eeso_real {s} = {printer.doprint(v)};" for s, v in temps]
    lines += [
        f"{indent}const eeso_real {n} = {printer.doprint(v)};"
        for n, v in zip(names, reduced, strict=True)
    ]
    return lines


def _inputs(indent: str) -> list[str]:
    """Declarations of every input a block may read (:func:`_prune` drops the unused)."""
    sources = {
        **{n: f"pose[{i}]" for i, n in enumerate(("mx", "my", "mphi"))},
        **{n: f"ref[{i}]" for i, n in enumerate(("rx", "ry", "rdx", "rdy", "rddx", "rddy"))},
        **{n: f"z[{i}]" for i, n in enumerate(("z1x", "z1y", "z2x", "z2y", "z3x", "z3y"))},
        "tau_prev_r": "c->tau_prev[0]",
        "tau_prev_l": "c->tau_prev[1]",
    }
    return [f"{indent}const eeso_real {n} = {src};" for n, src in sources.items()]


_DECL = re.compile(r"^\s*const eeso_real ([A-Za-z_][A-Za-z0-9_]*) = (.*);$")


def _prune(lines: list[str], keep: set[str]) -> list[str]:
    """Drop declarations nothing reads (``-Wunused-variable`` is an error under -Werror)."""
    lines = list(lines)
    while True:
        reads: set[str] = set(keep)
        for line in lines:
            if line.lstrip().startswith(("/*", "*")):
                continue  # a comment reads nothing
            m = _DECL.match(line)
            reads |= _identifiers(m.group(2) if m else line)
        kept = [ln for ln in lines if not ((m := _DECL.match(ln)) and m.group(1) not in reads)]
        if len(kept) == len(lines):
            return kept
        lines = kept


def _identifiers(text: str) -> set[str]:
    return set(re.findall(r"[A-Za-z_][A-Za-z0-9_]*", text))


def generate_c(
    scenario: Scenario,
    controller: str | None = None,
    *,
    precision: str = "double",
    command: str = "eeso export c",
) -> CCode:
    """Generate the C controller of ``scenario``.

    Parameters
    ----------
    scenario : Scenario
        A validated scenario (see :func:`eeso.load_scenario`).
    controller : str, optional
        ``"eeso"``, ``"eso"`` or ``"eso-ff"``; default the scenario's ``controller.type``.
    precision : str
        ``"double"`` (default) or ``"single"`` (``float`` arithmetic and interface).
    command : str
        The command line quoted in the header (how to regenerate); escaped, like every
        piece of text in the files, by :func:`eeso.export.templates.c_text`.

    Returns
    -------
    CCode
        The header and source text.

    Raises
    ------
    ValueError
        For an unknown ``precision``, or a value outside its range (naming the key, e.g.
        ``controller.model.m = 1e-300`` with ``precision="single"``).

    Examples
    --------
    >>> import eeso
    >>> code = generate_c(eeso.load_scenario(), "eeso")
    >>> "int eeso_controller_step(eeso_controller *c, eeso_real t" in code.header
    True
    >>> "static const eeso_real KP = 103.0;" in code.source
    True
    """
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {list(PRECISIONS)}; got {precision!r}")
    ctrl = Controller.from_scenario(scenario, controller)
    pr = _printer(precision)
    S = _Symbols()
    w_out, w_vel, w_ff = (sp.Integer(int(w)) if w in (0.0, 1.0) else w for w in ctrl.law.weights)
    kp = S.const("KP", ctrl.kp, "proportional gain k_p (paper eq. 32)", "controller.kp")
    kd = S.const("KD", ctrl.kd, "derivative gain k_d (paper eq. 32)", "controller.kd")
    model = ctrl.model
    key = _model_keys(scenario)
    nominal = [
        S.const("NOM_M", float(model.m), "nominal mass m [kg] ([controller.model])", key["m"]),
        S.const("NOM_J", float(model.j), "nominal yaw inertia j [kg m^2]", key["j"]),
        S.const("NOM_WHEEL_R", float(model.r), "nominal wheel radius r [m]", key["r"]),
        S.const("NOM_HALF_TRACK", float(model.R), "nominal half track width R [m]", key["R"]),
        S.const("NOM_L", float(model.l), "look-ahead l of the heading point [m] (eq. 5)", key["l"]),
    ]
    tiny = {"TINY": S.const("TINY", TINY[precision], "floor of a divisor in the limits", "TINY")}
    max_step = S.const(
        "TORQUE_STEP",
        ctrl.torque_rate_limit * ctrl.sample_period,
        "torque_rate_limit * Ts [N m]",
        "actuator.torque_rate_limit * controller.sample_period",
    )
    limit = S.const(
        "TORQUE_LIMIT", ctrl.torque_limit, "actuator.torque_limit [N m]", "actuator.torque_limit"
    )
    pose = [S.var(n) for n in ("mx", "my", "mphi")]
    ref = [S.var(n) for n in ("rx", "ry", "rdx", "rdy", "rddx", "rddy")]
    z = [S.var(n) for n in ("z1x", "z1y", "z2x", "z2y", "z3x", "z3y")]

    ind = " " * 8
    # init: z1 from the first measurement (eeso.Controller.reset)
    if ctrl.z1_from_measurement:
        px, py = symbolic(heading_point)(*pose, nominal[4])
        init = _block(
            [("z1x_0", px - w_out * ref[0]), ("z1y_0", py - w_out * ref[1])], pr, ind, "p"
        )
        init += [f"{ind}c->z[0] = z1x_0;", f"{ind}c->z[1] = z1y_0;"]
    else:
        init = [f"{ind}c->z[0] = {_zero(precision)};", f"{ind}c->z[1] = {_zero(precision)};"]
    init += [f"{ind}c->z[{i}] = {_zero(precision)};" for i in range(2, 6)]
    init = _prune(_inputs(ind) + init, set())

    law = symbolic(K.observer_control, tiny)(
        *pose, *ref, *z[2:], kp, kd, w_out, w_vel, w_ff, *nominal
    )
    body = [
        f"{ind}/* heading point p (eq. 5), U = w_ff r'' - k_p (p - r) - k_d (z2 - w_vel r') - z3"
    ]
    body += [f"{ind} * (paper eq. 32), tau = Pi(phi)^-1 U (eq. 33): kernels.observer_control */"]
    body += _block(
        list(zip(("ux", "uy", "tau_r_cmd", "tau_l_cmd", "y_x", "y_y"), law, strict=True)),
        pr,
        ind,
        "law",
    )
    cmd = [S.var("tau_r_cmd"), S.var("tau_l_cmd")]
    prev = [S.var("tau_prev_r"), S.var("tau_prev_l")]
    # no wheel speeds are measured: like eeso.Controller without wheel_speeds, v = w = 0
    limited = symbolic(K.actuate, tiny)(
        *cmd, *prev, Sym(0), Sym(0), max_step, limit, ctrl.wheel_speed_limit,
        nominal[2], nominal[3],
    )  # fmt: skip
    body += [f"{ind}/* torque rate limit, then torque limit, one factor for both wheels:"]
    body += [f"{ind} * kernels.actuate */"]
    body += _block(list(zip(("tau_r", "tau_l"), limited, strict=True)), pr, ind, "lim")
    told = symbolic(K.observer_input, tiny)(
        pose[2], S.var("tau_r"), S.var("tau_l"), S.var("ux"), S.var("uy"),
        sp.Integer(int(ctrl.observer_applied)), *nominal,
    )  # fmt: skip
    what = "Pi(phi) tau as applied (eq. 9)" if ctrl.observer_applied else "the commanded U"
    body += [f"{ind}/* the U the observer is told: {what}: kernels.observer_input */"]
    body += _block(list(zip(("uox", "uoy"), told, strict=True)), pr, ind, "pi")
    body = _prune(_inputs(ind) + body, {"tau_r", "tau_l", "uox", "uoy", "y_x", "y_y"})

    text_used = _identifiers("\n".join(body + init))
    consts = _constants(S.values, text_used, precision)
    observer_keys = "the observer gains (observer.*) and controller.sample_period"
    consts.append(
        _matrix("AD", ctrl.ad, precision, f"Ad: {_observer_eq(scenario, ctrl)}", observer_keys)
    )
    consts.append(
        _matrix("BD", ctrl.bd, precision, "Bd: input [U; y] to the observer", observer_keys)
    )
    uses_min_max = bool({"eeso_min", "eeso_max"} & text_used)
    return assemble(
        controller=ctrl.name,
        precision=precision,
        sample_period=check_range(ctrl.sample_period, "double", "controller.sample_period"),
        constants=consts,
        init_body=init,
        step_body=body,
        helpers=T.TRIG.format(sin=LIBM[precision][0], cos=LIBM[precision][1])
        + (T.MIN_MAX if uses_min_max else ""),
        summary=_summary(scenario, ctrl, precision),
        observer_eq=_observer_eq(scenario, ctrl),
        command=command,
    )


def assemble(
    *,
    controller: str,
    precision: str,
    sample_period: float,
    constants: Sequence[str],
    init_body: Sequence[str],
    step_body: Sequence[str],
    helpers: str,
    summary: str,
    observer_eq: str,
    command: str,
) -> CCode:
    """The two files around an init body and a step body, however those were produced.

    The bodies and ``constants``/``helpers`` are C that eeso printed; ``controller``,
    ``summary``, ``observer_eq`` and ``command`` are text, escaped by
    :func:`eeso.export.templates.c_text`. Every number in the finished files is checked
    against the range of ``precision`` (:func:`check_literals`).
    """
    text = {
        "controller": controller,
        "version": _version(),
        "summary": summary,
        "observer_eq": observer_eq,
        "command": command,
        "precision": precision,
    }
    header = T.fill(
        T.HEADER,
        text={k: text[k] for k in ("controller", "version", "summary", "command", "precision")},
        code={
            "marker": T.MARKER,
            "name": NAME,
            "guard": "EESO_CONTROLLER_H",
            "ctype": "float" if precision == "single" else "double",
            "ts": repr(float(sample_period)),
            "codes": T.error_code_macros(),
            "fields": T.header_fields(),
        },
    )
    source = T.fill(
        T.SOURCE,
        text={k: text[k] for k in ("version", "summary", "observer_eq")},
        code={
            "marker": T.MARKER,
            "name": NAME,
            "libm": ", ".join(LIBM[precision]),
            "tol_fraction": repr(TIME_TOLERANCE_FRACTION),
            "constants": "\n".join(constants),
            "helpers": helpers,
            "init_body": "\n".join(init_body),
            "step_body": "\n".join(step_body),
            "zero": _zero(precision),
        },
    )
    check_literals(header, "double")  # the header's numbers are double (EESO_SAMPLE_PERIOD)
    check_literals(source, precision)
    return CCode(header, source, controller, precision, float(sample_period), LIBM[precision])


def _model_keys(scenario: Scenario) -> dict[str, str]:
    """The scenario key each nominal parameter comes from: ``controller.model.*`` where set,
    else the robot's."""
    model = scenario.controller.model
    return {
        n: f"controller.model.{n}" if getattr(model, n, None) is not None else f"robot.{n}"
        for n in ("m", "j", "r", "R", "l")
    }


def _zero(precision: str) -> str:
    return "0.0F" if precision == "single" else "0.0"


def _constants(
    values: dict[str, tuple[float, str, str]], used: set[str], precision: str
) -> list[str]:
    return [
        f"static const eeso_real {name} = {_literal(v, precision, key)}; /* {T.c_text(comment)} */"
        for name, (v, comment, key) in values.items()
        if name in used
    ]


def _matrix(name: str, a: np.ndarray, precision: str, comment: str, key: str) -> str:
    rows = ",\n".join(
        "    {" + ", ".join(_literal(v, precision, f"{key} (entry of {name})") for v in row) + "}"
        for row in np.asarray(a)
    )
    n, m = np.asarray(a).shape
    return (
        f"/* {T.c_text(comment)} */\n"
        f"static const eeso_real {name}[{n}][{m}] = {{\n{rows}\n}};"
    )


def _observer_eq(scenario: Scenario, ctrl: Controller) -> str:
    kind = "EESO on y = p - r (eq. 20)" if ctrl.law.weights[0] else "ESO on y = p (eq. 16)"
    method = scenario.observer.discretisation
    how = "forward Euler" if method == "euler" else "exact zero-order hold"
    return f"{kind}, {how} at Ts = {ctrl.sample_period!r} s"


def _summary(scenario: Scenario, ctrl: Controller, precision: str) -> str:
    lim = ctrl.torque_limit
    return (
        f"Controller {ctrl.name!r}, {precision} precision, Ts = {ctrl.sample_period!r} s, "
        f"k_p = {ctrl.kp!r}, k_d = {ctrl.kd!r}, torque limit "
        f"{'none' if math.isinf(lim) else repr(lim)}."
    )


def _version() -> str:
    from eeso._version import __version__

    return str(__version__)


__all__ = [
    "NAME",
    "PRECISIONS",
    "RANGES",
    "TIME_TOLERANCE_FRACTION",
    "CCode",
    "assemble",
    "check_literals",
    "check_range",
    "generate_c",
]
