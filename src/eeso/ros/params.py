"""The controller node's ROS parameters: every ``[controller]`` and ``[observer]`` scenario key.

Each key is a parameter of the same dotted name (``controller.kp``, ``controller.model.l``,
``observer.bandwidth``), with the scenario's description and allowed range in its
descriptor. A change is validated as ``eeso run --set`` validates it (the whole scenario
again, :func:`eeso.scenario.with_overrides`) and refused with the same message; the types
are dynamic so that ``ros2 param set ... controller.kp 50`` (an integer) is judged by the
scenario's rules too, not refused by ROS's type check. Keys that are unset in the scenario
(``controller.sample_period``, ``controller.model.*``, ``observer.bandwidth``) start unset.
The observer's explicit gains ``observer.beta1..3`` are strings holding a TOML value
(``"[90.0, 90.0]"``), as ``--set`` reads them.
"""

from __future__ import annotations

import typing
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

from pydantic import BaseModel
from pydantic.fields import FieldInfo

from eeso.scenario import ControllerSection, Observer, Scenario, parse_value

TOML_KEYS = ("observer.beta1", "observer.beta2", "observer.beta3")
#: descriptions of the keys whose schema field has none
DESCRIPTIONS = {
    "controller.type": "the method: a registered controller name, not 'ideal'",
    "controller.kp": "proportional gain k_p [1/s^2]",
    "controller.kd": "derivative gain k_d [1/s]",
    "controller.sample_period": "controller period Ts [s], a whole multiple of simulation.dt "
    "(unset: simulation.dt); a change restarts the sample grid",
    "observer.bandwidth": "observer bandwidth w_o [rad/s], poles at -w_o (unset: 30)",
    "observer.discretisation": "observer discretisation",
    "observer.z1_init": "where z1 starts: the first measurement or zero",
    "observer.z2_init": "where z2 starts: zero or the reference velocity",
    **{f"controller.model.{k}": f"nominal {what} of the controller's model (unset: robot.{k})"
       for k, what in (("m", "mass m [kg]"), ("j", "yaw inertia j [kg m^2]"),
                       ("r", "wheel radius r [m]"), ("R", "half axle length R [m]"),
                       ("l", "look-ahead distance l [m]"))},
}  # fmt: skip


@dataclass(frozen=True)
class Key:
    """One scenario key offered as a parameter: its name, description and allowed values."""

    name: str
    description: str
    constraints: str


def _bounds(info: FieldInfo | None, annotation: Any) -> str:
    """The allowed values of a field, as its metadata says (``(0, 1e+12]``, ``'euler' | 'zoh'``)."""
    if typing.get_origin(annotation) is typing.Literal:
        return " | ".join(repr(a) for a in typing.get_args(annotation))
    metas = list(info.metadata) if info is not None else []
    for arg in typing.get_args(annotation):  # Optional[Annotated[float, Field(...)]]
        metas += [m for a in typing.get_args(arg)[1:] if isinstance(a, FieldInfo)
                  for m in a.metadata]  # fmt: skip
    low = high = ""
    for m in metas:
        for attr, fmt in (("gt", "({:g}"), ("ge", "[{:g}")):
            if getattr(m, attr, None) is not None:
                low = fmt.format(getattr(m, attr))
        for attr, fmt in (("lt", "{:g})"), ("le", "{:g}]")):
            if getattr(m, attr, None) is not None:
                high = fmt.format(getattr(m, attr))
    return f"{low}, {high}" if low and high else ""


def _walk(model: type[BaseModel], prefix: str) -> Iterator[Key]:
    for attr, info in model.model_fields.items():
        name = prefix + (info.alias or attr)
        ann = info.annotation
        if isinstance(ann, type) and issubclass(ann, BaseModel):
            yield from _walk(ann, name + ".")
            continue
        if name in TOML_KEYS:
            yield Key(name, "explicit observer gain: a TOML value (a number, [a, b] or "
                      "[[a, b], [c, d]]); give all three or observer.bandwidth", "TOML value")  # fmt: skip
            continue
        yield Key(name, info.description or DESCRIPTIONS.get(name, name), _bounds(info, ann))


def keys() -> tuple[Key, ...]:
    """Every ``[controller]`` and ``[observer]`` key, in the schema's order."""
    return (*_walk(ControllerSection, "controller."), *_walk(Observer, "observer."))


def value_of(sc: Scenario, name: str) -> Any:
    """The value of key ``name`` in ``sc`` as a parameter value (None where unset)."""
    node: Any = sc
    for part in name.split("."):
        node = getattr(node, "lambda_" if part == "lambda" else part)
    if name in TOML_KEYS and node is not None:
        return _toml_text(node)
    return node


def _toml_text(v: Any) -> str:
    if isinstance(v, (tuple, list)):
        return "[" + ", ".join(_toml_text(x) for x in v) + "]"
    return repr(float(v))


def override_of(name: str, value: Any) -> Any:
    """A parameter value as a scenario override (``--set``'s reading of TOML text for betas)."""
    if name in TOML_KEYS and isinstance(value, str):
        return parse_value(value)
    if isinstance(value, (list, tuple)):
        return list(value)
    return value


__all__ = ["DESCRIPTIONS", "TOML_KEYS", "Key", "keys", "override_of", "value_of"]
