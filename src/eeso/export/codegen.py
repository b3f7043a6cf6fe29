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

from collections.abc import Sequence
from typing import Any, Literal

import sympy as sp

from eeso.embedded import Controller
from eeso.export import templates as T
from eeso.export.ccode import NAME, CCode
from eeso.export.ccode import observer_eq as _observer_eq
from eeso.export.ccode import summary as _summary
from eeso.export.ccode import version as _version
from eeso.export.printing import RANGES, check_literals, check_range
from eeso.export.printing import Printer as _Printer
from eeso.export.printing import block as _block
from eeso.export.printing import bound as _bound
from eeso.export.printing import constants as _constants
from eeso.export.printing import identifiers as _identifiers
from eeso.export.printing import inputs as _inputs
from eeso.export.printing import printer as _printer
from eeso.export.printing import prune as _prune
from eeso.export.printing import zero as _zero
from eeso.export.symbolic import Sym
from eeso.export.trace import MODEL_NAMES, Traced, state_blocks, trace_method
from eeso.scenario import Scenario
from eeso.sim import kernels as K

Precision = Literal["double", "single", "fixed"]
PRECISIONS: tuple[str, ...] = ("double", "single", "fixed")
#: Default EESO_TIME_TOLERANCE as a fraction of Ts (the C macro can override it).
TIME_TOLERANCE_FRACTION = 0.1
#: The ``TINY`` of :func:`eeso.sim.kernels.actuate` per precision (1e-300 underflows a float).
TINY = {"double": K.TINY, "single": 1e-30}
LIBM = {"double": ("sin", "cos", "sqrt", "fabs"), "single": ("sinf", "cosf", "sqrtf", "fabsf")}


