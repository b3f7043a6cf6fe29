"""What the explorer computes, without a browser: its controls, the scenario they give, the runs.

The page (:mod:`eeso.explore.app`) is a thin shell over :class:`Explorer`: every control
value becomes a dotted override, the scenario is validated by :func:`eeso.load_scenario`
exactly as ``eeso run --set ...`` validates it (so a refused value shows the CLI's message),
and it is simulated by :func:`eeso.simulate`. Before that, :mod:`eeso.explore.guard` refuses
files outside the explorer's data folder and runs longer than its step budget.
"""

from __future__ import annotations

import io
import json
import math
import shlex
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from eeso.api import simulate
from eeso.controllers import CONTROLLERS
from eeso.explore.guard import (
    LatestRunner,
    check_budget,
    check_files,
    referenced_files,
    scrub,
)
from eeso.scenario import Scenario, ScenarioError, load_scenario, parse_value
from eeso.scenario.loading import read_toml

if TYPE_CHECKING:
    import pandas as pd

    from eeso.sim.result import Result

from eeso.explore.controls import (
    CONTROLLER_NAMES,
    control_values,
    method_values,
    overrides_for,
)

MAP_X, MAP_Y = "robot.l", "observer.bandwidth"  # the axes of the start-up stability map


def parse_overrides(text: str) -> dict[str, Any]:
    r"""``section.key=value`` lines (blank lines and ``#`` comments skipped), values as TOML.

    The same syntax and value parsing as ``eeso run --set``.

    Examples
    --------
    >>> parse_overrides("robot.l = 0.8\n# a comment\ncontroller.type=eso")
    {'robot.l': 0.8, 'controller.type': 'eso'}
    """
    out: dict[str, Any] = {}
    for line in text.splitlines():
        item = line.strip()
        if not item or item.startswith("#"):
            continue
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ScenarioError(f"expected section.key=value; got {item!r}")
        out[key.strip()] = parse_value(value.strip())
    return out


