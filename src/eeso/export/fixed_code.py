"""``generate_c(..., precision="fixed")``: the traced sample as integer-only C99.

The scenario is run (``eeso.simulate``, or the run given) and :class:`eeso.Controller` is
stepped over its measurements, recording its state: these give every value's range and so
its Q format (:mod:`eeso.export.fixed`). The start, the step and the observer update are
then built as integer graphs and printed one ``const eeso_real`` per operation, each with
its format; the a-priori torque error bound of every sample of that run is computed from
the same graphs (:class:`FixedFormat`).
"""

from __future__ import annotations

import math
import re
from typing import Any

import numpy as np
import sympy as sp

from eeso.export import fixed_text as FT
from eeso.export.fixed import Graph, Node, frac_bits, reachable, torque_bound
from eeso.export.fixed_range import POSE, REF, SLOTS, FixedFormat, constant_map, record
from eeso.export.printing import identifiers

#: Interface formats: one per group of quantities with the same unit.
GROUPS = {"POS": ("mx", "my", "rx", "ry"), "PHI": ("mphi",), "VEL": ("rdx", "rdy"),
          "ACC": ("rddx", "rddy")}  # fmt: skip
UNITS = {"POS": "m", "PHI": "rad", "VEL": "m/s", "ACC": "m/s^2", "TAU": "N m", "OMEGA": "rad/s"}
F_OMEGA = 20  # wheel speeds: not read by the methods fixed point exports


def _e(i: int) -> Any:
    out = np.zeros(len(SLOTS))
    out[i] = 1.0
    return out


def _conv(node: Node, f: int) -> tuple[str, Any, float]:
    """``node`` converted to format ``f``: the C, and its error (g, h)."""
    c = _ref(node)
    text = c if node.f == f else f"eeso_q((int64_t){c}, {node.f - f})"
    return text, node.err[0], node.err[1] + (0.5 * 2.0**-f if node.f > f else 0.0)


def _ref(n: Node) -> str:
    if n.op == "const":
        q = int(n.extra["int"])
        return f"((int32_t){q})" if q >= 0 else f"((int32_t)({q}))"
    return n.name


def _align(n: Node, f: int) -> str:
    return f"eeso_al({_ref(n)}, {f - n.f})"


def _cond(c: Node) -> str:
    if c.op == "bool":
        return "1" if bool(np.all(c.val)) else "0"
    if c.op in ("and", "or"):
        return "(" + (" && " if c.op == "and" else " || ").join(_cond(a) for a in c.args) + ")"
    if c.op == "not":
        return f"(!{_cond(c.args[0])})"
    a, b = c.args
    fc = min(max(a.f, b.f), min(a.f, b.f) + 31)
    return f"({_align(a, fc)} {c.extra['rel']} {_align(b, fc)})"


def c_expr(n: Node) -> str:
    """The C expression of one operation (its operands are variables or literals)."""
    a = n.args
    if n.op == "add":
        fw = n.extra["fw"]
        return f"eeso_q({' + '.join(_align(t, fw) for t in a)}, {fw - n.f})"
    if n.op == "mul":
        return f"eeso_q((int64_t){_ref(a[0])} * (int64_t){_ref(a[1])}, {a[0].f + a[1].f - n.f})"
    if n.op in ("neg", "abs", "sign"):
        return f"eeso_{n.op}({_ref(a[0])})"
    if n.op in ("sin", "cos"):
        if a[0].f < 3:
            raise ValueError("precision 'fixed': an angle's range is too large for eeso_turns")
        turn = f"eeso_turns({_ref(a[0])}, {a[0].f + 1})"
        return f"eeso_sin_turn({turn})" if n.op == "sin" else f"eeso_sin_turn({turn} + 0x40000000U)"
    if n.op in ("min", "max"):
        args = [_conv(x, n.f)[0] for x in a]
        out = args[-1]
        for x in reversed(args[:-1]):
            out = f"eeso_{n.op}({x}, {out})"
        return out
    if n.op == "sel":
        return f"({_cond(a[0])}) ? {_conv(a[1], n.f)[0]} : {_conv(a[2], n.f)[0]}"
    raise ValueError(f"precision 'fixed': no C for {n.op}")


