"""Options and helpers shared by the subcommands: scenario loading, ``--set``, safe writes."""

from __future__ import annotations

import os
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any, NoReturn

import click

from eeso.scenario import Scenario, ScenarioError, load_scenario, parse_value

EXIT_OK, EXIT_BAD_INPUT, EXIT_DIVERGED = 0, 2, 3


def fail(message: str) -> NoReturn:
    """Print ``message`` to stderr and exit with status 2 (bad input)."""
    click.echo(f"error: {message}", err=True)
    sys.exit(EXIT_BAD_INPUT)


def parse_sets(sets: tuple[str, ...]) -> dict[str, Any]:
    """``("robot.l=0.8", ...)`` -> ``{"robot.l": 0.8}``; values parsed as TOML."""
    out: dict[str, Any] = {}
    for item in sets:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            fail(f"--set expects section.key=value; got {item!r}")
        out[key.strip()] = parse_value(value.strip())
    return out


def scenario_from_cli(path: str | None, sets: tuple[str, ...], **extra: Any) -> Scenario:
    """Load the scenario file (or the paper scenario) with ``--set`` overrides; exit 2 if invalid."""
    overrides = parse_sets(sets)
    overrides.update({k: v for k, v in extra.items() if v is not None})
    try:
        return load_scenario(path, overrides)
    except ScenarioError as err:
        fail(str(err))


def scenario_options(f: Callable[..., Any]) -> Callable[..., Any]:
    """``[SCENARIO]`` argument and repeatable ``--set section.key=value``."""
    f = click.option(
        "--set",
        "sets",
        multiple=True,
        metavar="SECTION.KEY=VALUE",
        help="Override a scenario key (repeatable); the value is parsed as TOML.",
    )(f)
    return click.argument("scenario", required=False, type=click.Path(dir_okay=False))(f)


def backend_option(help_text: str = "Simulation engine.") -> Callable[..., Any]:
    """``--backend auto|numba|numpy`` (the names registered in :mod:`eeso.sim.backends`)."""
    from eeso.sim.backends import BACKENDS

    return click.option(
        "--backend",
        type=click.Choice(["auto", *BACKENDS]),
        default="auto",
        show_default=True,
        help=help_text,
    )


def write_atomic(path: Path, write: Callable[[Path], None]) -> None:
    """Write through a temporary file in the same folder, then rename into place."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        write(Path(tmp))
        os.chmod(tmp, 0o644)  # mkstemp creates owner-only files
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
