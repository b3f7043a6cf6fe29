"""``eeso map``: a stability map over two scenario keys (one batched simulation), PNG + CSV."""

from __future__ import annotations

import json
from typing import Any

import click
import numpy as np

from eeso._io import human_size
from eeso.analysis.maps import (
    DEFAULT_X,
    DEFAULT_Y,
    SAMPLE_BUDGET,
    Axis,
    map_summary,
    stability_map,
)
from eeso.cli.common import (
    RegistryChoice,
    backend_option,
    controller_option,
    dask_options,
    fail,
    force_option,
    one_cluster,
    out_option,
    progress_option,
    scenario_from_cli,
    scenario_options,
    value_option,
)
from eeso.cli.outputs import OutFolder
from eeso.cli.progress import Progress
from eeso.cli.provenance import provenance, scenario_toml
from eeso.metrics import BOOL_METRICS, METRIC_NAMES
from eeso.scenario import Scenario, ScenarioError

MAX_CELLS = 10**6
"""Most cells of one map (1000 x 1000)."""
MAX_GRID_STEPS = 10**10
"""Most integration steps of one map in all (cells x samples per cell)."""
BYTES_PER_CELL = 8 * (len(METRIC_NAMES) + 3)  # a row of the results table


def _current(sc: Scenario, key: str) -> float | None:
    """The scenario's own value of a dotted key, if it is a number (for the map's star)."""
    node: Any = sc
    for part in key.split("."):
        node = getattr(node, part, None)
        if node is None:
            if key == "observer.bandwidth" and sc.observer.beta1 is None:
                return 30.0
            return None
    return float(node) if isinstance(node, (int, float)) else None


def _grid_on_dask(
    sc: Scenario,
    x: Axis,
    y: Axis,
    controller: str | None,
    scheduler: str | None,
    workers: int | None,
    backend: str = "auto",
) -> Any:
    try:
        from eeso.sweep import grid_on_dask  # type: ignore[attr-defined]
    except ImportError as err:
        fail(
            "--scheduler/--workers need eeso.sweep.grid_on_dask (the distributed sweep), "
            f"which is not available here: {err}"
        )
    try:
        return grid_on_dask(
            sc,
            x.key,
            x.values.tolist(),
            y.key,
            y.values.tolist(),
            controller=controller or sc.controller.type,
            scheduler=scheduler,
            workers=workers,
            backend=backend,
        )
    except (OSError, TimeoutError) as err:
        fail(f"--scheduler {scheduler}: cannot run the grid on Dask: {err}")


