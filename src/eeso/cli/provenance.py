"""What was run: the provenance block of metrics.json (version, backend, command line, values).

The resolved scenario as TOML is :mod:`eeso.scenario.toml` (re-exported here for the
commands): ``eeso run OUT/scenario.toml`` reruns exactly the same scenario.
"""

from __future__ import annotations

import platform
import shlex
import sys
from typing import Any

from eeso import __version__
from eeso.scenario import Scenario
from eeso.scenario.toml import DEFAULT_BANDWIDTH, resolved_scenario, scenario_toml, to_toml


def command_line(argv: list[str] | None = None) -> str:
    """The command line as typed, shell-quoted (``eeso run --set robot.l=0.8``).

    Default: the arguments the ``eeso`` group parsed (also under ``CliRunner``), else
    ``sys.argv``.
    """
    if argv is None:
        import click

        from eeso.cli.signals import ARGV_KEY

        ctx = click.get_current_context(silent=True)
        given = ctx.find_root().meta.get(ARGV_KEY) if ctx is not None else None
        argv = ["eeso", *given] if given is not None else list(sys.argv)
    args = list(argv)
    if args and args[0].endswith(("eeso", "__main__.py")):
        args[0] = "eeso"
    return shlex.join(args)


def provenance(backend: str, sc: Scenario | None = None, **used: Any) -> dict[str, Any]:
    """The ``provenance`` block of metrics.json: version, backend, command line, values used.

    Parameters
    ----------
    backend : str
        The ``--backend`` given; the engine it stood for is added as ``backend_resolved``.
    sc : Scenario or None
        The scenario run; its resolved values go under ``scenario``.
    **used
        Further values the command used (options with their defaults filled in).
    """
    from eeso.sim.backends import resolve

    try:
        resolved = resolve(backend)
    except ValueError:
        resolved = backend
    doc: dict[str, Any] = {
        "eeso_version": __version__,
        "python": platform.python_version(),
        "command": command_line(),
        "backend": backend,
        "backend_resolved": resolved,
    }
    if used:
        doc["options"] = used
    if sc is not None:
        doc["scenario"] = resolved_scenario(sc)
    return doc


__all__ = [
    "DEFAULT_BANDWIDTH",
    "command_line",
    "provenance",
    "resolved_scenario",
    "scenario_toml",
    "to_toml",
]
