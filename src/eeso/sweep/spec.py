"""Sweep files (TOML, SPEC §7): schema, seeded draws and validation before any work.

A sweep names a base scenario and what varies::

    base = "scenario.toml"          # optional; relative to the sweep file; default the paper scenario
    controllers = ["eeso", "eso"]   # default ["eeso"]
    seed = 0                        # seeds the random draws
    samples = 1000                  # number of random draws (required with [random])
    [grid]                          # Cartesian product over scenario keys (file order, last fastest)
    "robot.l" = { start = 0.2, stop = 1.5, num = 14 }
    "observer.bandwidth" = [20.0, 30.0, 60.0]
    [random]                        # seeded draws, one value per sample
    "initial.x" = { dist = "uniform", low = -3.0, high = 3.0 }
    "initial.y" = { dist = "normal", mean = 0.0, std = 1.0 }

:func:`load_sweep` refuses, with a :class:`~eeso.scenario.ScenarioError` naming the key,
unknown keys, empty ranges, keys that are not scenario keys and values the scenario
schema refuses, before a cluster is started or a file is written.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from eeso.controllers import CONTROLLERS
from eeso.scenario import Scenario, ScenarioError, load_scenario, read_toml, with_overrides
from eeso.sim import plain_value as _plain

SWEEP_FORMAT = 1
FULL_CHECK_LIMIT = 2000  # grids up to this many points are validated point by point


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)


class GridRange(_Strict):
    """``{start, stop, num}``: ``num`` evenly spaced values, both ends included."""

    start: float
    stop: float
    num: int

    @model_validator(mode="after")
    def _not_empty(self) -> GridRange:
        if self.num < 1:
            raise ValueError(f"empty range: num must be >= 1 (got {self.num})")
        if self.num > 1 and self.start == self.stop:
            raise ValueError(f"empty range: start == stop ({self.start}) with num = {self.num}")
        return self

    def values(self) -> list[float]:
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
        return self

    def draw(self, rng: np.random.Generator, n: int) -> NDArray[np.float64]:
        return rng.uniform(self.low, self.high, n)


class Normal(_Strict):
    """``{dist = "normal", mean, std}``: Gaussian, ``std > 0``."""

    dist: Literal["normal"]
    mean: float = 0.0
    std: Annotated[float, Field(gt=0.0)]

    def draw(self, rng: np.random.Generator, n: int) -> NDArray[np.float64]:
        return rng.normal(self.mean, self.std, n)


Draw = Annotated[Uniform | Normal, Field(discriminator="dist")]


class SweepFile(_Strict):
    """The sweep file as written (see the module docstring)."""

    base: str | None = None
    controllers: list[str] = ["eeso"]
    seed: Annotated[int, Field(ge=0)] = 0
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


def _format(err: ValidationError, where: str) -> str:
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


def _stable_int(text: str) -> int:
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:8], "little")


def draw_samples(spec: Uniform | Normal, key: str, seed: int, samples: int) -> NDArray[np.float64]:
    """The ``samples`` draws of ``key``: a stream of its own, seeded by ``seed`` and the key name.

    The draws depend only on ``(seed, key, spec, samples)``, never on chunking, workers or
    the other keys of the sweep.

    Examples
    --------
    >>> u = Uniform(dist="uniform", low=0.0, high=1.0)
    >>> bool((draw_samples(u, "initial.x", 0, 4) == draw_samples(u, "initial.x", 0, 4)).all())
    True
    """
    ss = np.random.SeedSequence(entropy=seed, spawn_key=(_stable_int(key),))
    return spec.draw(np.random.default_rng(ss), samples)


@dataclass(frozen=True)
class Sweep:
    """A validated sweep: base scenario, controllers, grid values and random draws.

    Runs are enumerated as ``run_id = (c * G + g) * S + s`` for controller ``c`` (in the
    order of ``controllers``), grid point ``g`` (row-major over the grid keys in file
    order, the last key fastest) and random sample ``s``; ``G`` and ``S`` are 1 without a
    grid or draws. The same sweep gives every run the same id on every rerun.
    """

    base: Scenario
    controllers: tuple[str, ...]
    seed: int
    samples: int | None
    grid: tuple[tuple[str, tuple[Any, ...]], ...]
    random: tuple[tuple[str, NDArray[np.float64]], ...]
    grouping: frozenset[str]
    digest: str
    source: Path | None = None
    spec: dict[str, Any] = field(default_factory=dict, compare=False, repr=False)

    @property
    def grid_shape(self) -> tuple[int, ...]:
        return tuple(len(v) for _, v in self.grid)

    @property
    def n_grid(self) -> int:
        return math.prod(self.grid_shape)

    @property
    def n_samples(self) -> int:
        return self.samples or 1

    @property
    def n_runs(self) -> int:
        return len(self.controllers) * self.n_grid * self.n_samples

    @property
    def keys(self) -> tuple[str, ...]:
        """The varied scenario keys: grid keys, then random keys, in file order."""
        return tuple(k for k, _ in self.grid) + tuple(k for k, _ in self.random)

    def decompose(
        self, run_ids: NDArray[np.int64]
    ) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
        """``run_ids -> (controller index, grid multi-index (K, n), sample index)``."""
        run_ids = np.asarray(run_ids, dtype=np.int64)
        s = run_ids % self.n_samples
        g = (run_ids // self.n_samples) % self.n_grid
        c = run_ids // (self.n_samples * self.n_grid)
        if self.grid:
            gi = np.stack(np.unravel_index(g, self.grid_shape)).astype(np.int64)
        else:
            gi = np.zeros((0, run_ids.size), dtype=np.int64)
        return c, gi, s

    def values(self, run_ids: NDArray[np.int64]) -> dict[str, list[Any]]:
        """The value of every varied key for each run, as plain Python values."""
        _, gi, s = self.decompose(run_ids)
        out: dict[str, list[Any]] = {}
        for k, (key, vals) in enumerate(self.grid):
            out[key] = [vals[i] for i in gi[k]]
        for key, draws in self.random:
            out[key] = draws[s].tolist()
        return out

    def scenario(self, run_id: int) -> Scenario:
        """The full scenario of one run (controller excluded: see :meth:`controller_of`)."""
        values = {k: v[0] for k, v in self.values(np.array([run_id])).items()}
        return with_overrides(self.base, values) if values else self.base

    def controller_of(self, run_id: int) -> str:
        return self.controllers[int(self.decompose(np.array([run_id]))[0][0])]


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep file; nothing is simulated or written.

    Raises
    ------
    ScenarioError
        naming the offending key: unknown keys, empty ranges, keys that are not scenario
        keys, values the scenario refuses, random keys that cannot vary within a batch.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "s.toml"
    >>> _ = p.write_text('[grid]\\n"robot.l" = {start = 0.8, stop = 1.2, num = 3}\\n')
    >>> load_sweep(p).n_runs
    3
    """
    p = Path(path)
    data = read_toml(p)
    try:
        model = SweepFile.model_validate(data)
    except ValidationError as err:
        raise ScenarioError(_format(err, str(p))) from None
    base_path = None
    if model.base is not None:
        base_path = Path(model.base)
        if not base_path.is_absolute():
            base_path = p.parent / base_path
    try:
        base = load_scenario(base_path)
    except ScenarioError as err:
        raise ScenarioError(f"invalid sweep file {p}: base = {model.base!r}: {err}") from None
    grid = {k: v.values() if isinstance(v, GridRange) else list(v) for k, v in model.grid.items()}
    return build_sweep(
        base,
        grid=grid,
        random=model.random,
        controllers=model.controllers,
        seed=model.seed,
        samples=model.samples,
        source=p,
        spec=model.model_dump(mode="json"),
    )


