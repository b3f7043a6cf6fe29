"""Sweep files (TOML, docs/guide/sweeps.md): schema, seeded draws and validation before any work.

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
from typing import Any

import numpy as np
from numpy.typing import NDArray
from pydantic import ValidationError

from eeso.controllers import CONTROLLERS
from eeso.scenario import Scenario, ScenarioError, load_scenario, read_toml, with_overrides
from eeso.sim import plain_value as _plain
from eeso.sweep.schema import (
    MAX_SWEEP_SEED,
    GridRange,
    Normal,
    SweepFile,
    Uniform,
    check_size,
    format_sweep_error,
)

SWEEP_FORMAT = 1
FULL_CHECK_LIMIT = 2000  # grids up to this many points are validated point by point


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
        """The number of values of each grid key, in file order."""
        return tuple(len(v) for _, v in self.grid)

    @property
    def n_grid(self) -> int:
        """The number of grid points."""
        return math.prod(self.grid_shape)

    @property
    def n_samples(self) -> int:
        """The number of random draws per grid point (1 without random keys)."""
        return self.samples or 1

    @property
    def n_runs(self) -> int:
        """The number of runs: controllers x grid points x draws."""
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
        """The controller of run ``run_id``."""
        return self.controllers[int(self.decompose(np.array([run_id]))[0][0])]


def load_sweep(path: str | Path) -> Sweep:
    r"""Read and validate a sweep file; nothing is simulated or written.

    Raises
    ------
    ScenarioError
        naming the offending key: unknown keys, empty ranges, keys that are not scenario
        keys, values the scenario refuses, random keys that cannot vary within a batch.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "s.toml"
    >>> _ = p.write_text('[grid]\n"robot.l" = {start = 0.8, stop = 1.2, num = 3}\n')
    >>> load_sweep(p).n_runs
    3
    """
    p = Path(path)
    data = read_toml(p, "sweep file")
    try:
        model = SweepFile.model_validate(data)
    except ValidationError as err:
        raise ScenarioError(format_sweep_error(err, str(p))) from None
    base_path = None
    if model.base is not None:
        base_path = Path(model.base)
        if not base_path.is_absolute():
            base_path = p.parent / base_path
    try:
        base = load_scenario(base_path)
    except ScenarioError as err:
        raise ScenarioError(f"invalid sweep file {p}: base = {model.base!r}: {err}") from None
    sizes = [v.num if isinstance(v, GridRange) else len(v) for v in model.grid.values()]
    check_size(
        len(model.controllers),
        sizes,
        model.samples if model.random else None,
        len(model.grid) + len(model.random),
        f"sweep file {p}",
    )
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
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SWEEP_SEED:
        raise ScenarioError(
            f"invalid {where}: seed: expects an integer in [0, 2**63 - 1] (got {seed!r})"
        )
    if samples is not None and (
        isinstance(samples, bool) or not isinstance(samples, int) or samples < 1
    ):
        raise ScenarioError(f"invalid {where}: samples: expects an integer >= 1 (got {samples!r})")
    check_size(
        len(controllers), [len(v) for v in grids.values()], samples, len(grids) + len(random), where
    )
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
    "check_size",
    "draw_samples",
    "load_sweep",
]
