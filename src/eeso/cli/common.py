"""Options and helpers shared by the subcommands: scenario loading, ``--set``, exit codes.

The atomic writes live in :mod:`eeso._io` (re-exported here for the commands); the three
outcome classes of a run in :func:`eeso.metrics.outcomes`.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any, NoReturn

import click

from eeso._io import OutputError, clip_message, temp_prefix, write_atomic, write_text
from eeso.scenario import Scenario, ScenarioError, load_scenario, parse_value

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_DIVERGED = 0, 1, 2, 3
EXIT_SIGINT, EXIT_SIGTERM = 130, 143


def fail(message: str) -> NoReturn:
    """Print ``message`` to stderr and exit with status 2 (bad input)."""
    click.echo(f"error: {clip_message(message)}", err=True)
    sys.exit(EXIT_BAD_INPUT)


# what each optional extra brings (pyproject.toml's [project.optional-dependencies])
EXTRAS = {
    "sweep": ("dask", "distributed", "pyarrow"),
    "export": ("sympy",),
    "explore": ("bokeh",),
}


def require_extra(what: str, extra: str) -> None:
    """Exit 2 with one line naming ``extra`` when a package of it is not installed.

    ``what`` names the command or option that needs it (``"eeso sweep"``).
    """
    import importlib.util

    missing = [m for m in EXTRAS[extra] if importlib.util.find_spec(m) is None]
    if missing:
        fail(
            f"{what} needs the {extra} extra ({', '.join(missing)} not installed): "
            f'pip install "eeso[{extra}]"'
        )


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
    if path is not None and (not path.strip() or Path(path).is_dir()):
        fail(f"SCENARIO: expected a TOML file; got {path!r}" + (" (a folder)" if path else ""))
    overrides = parse_sets(sets)
    overrides.update({k: v for k, v in extra.items() if v is not None})
    try:
        return load_scenario(path, overrides)
    except ScenarioError as err:
        fail(str(err))
    except OSError as err:
        fail(f"SCENARIO {path}: {err.strerror or err}")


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


# library arguments that are command-line options of the same name (eeso.sweep, eeso.sim)
OPTION_ARGUMENTS = ("out", "backend", "workers", "scheduler", "chunk_size")


def as_option(message: str) -> str:
    """A library error in the user's terms.

    The library names its argument at the start of the message (``"backend: ..."``), the
    command line names the option (``"--backend: ..."``).

    Examples
    --------
    >>> as_option("chunk_size: must be >= 1; got 0")
    '--chunk-size: must be >= 1; got 0'
    >>> as_option("robot.l: Input should be a valid number")
    'robot.l: Input should be a valid number'
    """
    head, sep, rest = message.partition(": ")
    if sep and head in OPTION_ARGUMENTS:
        return f"--{head.replace('_', '-')}: {rest}"
    return message


def value_option(name: str, kind: Any, default: Any, help_text: str) -> Callable[..., Any]:
    """``NAME VALUE`` of the click type ``kind``; ``--help`` shows a ``default`` other than None."""
    return click.option(
        name, type=kind, default=default, show_default=default is not None, help=help_text
    )


def backend_option(help_text: str = "Simulation engine.") -> Callable[..., Any]:
    """``--backend auto|numba|numpy`` (the names registered in :mod:`eeso.sim.backends`)."""
    from eeso.sim.backends import BACKENDS

    return value_option("--backend", click.Choice(["auto", *BACKENDS]), "auto", help_text)


def _scheduler(value: str | None) -> str | None:
    """``--scheduler`` checked before any work: a typo fails at once, exit 2."""
    if value is None:
        return None
    require_extra("--scheduler", "sweep")
    from eeso.sweep.cluster import check_scheduler_address

    try:
        return check_scheduler_address(value)
    except ValueError as err:
        raise click.BadParameter(str(err).removeprefix("scheduler: ")) from None


def dask_options(
    scheduler_help: str, workers_help: str, *, check_address: bool = True
) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """``--scheduler ADDRESS`` (checked at once with ``check_address``) and ``--workers N``.

    Pair it with :func:`one_cluster`: the two options name two clusters.
    """

    def add(f: Callable[..., Any]) -> Callable[..., Any]:
        f = value_option("--workers", click.IntRange(min=1), None, workers_help)(f)
        check = (lambda ctx, param, value: _scheduler(value)) if check_address else None
        return click.option(
            "--scheduler", metavar="ADDRESS", default=None, callback=check, help=scheduler_help
        )(f)

    return add


def one_cluster(scheduler: str | None, workers: int | None, local: str = "the embedded") -> None:
    """Exit 2 when both ``--scheduler`` and ``--workers`` are given."""
    if scheduler is not None and workers is not None:
        fail(f"--workers sizes {local} cluster; it cannot be combined with --scheduler")


class RegistryChoice(click.Choice):  # type: ignore[type-arg]
    """A ``click.Choice`` whose choices are ``names()`` when the command line is read.

    So a member registered after the command was built (by ``eeso --import MODULE``, a
    plug-in) can be chosen; ``--help`` and the message for a bad value list it too.
    """

    def __init__(self, names: Callable[[], Iterable[str]]) -> None:
        self._names = names
        super().__init__(())

    @property  # type: ignore[override]
    def choices(self) -> tuple[str, ...]:
        """The names registered now."""
        return tuple(self._names())

    @choices.setter
    def choices(self, value: Any) -> None:  # click.Choice.__init__ sets it: the registry rules
        pass


def controller_option(
    help_text: str, choices: Callable[[], Iterable[str]] | None = None
) -> Callable[..., Any]:
    """``--controller NAME``: a registered controller (sorted), or one of ``choices()``.

    Both are read when the command line is parsed (:class:`RegistryChoice`).
    """
    from eeso.controllers import CONTROLLERS

    names = choices or (lambda: sorted(CONTROLLERS))
    return value_option("--controller", RegistryChoice(names), None, help_text)


def import_members(ctx: click.Context, param: click.Parameter, values: Sequence[str]) -> None:
    """``eeso --import MODULE``: import each module (a name, or a ``.py`` file) first.

    A name is looked up as ``python -m`` would (the current folder included, after the
    rest of the path).

    What it registers (methods, observers, plants, metrics) can then be chosen by the
    command's options; an import that fails exits 2 naming the module.
    """
    import importlib
    import importlib.util

    from eeso._user import UserCodeError, call_user

    for value in values:
        try:
            if value.endswith(".py"):
                path = Path(value)
                if not path.is_file():
                    raise UserCodeError(f"{value}: no such file")
                spec = importlib.util.spec_from_file_location(path.stem, path)
                module = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
                sys.modules[path.stem] = module  # where its members' functions live
                try:
                    call_user(spec.loader.exec_module, f"{value}", module)  # type: ignore[union-attr]
                except UserCodeError:
                    sys.modules.pop(path.stem, None)
                    raise
            else:  # as python -m would find it: the current folder too (last)
                if os.getcwd() not in sys.path:
                    sys.path.append(os.getcwd())
                call_user(importlib.import_module, f"module {value!r}", value)
        except UserCodeError as err:
            raise click.BadParameter(f"cannot import it: {err}", ctx, param) from None


def out_option(help_text: str, **extra: Any) -> Callable[..., Any]:
    """``--out DIR`` (a folder; ``extra``: ``required``, ``default``, ``show_default``)."""
    return click.option("--out", type=click.Path(file_okay=False), help=help_text, **extra)


def force_option(f: Callable[..., Any]) -> Callable[..., Any]:
    """``--force``: let ``--out`` replace files that eeso did not write there."""
    return click.option(
        "--force",
        is_flag=True,
        help="Overwrite files in --out that eeso did not write (default: refuse).",
    )(f)


def progress_option(f: Callable[..., Any]) -> Callable[..., Any]:
    """``--no-progress``: no progress bar or progress lines on stderr."""
    return click.option(
        "--no-progress", is_flag=True, help="No progress bar (terminal) or lines (logs)."
    )(f)


__all__ = [
    "EXIT_BAD_INPUT",
    "EXIT_DIVERGED",
    "EXIT_FAILED",
    "EXIT_OK",
    "EXIT_SIGINT",
    "EXIT_SIGTERM",
    "OutputError",
    "RegistryChoice",
    "backend_option",
    "controller_option",
    "dask_options",
    "fail",
    "force_option",
    "import_members",
    "one_cluster",
    "out_option",
    "parse_sets",
    "progress_option",
    "scenario_from_cli",
    "scenario_options",
    "temp_prefix",
    "value_option",
    "write_atomic",
    "write_text",
]
