"""Scenario fields derived from the family members: their parameters and the plant registry.

A method's observer and law declare their keys (:class:`eeso.observers.family.Param`: key,
default, unit, range); the schema's fields for them are built here from those
declarations, so a key's range is written once. :func:`registries` and :func:`member_key`
say what they were built from; :func:`eeso.scenario.schema.follow_registries` rebuilds them
(in place, :func:`fit`) when a method or plant registered later changes them.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated, Any, Literal

from pydantic import Field, create_model, field_validator, model_validator
from pydantic.fields import FieldInfo

from eeso.controllers import CONTROLLERS, get_controller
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
    bounds: dict[str, Any] = {"gt" if param.low_open else "ge": param.low}
    bounds["lt" if param.high_open else "le"] = param.high
    unit = f" [{param.unit}]" if param.unit else ""
    return Annotated[float, Field(description=f"{param.doc}{unit} {param.range_text()}", **bounds)]


def member_fields(params: tuple[Param, ...]) -> dict[str, Any]:
    """Pydantic fields for ``params``, named by the last part of each key.

    ``lambda``, a Python keyword, is the field ``lambda_`` read and written as ``lambda``.
    """
    fields: dict[str, Any] = {}
    for p in params:
        last = p.key.split(".")[-1]
        attr = f"{last}_" if last == "lambda" else last
        fields[attr] = (param_type(p), Field(default=p.default, alias=last))
    return fields


def member_section(name: str, params: tuple[Param, ...], doc: str) -> type[Section]:
    """A scenario section whose fields are ``params`` (see :func:`member_fields`).

    The class is an attribute of this module under ``name``, so a scenario holding it pickles;
    asked again (the registries changed), that class is given the fields (:func:`fit`).
    """
    if isinstance(globals().get(name), type) and issubclass(globals()[name], Section):
        fit(globals()[name], member_fields(params))
        return globals()[name]  # type: ignore[no-any-return]
    model = create_model(name, __base__=Section, __doc__=doc, **member_fields(params))
    model.model_config["populate_by_name"] = True
    model.model_rebuild(force=True)
    model.__module__ = __name__
    globals()[name] = model
    return model


def extend(base: type[Section], name: str, fields: dict[str, Any]) -> type[Section]:
    """The section ``name``: ``base`` (its validators and docstring) with ``fields`` added.

    Its ``__module__`` is ``base``'s, where it is to be bound under ``name`` (it pickles).
    """
    model = create_model(name, __base__=base, __doc__=base.__doc__, **fields)
    model.model_config["populate_by_name"] = True
    model.model_rebuild(force=True)
    model.__module__ = base.__module__
    return model


def fit(model: type[Section], fields: dict[str, Any]) -> None:
    """Give ``model`` (made by :func:`extend` or :func:`member_section`) its base's fields and ``fields``.

    In place: the class stays the same object (every name bound to it, the scenarios
    holding it and their pickles stay valid). pydantic has no public call that changes a
    model's fields; ``model_rebuild(force=True)`` rebuilds the validator and serializer from
    ``__pydantic_fields__``, which is set here. ``fields`` as for ``create_model``:
    ``{name: (type, default or Field(...))}``.
    """
    base = model.__bases__[0]
    infos = dict(base.model_fields) if issubclass(base, Section) else {}
    infos.update(field_infos(fields))
    set_fields(model, infos)


def field_infos(fields: dict[str, Any]) -> dict[str, FieldInfo]:
    """``{name: (type, default or Field(...))}`` as pydantic's field infos."""
    return {
        k: FieldInfo.from_annotated_attribute(tp, default) for k, (tp, default) in fields.items()
    }


def set_fields(model: type[Section], infos: dict[str, FieldInfo]) -> None:
    """``model``'s fields become ``infos`` (in their order), its validator rebuilt (:func:`fit`)."""
    model.__pydantic_fields__ = infos
    model.model_rebuild(force=True)


def sub_sections(section: str, params: dict[str, tuple[Param, ...]]) -> dict[str, Any]:
    """Fields for the sub-sections of :func:`registered_params` (``[controller.smc]``, ...)."""
    out = {}
    for sub, ps in params.items():
        if sub:
            doc = f"``[{section}.{sub}]``: the {sub} member's keys."
            model = member_section(f"{sub.capitalize()}Section", ps, doc)
            out[sub] = (model, model())
    return out


