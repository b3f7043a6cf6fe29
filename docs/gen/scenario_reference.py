"""Scenario-key reference (Markdown) generated from the pydantic schema.

Types, defaults and allowed ranges come from ``Scenario.model_json_schema()``; the
description of a section from its model's docstring (which pydantic puts in the schema);
units from the schema's ``description`` when a field has one that starts with ``[unit]``,
else from :data:`UNITS` below. ``tests/test_docs.py`` checks that every key has a unit.
"""

from __future__ import annotations

import json
import re
from typing import Any

#: unit of each key, by schema model and field ("" for a dimensionless value or a name)
UNITS: dict[str, dict[str, str]] = {
    "Robot": {"m": "kg", "j": "kg m²", "r": "m", "R": "m", "l": "m"},
    "NominalModel": {"m": "kg", "j": "kg m²", "r": "m", "R": "m", "l": "m"},
    "Initial": {"x": "m", "y": "m", "phi": "rad", "v": "m/s", "w": "rad/s"},
    "CircleRef": {"type": "", "radius": "m", "omega": "rad/s", "center": "m", "phase": "rad"},
    "LemniscateRef": {"type": "", "amplitude": "m", "omega": "rad/s", "center": "m"},
    "LineRef": {"type": "", "start": "m", "heading": "rad", "speed": "m/s"},
    "WaypointsRef": {"type": "", "points": "[s, m, m]"},
    "CsvRef": {"type": "", "path": ""},
    "ConstantDist": {"type": "", "value": "m/s² (v), rad/s² (w)"},
    "SineDist": {
        "type": "",
        "amplitude": "m/s² (v), rad/s² (w)",
        "omega": "rad/s",
        "phase": "rad",
    },
    "StepDist": {"type": "", "amplitude": "m/s² (v), rad/s² (w)", "time": "s"},
    "OUDist": {"type": "", "std": "m/s² (v), rad/s² (w)", "tau": "s", "seed": ""},
    "SlipDist": {"type": "", "wheel": "", "start": "s", "stop": "s", "fraction": ""},
    "Disturbance": {"v": "", "w": ""},
    "Observer": {
        "bandwidth": "rad/s",
        "beta1": "1/s",
        "beta2": "1/s²",
        "beta3": "1/s³",
        "discretisation": "",
        "z1_init": "",
        "z2_init": "",
        "delta": "m",
        "alpha": "",
    },
    "ControllerSection": {
        "type": "",
        "kp": "1/s²",
        "kd": "1/s",
        "sample_period": "s",
        "ki": "1/s³",
        "derivative_filter": "s",
    },
    "SmcSection": {"lambda": "1/s", "eta": "1/s", "k": "m/s²", "phi": "m/s"},
    "KinematicSection": {"k": "1/s", "wheel_kp": "N m s", "wheel_ki": "N m"},
    "Sensor": {"noise_std": "[m, m, rad]", "bias": "[m, m, rad]", "delay_samples": "samples"},
    "Actuator": {
        "torque_limit": "N m",
        "torque_rate_limit": "N m/s",
        "wheel_speed_limit": "rad/s",
        "observer_input": "",
    },
    "PlantSection": {"type": "", "friction": "", "wheel_mass": "kg", "integrator": ""},
    "Simulation": {
        "duration": "s",
        "dt": "s",
        "substeps": "",
        "steady_state_from": "s",
        "divergence_threshold": "m",
        "convergence_tolerance": "m",
    },
}
#: keys that are dimensionless in every section
DIMENSIONLESS = {"seed", "type"}

_UNIT = re.compile(r"^\[([^\]]*)\]")


def _ref_name(node: dict[str, Any]) -> str | None:
    ref = node.get("$ref")
    return ref.rsplit("/", 1)[-1] if isinstance(ref, str) else None