def _set_value(value: Any) -> str:
    """``value`` spelled as a ``--set`` value (parsed back as TOML by :func:`parse_value`)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_set_value(v) for v in value) + "]"
    if isinstance(value, str):
        return value if value.replace("-", "").replace("_", "").isalnum() else json.dumps(value)
    return repr(value)


def command_line(path: str | None, overrides: Mapping[str, Any]) -> str:
    """The ``eeso run`` command that simulates the same scenario.

    An override to "not set" (None) has no ``--set`` spelling and is left out; the TOML
    download carries it.

    Examples
    --------
    >>> command_line(None, {"observer.bandwidth": 40.0, "controller.type": "eso"})
    'eeso run --set observer.bandwidth=40.0 --set controller.type=eso'
    """
    parts = ["eeso", "run"] + ([shlex.quote(path)] if path else [])
    for key, value in overrides.items():
        if value is not None:
            parts += ["--set", shlex.quote(f"{key}={_set_value(value)}")]
    return " ".join(parts)


def decimate(n: int, most: int) -> np.ndarray:
    """Indices of at most ``most`` + 1 evenly strided samples of ``n``, the last one included.

    Examples
    --------
    >>> decimate(10, 4).tolist()
    [0, 3, 6, 9]
    """
    stride = max(1, math.ceil(n / most))
    idx = np.arange(0, n, stride)
    if n and idx[-1] != n - 1:
        idx = np.append(idx, n - 1)
    return idx


def stability_axes(sc: Scenario, num: int = 12) -> tuple[np.ndarray, np.ndarray]:
    """The coarse ``l`` (linear) and ``w_o`` (geometric) grid of the start-up map.

    It spans 0.1..2 m and 5..300 rad/s, widened to hold the scenario's own values.
    """
    v = control_values(sc)
    l_hi = max(2.0, 1.1 * float(v["l"] or 0.0))
    w = float(v["w_o"] or 30.0)
    ls = np.linspace(min(0.1, float(v["l"] or 0.1)), l_hi, num)
    ws = np.geomspace(min(5.0, w), max(300.0, w), num)
    return ls, ws


def map_classes(df: pd.DataFrame) -> np.ndarray:
    """``"diverged"``, ``"not converged"`` or ``"converged"`` for each map cell (docs/reference/contracts.md).

    The names of :data:`eeso.metrics.OUTCOMES` for :func:`eeso.metrics.outcomes` of ``df``.
    """
    from eeso.metrics import OUTCOMES, outcomes

    return np.asarray(OUTCOMES)[outcomes(df)]


def figures_zip(results: Mapping[str, Result], sc: Scenario, chosen: str) -> bytes:
    """The current runs drawn as the paper's matplotlib figures, PNG files in a ZIP archive.

    ``trajectory.png`` (the ``chosen`` controller), ``errors.png`` and ``torques.png`` (every
    controller), ``disturbance.png`` (EESO and ESO estimates against the truth).
    """
    import matplotlib

    matplotlib.use("Agg")
    from eeso.plotting import paper
    from eeso.plotting.style import use_style

    use_style()
    figures = {
        "trajectory.png": paper.plot_trajectory(results[chosen], sc.robot.build()),
        "errors.png": paper.plot_error_comparison(results),
        "torques.png": paper.plot_torques(results),
    }
    if "eeso" in results and "eso" in results:
        figures["disturbance.png"] = paper.plot_disturbance_estimates(
            results["eeso"], results["eso"]
        )
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, fig in figures.items():
            png = io.BytesIO()
            fig.savefig(png, format="png")
            zf.writestr(name, png.getvalue())
    return buf.getvalue()


class Explorer:
    """The explorer's state shared by every open page: the start scenario and its map.

    Parameters
    ----------
    path : str or None
        Scenario file (None: the paper scenario).
    overrides : mapping or None
        Dotted overrides applied to the file first (``eeso explore --set``).
    backend : str
        Engine for :func:`eeso.simulate` (``"auto"``: the compiled one when installed).
    data_dir : str or Path, optional
        The only folder whose files (``reference.path``) a change may read; default the
        folder of ``path`` (none at all without a ``path``).

    Examples
    --------
    >>> ex = Explorer(overrides={"simulation.duration": 6.0})
    >>> sc = ex.scenario({"w_o": 40.0})
    >>> sc.observer.bandwidth, ex.overrides({"w_o": 40.0})
    (40.0, {'simulation.duration': 6.0, 'observer.bandwidth': 40.0})
    """

    def __init__(
        self,
        path: str | Path | None = None,
        overrides: Mapping[str, Any] | None = None,
        *,
        backend: str = "auto",
        data_dir: str | Path | None = None,
    ) -> None:
        self.path = None if path is None else str(path)
        self.base_overrides = dict(overrides or {})
        self.backend = backend
        self.start = load_scenario(self.path, self.base_overrides)
        check_budget(self.start)
        folder = data_dir if data_dir is not None else (Path(path).parent if path else None)
        self.data_dir = None if folder is None else Path(folder).resolve()
        if self.data_dir is not None and not self.data_dir.is_dir():
            raise ValueError(f"data_dir: {folder} is not a folder")
        self._raw = read_toml(self.path) if self.path else {}
        self._trusted = frozenset(
            p.resolve() for _, p in referenced_files(self.path, self.base_overrides, self._raw)
        )
        self.runner = LatestRunner()
        self.start_values: dict[str, Any] = {
            **control_values(self.start),
            **method_values(self.start),
            "controller": self.start.controller.type,
        }
        self.maps: dict[str, pd.DataFrame] = {}
        self.map_error: str | None = None

    def overrides(self, values: Mapping[str, Any], extra: str = "") -> dict[str, Any]:
        """Every override, in the order applied: ``--set`` at start, the controls, ``extra``."""
        out = dict(self.base_overrides)
        out.update(overrides_for(values, self.start_values))
        out.update(parse_overrides(extra))
        return out

    def scenario(self, values: Mapping[str, Any], extra: str = "") -> Scenario:
        """The validated scenario of the controls; :class:`ScenarioError` as ``eeso run`` gives.

        Also refused: a file outside :attr:`data_dir` (the message shows none of a refused
        file's content) and a run of more than :data:`eeso.explore.guard.MAX_STEPS` steps.
        """
        overrides = self.overrides(values, extra)
        files = referenced_files(self.path, overrides, self._raw)
        check_files(files, self.data_dir, self._trusted)
        try:
            sc = load_scenario(self.path, overrides)
        except ScenarioError as err:
            raise ScenarioError(scrub(str(err), files)) from None
        check_budget(sc)
        return sc

    def command(self, values: Mapping[str, Any], extra: str = "") -> str:
        """The equivalent ``eeso run`` command line."""
        return command_line(self.path, self.overrides(values, extra))

    def run(self, sc: Scenario, controller: str | None = None) -> Result:
        """:func:`eeso.simulate` on the explorer's backend."""
        return simulate(sc, controller=controller, backend=self.backend)

    def warm_up(self) -> None:
        """Compile (or load) the engine for every controller with a short run."""
        short = load_scenario(
            self.path,
            {
                **self.base_overrides,
                "simulation.duration": 10 * self.start.sample_period,
                "simulation.steady_state_from": 0.0,
            },
        )
        for name in CONTROLLER_NAMES:
            if name in CONTROLLERS:
                self.run(short, name)

    def compute_maps(self, num: int = 12) -> None:
        """The ``l`` x ``w_o`` map of each controller at the start values (metrics only)."""
        from eeso.analysis.maps import Axis, stability_map

        ls, ws = stability_axes(self.start, num)
        try:
            for name in CONTROLLER_NAMES:
                self.maps[name] = stability_map(
                    self.start,
                    Axis(MAP_X, ls),
                    Axis(MAP_Y, ws),
                    controller=name,
                    backend=self.backend,
                )
        except (ScenarioError, ValueError) as err:
            self.maps.clear()
            self.map_error = str(err)


__all__ = [
    "MAP_X",
    "MAP_Y",
    "Explorer",
    "command_line",
    "decimate",
    "figures_zip",
    "map_classes",
    "parse_overrides",
    "stability_axes",
]
