"""Reference sections of the scenario schema, and their registry.

``[reference]`` with ``type`` circle, lemniscate, line, waypoints or csv
(docs/reference/contracts.md). The schema's ``reference`` union is the registry: the error
messages and the batch planner's fast route (:mod:`eeso.sim.fast_plan`) read its members
(:data:`REFERENCES`, by ``type``). A section's ``fast_fields`` are the numeric keys that no
other key constrains and that become the same-named field of the reference it builds.
"""

from __future__ import annotations

import typing
from pathlib import Path
from typing import Annotated, Any, ClassVar, Literal

import numpy as np
from pydantic import Field, ValidationInfo, field_validator

import eeso.references as refs
from eeso.scenario.types import MAX_POINTS, Fixed, Positive, Real, Section, Time

_Section = Section


Point = Fixed[tuple[Real, Real]]


class CircleRef(_Section):
    """Circle ``c + radius (cos(omega t + phase), sin(omega t + phase))``."""

    type: Literal["circle"] = "circle"
    radius: Positive = 5.0
    omega: Real = 1.0
    center: Point = (0.0, 0.0)
    phase: Real = 0.0
    fast_fields: ClassVar[tuple[str, ...]] = ("radius", "omega", "phase")

    def build(self) -> refs.Circle:
        """The :class:`~eeso.references.Circle` this section describes."""
        return refs.Circle(self.radius, self.omega, self.center[0], self.center[1], self.phase)


class LemniscateRef(_Section):
    """Figure eight ``c + a (sin(omega t), sin(2 omega t) / 2)``."""

    type: Literal["lemniscate"]
    amplitude: Positive = 5.0
    omega: Real = 0.5
    center: Point = (0.0, 0.0)
    fast_fields: ClassVar[tuple[str, ...]] = ("amplitude", "omega")

    def build(self) -> refs.Lemniscate:
        """The :class:`~eeso.references.Lemniscate` this section describes."""
        return refs.Lemniscate(self.amplitude, self.omega, self.center[0], self.center[1])


class LineRef(_Section):
    """Straight line from ``start`` along ``heading`` [rad] at ``speed`` [m/s]."""

    type: Literal["line"]
    start: Point = (0.0, 0.0)
    heading: Real = 0.0
    speed: Positive = 1.0
    fast_fields: ClassVar[tuple[str, ...]] = ("heading", "speed")

    def build(self) -> refs.Line:
        """The :class:`~eeso.references.Line` this section describes."""
        return refs.Line(self.start[0], self.start[1], self.heading, self.speed)


class WaypointsRef(_Section):
    """Cubic spline through timed waypoints ``points = [[t, x, y], ...]`` (times increasing)."""

    type: Literal["waypoints"]
    points: Annotated[list[Fixed[tuple[Time, Real, Real]]], Field(max_length=MAX_POINTS)]

    @field_validator("points")
    @classmethod
    def _check(cls, points: list[tuple[float, float, float]]) -> list[tuple[float, float, float]]:
        a = np.asarray(points, dtype=float).reshape(-1, 3)
        refs.spline.check_samples(a[:, 0], a[:, 1], a[:, 2], "reference.points")
        return points

    def build(self) -> refs.Spline:
        """The :class:`~eeso.references.Spline` through the waypoints."""
        a = np.asarray(self.points, dtype=float)
        return refs.Spline(a[:, 0], a[:, 1], a[:, 2])


class CsvRef(_Section):
    """Trajectory from a CSV file with columns ``t, x, y`` (path relative to the scenario file)."""

    type: Literal["csv"]
    path: str

    @field_validator("path")
    @classmethod
    def _check(cls, path: str, info: ValidationInfo) -> str:
        base = (info.context or {}).get("base_dir")
        p = Path(path)
        if not p.is_absolute() and base is not None:
            p = Path(base) / p
        if p.is_dir():
            raise ValueError(f"{p} is a directory; give a CSV file with columns t, x, y")
        try:
            refs.read_csv_trajectory(p)
        except OSError as err:
            raise ValueError(f"cannot read {p}: {err.strerror or err}") from None
        return str(p.resolve())

    def build(self) -> refs.Spline:
        """The :class:`~eeso.references.Spline` through the file's samples."""
        return refs.Spline(*refs.read_csv_trajectory(self.path))


def tag(section: type[Section]) -> str:
    """The ``type`` value a tagged section (a reference, a disturbance term) is chosen by.

    Examples
    --------
    >>> tag(LineRef)
    'line'
    """
    return str(typing.get_args(section.model_fields["type"].annotation)[0])


def members(union: Any) -> dict[str, type[Section]]:
    """The sections of the discriminated ``union`` by their ``type``: the registry it is."""
    return {tag(m): m for m in typing.get_args(typing.get_args(union)[0])}


ReferenceSpec = Annotated[
    CircleRef | LemniscateRef | LineRef | WaypointsRef | CsvRef, Field(discriminator="type")
]
REFERENCES: dict[str, type[Section]] = members(ReferenceSpec)
"""The reference sections by ``reference.type`` (a new one: a section here, in the union)."""


__all__ = [
    "CircleRef",
    "CsvRef",
    "LemniscateRef",
    "LineRef",
    "Point",
    "REFERENCES",
    "ReferenceSpec",
    "WaypointsRef",
    "members",
    "tag",
]