def statements(outputs: list[Node], indent: str) -> list[str]:
    """One ``const`` line per operation the outputs read, with its Q format."""
    lines = []
    for n in reachable(outputs):
        if n.op in ("const", "in"):
            continue
        lines.append(f"{indent}const eeso_real {n.name} = {c_expr(n)}; /* Q{n.f} */")
    return lines


def _inputs(g: Graph, names: dict[str, str], outputs: list[Node], indent: str) -> list[str]:
    used = {id(n) for n in reachable(outputs)}
    return [f"{indent}const eeso_real {s} = {src};" for s, src in names.items()
            if s in g.symbols and id(g.symbols[s]) in used]  # fmt: skip


def _interface(g: Graph, data: dict[str, Any], fmt: dict[str, int], half: bool) -> None:
    for name in (*POSE, *REF):
        f = fmt[name]
        g.input(name, data[name], f, (np.zeros(len(SLOTS)), 0.5 * 2.0**-f if half else 0.0))


def _formats(data: dict[str, Any], states: Any, taus: Any) -> tuple[Any, Any, list[int]]:
    """Interface formats by input, ``{group: (F, largest |value|)}``, and the state's formats."""
    fmt: dict[str, int] = {}
    groups = {}
    for grp, names in GROUPS.items():
        values = np.concatenate([data[k] for k in names])
        groups[grp] = (frac_bits(values), float(np.max(np.abs(values))))
        fmt |= dict.fromkeys(names, groups[grp][0])
    f_tau = frac_bits(taus)
    groups["TAU"] = (f_tau, float(np.max(np.abs(taus))))
    f_state = [frac_bits(states[:, i]) for i in range(6)] + [f_tau, f_tau]
    f_state += [frac_bits(states[:, 8 + q]) for q in range(8)]
    return fmt, groups, f_state


