"""The ``eeso`` command line (SPEC §6). Each subcommand lives in its own module."""

from __future__ import annotations

import click

from eeso import __version__
from eeso.cli.reproduce import reproduce
from eeso.cli.run import run
from eeso.cli.sweep import sweep


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="eeso")
def cli() -> None:
    """eeso: EESO-based output-feedback tracking control of wheeled mobile robots.

    \b
    Commands:
      run        simulate one scenario (default: the paper scenario)
      reproduce  the paper's simulation: every figure, a report, metrics.json, a GIF
      sweep      grids and Monte Carlo on Dask, resumable (Parquet results)
    Exit status: 0 success, 2 bad input, 3 the simulation diverged.
    """


cli.add_command(run)
cli.add_command(reproduce)
cli.add_command(sweep)


def main() -> None:
    """Console entry point."""
    cli(prog_name="eeso")
