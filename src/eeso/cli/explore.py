"""``eeso explore``: serve the live tuning page (Bokeh) on 127.0.0.1."""

from __future__ import annotations

import os
import sys
import time

import click

from eeso.cli.common import (
    EXIT_BAD_INPUT,
    backend_option,
    fail,
    parse_sets,
    require_extra,
    scenario_options,
    value_option,
)
from eeso.cli.signals import exit_code, interrupted_message
from eeso.scenario import ScenarioError


@click.command()
@scenario_options
@value_option(
    "--port",
    click.IntRange(1, 65535),
    8765,
    "TCP port to serve on (the address is 127.0.0.1 unless --address says otherwise).",
)
@click.option(
    "--address",
    default="127.0.0.1",
    show_default=True,
    help="Address to bind; the default keeps the page on this machine.",
)
@click.option("--no-browser", is_flag=True, help="Do not open a browser tab; just serve.")
@value_option(
    "--map-points",
    click.IntRange(2, 40),
    12,
    "Grid points per axis of the start-up l x w_o stability map (per controller).",
)
@value_option(
    "--data-dir",
    click.Path(file_okay=False, exists=True),
    None,
    "The only folder whose files (reference.path) the page may read "
    "[default: the folder of SCENARIO; none without one].",
)
@backend_option("Simulation engine for every re-simulation and the map.")
def explore(
    scenario: str | None,
    sets: tuple[str, ...],
    port: int,
    address: str,
    no_browser: bool,
    map_points: int,
    data_dir: str | None,
    backend: str,
) -> None:
    """Tune the loop live in the browser: a local web app over SCENARIO (default: the paper's).

    Controls: controller (every registered method: eeso / eso / eso-ff / ideal / fteso /
    kinematic / nleso / pid / smc), kp, kd, w_o (observer.bandwidth), l, the disturbance
    amplitudes, sensor noise, torque limit, controller period, one slider per parameter
    of the chosen method (observer.alpha, controller.smc.lambda, ...), and any other key
    as section.key=value lines. Views: the trajectory with the robot, the heading-point
    error (log scale) of the chosen method beside eeso, eso, eso-ff and ideal, the
    torques, the disturbance estimate against the truth, the headline metrics and the
    current point on an l x w_o stability map (computed once at start, at the start
    values, for those four). Every change re-simulates
    with eeso.simulate; values that eeso run would refuse are refused in the page with the
    same message. The page downloads the current scenario as TOML (loadable by eeso run)
    and the figures as PNG files.

    What the page may do is bounded: it reads files (reference.path) only under the
    folder of SCENARIO or --data-dir and never shows what a refused file holds; a change
    that would simulate more than 200000 steps (simulation.duration / simulation.dt) is
    refused before it runs; simulations run on a worker thread, and a newer change
    cancels an older one's runs.

    Needs the explore extra: pip install 'eeso[explore]'. Stop with Ctrl-C (exit 130) or SIGTERM (143).
    """
    from eeso.explore.core import Explorer

    require_extra("eeso explore", "explore")
    try:
        ex = Explorer(scenario, parse_sets(sets), backend=backend, data_dir=data_dir)
    except ScenarioError as err:
        fail(str(err))
    except ValueError as err:
        fail(str(err))
    from eeso.explore.server import serve

    t0 = time.perf_counter()
    click.echo("eeso explore: compiling the engine and computing the stability map ...", err=True)
    ex.warm_up()
    ex.compute_maps(map_points)
    note = ex.map_error or f"{map_points} x {map_points} points per controller"
    click.echo(f"eeso explore: ready in {time.perf_counter() - t0:.1f} s (map: {note})", err=True)

    def ready(url: str) -> None:
        click.echo(f"eeso explore: serving {url} (Ctrl-C to stop)", err=True)

    try:
        serve(ex, port=port, address=address, open_browser=not no_browser, on_ready=ready)
    except KeyboardInterrupt as err:  # Ctrl-C / SIGTERM: one line, exit 130 / 143, at once
        # the server writes no file, so nothing needs the seconds an orderly interpreter
        # shutdown of Bokeh, Tornado and the compiled engine takes
        click.echo(interrupted_message("eeso explore", err, "the server stopped"), err=True)
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(exit_code(err))
    except OSError as err:
        click.echo(
            f"error: --port {port}: cannot serve on {address}: {err.strerror or err}", err=True
        )
        sys.exit(EXIT_BAD_INPUT)


__all__ = ["explore"]