def build(
    traced: Any,
    consts: dict[str, float],
    run: tuple[Any, Any, Any],
    has_observer: bool,
    caps: dict[str, dict[str, float]] | None = None,
) -> dict[str, Any]:
    """The three graphs, their formats, C bodies and the torque error bound."""
    data, states, taus = run
    n = states.shape[0]
    fmt, groups, f_state = _formats(data, states, taus)
    f_tau = groups["TAU"][0]
    ind, ind4 = " " * 8, " " * 4
    zero = {sp.Symbol(s, real=True): 0 for s in SLOTS}
    # init: the start from pose and reference (state zero)
    caps = caps or {}
    gi = Graph(len(SLOTS), n)
    gi.consts = consts
    _interface(gi, data, fmt, True)
    for sym, expr in traced.bindings["start"]:
        gi.bind(sym, expr.subs(zero))
    starts = {k: gi.build(v.e.subs(zero)) for k, v in traced.start.items()}
    e0 = np.zeros(len(SLOTS))
    init = [f"{ind}c->{s.rsplit('_', 1)[0]}[{s.rsplit('_', 1)[1]}] = 0;" for s in SLOTS
            if not s.startswith("tau_prev") and (s.startswith("z") or int(s[4:]) < traced.state.get("law", 0))]  # fmt: skip
    starts_out = list(starts.values())
    body = statements(starts_out, ind)
    for k, node in starts.items():
        slot = SLOTS.index(k.replace("[", "_").replace("]", ""))
        text, _, h = _conv(node, f_state[slot])
        body.append(f"{ind}c->{k} = {text};")
        e0[slot] = h
    init += _inputs(gi, _sources(), starts_out, ind) + body
    # step: the traced sample
    gs = Graph(len(SLOTS), n, caps.get("step"))
    gs.consts = consts
    _interface(gs, data, fmt, True)
    for i, s in enumerate(SLOTS):
        gs.input(s, states[:, i], f_state[i], (_e(i), 0.0))
    still = {sp.Symbol("v", real=True): 0, sp.Symbol("w", real=True): 0}
    for sym, expr in traced.bindings["step"]:
        gs.bind(sym, expr.subs(still))
    outs = {"tau_r": traced.step["tau_r"], "tau_l": traced.step["tau_l"]}
    if has_observer:
        outs |= {"uox": traced.step["u_obs_x"], "uoy": traced.step["u_obs_y"],
                 "y_x": traced.step["y_x"], "y_y": traced.step["y_y"]}  # fmt: skip
    laws = sorted(k for k in traced.step if k.startswith("law["))
    outs |= {f"law_next_{k[4:-1]}": traced.step[k] for k in laws}
    nodes = {k: gs.build(sp.sympify(v.e).subs(still)) for k, v in outs.items()}
    f_obs = (
        [frac_bits(nodes[k].val) for k in ("uox", "uoy", "y_x", "y_y")]
        if has_observer
        else [F_OMEGA] * 4
    )
    target = {"tau_r": f_tau, "tau_l": f_tau} | dict(
        zip(("uox", "uoy", "y_x", "y_y"), f_obs, strict=False)
    )
    target |= {f"law_next_{k[4:-1]}": f_state[8 + int(k[4:-1])] for k in laws}
    step = statements(list(nodes.values()), ind)
    conv = {}
    for k, node in nodes.items():
        text, g, h = conv[k] = _conv(node, target[k])
        step.append(f"{ind}const eeso_real {k} = {text};")
    if not has_observer:
        step += [f"{ind}const eeso_real {k} = 0;" for k in ("uox", "uoy", "y_x", "y_y")]
    step = (
        _inputs(
            gs,
            _sources()
            | {s: f"c->{s.rsplit('_', 1)[0]}[{s.rsplit('_', 1)[1]}]" for s in SLOTS[6:]}
            | {f"z_{q}": f"z[{q}]" for q in range(6)},
            list(nodes.values()),
            ind,
        )
        + step
    )
    G = np.zeros((len(SLOTS), len(SLOTS)))
    H = np.zeros(len(SLOTS))
    for i, k in ((6, "tau_r"), (7, "tau_l")):
        G[i], H[i] = conv[k][1], conv[k][2]
    for k in laws:
        i = 8 + int(k[4:-1])
        G[i], H[i] = conv[f"law_next_{k[4:-1]}"][1], conv[f"law_next_{k[4:-1]}"][2]
    torque = (
        np.array([conv["tau_r"][1], conv["tau_l"][1]]),
        np.array([conv["tau_r"][2], conv["tau_l"][2]]),
    )
    commit = [f"{ind}c->law[{k[4:-1]}] = law_next_{k[4:-1]};" for k in laws]
    graphs = {"init": gi, "step": gs}
    # observer update, with obs_in = the step's outputs (their errors carried over)
    if has_observer:
        go = Graph(len(SLOTS), n, caps.get("observer"))
        go.consts = consts
        for q in range(6):
            go.input(f"z_{q}", states[:, q], f_state[q], (_e(q), 0.0))
        for q, k in enumerate(("uox", "uoy", "y_x", "y_y")):
            go.input(f"obs_in_{q}", nodes[k].val, f_obs[q], (conv[k][1], conv[k][2]))
        sub = {sp.Symbol(s, real=True): sp.Symbol(f"obs_in_{q}", real=True)
               for q, s in enumerate(("u_obs_x", "u_obs_y", "y_x", "y_y"))}  # fmt: skip
        for sym, expr in traced.bindings["observer"]:
            go.bind(sym, expr.subs(sub))
        znext = [go.build(traced.observer[f"z[{q}]"].e.subs(sub)) for q in range(6)]
        obs = _inputs(
            go,
            {f"z_{q}": f"z[{q}]" for q in range(6)}
            | {f"obs_in_{q}": f"obs_in[{q}]" for q in range(4)},
            znext,
            ind4,
        )
        obs += statements(znext, ind4)
        for q, node in enumerate(znext):
            text, G[q], H[q] = _conv(node, f_state[q])
            obs.append(f"{ind4}z[{q}] = {text};")
        graphs["observer"] = go
        catch = [
            f"{ind}obs_in[{2 + q}] = {_conv_var(f'z[{q}]', f_state[q], f_obs[2 + q])};"
            for q in range(2)
        ]
    else:
        obs = [f"{ind4}(void)z;", f"{ind4}(void)obs_in;"]
        catch = [f"{ind}obs_in[2] = z[0];", f"{ind}obs_in[3] = z[1];"]
    M = constant_map(data["jacobians"])
    bound, worst = torque_bound(G, H, torque, e0, n, M)
    errors: dict[str, dict[str, float]] = {}
    for label, g in graphs.items():  # the bound needs every error under its cap
        errors[label] = {}
        for node in g.nodes:
            if node.op != "const" and node.err[0] is not None:
                with np.errstate(over="ignore", invalid="ignore"):
                    e = float(np.nan_to_num(node.err[0] @ worst + node.err[1], nan=math.inf))
                errors[label][node.name] = e
                if not e <= g.cap(node):
                    bound = np.full(n, math.inf)
    return {
        "errors": errors,
        "init": init, "step": step, "commit": commit, "observer": obs, "catch_up": catch,
        "format": FixedFormat(
            pose=tuple(fmt[k] for k in POSE), ref=tuple(fmt[k] for k in REF), tau=f_tau,
            omega=F_OMEGA, z=tuple(f_state[:6]), law=tuple(f_state[8:]), obs=tuple(f_obs),
            groups=groups, bound=bound,
        ),
    }  # fmt: skip


