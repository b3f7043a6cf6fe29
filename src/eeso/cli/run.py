"""``eeso run``: simulate one scenario, write its series and metrics."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from eeso.cli.common import (
    EXIT_DIVERGED,
    backend_option,
    fail,
    scenario_from_cli,
    scenario_options,
    write_atomic,
)
from eeso.controllers import CONTROLLERS
from eeso.plants import PLANTS
from eeso.plants.mujoco import INTEGRATORS
from eeso.sim import simulate


@click.command()
@scenario_options
@click.option(
    "--controller",
    type=click.Choice(sorted(CONTROLLERS)),
    default=None,
    help="Controller to use (overrides controller.type).",
)
@click.option(
    "--out",
    type=click.Path(file_okay=False),
    default=None,
    help="Write series.csv and metrics.json here.",
)
@click.option("--json", "as_json", is_flag=True, help="Print the metrics JSON to stdout.")
@click.option(
    "--animate",
    "animate_to",
    type=click.Path(dir_okay=False),
    default=None,
    metavar="FILE.gif",
    help="Also write an animated GIF of the run (6 s at 20 frames/s, whatever dt).",
)
@backend_option("Simulation engine (ideal plant only).")
@click.option(
    "--plant",
    type=click.Choice(list(PLANTS)),
    default=None,
    help="Plant (sets plant.type; default the scenario's, 'ideal'): the paper's model or a "
    "MuJoCo robot (needs pip install 'eeso[mujoco]').",
)
@click.option(
    "--friction",
    type=float,
    default=None,
    help="MuJoCo plant only (plant.friction): wheel-ground friction coefficient (default 1.5).",
)
@click.option(
    "--wheel-mass",
    type=float,
    default=None,
    help="MuJoCo plant only (plant.wheel_mass): mass of each driven wheel [kg], part of robot.m "
    "(default 0.25).",
)
@click.option(
    "--integrator",
    type=click.Choice(list(INTEGRATORS)),
    default=None,
    help="MuJoCo plant only (plant.integrator): MuJoCo integrator (default implicitfast).",
)
def run(
    scenario: str | None,
    sets: tuple[str, ...],
    controller: str | None,
    out: str | None,
    as_json: bool,
    animate_to: str | None,
    backend: str,
    plant: str | None,
    friction: float | None,
    wheel_mass: float | None,
    integrator: str | None,
) -> None:
    """Simulate SCENARIO (a TOML file; default: the paper scenario).

    Writes OUT/series.csv (one row per sample) and OUT/metrics.json. Exit status 0 on
    success, 2 on bad input (nothing written), 3 if the simulation diverged (metrics
    still written).

    --plant mujoco runs the same embedded controller (eeso.Controller) on a MuJoCo
    differential-drive robot built from [robot] (eeso.plants.mujoco); --friction,
    --wheel-mass and --integrator set that robot and are refused on the ideal plant.
    """
    sc = scenario_from_cli(
        scenario,
        sets,
        **{
            "controller.type": controller,
            "plant.type": plant,
            "plant.friction": friction,
            "plant.wheel_mass": wheel_mass,
            "plant.integrator": integrator,
        },
    )
    if out is not None and Path(out).exists() and not Path(out).is_dir():
        fail(f"--out: {out} exists and is not a directory")
    if animate_to is not None and not animate_to.lower().endswith(".gif"):
        fail(f"--animate: the file name must end in .gif; got {animate_to!r}")
    try:
        res = simulate(sc, backend=backend)
    except (ValueError, ModuleNotFoundError) as err:
        fail(str(err))
    if animate_to is not None:
        from eeso.plotting.animation import animate

        animate(res, animate_to, sc.robot.build())
    text = res.metrics_json()
    if out is not None:
        folder = Path(out)
        write_atomic(folder / "series.csv", res.to_csv)
        write_atomic(folder / "metrics.json", lambda p: None if p.write_text(text + "\n") else None)
    if as_json:
        click.echo(text)
    else:
        m = res.metrics
        if m["diverged"]:
            click.echo(f"{res.controller}: DIVERGED at t = {m['diverged_at']:.3f} s", err=True)
        else:
            click.echo(
                f"{res.controller}: steady RMS error {m['rms_error']:.3e} m, "
                f"max {m['max_error']:.3e} m, peak torque {m['max_torque']:.3g} N m"
            )
    if res.diverged:
        sys.exit(EXIT_DIVERGED)


__all__ = ["run"]
