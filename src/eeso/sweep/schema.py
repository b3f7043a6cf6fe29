"""The sweep file's schema (docs/guide/sweeps.md): grids, seeded draws, controllers, and size limits.

Refusals are :class:`~eeso.scenario.ScenarioError` naming the key; :func:`check_size`
refuses absurd run counts before anything is drawn or listed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Annotated, Any, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from eeso.controllers import CONTROLLERS
from eeso.scenario import ScenarioError
from eeso.scenario.types import human_bytes

MAX_RUNS = 10**7
"""Most runs one sweep may hold (controllers x grid points x samples); split bigger studies."""
MAX_SWEEP_SEED = 2**63 - 1
"""Largest sweep ``seed``: it is stored in the int64 ``seed`` column of every result row."""
BYTES_PER_RUN = 8
"""Bytes per run and per column of the sweep's own arrays (run ids, draws, result rows)."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)


class GridRange(_Strict):
    """``{start, stop, num}``: ``num`` evenly spaced values, both ends included."""

    start: float
    stop: float
    num: Annotated[int, Field(le=MAX_RUNS)]

    @model_validator(mode="after")
    def _not_empty(self) -> GridRange:
        if self.num < 1:
            raise ValueError(f"empty range: num must be >= 1 (got {self.num})")
        if self.num > 1 and self.start == self.stop:
            raise ValueError(f"empty range: start == stop ({self.start}) with num = {self.num}")
        return self

    def values(self) -> list[float]:
        """The ``num`` evenly spaced values from ``start`` to ``stop`` (both included)."""
        return [float(v) for v in np.linspace(self.start, self.stop, self.num)]


class Uniform(_Strict):
    """``{dist = "uniform", low, high}``: uniform on ``[low, high)``."""

    dist: Literal["uniform"]
    low: float
    high: float

    @model_validator(mode="after")
    def _ordered(self) -> Uniform:
        if not self.low < self.high:
            raise ValueError(f"empty range: low ({self.low}) must be below high ({self.high})")
        if not math.isfinite(self.high - self.low):
            raise ValueError(
                f"high - low ({self.high} - {self.low}) overflows a float64; the width of a "
                "uniform range must be finite (at most about 1.8e308)"
            )
        return self

    def draw(self, rng: np.random.Generator, n: int) -> NDArray[np.float64]:
        """``n`` draws from ``rng``."""
        return rng.uniform(self.low, self.high, n)


class Normal(_Strict):
    """``{dist = "normal", mean, std}``: Gaussian, ``std > 0``."""

    dist: Literal["normal"]
    mean: float = 0.0
    std: Annotated[float, Field(gt=0.0)]

    def draw(self, rng: np.random.Generator, n: int) -> NDArray[np.float64]:
        """``n`` draws from ``rng``."""
        return rng.normal(self.mean, self.std, n)


Draw = Annotated[Uniform | Normal, Field(discriminator="dist")]


class SweepFile(_Strict):
    """The sweep file as written (see the module docstring)."""

    base: str | None = None
    controllers: list[str] = ["eeso"]
    seed: Annotated[int, Field(ge=0, le=MAX_SWEEP_SEED)] = 0
    samples: Annotated[int, Field(ge=1)] | None = None
    grid: dict[str, GridRange | list[Any]] = {}
    random: dict[str, Draw] = {}

    @field_validator("controllers")
    @classmethod
    def _known_controllers(cls, names: list[str]) -> list[str]:
        if not names:
            raise ValueError(f"empty list; give one or more of {sorted(CONTROLLERS)}")
        for name in names:
            if name not in CONTROLLERS:
                raise ValueError(f"unknown controller {name!r}; allowed: {sorted(CONTROLLERS)}")
        if len(set(names)) != len(names):
            raise ValueError("a controller is listed twice")
        return names

    @field_validator("grid")
    @classmethod
    def _lists_not_empty(cls, grid: dict[str, Any]) -> dict[str, Any]:
        for key, spec in grid.items():
            if isinstance(spec, list) and not spec:
                raise ValueError(f'"{key}": empty range (an empty list)')
        return grid

    @model_validator(mode="after")
    def _consistent(self) -> SweepFile:
        both = sorted(set(self.grid) & set(self.random))
        if both:
            raise ValueError(f"{both[0]!r} is both in [grid] and in [random]; keep one")
        if self.random and self.samples is None:
            raise ValueError("samples: required when [random] is present (number of draws)")
        if self.samples is not None and not self.random:
            raise ValueError("samples: only meaningful with a [random] section")
        return self


def format_sweep_error(err: ValidationError, where: str) -> str:
    """The validation error of the sweep file ``where`` as one message, a line per key.

    Parameters
    ----------
    err : pydantic.ValidationError
        What validating the file raised.
    where : str
        The file, as the message names it.

    Returns
    -------
    str
        ``"invalid sweep file WHERE:"`` then one ``key: problem (got value)`` line per error.
    """
    lines = []
    for e in err.errors():
        parts = [str(p) if "." not in str(p) else f'"{p}"' for p in e["loc"]]
        # pydantic adds the union member tried ("list[any]", "GridRange", "uniform"); drop it
        parts = [p for p in parts if p not in {"GridRange", "list[any]", "uniform", "normal"}]
        loc = ".".join(parts) or "sweep"
        msg = e["msg"].removeprefix("Value error, ")
        if e["type"] == "extra_forbidden":
            msg = "unknown key"
            if len(parts) == 1:
                msg += f"; allowed keys: {', '.join(SweepFile.model_fields)}"
        given = e.get("input")
        shown = "" if isinstance(given, (dict, list)) else f" (got {given!r})"
        lines.append(f"{loc}: {msg}{shown}")
    return f"invalid sweep file {where}:\n  " + "\n  ".join(dict.fromkeys(lines))


def check_size(
    n_controllers: int, grid_sizes: Sequence[int], samples: int | None, n_keys: int, where: str
) -> int:
    """The run count of a sweep, refused (with the memory it would need) above ``MAX_RUNS``.

    Called before any value is drawn or listed, so an absurd ``samples`` or ``num`` costs
    nothing.

    Examples
    --------
    >>> check_size(2, [3, 4], 10, 3, "sweep")
    240
    """
    from eeso.metrics import METRIC_NAMES

    n = n_controllers * math.prod(grid_sizes) * (samples or 1)
    if n > MAX_RUNS:
        per_run = BYTES_PER_RUN * (len(METRIC_NAMES) + 8 + 2 * n_keys)
        shape = " x ".join(
            [f"{n_controllers} controllers", *(str(g) for g in grid_sizes)]
            + ([f"{samples} samples"] if samples else [])
        )
        raise ScenarioError(
            f"invalid {where}: {shape} = {n:.3g} runs, more than the {MAX_RUNS:.0e} one sweep "
            f"may hold (its draws, run ids and result rows alone would need about "
            f"{human_bytes(n * per_run)} of memory); lower samples or the grid sizes, or split "
            "the study into several sweeps"
        )
    return n


__all__ = [
    "BYTES_PER_RUN",
    "MAX_RUNS",
    "MAX_SWEEP_SEED",
    "GridRange",
    "Normal",
    "SweepFile",
    "Uniform",
    "check_size",
    "format_sweep_error",
]