def _conv_var(var: str, f_from: int, f_to: int) -> str:
    return var if f_from == f_to else f"eeso_q((int64_t){var}, {f_from - f_to})"


def _sources() -> dict[str, str]:
    return {n: f"pose[{i}]" for i, n in enumerate(POSE)} | {
        n: f"ref[{i}]" for i, n in enumerate(REF)
    }


def formats_text(fmt: FixedFormat) -> str:
    """The ``#define EESO_Q_*`` lines of the header, with the range each was chosen for."""
    lines = []
    for grp, (f, big) in fmt.groups.items():
        lines.append(
            f"#define EESO_Q_{grp} {f} /* {UNITS[grp]}: largest |value| {big:.4g} of the run */"
        )
    lines.append(
        f"#define EESO_Q_OMEGA {fmt.omega} /* rad/s: wheel speeds (not read by this law) */"
    )
    lines.append(
        "/* pose = {x, y, phi} in Q(EESO_Q_POS, EESO_Q_POS, EESO_Q_PHI); ref = {r_x, r_y} "
        "Q EESO_Q_POS, {r_x', r_y'} Q EESO_Q_VEL, {r_x'', r_y''} Q EESO_Q_ACC; tau Q EESO_Q_TAU. */"
    )
    lines.append(
        f"/* state formats: z {list(fmt.z)}, law {list(fmt.law)}, observer input {list(fmt.obs)} */"
    )
    return "\n".join(lines)


def sample_period_ns(ts: float) -> int:
    """``Ts`` in whole nanoseconds (``ValueError`` if it is not one)."""
    ns = round(ts * 1e9)
    if ns <= 0 or abs(ns - ts * 1e9) > 1e-6:
        raise ValueError(
            f"controller.sample_period = {ts!r} is not a whole number of nanoseconds, which "
            "precision 'fixed' needs (its time is integer nanoseconds)"
        )
    return int(ns)