def build_sweep(
    base: Scenario,
    *,
    grid: Mapping[str, Sequence[Any]] | None = None,
    random: Mapping[str, Uniform | Normal] | None = None,
    controllers: Sequence[str] = ("eeso",),
    seed: int = 0,
    samples: int | None = None,
    source: Path | None = None,
    spec: dict[str, Any] | None = None,
) -> Sweep:
    """Validate the varied keys against ``base`` and return the :class:`Sweep`.

    Each grid value and the extreme draws of each random key are applied to ``base``
    through :func:`eeso.with_overrides`; grids up to ``FULL_CHECK_LIMIT`` points are then
    validated point by point (catching cross-key limits such as ``steady_state_from <
    duration``). Grid keys that cannot vary within one batch of the engine (such as
    ``simulation.dt``) are recorded in :attr:`Sweep.grouping`, so that every chunk shares
    their value; random keys of that kind are refused.
    """
    where = f"sweep file {source}" if source is not None else "sweep"
    grids: dict[str, list[Any]] = {k: [_plain(v) for v in vals] for k, vals in (grid or {}).items()}
    random = dict(random or {})
    for name in controllers:
        if name not in CONTROLLERS:
            raise ScenarioError(
                f"invalid {where}: controllers: unknown controller {name!r}; allowed: {sorted(CONTROLLERS)}"
            )
    if random and samples is None:
        raise ScenarioError(f"invalid {where}: samples: required when [random] is present")
    samples = samples if random else None
    for key, vals in grids.items():
        if not vals:
            raise ScenarioError(f'invalid {where}: grid."{key}": empty range')
    for key in [*grids, *random]:
        if key == "controller.type":
            raise ScenarioError(
                f'invalid {where}: "{key}": choose controllers with the top-level '
                f"`controllers = [...]` list, not a scenario key"
            )
    draws = {key: draw_samples(spec_, key, seed, samples or 1) for key, spec_ in random.items()}
    scenarios: dict[str, list[Scenario]] = {}
    for key, vals in grids.items():
        scenarios[key] = [_apply(base, {key: v}, f'grid."{key}" = {v!r}', where) for v in vals]
    for key, d in draws.items():
        lo, hi = float(d.min()), float(d.max())
        scenarios[key] = [
            _apply(base, {key: v}, f'random."{key}" = {v!r}', where) for v in (lo, hi)
        ]
    grouping = set()
    for key, scs in scenarios.items():
        if len(scs) > 1 and not _batchable(scs, controllers[0]):
            if key in random:
                raise ScenarioError(
                    f'invalid {where}: random."{key}": this key cannot vary within one batch '
                    f"of the engine, so it cannot be drawn per sample; put its values in [grid]"
                )
            grouping.add(key)
    _check_points(base, grids, draws, where)
    if spec is None:
        spec = {
            "controllers": list(controllers),
            "seed": seed,
            "samples": samples,
            "grid": {k: list(v) for k, v in grids.items()},
            "random": {k: s.model_dump(mode="json") for k, s in random.items()},
        }
    spec = {k: v for k, v in spec.items() if k != "base"}
    payload = {"format": SWEEP_FORMAT, "sweep": spec, "base": base.model_dump(mode="json")}
    digest = hashlib.sha256(json.dumps(payload, default=repr).encode()).hexdigest()
    return Sweep(
        base=base,
        controllers=tuple(controllers),
        seed=seed,
        samples=samples,
        grid=tuple((k, tuple(v)) for k, v in grids.items()),
        random=tuple(draws.items()),
        grouping=frozenset(grouping),
        digest=digest,
        source=source,
        spec=spec,
    )


