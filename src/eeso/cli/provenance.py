"""What was run: the resolved scenario as TOML and the provenance block of metrics.json.

:func:`resolved_scenario` writes every value the run used, defaults included (the
observer bandwidth, the controller's sample period and nominal model), and leaves out
only what is absent by design (no torque limit, MuJoCo options on the ideal plant), so
``eeso run OUT/scenario.toml`` reruns exactly the same scenario.
"""

from __future__ import annotations

import json
import math
import platform
import shlex
import sys
from typing import Any

from eeso import __version__
from eeso.scenario import Scenario

#: the observer bandwidth a scenario without ``[observer]`` gains uses (SPEC §2, the paper's)
DEFAULT_BANDWIDTH = 30.0


def _drop_none(node: Any) -> Any:
    if isinstance(node, dict):
        return {k: _drop_none(v) for k, v in node.items() if v is not None}
    if isinstance(node, list):
        return [_drop_none(v) for v in node]
    return node


def resolved_scenario(sc: Scenario) -> dict[str, Any]:
    """The scenario as a plain dict with every default written out (``None``: key absent).

    Examples
    --------
    >>> import eeso
    >>> d = resolved_scenario(eeso.load_scenario())
    >>> d["observer"]["bandwidth"], d["controller"]["sample_period"], d["controller"]["model"]["l"]
    (30.0, 0.001, 1.0)
    """
    data = sc.model_dump(mode="json")
    obs = data["observer"]
    if obs.get("bandwidth") is None and obs.get("beta1") is None:
        obs["bandwidth"] = DEFAULT_BANDWIDTH
    ctrl = data["controller"]
    ctrl["sample_period"] = sc.sample_period
    model = ctrl.get("model") or {}
    for k in list(model):
        if model[k] is None:
            model[k] = data["robot"][k]
    return _drop_none(data)  # type: ignore[no-any-return]


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)  # the shortest text that reads back as the same double
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {type(v).__name__} as TOML")


def _key(k: str) -> str:
    return k if k.replace("_", "").replace("-", "").isalnum() else json.dumps(k)


def to_toml(data: dict[str, Any], header: str = "") -> str:
    """A two-level dict (sections of key/values, one level of sub-tables) as TOML text.

    Examples
    --------
    >>> print(to_toml({"robot": {"l": 0.8}, "controller": {"type": "eeso", "model": {"l": 1.0}}}))
    [robot]
    l = 0.8
    <BLANKLINE>
    [controller]
    type = "eeso"
    <BLANKLINE>
    [controller.model]
    l = 1.0
    <BLANKLINE>
    """
    lines = [f"# {h}" for h in header.splitlines()] if header else []
    if lines:
        lines.append("")

    def table(name: str, body: dict[str, Any]) -> None:
        subs = {k: v for k, v in body.items() if isinstance(v, dict)}
        lines.append(f"[{name}]")
        lines.extend(
            f"{_key(k)} = {_toml_value(v)}" for k, v in body.items() if not isinstance(v, dict)
        )
        lines.append("")
        for k, v in subs.items():
            table(f"{name}.{_key(k)}", v)

    for name, body in data.items():
        table(_key(name), body)
    return "\n".join(lines)


def scenario_toml(sc: Scenario, command: str | None = None) -> str:
    """The resolved scenario (:func:`resolved_scenario`) as a loadable TOML file."""
    head = f"resolved scenario written by eeso {__version__}"
    if command:
        head += f"\ncommand: {command}"
    head += "\nevery value the run used, defaults included; rerun with: eeso run scenario.toml"
    return to_toml(resolved_scenario(sc), head)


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
