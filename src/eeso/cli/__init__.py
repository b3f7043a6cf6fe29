"""The ``eeso`` command line (docs/reference/contracts.md). Each subcommand lives in its own module."""

from __future__ import annotations

import click

from eeso import __version__
from eeso.cli.analyze import analyze
from eeso.cli.bench import bench
from eeso.cli.common import import_members
from eeso.cli.explore import explore
from eeso.cli.export import export_group
from eeso.cli.map import map_command
from eeso.cli.reproduce import reproduce
from eeso.cli.ros import ros_group
from eeso.cli.run import run
from eeso.cli.scenario import scenario_group
from eeso.cli.signals import EesoGroup
from eeso.cli.sweep import sweep
from eeso.cli.tune import tune


@click.group(cls=EesoGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="eeso")
@click.option(
    "--import",
    "imports",
    multiple=True,
    metavar="MODULE",
    envvar="EESO_IMPORT",
    expose_value=False,
    callback=import_members,
    help="Import MODULE (a module name, or a file ending in .py) before the command: the "
    "methods, observers, plants and metrics it registers can then be chosen. Repeatable; "
    "EESO_IMPORT may list modules too (separated by spaces).",
)
def cli() -> None:
    """eeso: EESO-based output-feedback tracking control of wheeled mobile robots.

    Every command that simulates takes --backend auto|numba|numpy; long ones show a
    progress bar on a terminal and a progress line every few seconds elsewhere. Output
    folders (--out) get the resolved scenario.toml beside the results.

    \b
    Exit status: 0 success (eeso run: the run converged), 1 an output could not
    be written (e.g. disk full), 2 bad input (nothing written), 3 the run did not
    converge (eeso run: diverged, or not settled: growing, or steady max error
    above simulation.convergence_tolerance; eeso analyze: its check run diverged),
    4 eeso export c --verify: the C controller failed the lockstep check,
    130 interrupted (SIGINT, Ctrl-C), 143 terminated (SIGTERM).
    """  # noqa: D301 - click's \b (no rewrap) marker is the escape itself


cli.add_command(run)
cli.add_command(sweep)
cli.add_command(analyze)
cli.add_command(map_command)
cli.add_command(tune)
cli.add_command(reproduce)
cli.add_command(explore)
cli.add_command(export_group)
cli.add_command(bench)
cli.add_command(scenario_group)
cli.add_command(ros_group)


def main() -> None:
    """Console entry point."""
    cli(prog_name="eeso")