def _apply(base: Scenario, values: dict[str, Any], what: str, where: str) -> Scenario:
    try:
        return with_overrides(base, values)
    except ScenarioError as err:
        raise ScenarioError(f"invalid {where}: {what}: {err}") from None


def _batchable(scenarios: list[Scenario], controller: str) -> bool:
    """Whether these scenarios can share one batch of the engine (no simulation is run)."""
    from eeso.sim import build_plan

    try:
        build_plan(scenarios, controller)
    except ScenarioError:
        return False
    return True


def _check_points(
    base: Scenario, grid: dict[str, list[Any]], draws: dict[str, NDArray[np.float64]], where: str
) -> None:
    """Validate whole grid points (small grids) so cross-key limits fail before any work."""
    if not grid:
        return
    n = math.prod(len(v) for v in grid.values())
    first_draw = {k: float(d[0]) for k, d in draws.items()}
    if n > FULL_CHECK_LIMIT:
        return
    for point in itertools.product(*grid.values()):
        values = dict(zip(grid, point, strict=True)) | first_draw
        shown = ", ".join(f"{k} = {v!r}" for k, v in zip(grid, point, strict=True))
        _apply(base, values, f"grid point ({shown})", where)


__all__ = [
    "GridRange",
    "Normal",
    "Sweep",
    "SweepFile",
    "Uniform",
    "build_sweep",
    "draw_samples",
    "load_sweep",
]