def _variants(node: dict[str, Any]) -> list[str] | None:
    """Model names of a discriminated union (``oneOf`` of ``$ref``), else None."""
    options = node.get("oneOf") or node.get("anyOf") or []
    names = [_ref_name(o) for o in options]
    return [n for n in names if n] if names and all(names) else None


def _type(node: dict[str, Any]) -> str:
    if "anyOf" in node:
        kinds = [_type(o) for o in node["anyOf"]]
        return " or ".join(k for k in kinds if k != "null") + (
            " (optional)" if "null" in kinds else ""
        )
    if "const" in node:
        return "string"
    if node.get("type") == "array":
        if "prefixItems" in node:
            return "[" + ", ".join(_type(o) for o in node["prefixItems"]) + "]"
        items = node.get("items", {})
        if _variants(items):
            return "term or list of terms"
        return f"list of {_type(items)}" if items else "list"
    kind = node.get("type")
    return {"number": "float", "integer": "int", "string": "string", "boolean": "bool"}.get(
        kind, kind or "any"
    )


def _num(v: float, integer: bool) -> str:
    if integer:
        return str(int(v))
    return f"{v:g}".replace("e+0", "e").replace("e+", "e")


def _interval(node: dict[str, Any]) -> str:
    """``[lo, hi]`` / ``(lo, hi]`` ... of a number node, ``""`` when it has no bounds."""
    integer = node.get("type") == "integer"
    lo = hi = None
    left = right = ""
    if "minimum" in node:
        lo, left = node["minimum"], "["
    elif "exclusiveMinimum" in node:
        lo, left = node["exclusiveMinimum"], "("
    if "maximum" in node:
        hi, right = node["maximum"], "]"
    elif "exclusiveMaximum" in node:
        hi, right = node["exclusiveMaximum"], ")"
    if lo is None and hi is None:
        return "finite" if node.get("type") == "number" else ""
    if hi is None:
        return f"{'>=' if left == '[' else '>'} {_num(lo, integer)}"
    if lo is None:
        return f"{'<=' if right == ']' else '<'} {_num(hi, integer)}"
    return f"{left}{_num(lo, integer)}, {_num(hi, integer)}{right}"


def _leaves(node: dict[str, Any]) -> set[str]:
    """Intervals of the numbers inside a (nested) array node."""
    if node.get("type") != "array":
        return {_interval(node)}
    children = node.get("prefixItems") or [node.get("items", {})]
    return {leaf for c in children for leaf in _leaves(c)}


def _range(node: dict[str, Any]) -> str:
    """Allowed values of a schema node, as a short phrase."""
    if "anyOf" in node:
        options = [o for o in node["anyOf"] if o.get("type") != "null"]
        leaves = {leaf for o in options for leaf in _leaves(o)}
        if len(options) > 1 and len(leaves) == 1 and all("enum" not in o for o in options):
            parts = [f"every entry in {leaves.pop()}"]
        else:
            parts = [_range(o) for o in options]
        text = "; ".join(dict.fromkeys(p for p in parts if p))
        nullable = any(o.get("type") == "null" for o in node["anyOf"])
        return (text + "; or unset" if text else "or unset") if nullable else text
    if "enum" in node:
        return ", ".join(f'`"{v}"`' for v in node["enum"])
    if "const" in node:
        return f'`"{node["const"]}"`'
    if node.get("type") == "array":
        if "prefixItems" in node:
            inner = [_range(i) for i in node["prefixItems"]]
            if len(set(inner)) == 1:
                return f"each in {inner[0]}" if inner[0] not in ("", "finite") else inner[0]
            return "[" + "; ".join(inner) + "]"
        inner = _range(node.get("items", {}))
        count = node.get("maxItems")
        parts = [f"at most {count} items" if count else "", f"items: {inner}" if inner else ""]
        return "; ".join(p for p in parts if p)
    return _interval(node)


def _default(node: dict[str, Any]) -> str:
    if "default" not in node:
        return "required"
    value = node["default"]
    if value is None:
        return "unset"
    if isinstance(value, dict):
        return "see below"
    return f"`{json.dumps(value)}`"


