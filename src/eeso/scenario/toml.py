"""The resolved scenario as a loadable TOML file (the ``scenario.toml`` of every output folder).

:func:`resolved_scenario` writes every value a run used, defaults included (the observer
bandwidth, the controller's sample period and nominal model), and leaves out only what is
absent by design (no torque limit, MuJoCo options on the ideal plant), so loading the text
of :func:`scenario_toml` gives back the same scenario.
"""

from __future__ import annotations

import json
import math
from typing import Any

from eeso.scenario.schema import Scenario

#: the observer bandwidth a scenario without ``[observer]`` gains uses (the paper's, w_o = 30)
DEFAULT_BANDWIDTH = 30.0


def _drop_none(node: Any) -> Any:
    if isinstance(node, dict):
        return {k: _drop_none(v) for k, v in node.items() if v is not None}
    if isinstance(node, list):
        return [_drop_none(v) for v in node]
    return node


def resolved_scenario(sc: Scenario) -> dict[str, Any]:
    """The scenario as a plain dict with every default written out (``None``: key absent).

    Parameters
    ----------
    sc : Scenario
        A validated scenario.

    Returns
    -------
    dict
        Sections of key/values, JSON-ready.

    Examples
    --------
    >>> from eeso.scenario import load_scenario
    >>> d = resolved_scenario(load_scenario())
    >>> d["observer"]["bandwidth"], d["controller"]["sample_period"], d["controller"]["model"]["l"]
    (30.0, 0.001, 1.0)
    """
    data = sc.model_dump(mode="json", by_alias=True)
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

    Parameters
    ----------
    data : dict
        ``{section: {key: value or {key: value}}}``.
    header : str
        Written first as ``#`` comment lines.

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
    """The resolved scenario (:func:`resolved_scenario`) as a loadable TOML file.

    Parameters
    ----------
    sc : Scenario
        The scenario run.
    command : str or None
        The command line that ran it, named in the header comment.

    Examples
    --------
    >>> import tomllib
    >>> from eeso.scenario import load_scenario, validate
    >>> sc = load_scenario(overrides={"robot.l": 0.8})
    >>> back = validate(tomllib.loads(scenario_toml(sc)))
    >>> resolved_scenario(back) == resolved_scenario(sc), back.robot.l
    (True, 0.8)
    """
    from eeso._version import __version__

    head = f"resolved scenario written by eeso {__version__}"
    if command:
        head += f"\ncommand: {command}"
    head += "\nevery value the run used, defaults included; rerun with: eeso run scenario.toml"
    return to_toml(resolved_scenario(sc), head)


__all__ = ["DEFAULT_BANDWIDTH", "resolved_scenario", "scenario_toml", "to_toml"]