#: ``(smallest normal, largest)`` magnitude a constant may have per precision (a smaller
#: nonzero one would be a subnormal or zero in the C type, a larger one infinite).
def generate_c(
    scenario: Scenario,
    controller: str | None = None,
    *,
    precision: str = "double",
    command: str = "eeso export c",
    run: Any = None,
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
    run : Result, optional
        For ``"fixed"``: the run whose ranges choose the Q formats (default
        ``eeso.simulate(scenario, controller=..., backend="numpy")``).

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
    >>> "int eeso_controller_step(eeso_controller *c, eeso_time t" in code.header
    True
    >>> "static const eeso_real KP = 103.0;" in code.source
    True
    """
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {list(PRECISIONS)}; got {precision!r}")
    ctrl = Controller.from_scenario(scenario, controller)
    pr = _printer(precision)
    traced = trace_method(ctrl.law, ctrl._W, {"TINY": Sym(sp.Symbol("TINY", positive=True))})
    keys = _constant_keys(scenario, ctrl)
    values = {
        name: (value, comment, keys.get(name, name))
        for name, (value, comment) in traced.constants.items()
    }
    values["TINY"] = (TINY.get(precision, K.TINY), "floor of a divisor in the limits", "TINY")
    if precision == "fixed":
        from eeso.export.fixed_code import generate_fixed

        return generate_fixed(scenario, ctrl, traced, values, command=command, run=run)
    ind = " " * 8
    lay = ctrl._layout
    state = _state_inputs(state_blocks(ctrl.law))
    # init: every state zero, then the first sample's start (observer z1, z2; law state)
    zero = {sp.Symbol(n, real=True): 0 for n in state}
    init = [
        f"{ind}c->{name}[{q}] = {_zero(precision)};"
        for name, q in _state_slots(traced, lay.n_obs_z)
    ]
    start = [(f"start_{_ident(k)}", v.e.subs(zero)) for k, v in traced.start.items()]
    init += _bound(traced.bindings["start"], zero, pr, ind)
    init += _block(start, pr, ind, "s")
    init += [f"{ind}c->{k} = start_{_ident(k)};" for k in traced.start]
    init = _prune(_inputs(ind) + init, set())
    # step: the traced sample; the observer update is eeso_observer_update (also for catch-up)
    outputs = [("tau_r", traced.step["tau_r"]), ("tau_l", traced.step["tau_l"])]
    if ctrl.law.observer is not None:
        outputs += [(n, traced.step[k]) for n, k in
                    (("uox", "u_obs_x"), ("uoy", "u_obs_y"), ("y_x", "y_x"), ("y_y", "y_y"))]  # fmt: skip
    laws = sorted(k for k in traced.step if k.startswith("law["))
    outputs += [(f"law_next_{k[4:-1]}", traced.step[k]) for k in laws]
    body = [f"{ind}/* the sample traced from the loop's kernels: law, actuator limits and the"]
    body += [f"{ind} * input the observer is told (eeso.sim.loop.sample, {ctrl.name}) */"]
    vw = (sp.Symbol("v", real=True), sp.Symbol("w", real=True))
    still = {} if ctrl.law.measures_wheel_speeds else {vw[0]: 0, vw[1]: 0}
    if ctrl.law.measures_wheel_speeds:  # v, w from the encoders, as eeso.Controller has them
        speeds = [
            f"{ind}const eeso_real v = 0.5 * NOM_WHEEL_R * (c->omega[0] + c->omega[1]);",
            f"{ind}const eeso_real w = 0.5 * NOM_WHEEL_R * (c->omega[0] - c->omega[1]) / "
            "NOM_HALF_TRACK;",
        ]
    else:  # no wheel speeds are measured: v = w = 0 (the speed limit never binds)
        outputs = [(n, Sym(e).e.subs(still)) for n, e in outputs]
        speeds = []
    body += speeds + _bound(traced.bindings["step"], still, pr, ind) + _block(outputs, pr, ind, "t")
    if ctrl.law.observer is None:  # no observer: its input and output are unused zeros
        body += [
            f"{ind}const eeso_real {n} = {_zero(precision)};" for n in ("uox", "uoy", "y_x", "y_y")
        ]
    keep = {"tau_r", "tau_l", "uox", "uoy", "y_x", "y_y"} | {f"law_next_{k[4:-1]}" for k in laws}
    body = _prune(_inputs(ind) + state_decls(state, ind) + body, keep)
    commit = [f"{ind}c->law[{k[4:-1]}] = law_next_{k[4:-1]};" for k in laws]
    observer = _observer_body(traced, pr, precision, lay.n_obs_z)
    text_used = _identifiers("\n".join(body + init + observer))
    if ctrl.law.measures_wheel_speeds:
        text_used |= {"NOM_WHEEL_R", "NOM_HALF_TRACK"}
    consts = _constants(values, text_used, precision)
    return assemble(
        controller=ctrl.name,
        precision=precision,
        sample_period=check_range(ctrl.sample_period, "double", "controller.sample_period"),
        constants=consts,
        init_body=init,
        step_body=body,
        commit_body=commit,
        observer_body=observer,
        helpers=T.TRIG.format(sin=LIBM[precision][0], cos=LIBM[precision][1])
        + "".join(ln + "\n" for ln in T.MIN_MAX.splitlines() if ln[17:25] in text_used),
        summary=_summary(scenario, ctrl, precision),
        observer_eq=_observer_eq(scenario, ctrl),
        command=command,
        n_z=lay.n_obs_z,
        z1=(lay.estimates[0] - lay.obs_z, lay.estimates[1] - lay.obs_z),
        n_law=max(8, lay.n_law_s),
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
    commit_body: Sequence[str] = (),
    observer_body: Sequence[str] = (),
    summary: str,
    observer_eq: str,
    command: str,
    n_z: int = 6,
    z1: tuple[int, int] = (0, 1),
    n_law: int = 8,
) -> CCode:
    """The two files around an init body and a step body, however those were produced.

    The bodies and ``constants``/``helpers`` are C that eeso printed; ``controller``,
    ``summary``, ``observer_eq`` and ``command`` are text, escaped by
    :func:`eeso.export.templates.c_text`. Every number in the finished files is checked
    against the range of ``precision`` (:func:`check_literals`). ``n_z``, ``n_law``: the
    observer's and the law's states; ``z1``: which observer states are ``z1x, z1y`` (the
    measurement a missed sample is advanced with).
    """
    fields = T.struct_fields(n_z, n_law)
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
            "types": T.TYPES.format(
                ctype="float" if precision == "single" else "double", ts=repr(float(sample_period))
            ),
            "codes": T.error_code_macros(),
            "fields": T.header_fields(fields),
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
            "commit_body": "\n".join(commit_body),
            "law_finite": _law_finite(commit_body),
            "observer_body": "\n".join(observer_body),
            "zero": _zero(precision),
            "n_z": str(n_z),
            "z1x": str(z1[0]),
            "z1y": str(z1[1]),
            "z_doc": "(z1x, z1y, z2x, z2y, z3x, z3y)" if n_z == 6 else f"its {n_z} states",
        },
    )
    check_literals(header, "double")  # the header's numbers are double (EESO_SAMPLE_PERIOD)
    check_literals(source, precision)
    return CCode(header, source, controller, precision, float(sample_period), LIBM[precision],
                 fields=fields)  # fmt: skip


def _model_keys(scenario: Scenario) -> dict[str, str]:
    """The scenario key each nominal parameter comes from.

    That is ``controller.model.*`` where set, else the robot's.
    """
    model = scenario.controller.model
    return {
        n: f"controller.model.{n}" if getattr(model, n, None) is not None else f"robot.{n}"
        for n in ("m", "j", "r", "R", "l")
    }


def _constant_keys(scenario: Scenario, ctrl: Controller) -> dict[str, str]:
    """The scenario key(s) each traced constant comes from (named in a range error)."""
    model = _model_keys(scenario)
    keys = dict(zip(MODEL_NAMES, (model[n] for n in ("m", "j", "r", "R", "l")), strict=True))
    keys.update(
        KP="controller.kp", KD="controller.kd", TS="controller.sample_period",
        TORQUE_STEP="actuator.torque_rate_limit * controller.sample_period",
        TORQUE_LIMIT="actuator.torque_limit", WHEEL_SPEED_LIMIT="actuator.wheel_speed_limit",
    )  # fmt: skip
    obs = ", ".join(p.key for p in (ctrl.law.observer.params if ctrl.law.observer else ()))
    law = ", ".join(p.key for p in ctrl.law.law.params)
    for q in range(8):
        keys[f"OBS_P{q}"] = (
            f"the observer's parameters (observer.bandwidth{', ' + obs if obs else ''})"
        )
        keys[f"LAW_P{q}"] = f"the law's parameters ({law or 'none'})"
    return keys


def _law_finite(commit_body: Sequence[str]) -> str:
    """`` || !eeso_finite(law_next_q)`` for each law state the step commits."""
    names = [ln.split(" = ")[1].rstrip(";") for ln in commit_body]
    return "".join(f" || !eeso_finite({n})" for n in names)


def _ident(entry: str) -> str:
    """``z[3]`` -> ``z_3``: a struct entry as a C identifier."""
    return entry.replace("[", "_").replace("]", "")


def _state_inputs(blocks: dict[str, tuple[int, int]]) -> dict[str, str]:
    """State symbol -> where the step reads it (``z`` after the catch-up, the struct's rest)."""
    out = {}
    for name, (_, size) in blocks.items():
        for q in range(size):
            out[f"{name}_{q}"] = f"z[{q}]" if name == "z" else f"c->{name}[{q}]"
    return out


def _state_slots(traced: Traced, n_z: int = 6) -> list[tuple[str, int]]:
    """Every state entry the struct holds: ``z`` (``n_z``), ``tau_prev`` (2), ``law`` (used ones)."""
    return [("z", q) for q in range(n_z)] + [("law", q) for q in range(traced.state.get("law", 0))]


def state_decls(state: dict[str, str], indent: str) -> list[str]:
    """Declarations of every state value a block may read (:func:`_prune` drops the unused)."""
    return [f"{indent}const eeso_real {n} = {src};" for n, src in state.items()]


def _observer_body(traced: Traced, printer: _Printer, precision: str, n_z: int = 6) -> list[str]:
    """The body of ``eeso_observer_update(z, obs_in)``: the member's update, traced."""
    ind = " " * 4
    if not traced.observer:
        return [f"{ind}(void)z;", f"{ind}(void)obs_in;"]
    sub = {
        sp.Symbol(n, real=True): sp.Symbol(f"obs_in_{q}", real=True)
        for q, n in enumerate(("u_obs_x", "u_obs_y", "y_x", "y_y"))
    }
    outs = [(f"z_next_{k[2:-1]}", v.e.subs(sub)) for k, v in traced.observer.items()]
    lines = [f"{ind}const eeso_real z_{q} = z[{q}];" for q in range(n_z)]
    lines += [f"{ind}const eeso_real obs_in_{q} = obs_in[{q}];" for q in range(4)]
    lines += _bound(traced.bindings["observer"], sub, printer, ind)
    lines += _block(outs, printer, ind, "o")
    lines = _prune(lines, {f"z_next_{q}" for q in range(n_z)})
    return lines + [f"{ind}z[{q}] = z_next_{q};" for q in range(n_z)]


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