def _unit(model: str, key: str, node: dict[str, Any]) -> str | None:
    match = _UNIT.match(node.get("description", ""))
    if match:
        return match.group(1)
    if key in DIMENSIONLESS:
        return ""
    return UNITS.get(model, {}).get(key)


def keys(schema: dict[str, Any]) -> list[tuple[str, str, str, dict[str, Any]]]:
    """Every documented key as ``(dotted key, model, field, schema node)``, in file order.

    Parameters
    ----------
    schema : dict
        ``Scenario.model_json_schema()``.

    Returns
    -------
    list of tuple
        One entry per key; a union section lists each variant's keys under
        ``section[type=name]``, and disturbance terms under ``disturbance.term[type=name]``.
    """
    defs = schema["$defs"]
    out: list[tuple[str, str, str, dict[str, Any]]] = []

    def walk(prefix: str, model: str) -> None:
        for field, node in defs[model].get("properties", {}).items():
            sub = _ref_name(node)
            if sub is not None and sub in defs:
                walk(f"{prefix}.{field}", sub)
                continue
            out.append((f"{prefix}.{field}", model, field, node))

    for section, node in schema["properties"].items():
        name = _ref_name(node)
        variants = _variants(node)
        if name:
            walk(section, name)
        elif variants:
            for v in variants:
                tag = defs[v]["properties"]["type"].get("const", v)
                walk(f"{section}[type={tag}]", v)
    terms: list[str] = []
    for field in ("v", "w"):
        items = defs.get("Disturbance", {}).get("properties", {}).get(field, {}).get("items", {})
        terms += [t for t in (_variants(items) or []) if t not in terms]
    for v in terms:
        tag = defs[v]["properties"]["type"].get("const", v)
        walk(f"disturbance.term[type={tag}]", v)
    return out


def scenario_markdown(schema: dict[str, Any]) -> str:
    """The scenario reference page.

    Parameters
    ----------
    schema : dict
        ``Scenario.model_json_schema()``.

    Returns
    -------
    str
        Markdown: one table per section (or variant), every key with its type, default,
        unit and allowed values.
    """
    defs = schema["$defs"]
    lines = [
        "# Scenario reference",
        "",
        "Generated from the scenario schema (`eeso.Scenario.model_json_schema()`) when the site",
        "is built. Every key is optional unless marked *required*; the defaults are the paper",
        "scenario (paper §4). Unknown keys, wrong types and values outside the allowed range",
        "are refused with a message naming the key; nothing is simulated.",
        "",
    ]
    groups: dict[str, list[tuple[str, str, str, dict[str, Any]]]] = {}
    for entry in keys(schema):
        dotted, model, field, node = entry
        head = dotted.rsplit(".", 1)[0]
        groups.setdefault(head, []).append(entry)
    for head, entries in groups.items():
        model = entries[0][1]
        section, _, variant = head.partition("[type=")
        if section == "disturbance.term":
            title = f'Disturbance term `{{type = "{variant[:-1]}", ...}}` (in `v` or `w`)'
        elif variant:
            title = f'`[{section}]` type = `"{variant[:-1]}"`'
        else:
            title = f"`[{head}]`"
        lines += [f"## {title}", ""]
        description = defs[model].get("description", "").strip()
        if description:
            lines += [description, ""]
        lines += ["| key | type | default | unit | allowed |", "|---|---|---|---|---|"]
        for _dotted, mdl, field, node in entries:
            unit = _unit(mdl, field, node)
            lines.append(
                f"| `{field}` | {_type(node)} | {_default(node)} | {unit or '-'} "
                f"| {_range(node) or '-'} |"
            )
        lines.append("")
    return "\n".join(lines)


__all__ = ["DIMENSIONLESS", "UNITS", "keys", "scenario_markdown"]