@click.command(name="map")
@scenario_options
@click.option(
    "--x",
    "x_text",
    default=DEFAULT_X,
    show_default=True,
    metavar="KEY=START:STOP:NUM",
    help="Horizontal axis: a scenario key and NUM values from START to STOP (inclusive).",
)
@click.option(
    "--y",
    "y_text",
    default=DEFAULT_Y,
    show_default=True,
    metavar="KEY=START:STOP:NUM",
    help="Vertical axis, as --x.",
)
@controller_option("Controller to map (default: controller.type of the scenario).")
@value_option(
    "--metric",
    RegistryChoice(lambda: [m for m in METRIC_NAMES if m not in BOOL_METRICS]),
    "rms_error",
    "Metric shown in the heat map (log colour scale).",
)
@value_option(
    "--tolerance",
    click.FloatRange(min=0.0, min_open=True),
    None,
    "Set simulation.convergence_tolerance [m]: cells whose steady max error exceeds it "
    "(or whose error grows over the steady window) have not converged (light red). "
    "[default: the scenario's, 0.5 m]",
)
@out_option(
    "Write map.png, map.csv, map.json (summary, provenance) and scenario.toml here "
    "(without it nothing is written; the summary is printed).",
)
@force_option
@dask_options(
    "Run the grid on a Dask cluster at ADDRESS (eeso.sweep.grid_on_dask).",
    "Run the grid on a local Dask cluster of N workers (eeso.sweep.grid_on_dask).",
    check_address=False,
)
@click.option(
    "--json", "as_json", is_flag=True, help="Print the summary (cells, diverged, boundary) as JSON."
)
@backend_option()
@progress_option
def map_command(
    *,  # click passes every option by name
    scenario: str | None,
    sets: tuple[str, ...],
    x_text: str,
    y_text: str,
    controller: str | None,
    metric: str,
    tolerance: float | None,
    out: str | None,
    force: bool,
    scheduler: str | None,
    workers: int | None,
    as_json: bool,
    backend: str,
    no_progress: bool,
) -> None:
    """Stability map of SCENARIO over two scenario keys (default: the paper scenario).

    Simulates the grid in batched simulations (or on Dask with --scheduler or --workers)
    and prints the summary; with --out it writes OUT/map.csv (one row per cell: the two
    keys, controller, every metric and converged), OUT/map.png (the three classes:
    converged cells coloured by --metric on a log scale, not-converged cells light red,
    diverged cells dark red), OUT/map.json (the summary and a provenance block) and
    OUT/scenario.toml. The default shows where the paper's gains stop converging as
    robot.l shrinks. A grid of more than 10^6 cells, or of more than 10^10 integration
    steps in all (cells x simulation.duration / simulation.dt), is refused before anything
    runs. Exit status 0 on success, 1 when the output could not be written, 2 on bad input
    (nothing written), 130/143 when interrupted (nothing written).
    """
    # the engine's converged metric carries the tolerance: set it before simulating
    sc = scenario_from_cli(scenario, sets, **{"simulation.convergence_tolerance": tolerance})
    axes = []
    for opt, text in (("--x", x_text), ("--y", y_text)):
        try:
            axes.append(Axis.parse(text))
        except ValueError as err:
            fail(f"{opt}: {str(err).removeprefix('axis ')}")
    x, y = axes
    if x.key == y.key:
        fail(f"--x and --y must be different keys; both are {x.key!r}")
    one_cluster(scheduler, workers, local="a local Dask")
    tol = sc.simulation.convergence_tolerance  # for the labels only
    n = x.values.size * y.values.size
    check_grid(x.values.size, y.values.size, sc.simulation.n_steps)
    folder = OutFolder(out, force=force) if out is not None else None
    if folder is not None:
        folder.check(["map.png", "map.csv", "map.json", "scenario.toml"])
    try:
        with Progress("eeso map", n, unit="cells", enabled=not no_progress) as bar:
            if scheduler is not None or workers is not None:
                df = _grid_on_dask(sc, x, y, controller, scheduler, workers, backend)
            else:
                df = _grid(sc, x, y, controller, backend, bar)
    except (ScenarioError, ValueError) as err:
        fail(f"--x {x.key} / --y {y.key}: {err}" if "map over" not in str(err) else str(err))
    name = str(df["controller"].iloc[0]) if len(df) else (controller or sc.controller.type)
    summary = map_summary(df, x.key, y.key)
    doc = {
        "controller": name,
        "x": x.key,
        "y": y.key,
        **{k: v for k, v in summary.items() if k != "boundary"},
        "tolerance": tol,
        "boundary": [[k, v] for k, v in summary["boundary"].items()],
    }
    text = json.dumps(doc, indent=2)
    if folder is not None:
        prov = provenance(
            backend, sc, x=x_text, y=y_text, metric=metric, tolerance=tol, controller=name
        )
        _write(folder, sc, df, (x.key, y.key), metric, name, {**doc, "provenance": prov})
    if as_json:
        click.echo(text)
        return
    click.echo(
        f"{name}: {summary['cells']} cells over {x.key} x {y.key}: {summary['converged']} converged, "
        f"{summary['not_converged']} not converged (steady max error > {tol:g} m, or growing), "
        f"{summary['diverged']} diverged"
        + (f"; wrote {folder.path / 'map.png'} and {folder.path / 'map.csv'}" if folder else "")
    )
    shown = list(summary["boundary"].items())
    step = max(1, len(shown) // 8)
    for yv, xv in shown[::step]:
        edge = "never converges" if xv is None else f"converges for {x.key} >= {xv:.4g}"
        click.echo(f"  {y.key} = {yv:.4g}: {edge}")
    if not np.isfinite(df[metric].to_numpy(dtype=float)).any():
        click.echo(f"  (no finite {metric} anywhere on the grid)")


def check_grid(nx: int, ny: int, n_steps: int) -> None:
    """Exit 2 for a grid above :data:`MAX_CELLS` cells or :data:`MAX_GRID_STEPS` steps.

    Checked before anything is simulated, as ``eeso sweep`` checks its run count.
    """
    cells = nx * ny
    steps = cells * (n_steps + 1)
    if cells > MAX_CELLS or steps > MAX_GRID_STEPS:
        fail(
            f"--x/--y: {nx} x {ny} = {cells:.3g} cells of {n_steps + 1} steps each "
            f"({steps:.3g} integration steps in all; its results table alone about "
            f"{human_size(cells * BYTES_PER_CELL)}) is more than one map may take "
            f"({MAX_CELLS:.0e} cells, {MAX_GRID_STEPS:.0e} steps); lower NUM, shorten "
            "simulation.duration, or run the grid as an eeso sweep"
        )


def _write(
    folder: OutFolder,
    sc: Scenario,
    df: Any,
    keys: tuple[str, str],
    metric: str,
    name: str,
    doc: dict[str, Any],
) -> None:
    """map.csv, map.png, map.json and scenario.toml, staged into ``folder``."""
    from eeso.plotting.maps import heat_map, save

    mx, my = _current(sc, keys[0]), _current(sc, keys[1])
    marker = (mx, my) if mx is not None and my is not None else None
    fig = heat_map(df, *keys, metric=metric, title=f"{name}: {metric}", marker=marker,
                   tolerance=doc["tolerance"])  # fmt: skip
    with folder.staging() as stage:
        df.to_csv(stage / "map.csv", index=False, float_format="%.10g")
        save(fig, stage / "map.png")
        (stage / "map.json").write_text(json.dumps(doc, indent=2) + "\n")
        (stage / "scenario.toml").write_text(scenario_toml(sc, doc["provenance"]["command"]))


def _grid(
    sc: Scenario, x: Axis, y: Axis, controller: str | None, backend: str, bar: Progress
) -> Any:
    """:func:`stability_map` a few rows of ``y`` at a time, so the progress moves."""
    import pandas as pd

    per_call = max(1, SAMPLE_BUDGET // (sc.simulation.n_steps + 1))
    rows = max(1, min(per_call // x.values.size, -(-y.values.size // 8)))
    parts = []
    for start in range(0, y.values.size, rows):
        part = Axis(y.key, y.values[start : start + rows])
        parts.append(stability_map(sc, x, part, controller=controller, backend=backend))
        bar.update(x.values.size * min(y.values.size, start + rows), label=f"{y.key} rows done")
    return pd.concat(parts, ignore_index=True)


__all__ = ["map_command"]