def generate_fixed(
    scenario: Any, ctrl: Any, traced: Any, values: dict[str, Any], *, command: str, run: Any
) -> Any:
    """The fixed-point :class:`~eeso.export.codegen.CCode` of ``ctrl`` (see the module)."""
    from eeso.export import templates as T
    from eeso.export.ccode import NAME, CCode
    from eeso.export.ccode import observer_eq as _observer_eq
    from eeso.export.ccode import summary as _summary
    from eeso.export.ccode import version as _version

    if ctrl.law.measures_wheel_speeds:
        raise ValueError(
            f"precision 'fixed' does not export the {ctrl.name!r} law (it reads wheel speeds); "
            "use precision 'double' or 'single'"
        )
    for key in ("torque_limit", "torque_rate_limit"):
        value = getattr(scenario.actuator, key)
        if value is not None and math.isfinite(value):
            raise ValueError(
                f"precision 'fixed' does not export actuator.{key} (the limit scales the torque "
                "by a quotient, which has no integer form here); use precision 'double' or "
                "'single', or no torque limit"
            )
    ts = sample_period_ns(ctrl.sample_period)
    if run is None:
        from eeso.api import simulate

        run = simulate(scenario, controller=ctrl.name, backend="numpy")
    consts = {k: float(v[0]) for k, v in values.items()}
    data = record(scenario, ctrl.name, run)
    parts = build(traced, consts, data, ctrl.law.observer is not None)
    errs = [e for v in parts["errors"].values() for e in v.values()]
    if not math.isfinite(parts["format"].torque_bound) and all(map(math.isfinite, errs)):
        # again, with the errors found as the caps of the products' second-order terms
        caps = {k: {n: 1.25 * e for n, e in v.items()} for k, v in parts["errors"].items()}
        parts = build(traced, consts, data, ctrl.law.observer is not None, caps)
    fmt: FixedFormat = parts["format"]
    used = identifiers("\n".join(parts["init"] + parts["step"] + parts["observer"]))
    text = {"controller": ctrl.name, "version": _version(), "command": command,
            "summary": _summary(scenario, ctrl, "fixed"), "observer_eq": _observer_eq(scenario, ctrl)}  # fmt: skip
    header = T.fill(
        T.HEADER,
        text={k: text[k] for k in ("controller", "version", "summary", "command")} | {"precision": "fixed"},
        code={"marker": T.MARKER, "name": NAME, "guard": "EESO_CONTROLLER_H",
              "types": FT.TYPES.format(ts=f"{ts}LL", formats=formats_text(fmt)),
              "codes": T.error_code_macros(), "fields": T.header_fields()},
    )  # fmt: skip
    source = T.fill(
        FT.SOURCE,
        text={k: text[k] for k in ("version", "summary", "observer_eq")},
        code={"marker": T.MARKER, "name": NAME, "tol_divisor": "10", "helpers": FT.helpers(used),
              "init_body": "\n".join(parts["init"]), "step_body": "\n".join(parts["step"]),
              "commit_body": "\n".join(parts["commit"]), "observer_body": "\n".join(parts["observer"]),
              "catch_up": "\n".join(parts["catch_up"]),
              "n_z": "6", "z_doc": "(z1x, z1y, z2x, z2y, z3x, z3y)"},
    )  # fmt: skip
    check_integer_only(header)
    check_integer_only(source)
    return CCode(header, source, ctrl.name, "fixed", float(ctrl.sample_period), (), fmt)


_REAL = re.compile(r"\b(float|double)\b|(?<![\w.])(\d+\.\d*|\.\d+|\d+[eE][+-]?\d+)(?![\w.])")
_COMMENT = re.compile(r"/\*.*?\*/|\"(?:[^\"\\\n]|\\.)*\"", re.S)


def check_integer_only(text: str) -> None:
    """``ValueError`` if the C ``text`` has a ``float``/``double`` or a real literal (outside comments)."""
    m = _REAL.search(_COMMENT.sub(" ", text))
    if m:
        raise ValueError(f"precision 'fixed': the generated C holds {m.group(0)!r}")


__all__ = ["FixedFormat", "build", "check_integer_only", "formats_text", "generate_fixed",
           "record", "sample_period_ns", "statements"]  # fmt: skip
