"""Options and helpers shared by the subcommands: scenario loading, ``--set``, safe writes.

Also the three outcome classes of a run (diverged / not converged / converged), used alike
by ``eeso run``, ``eeso map`` and ``eeso sweep``.
"""

from __future__ import annotations

import errno
import os
import sys
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, NoReturn

import click
import numpy as np

from eeso.scenario import Scenario, ScenarioError, load_scenario, parse_value

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_DIVERGED = 0, 1, 2, 3
EXIT_SIGINT, EXIT_SIGTERM = 130, 143
#: steady max error [m] above which a run that did not diverge has not converged, used
#: while the scenario has no ``simulation.convergence_tolerance`` key
DEFAULT_CONVERGENCE_TOLERANCE = 0.5
#: the three outcome classes, worst first (their index is the class code)
OUTCOMES = ("diverged", "not converged", "converged")


class OutputError(OSError):
    """An output could not be written (full disk, no permission); the CLI exits 1 with one line."""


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


# --- outcome classes -------------------------------------------------------------------------


def convergence_tolerance(sc: Scenario | None) -> float:
    """``simulation.convergence_tolerance`` of ``sc`` [m], or the documented default."""
    value = getattr(getattr(sc, "simulation", None), "convergence_tolerance", None)
    return DEFAULT_CONVERGENCE_TOLERANCE if value is None else float(value)


def converged(metrics: Any, tolerance: float) -> Any:
    """Whether runs converged: not diverged and steady max error at most ``tolerance`` [m].

    ``metrics`` is one run's metrics mapping (returns a ``bool``) or a DataFrame with one
    row per run (returns a boolean array). A ``converged`` entry already there is used.

    Examples
    --------
    >>> converged({"diverged": False, "max_error": 0.01}, 0.5)
    True
    >>> converged({"diverged": False, "max_error": 235.0}, 0.5)
    False
    """
    if isinstance(metrics, Mapping):
        if metrics.get("converged") is not None:
            return bool(metrics["converged"])
        err = metrics.get("max_error")
        return bool(
            not metrics["diverged"] and err is not None and np.isfinite(err) and err <= tolerance
        )
    if "converged" in metrics.columns:
        return metrics["converged"].to_numpy(dtype=bool)
    err = metrics["max_error"].to_numpy(dtype=float)
    return ~metrics["diverged"].to_numpy(dtype=bool) & np.isfinite(err) & (err <= tolerance)


def outcome_codes(df: Any, tolerance: float) -> np.ndarray:
    """Per row of ``df``: 0 diverged, 1 not converged, 2 converged (see :data:`OUTCOMES`)."""
    div = df["diverged"].to_numpy(dtype=bool)
    return np.where(div, 0, np.where(converged(df, tolerance), 2, 1)).astype(np.int8)


# --- writing outputs -------------------------------------------------------------------------


def write_atomic(path: Path, write: Callable[[Path], None]) -> None:
    """Write through a temporary file in the same folder, then rename into place.

    A full disk or a refused write raises :class:`OutputError` naming the file; the
    temporary file is removed whatever happens, so no partial output remains.
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=temp_prefix(path), suffix=".tmp")
    except OSError as err:
        raise OutputError(_os_message(err, path)) from None
    os.close(fd)
    try:
        write(Path(tmp))
        os.chmod(tmp, 0o644)  # mkstemp creates owner-only files
        os.replace(tmp, path)
    except OSError as err:
        Path(tmp).unlink(missing_ok=True)
        raise OutputError(_os_message(err, path)) from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def temp_prefix(path: Path) -> str:
    """Prefix of this process's temporary files for ``path``: ``.NAME.eesoPID.``.

    The process id lets the next run tell a killed run's leftovers from a live run's files.
    """
    return f".{Path(path).name}.eeso{os.getpid()}."


def write_text(path: Path, text: str) -> None:
    """:func:`write_atomic` of a UTF-8 text."""
    write_atomic(path, lambda p: None if p.write_text(text, encoding="utf-8") else None)


def _os_message(err: OSError, path: Path) -> str:
    if err.errno in (errno.ENOSPC, errno.EDQUOT):
        return f"no space left on the device writing {path}; free some space and rerun"
    return f"cannot write {path}: {err.strerror or err}"


__all__ = [
    "DEFAULT_CONVERGENCE_TOLERANCE",
    "EXIT_BAD_INPUT",
    "EXIT_DIVERGED",
    "EXIT_FAILED",
    "EXIT_OK",
    "EXIT_SIGINT",
    "EXIT_SIGTERM",
    "OUTCOMES",
    "OutputError",
    "backend_option",
    "convergence_tolerance",
    "converged",
    "fail",
    "force_option",
    "outcome_codes",
    "parse_sets",
    "progress_option",
    "scenario_from_cli",
    "scenario_options",
    "temp_prefix",
    "write_atomic",
    "write_text",
]
