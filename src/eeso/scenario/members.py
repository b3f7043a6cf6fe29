"""Scenario fields derived from the family members: their parameters and the plant registry.

A method's observer and law declare their keys (:class:`eeso.observers.family.Param`: key,
default, unit, range); the schema's fields for them are built here from those
declarations, so a key's range is written once.
"""

from __future__ import annotations

import sys
from typing import Annotated, Any, ClassVar, Literal

from pydantic import Field, create_model, field_validator, model_validator

from eeso.controllers import get_controller
from eeso.observers.family import Param
from eeso.plants import PLANTS, check_plant
from eeso.scenario.types import Positive, Section


def param_type(param: Param) -> Any:
    """The pydantic type of ``param``: a float in its range, described with its unit.

    Examples
    --------
    >>> from eeso.observers.fteso import ALPHA
    >>> param_type(ALPHA).__metadata__[0].description
    'homogeneity degree alpha (1: linear) (0.666667, 1]'
    """
    bounds: dict[str, float] = {"gt" if param.low_open else "ge": param.low}
    bounds["lt" if param.high_open else "le"] = param.high
    unit = f" [{param.unit}]" if param.unit else ""
    return Annotated[float, Field(description=f"{param.doc}{unit} {param.range_text()}", **bounds)]


def member_section(name: str, params: tuple[Param, ...], doc: str) -> type[Section]:
    """A scenario section whose fields are ``params`` (named by the last part of each key).

    ``lambda``, a Python keyword, is the field ``lambda_`` read and written as ``lambda``.
    The class belongs to the calling module (which must keep it under ``name``), so that a
    scenario holding it pickles.
    """
    fields: dict[str, Any] = {}
    for p in params:
        last = p.key.split(".")[-1]
        attr = f"{last}_" if last == "lambda" else last
        fields[attr] = (param_type(p), Field(default=p.default, alias=last))
    module = sys._getframe(1).f_globals.get("__name__", __name__)
    model = create_model(name, __base__=Section, __doc__=doc, __module__=module, **fields)
    model.model_config["populate_by_name"] = True
    model.model_rebuild(force=True)
    return model


def check_discretisation(controller: str, discretisation: str) -> None:
    """Refuse an ``observer.discretisation`` the chosen method's observer does not have.

    Raises
    ------
    ValueError
        Naming ``observer.discretisation``, the method and the allowed values.
    """
    method = get_controller(controller)
    if method.observer is not None and discretisation not in method.observer.discretisations:
        raise ValueError(
            f"observer.discretisation must be one of {list(method.observer.discretisations)} "
            f"for controller.type = {controller!r} (a nonlinear observer has no exact-hold form); "
            f"got {discretisation!r}"
        )


class PlantSection(Section):
    """``[plant]``: which plant runs the scenario, and the MuJoCo robot's extra properties.

    ``type = "ideal"`` is the paper's model (its §2.1); ``"mujoco"`` a differential-drive
    robot in MuJoCo built from ``[robot]`` (:mod:`eeso.plants.mujoco`).
    """

    type: str = "ideal"
    friction: Positive | None = None
    wheel_mass: Positive | None = None
    integrator: Literal["Euler", "implicit", "implicitfast", "RK4"] | None = None
    cross_field: ClassVar[frozenset[str]] = frozenset(
        {"type", "friction", "wheel_mass", "integrator"}
    )

    @field_validator("type")
    @classmethod
    def _known_plant(cls, name: str) -> str:
        return check_plant(name)  # ValueError naming plant.type and the registered plants

    @model_validator(mode="after")
    def _plant_options(self) -> PlantSection:
        takes = PLANTS[self.type].options
        given = [
            k for k in ("friction", "wheel_mass", "integrator") if getattr(self, k) is not None
        ]
        for key in given:
            if key not in takes:
                owners = sorted(n for n, p in PLANTS.items() if key in p.options)
                raise ValueError(f"plant.{key}: only for plant.type = {' or '.join(map(repr, owners))}")
        return self

    def options(self) -> dict[str, Any]:
        """The MuJoCo options that were given."""
        return {k: v for k, v in self.model_dump().items() if k != "type" and v is not None}


__all__ = ["PlantSection", "check_discretisation", "member_section", "param_type"]