def registered_params(section: str) -> dict[str, tuple[Param, ...]]:
    """The registered methods' keys under ``section``, by the sub-section they are in.

    ``""`` holds the keys of ``section`` itself (``observer.delta``), ``"smc"`` those of
    ``[controller.smc]``; each key once, in registration order.

    Examples
    --------
    >>> sorted(registered_params("controller"))
    ['', 'kinematic', 'smc']
    """
    out: dict[str, dict[str, Param]] = {}
    for method in CONTROLLERS.values():
        for p in method.params:
            head = p.key.split(".")[:-1]
            if head[0] == section:
                out.setdefault(".".join(head[1:]), {}).setdefault(p.key, p)
    return {sub: tuple(ps.values()) for sub, ps in out.items()}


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


class _PlantBase(Section):
    """``[plant]``: which plant runs the scenario, and that plant's own options.

    ``type = "ideal"`` is the paper's model (its §2.1); ``"motor"`` the same robot driven by
    DC motors (:mod:`eeso.plants.motor`); ``"mujoco"`` a differential-drive robot in MuJoCo
    built from ``[robot]`` (:mod:`eeso.plants.mujoco`). An option is accepted only with the
    plant that reads it; one not given takes that plant's default.
    """

    type: str = "ideal"
    friction: Positive | None = None
    wheel_mass: Positive | None = None
    integrator: Literal["Euler", "implicit", "implicitfast", "RK4"] | None = None

    @field_validator("type")
    @classmethod
    def _known_plant(cls, name: str) -> str:
        return check_plant(name)  # ValueError naming plant.type and the registered plants

    @model_validator(mode="after")
    def _plant_options(self) -> _PlantBase:
        takes = PLANTS[self.type].options
        for key in self.option_keys():
            if getattr(self, key) is not None and key not in takes:
                owners = sorted(n for n, p in PLANTS.items() if key in p.options)
                raise ValueError(
                    f"plant.{key}: only for plant.type = {' or '.join(map(repr, owners))}"
                )
        return self

    @classmethod
    def option_keys(cls) -> tuple[str, ...]:
        """Every ``[plant]`` key besides ``type``."""
        return tuple(k for k in cls.model_fields if k != "type")

    def options(self) -> dict[str, Any]:
        """The options that were given (those of the chosen plant)."""
        return {k: v for k, v in self.model_dump().items() if k != "type" and v is not None}

    def settings(self) -> dict[str, float]:
        """The chosen loop plant's parameters by dotted key, its defaults where not given."""
        member = PLANTS[self.type].member
        out = {}
        for p in member.params if member is not None else ():
            given = getattr(self, p.key.split(".")[-1], None)
            out[p.key] = float(p.default if given is None else given)
        return out


def plant_fields() -> dict[str, Any]:
    """One optional ``[plant]`` field per parameter of the registered loop plants."""
    fields: dict[str, Any] = {}
    for kind in PLANTS.values():
        for p in kind.member.params if kind.member is not None else ():
            text = f"[{p.unit}] {p.doc} {p.range_text()}; default {p.default:g} (plant.type = {kind.name!r})"
            fields[p.key.split(".")[-1]] = (
                param_type(p) | None,
                Field(default=None, description=text),
            )
    return fields


def fit_plant(model: type[_PlantBase]) -> None:
    """``[plant]`` (``model``) with the fields of :func:`plant_fields`, in place (:func:`fit`)."""
    fit(model, plant_fields())
    model.cross_field = frozenset(model.model_fields)  # every option is read with type


def _plant_section() -> type[_PlantBase]:
    """``[plant]`` with one optional field per parameter of the registered loop plants."""
    model = create_model("PlantSection", __base__=_PlantBase, __doc__=_PlantBase.__doc__,
                         **plant_fields())  # fmt: skip
    model.cross_field = frozenset(model.model_fields)  # every option is read with type
    return model


def registries() -> tuple[tuple[Any, ...], tuple[Any, ...]]:
    """The registered methods and plants, which the member sections are built from.

    Cheap to compare: equal tuples of the same objects compare by identity.
    """
    return tuple(CONTROLLERS.values()), tuple(PLANTS.values())


def member_key() -> tuple[Any, ...]:
    """What of the registries the member sections show: the methods' keys, the plants' options."""
    keys = tuple(p for method in CONTROLLERS.values() for p in method.params)
    plants = tuple((k.name, k.options, k.member.params if k.member is not None else ())
                   for k in PLANTS.values())  # fmt: skip
    return keys, plants


if TYPE_CHECKING:  # the type checker sees the section's own keys; the plants' come at run time
    PlantSection = _PlantBase
else:
    PlantSection = _plant_section()


__all__ = [
    "PlantSection",
    "check_discretisation",
    "extend",
    "field_infos",
    "fit",
    "fit_plant",
    "member_fields",
    "member_key",
    "member_section",
    "param_type",
    "registered_params",
    "registries",
    "set_fields",
    "sub_sections",
]
