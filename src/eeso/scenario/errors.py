"""Explaining refused scenario values: one line per key, as the user typed it.

:func:`format_error` turns a pydantic ``ValidationError`` from validating a scenario into the
message of a :class:`eeso.scenario.types.ScenarioError`: the key (with the term it resolved
to), why it was refused, the allowed values or keys, and what was given (cut when long).
"""

from __future__ import annotations

import types
import typing
from collections.abc import Mapping
from typing import Any

from pydantic import BaseModel, ValidationError

from eeso._io import clip_message
from eeso.scenario import disturbance_specs as D
from eeso.scenario import reference_specs as R
from eeso.scenario import schema as S

Loc = tuple[str | int, ...]

# discriminator tag -> section model: pydantic puts the tag into an error's location
_TAGGED: dict[str, type[BaseModel]] = {**R.REFERENCES, **D.TERMS}
_NUMERIC_ERRORS = {
    "float_type",
    "float_parsing",
    "int_type",
    "int_parsing",
    "int_from_float",
    "finite_number",
    "greater_than",
    "greater_than_equal",
    "less_than",
    "less_than_equal",
}
_SHOWN_CHARS = 60  # a 400-digit value is shown cut, not in full


def _section_model(annotation: Any) -> type[BaseModel] | None:
    """The first pydantic model inside ``annotation`` (``Robot``, ``list[TermSpec]`` -> first term)."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in typing.get_args(annotation):
        found = _section_model(arg)
        if found is not None:
            return found
    return None


def _walk(loc: Loc) -> tuple[Loc, Any]:
    """An error location without pydantic's union/tag parts, and the leaf field's info."""
    model: type[BaseModel] | None = S.Scenario
    clean: list[str | int] = []
    info = None
    for i, part in enumerate(loc):
        if isinstance(part, int):
            clean.append(part)
        elif part in _TAGGED:
            model, info = _TAGGED[part], None
        elif model is not None and part in model.model_fields:
            clean.append(part)
            info = model.model_fields[part]
            model = _section_model(info.annotation)
        elif i == len(loc) - 1 and model is not None:
            clean.append(part)  # an unknown key of a section
            info = None
        # anything else names a member of a union (``tuple[float, float]``): not a key
    return tuple(clean), info


def _constraints(info: Any) -> tuple[dict[str, float], set[type]]:
    """Bounds (``gt``, ``ge``, ``lt``, ``le``) and base types of a field, through unions."""
    bounds: dict[str, float] = {}
    kinds: set[type] = set()

    def visit(node: Any) -> None:
        for meta in getattr(node, "metadata", ()) or ():
            for name in ("gt", "ge", "lt", "le"):
                if getattr(meta, name, None) is not None:
                    bounds.setdefault(name, getattr(meta, name))
        if node in (int, float):
            kinds.add(node)
        for arg in typing.get_args(node):
            visit(arg)

    visit(info)
    visit(getattr(info, "annotation", None))
    return bounds, kinds


def _describe(info: Any) -> str | None:
    """``"a number in (0, 1e+06]"`` for a numeric field, None for anything else."""
    bounds, kinds = _constraints(info)
    if not kinds:
        return None
    what = "an integer" if kinds == {int} else "a finite number"
    if _is_gain(getattr(info, "annotation", None)):
        what = "a gain (a number, [g1, g2] or [[a, b], [c, d]]) with entries"

    def show(v: float) -> str:
        return str(v) if isinstance(v, int) else f"{v:g}"

    lo = (
        "(" + show(bounds["gt"])
        if "gt" in bounds
        else "[" + show(bounds["ge"])
        if "ge" in bounds
        else None
    )
    hi = (
        show(bounds["lt"]) + ")"
        if "lt" in bounds
        else show(bounds["le"]) + "]"
        if "le" in bounds
        else None
    )
    if lo is None and hi is None:
        return what
    return f"{what} in {lo or '(-inf'}, {hi or 'inf)'}"


def _is_gain(annotation: Any) -> bool:
    """Whether a field takes a number *or* a tuple (an observer gain: scalar, diagonal, matrix)."""
    members: list[Any] = []

    def flatten(node: Any) -> None:
        origin = typing.get_origin(node)
        if origin is typing.Annotated:
            flatten(typing.get_args(node)[0])
        elif origin in (typing.Union, types.UnionType):
            for a in typing.get_args(node):
                flatten(a)
        else:
            members.append(node)

    flatten(annotation)
    return any(typing.get_origin(m) is tuple for m in members) and float in members


def _dotted(parts: Loc) -> str:
    out = ""
    for p in parts:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out


def _show_loc(clean: Loc, names: Mapping[Loc, str]) -> str:
    """The key as the user typed it, with the term it resolved to where they differ."""
    full = _dotted(clean) or "scenario"
    for cut in range(len(clean), 0, -1):
        if clean[:cut] in names:
            rest = clean[cut:]
            typed = names[clean[:cut]] + "".join(
                f"[{p}]" if isinstance(p, int) else f".{p}" for p in rest
            )
            return typed if typed == full else f"{typed} ({full})"
    return full


def format_error(err: ValidationError, names: Mapping[Loc, str] | None = None) -> str:
    """One line per refused value: the key (as typed where ``names`` maps it), why, what was given."""
    lines: dict[str, str] = {}  # one line per key: a union's members each report an error
    for e in err.errors():
        clean, info = _walk(tuple(e["loc"]))
        if info is not None and _is_gain(info.annotation):
            while clean and isinstance(clean[-1], int):
                clean = clean[:-1]  # one message for the whole gain
        loc = _show_loc(clean, names or {})
        if loc in lines:
            continue
        msg = e["msg"].removeprefix("Value error, ")
        given = e.get("input")
        if e["type"] == "extra_forbidden":
            allowed = _allowed_keys(tuple(e["loc"]))
            msg = "unknown key" + (f"; allowed keys: {', '.join(allowed)}" if allowed else "")
        elif e["type"] in _NUMERIC_ERRORS and info is not None and _describe(info):
            msg = f"{msg}; expects {_describe(info)}"
        shown = "" if isinstance(given, (dict, list)) else f" (got {_cut(repr(given))})"
        if clean[-1:] == ("l",) and isinstance(given, (int, float)) and given <= 0:
            shown += "; l = 0 makes Pi singular"
        lines[loc] = clip_message(f"{loc}: {msg}") + shown
    return "invalid scenario:\n  " + "\n  ".join(lines.values())


def _cut(text: str) -> str:
    if len(text) <= _SHOWN_CHARS:
        return text
    return f"{text[: _SHOWN_CHARS // 2]}...{text[-10:]} ({len(text)} characters)"


def _allowed_keys(loc: Loc) -> list[str]:
    """Keys allowed in the section that ``loc`` (without its last part) points to."""
    model: Any = S.Scenario
    for part in loc[:-1]:
        if isinstance(part, int):
            continue
        if part in _TAGGED:
            model = _TAGGED[part]
            continue
        field = getattr(model, "model_fields", {}).get(part)
        if field is None:
            return []
        model = _section_model(field.annotation) or field.annotation
    return list(getattr(model, "model_fields", {}))


__all__ = ["Loc", "format_error"]
