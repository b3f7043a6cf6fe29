"""A batch's :class:`~eeso.sim.plan.Plan` built from one base scenario and columns of values.

:func:`vary_plan` gives the Plan of ``build_plan(expand_vary(base, vary))`` without building
one :class:`~eeso.scenario.Scenario` per robot, for the numeric keys it knows; for any other
key it returns None and the caller takes the per-scenario route.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np
from pydantic import BaseModel

from eeso.disturbances import Sum
from eeso.observers import ObserverGains
from eeso.scenario import Scenario
from eeso.sim.plan import Plan, build_plan, member_rows

# ``vary_plan`` builds the same Plan as ``build_plan(expand_vary(base, vary))`` without one
# Scenario per robot, for the numeric keys below. Each key's values are validated in one
# call by pydantic against the very field annotation and config the scenario loader uses;
# a key is taken only when no cross-field rule reads it (the schema declares those fields:
# ``Section.cross_field``), so a row is valid exactly when each of its values is. Anything
# else returns None and the caller takes the per-scenario route.

_ROBOT_FIELDS = ("m", "j", "r", "R", "l")
_INITIAL_FIELDS = ("x", "y", "phi", "v", "w")
# a reference's or a disturbance term's numeric keys: its section's ``fast_fields``
# (the registries :data:`eeso.scenario.REFERENCES` and :data:`eeso.scenario.TERMS`)


def _fast_fields(section: Any) -> tuple[str, ...]:
    return tuple(getattr(section, "fast_fields", ()))


@dataclass(frozen=True)
class _Leaf:
    """Where a varied key lives: the section model and field, and its Plan target."""

    model: type[BaseModel]
    field: str
    target: tuple[Any, ...]


def _independent(model: type[BaseModel], field: str) -> bool:
    """Whether ``field`` of ``model`` is valid by its annotation alone (the schema's contract)."""
    return field not in getattr(model, "cross_field", frozenset())


def _resolve(base: Scenario, key: str) -> _Leaf | None:
    """The :class:`_Leaf` of ``key``, or None where the fast path does not handle it."""
    import eeso.scenario as S

    parts = key.split(".")
    head, last = parts[:-1], parts[-1]
    leaf: _Leaf | None = None
    if head == ["robot"] and last in _ROBOT_FIELDS:
        leaf = _Leaf(S.Robot, last, ("robot", last))
    elif head == ["initial"] and last in _INITIAL_FIELDS:
        leaf = _Leaf(S.Initial, last, ("initial", _INITIAL_FIELDS.index(last)))
    elif head == ["controller"] and last in ("kp", "kd"):
        leaf = _Leaf(S.ControllerSection, last, (last,))
    elif head == ["controller", "model"] and last in _ROBOT_FIELDS:
        leaf = _Leaf(S.NominalModel, last, ("model", last))
    elif key == "sensor.seed":
        leaf = _Leaf(S.Sensor, last, ("sensor_seed",))
    elif key == "observer.bandwidth":
        if any(b is not None for b in (base.observer.beta1, base.observer.beta2)):
            return None
        if base.observer.beta3 is not None:
            return None
        leaf = _Leaf(S.Observer, last, ("gains",))
    elif head == ["reference"] and last in _fast_fields(type(base.reference)):
        leaf = _Leaf(type(base.reference), last, ("reference", last))
    elif len(head) in (2, 3) and head[0] == "disturbance" and head[1] in ("v", "w"):
        leaf = _term_leaf(base, head[1], head[2:], last)
    if leaf is None or not _independent(leaf.model, leaf.field) or key in Scenario.cross_field:
        return None
    return leaf


def _term_leaf(base: Scenario, side: str, index: list[str], last: str) -> _Leaf | None:
    """A disturbance term's field: its position in the built :class:`DisturbanceSet`."""
    terms = list(getattr(base.disturbance, side))
    if index:
        if not index[0].isdigit() or int(index[0]) >= len(terms):
            return None
        i = int(index[0])
    elif len(terms) == 1:
        i = 0
    else:
        return None
    term = terms[i]
    if last not in _fast_fields(type(term)):
        return None
    before: list[Any] = terms[:i]  # Disturbance.build picks terms in order, per group
    if term.group == "additive":
        group = side
    elif term.group == "ou":
        group = f"ou_{side}"
    else:
        group = "slip"
        before = [*base.disturbance.v, *terms[:i]] if side == "w" else before
    pos = sum(t.group == term.group for t in before)
    return _Leaf(type(term), last, ("disturbance", group, pos, last))


def _column(values: list[Any]) -> Any:
    """Validated scalars as a Plan field: identical -> the first, else a float array (as ``_stack``)."""
    first = values[0]
    if values.count(first) == len(values):  # == per item (validated values are never NaN)
        return first
    return np.asarray(values, dtype=float)


_CERTIFIED = (1e-4, 1e4)  # observer bandwidths whose A_o is Hurwitz as computed


def _bandwidth_gains(values: list[float], ts: float, method: str) -> ObserverGains | None:
    """Observer gains per robot for bandwidths ``values``, built once per distinct value.

    Forward Euler is computed for all distinct values at once with the very operations of
    :meth:`ObserverGains.build`; ZOH builds each distinct value. None: a matrix is not Hurwitz.
    """
    from eeso.observers import bandwidth_gains

    uniq, inverse = np.unique(np.asarray(values, dtype=float), return_inverse=True)
    if method != "euler":
        from eeso.observers import gain_matrix

        built = []
        for w in uniq.tolist():
            try:
                b1, b2, b3 = (gain_matrix(b) for b in bandwidth_gains(w))
                built.append(ObserverGains.build(b1, b2, b3, dt=ts, method=method))  # type: ignore[arg-type]
            except ValueError:
                return None
        stacked = {
            f: np.stack([getattr(g, f) for g in built])
            for f in ("beta1", "beta2", "beta3", "ad", "bd")
        }
    else:
        try:
            b = np.array([bandwidth_gains(w) for w in uniq.tolist()], dtype=float)  # (U, 3)
        except OverflowError:
            return None  # the per-scenario route reports it as the loader does
        eye2 = np.eye(2)
        beta = [b[:, k, None, None] * eye2 for k in range(3)]  # float(b) * np.eye(2)
        u = len(uniq)
        a = np.zeros((u, 6, 6))
        a[:, 0:2, 0:2] = -beta[0]
        a[:, 2:4, 0:2] = -beta[1]
        a[:, 4:6, 0:2] = -beta[2]
        a[:, 0:2, 2:4] = eye2
        a[:, 2:4, 4:6] = eye2
        bm = np.zeros((u, 6, 4))
        bm[:, 2:4, 0:2] = eye2
        bm[:, 0:2, 2:4] = beta[0]
        bm[:, 2:4, 2:4] = beta[1]
        bm[:, 4:6, 2:4] = beta[2]
        # A_o(w) = w T A_o(1) T^-1 with T = diag(I, w I, w^2 I): all six poles are exactly
        # -w. Inside _CERTIFIED the computed eigenvalues' real parts stay within 2e-5 w of
        # -w (tests/test_batch_build.py checks a dense grid), so the loader's Hurwitz check
        # passes there; elsewhere it is run as the loader runs it.
        lo, hi = _CERTIFIED
        outside = (uniq < lo) | (uniq > hi)
        if outside.any() and np.any(np.linalg.eigvals(a[outside]).real >= 0.0):
            return None
        stacked = {
            "beta1": beta[0],
            "beta2": beta[1],
            "beta3": beta[2],
            "ad": np.eye(6) + ts * a,
            "bd": ts * bm,
        }
    if len(uniq) == 1:
        return ObserverGains(**{f: v[0] for f, v in stacked.items()})
    return ObserverGains(**{f: v[inverse] for f, v in stacked.items()})


def vary_plan(
    base: Scenario,
    columns: dict[str, list[Any]],
    controller: str | None = None,
) -> Plan | None:
    """The :class:`Plan` of ``build_plan(expand_vary(base, columns), controller)``, built fast.

    ``columns`` maps dotted keys to equal-length lists of plain values. Returns None where
    a key (or the base scenario) is outside the fast path; raises the loader's
    :class:`ScenarioError` for the first run holding an invalid value.
    """
    from pydantic import TypeAdapter, ValidationError

    from eeso.scenario import with_overrides

    if not columns:
        return None
    n = len(next(iter(columns.values())))
    if n == 0:
        return None
    leaves = {}
    for key in columns:
        leaf = _resolve(base, key)
        if leaf is None:
            return None
        leaves[key] = leaf
    if len({(lf.target) for lf in leaves.values()}) != len(leaves):
        return None  # two spellings of one field
    validated: dict[str, list[Any]] = {}
    bad = n
    for key, leaf in leaves.items():
        info = leaf.model.model_fields[leaf.field]
        item: Any = info.rebuild_annotation()
        adapter: TypeAdapter[list[Any]] = TypeAdapter(list[item], config=leaf.model.model_config)
        try:
            validated[key] = adapter.validate_python(columns[key])
        except ValidationError as err:
            bad = min([bad, *(int(e["loc"][0]) for e in err.errors() if e["loc"])])
            continue
        if None in validated[key]:
            return None  # an optional field set to None: the per-scenario route
    if bad < n:
        with_overrides(base, {k: col[bad] for k, col in columns.items()})  # raises, naming keys
        return None  # not refused after all: let the per-scenario route decide
    sc = with_overrides(base, {})  # the route every per-robot scenario takes
    plan = build_plan([sc], controller)
    changes: dict[str, Any] = {"n": n, "initial": np.tile(plan.initial, (n, 1))}
    robot: dict[str, Any] = {}
    model: dict[str, Any] = {}
    dist: dict[tuple[str, int], dict[str, Any]] = {}
    reference: dict[str, Any] = {}
    for key, leaf in leaves.items():
        vals = validated[key]
        kind = leaf.target[0]
        if kind == "initial":
            changes["initial"][:, leaf.target[1]] = np.asarray(vals, dtype=float)
        elif kind == "robot":
            robot[leaf.field] = vals
        elif kind == "model":
            model[leaf.field] = vals
        elif kind in ("kp", "kd"):
            changes[kind] = _column(vals)
        elif kind == "sensor_seed":
            changes[kind] = _column([float(v) for v in vals])
        elif kind == "reference":
            reference[leaf.field] = _column(vals)
        elif kind == "disturbance":
            dist.setdefault((leaf.target[1], leaf.target[2]), {})[leaf.field] = _column(vals)
        else:  # observer.bandwidth
            gains = _bandwidth_gains(vals, plan.ts, sc.observer.discretisation)
            if gains is None:
                return None
            changes["gains"] = gains  # and the observer's rows built from them (Ad, Bd ...)
            changes["member_params"] = member_rows([sc], plan.controller, gains, plan.ts)
    for k in _ROBOT_FIELDS:  # the nominal model follows [robot] where controller.model omits k
        if k not in model and k in robot and getattr(sc.controller.model, k) is None:
            model[k] = robot[k]
    if robot:
        changes["robot"] = dataclasses.replace(
            plan.robot, **{k: _column(v) for k, v in robot.items()}
        )
    if model:
        changes["model"] = dataclasses.replace(
            plan.model, **{k: _column(v) for k, v in model.items()}
        )
    if reference:
        changes["reference"] = dataclasses.replace(plan.reference, **reference)  # type: ignore[type-var]
    if dist:
        groups: dict[str, Any] = {}
        for (group, pos), fields in dist.items():
            terms = list(groups.get(group, getattr(plan.disturbance, group)).terms)
            terms[pos] = dataclasses.replace(terms[pos], **fields)
            groups[group] = Sum(tuple(terms))
        changes["disturbance"] = dataclasses.replace(plan.disturbance, **groups)
    return dataclasses.replace(plan, **changes)


__all__ = ["vary_plan"]
