"""``eeso map``: a stability map over two scenario keys (one batched simulation), PNG + CSV."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import click
import numpy as np

from eeso.analysis.maps import (
    DEFAULT_TOLERANCE,
    DEFAULT_X,
    DEFAULT_Y,
    Axis,
    map_summary,
    stability_map,
)
from eeso.cli.common import fail, scenario_from_cli, scenario_options, write_atomic
from eeso.controllers import CONTROLLERS
from eeso.metrics import METRIC_NAMES
from eeso.scenario import Scenario, ScenarioError

NUMERIC_METRICS = [m for m in METRIC_NAMES if m != "diverged"]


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
@click.option(
    "--controller",
    type=click.Choice(sorted(CONTROLLERS)),
    default=None,
    help="Controller to map (default: controller.type of the scenario).",
)
@click.option(
    "--metric",
    type=click.Choice(NUMERIC_METRICS),
    default="rms_error",
    show_default=True,
    help="Metric shown in the heat map (log colour scale).",
)
@click.option(
    "--tolerance",
    type=click.FloatRange(min=0.0, min_open=True),
    default=DEFAULT_TOLERANCE,
    show_default=True,
    help="Cells whose steady max error exceeds this [m] count as not converged (light red).",
)
@click.option(
    "--out",
    type=click.Path(file_okay=False),
    default="map",
    show_default=True,
    help="Write map.png and map.csv here.",
)
@click.option(
    "--scheduler",
    default=None,
    metavar="ADDRESS",
    help="Run the grid on a Dask cluster at ADDRESS (eeso.sweep.grid_on_dask).",
)
@click.option(
    "--workers",
    type=click.IntRange(min=1),
    default=None,
    help="Run the grid on a local Dask cluster of N workers (eeso.sweep.grid_on_dask).",
)
@click.option(
    "--json", "as_json", is_flag=True, help="Print the summary (cells, diverged, boundary) as JSON."
)
def map_command(
    scenario: str | None,
    sets: tuple[str, ...],
    x_text: str,
    y_text: str,
    controller: str | None,
    metric: str,
    tolerance: float,
    out: str,
    scheduler: str | None,
    workers: int | None,
    as_json: bool,
) -> None:
    """Stability map of SCENARIO over two scenario keys (default: the paper scenario).

    Simulates the whole grid in one batched simulation (or on Dask with --scheduler or
    --workers) and writes OUT/map.csv (one row per cell: the two keys, controller and
    every metric) and OUT/map.png (heat map of --metric, log colour scale, diverged
    cells in dark red, cells above --tolerance in light red). The default shows where the paper's gains stop converging as
    robot.l shrinks. Exit status 0 on success, 2 on bad input (nothing written).
    """
    sc = scenario_from_cli(scenario, sets)
    try:
        x, y = Axis.parse(x_text), Axis.parse(y_text)
    except ValueError as err:
        fail(str(err))
    if x.key == y.key:
        fail(f"--x and --y must be different keys; both are {x.key!r}")
    folder = Path(out)
    if folder.exists() and not folder.is_dir():
        fail(f"--out: {out} exists and is not a directory")
    try:
        if scheduler is not None or workers is not None:
            df = _grid_on_dask(sc, x, y, controller, scheduler, workers)
        else:
            df = stability_map(sc, x, y, controller=controller)
    except (ScenarioError, ValueError) as err:
        fail(str(err))
    name = str(df["controller"].iloc[0]) if len(df) else (controller or sc.controller.type)

    from eeso.plotting.maps import heat_map, save

    mx, my = _current(sc, x.key), _current(sc, y.key)
    marker = (mx, my) if mx is not None and my is not None else None
    fig = heat_map(
        df,
        x.key,
        y.key,
        metric=metric,
        title=f"{name}: {metric}",
        marker=marker,
        tolerance=tolerance,
    )
    write_atomic(folder / "map.csv", lambda p: df.to_csv(p, index=False, float_format="%.10g"))
    write_atomic(folder / "map.png", lambda p: save(fig, p))
    summary = map_summary(df, x.key, y.key, tolerance)
    if as_json:
        click.echo(
            json.dumps(
                {
                    "controller": name,
                    "x": x.key,
                    "y": y.key,
                    **{k: v for k, v in summary.items() if k != "boundary"},
                    "boundary": [[k, v] for k, v in summary["boundary"].items()],
                },
                indent=2,
            )
        )
        return
    click.echo(
        f"{name}: {summary['cells']} cells over {x.key} x {y.key}, {summary['diverged']} diverged, "
        f"{summary['not_converged']} not converged (steady max error > {tolerance:g} m); "
        f"wrote {folder / 'map.png'} and {folder / 'map.csv'}"
    )
    shown = list(summary["boundary"].items())
    step = max(1, len(shown) // 8)
    for yv, xv in shown[::step]:
        edge = "never converges" if xv is None else f"converges for {x.key} >= {xv:.4g}"
        click.echo(f"  {y.key} = {yv:.4g}: {edge}")
    if not np.isfinite(df[metric].to_numpy(dtype=float)).any():
        click.echo(f"  (no finite {metric} anywhere on the grid)")


__all__ = ["map_command"]
