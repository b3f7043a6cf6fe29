"""The ``eeso`` command line (SPEC §6). Each subcommand lives in its own module."""

from __future__ import annotations

import click

from eeso import __version__
from eeso.cli.analyze import analyze
from eeso.cli.map import map_command
from eeso.cli.reproduce import reproduce
from eeso.cli.run import run
from eeso.cli.sweep import sweep
from eeso.cli.tune import tune


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="eeso")
def cli() -> None:
    """eeso: EESO-based output-feedback tracking control of wheeled mobile robots.

    \b
    Commands:
      run        simulate one scenario (default: the paper scenario)
      sweep      grids and Monte Carlo on Dask, resumable (Parquet results)
      analyze    eigenvalues, Lyapunov M/N, the paper's bounds beside the L1 bound
      map        stability map over two scenario keys (PNG heat map + CSV)
      tune       search observer/controller bandwidths, print a scenario fragment
      reproduce  the paper's simulation: every figure, a report, metrics.json, a GIF
    Exit status: 0 success, 2 bad input, 3 the simulation diverged.
    """


cli.add_command(run)
cli.add_command(sweep)
cli.add_command(analyze)
cli.add_command(map_command)
cli.add_command(tune)
cli.add_command(reproduce)


def main() -> None:
    """Console entry point."""
    cli(prog_name="eeso")
