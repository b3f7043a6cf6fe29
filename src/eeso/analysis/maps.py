"""Stability maps: the closed loop over a grid of two scenario keys, in one batched simulation.

A cell's class (diverged / not converged / converged) is the engine's own, read by
:func:`eeso.metrics.outcomes`; the tolerance is the scenario's
``simulation.convergence_tolerance``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from eeso._types import FloatArray
from eeso.metrics import CONVERGED, DIVERGED, NOT_CONVERGED, outcomes
from eeso.scenario import Scenario, ScenarioError

if TYPE_CHECKING:
    import pandas as pd

DEFAULT_X = "robot.l=0.1:2.0:40"
DEFAULT_Y = "observer.bandwidth=10:200:40"
SAMPLE_BUDGET = 4_000_000  # cells x samples per engine call (the engine keeps every series)


@dataclass(frozen=True)
class Axis:
    """One map axis: a dotted scenario key and its values."""

    key: str
    values: FloatArray

    @classmethod
    def parse(cls, text: str) -> Axis:
        """``"robot.l=0.1:2.0:40"`` -> 40 values from 0.1 to 2.0 (``START:STOP:NUM``, inclusive).

        Examples
        --------
        >>> Axis.parse("robot.l=0.5:1.0:3").values.tolist()
        [0.5, 0.75, 1.0]
        """
        key, sep, spec = text.partition("=")
        key = key.strip()
        parts = spec.split(":")
        if not sep or not key or len(parts) != 3:
            raise ValueError(f"axis must be KEY=START:STOP:NUM (e.g. {DEFAULT_X}); got {text!r}")
        try:
            start, stop = float(parts[0]), float(parts[1])
            num = int(parts[2])
        except ValueError:
            raise ValueError(
                f"axis {key}: START and STOP must be numbers and NUM a whole number; got {spec!r}"
            ) from None
        if not (np.isfinite(start) and np.isfinite(stop)) or num < 1 or num > 10_000:
            raise ValueError(
                f"axis {key}: need finite START, STOP and 1 <= NUM <= 10000; got {spec!r}"
            )
        if num > 1 and start == stop:
            raise ValueError(f"axis {key}: START equals STOP with NUM > 1")
        return cls(key, np.linspace(start, stop, num))


def grid_vary(x: Axis, y: Axis) -> dict[str, FloatArray]:
    """``vary`` arrays of the Cartesian grid, x fastest (row-major over ``(y, x)``)."""
    if x.key == y.key:
        raise ValueError(f"the two axes must be different keys; both are {x.key!r}")
    xx, yy = np.meshgrid(x.values, y.values)
    return {x.key: xx.ravel(), y.key: yy.ravel()}


def stability_map(
    sc: Scenario,
    x: Axis,
    y: Axis,
    *,
    controller: str | None = None,
    backend: str = "auto",
    max_batch: int | None = None,
) -> pd.DataFrame:
    """Every metric over the ``x`` by ``y`` grid, from one :func:`eeso.simulate_batch` call.

    Returns a DataFrame with one row per cell: ``x.key``, ``y.key``, ``controller`` and
    every metric (``diverged`` marks the cells where the loop blew up).

    The engine records every run's full series, so a grid whose cells x samples exceed
    :data:`SAMPLE_BUDGET` (about 1 GB of series) is split into as few batched calls as fit
    (``max_batch`` cells each; default from the budget): 200 cells per call at 20 s, 1 kHz.

    Examples
    --------
    >>> import eeso
    >>> sc = eeso.load_scenario(overrides={"simulation.duration": 6.0})
    >>> x, y = Axis.parse("robot.l=0.2:1.0:2"), Axis.parse("observer.bandwidth=30:30:1")
    >>> df = stability_map(sc, x, y)
    >>> df["converged"].tolist()  # l = 0.2 has lost the reference, l = 1 tracks
    [False, True]
    """
    import pandas as pd

    from eeso.sim import simulate_batch

    vary = grid_vary(x, y)
    n = x.values.size * y.values.size
    per_call = max_batch or max(1, SAMPLE_BUDGET // (sc.simulation.n_steps + 1))
    parts = []
    try:
        for start in range(0, n, per_call):
            part = {k: v[start : start + per_call].tolist() for k, v in vary.items()}
            parts.append(simulate_batch(sc, part, controller=controller, backend=backend))
    except ScenarioError as err:
        raise ScenarioError(f"map over {x.key} x {y.key}: {err}") from None
    return pd.concat(parts, ignore_index=True) if len(parts) > 1 else parts[0]  # type: ignore[return-value]


def grid_arrays(
    df: pd.DataFrame,
    x_key: str,
    y_key: str,
    metric: str = "rms_error",
    flag: np.ndarray | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray, np.ndarray]:
    """``(x_values, y_values, metric (ny, nx), flag (ny, nx))`` from a map DataFrame.

    ``flag`` is a per-row boolean (default the ``diverged`` column).
    """
    xs = np.unique(df[x_key].to_numpy(dtype=float))
    ys = np.unique(df[y_key].to_numpy(dtype=float))
    ix = np.searchsorted(xs, df[x_key].to_numpy(dtype=float))
    iy = np.searchsorted(ys, df[y_key].to_numpy(dtype=float))
    values = np.full((ys.size, xs.size), np.nan)
    diverged = np.zeros((ys.size, xs.size), dtype=bool)
    values[iy, ix] = df[metric].to_numpy(dtype=float)
    diverged[iy, ix] = df["diverged"].to_numpy(dtype=bool) if flag is None else flag
    return xs, ys, values, diverged


def boundary(df: pd.DataFrame, x_key: str, y_key: str) -> dict[float, float | None]:
    """For each ``y``, the smallest ``x`` from which every larger cell converged (None if none).

    A loop that has lost the reference can take longer than the run to cross the
    divergence threshold, so the edge is drawn by ``converged``, not ``diverged`` alone.

    Examples
    --------
    >>> import pandas as pd
    >>> df = pd.DataFrame({"l": [0.2, 0.5, 1.0], "w": 30.0, "diverged": [True, False, False],
    ...                    "converged": [False, False, True]})
    >>> boundary(df, "l", "w")
    {30.0: 1.0}
    """
    lost = outcomes(df) != CONVERGED
    xs, ys, _, div = grid_arrays(df, x_key, y_key, metric="converged", flag=lost)
    out: dict[float, float | None] = {}
    for j, yv in enumerate(ys):
        bad = np.flatnonzero(div[j])
        if bad.size == 0:
            out[float(yv)] = float(xs[0])
        elif bad[-1] == xs.size - 1:
            out[float(yv)] = None
        else:
            out[float(yv)] = float(xs[bad[-1] + 1])
    return out


def sampled_cells(n: int, count: int, seed: int = 0) -> Sequence[int]:
    """``count`` distinct cell indices out of ``n``, reproducible for ``seed``."""
    rng = np.random.default_rng(seed)
    return sorted(rng.choice(n, size=min(count, n), replace=False).tolist())


def map_summary(df: pd.DataFrame, x_key: str, y_key: str) -> dict[str, Any]:
    """Cells in each of the three classes and the convergence boundary of a map.

    Examples
    --------
    >>> import pandas as pd
    >>> df = pd.DataFrame({"l": [0.2, 0.5, 1.0], "w": 30.0, "diverged": [True, False, False],
    ...                    "converged": [False, False, True]})
    >>> map_summary(df, "l", "w")
    {'cells': 3, 'diverged': 1, 'not_converged': 1, 'converged': 1, 'boundary': {30.0: 1.0}}
    """
    codes = outcomes(df)
    return {
        "cells": int(len(df)),
        "diverged": int((codes == DIVERGED).sum()),
        "not_converged": int((codes == NOT_CONVERGED).sum()),
        "converged": int((codes == CONVERGED).sum()),
        "boundary": boundary(df, x_key, y_key),
    }


__all__ = [
    "DEFAULT_X",
    "DEFAULT_Y",
    "SAMPLE_BUDGET",
    "Axis",
    "boundary",
    "grid_arrays",
    "grid_vary",
    "map_summary",
    "sampled_cells",
    "stability_map",
]
