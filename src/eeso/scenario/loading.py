"""Reading scenario files and applying dotted-key overrides.

Everything a user writes passes through :func:`load_scenario` (or :func:`with_overrides`),
which refuses unreadable files, unknown keys, wrong types, non-finite and out-of-range
values with a :class:`ScenarioError` naming the key (as the user typed it) and the
allowed values (:func:`format_error`, from :mod:`eeso.scenario.errors`), before anything
is simulated.
"""

from __future__ import annotations

import copy
import functools
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from eeso._io import InputError, parse_toml, read_toml_file
from eeso.scenario import schema as S
from eeso.scenario.errors import Loc, format_error
from eeso.scenario.types import ScenarioError

_LIST_KEYS = {("disturbance", "v"), ("disturbance", "w")}  # one term or a list of terms


@functools.cache
def _defaults() -> dict[str, Any]:
    return S.Scenario().model_dump(exclude_none=True, by_alias=True)


def set_dotted(data: dict[str, Any], key: str, value: Any) -> Loc:
    """Set ``data["a"]["b"] = value`` for ``key = "a.b"``, creating sections on the way.

    A list (the terms of a disturbance) is indexed by a number (``disturbance.v.0.amplitude``);
    a list of one term may be addressed without it (``disturbance.v.amplitude``). A term
    list that ``data`` does not hold (or holds as one table) is taken from the defaults
    first, so both spellings work whatever form the file used.

    Returns
    -------
    tuple
        The resolved location (``("disturbance", "v", 0, "amplitude")``).

    Examples
    --------
    >>> data = {}
    >>> set_dotted(data, "disturbance.v.amplitude", 2.0)
    ('disturbance', 'v', 0, 'amplitude')
    >>> data["disturbance"]["v"][0]["amplitude"], data["disturbance"]["v"][0]["type"]
    (2.0, 'sine')
    """
    if not isinstance(key, str) or not key or any(not p.strip() for p in key.split(".")):
        raise ScenarioError(f"{key!r}: expected a dotted key such as 'robot.l'")
    parts = key.split(".")
    node: Any = data
    default: Any = _defaults()
    path: list[str | int] = []
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        if isinstance(node, list):
            if not part.isdigit():
                if len(node) != 1:
                    where = ".".join(parts[:i])
                    raise ScenarioError(
                        f"{key}: {where} holds {len(node)} terms; name one by index "
                        f"({where}.0.{'.'.join(parts[i:])})"
                    )
                node, default, path = node[0], _at(default, 0), [*path, 0]
            else:
                index = int(part)
                if index >= len(node):
                    where = ".".join(parts[:i])
                    held = {0: "no terms", 1: "one term (0)"}.get(
                        len(node), f"terms 0..{len(node) - 1}"
                    )
                    raise ScenarioError(f"{key}: there is no term {index}; {where} has {held}")
                if last:
                    node[index] = value
                    return (*path, index)
                node, default, path = node[index], _at(default, index), [*path, index]
                continue
        if not isinstance(node, dict):
            raise ScenarioError(f"{key}: {'.'.join(parts[:i])} is a value, not a section")
        path.append(part)
        if last:
            node[part] = value
            return tuple(path)
        if part not in node:
            fill = default.get(part) if isinstance(default, dict) else None
            node[part] = copy.deepcopy(fill) if isinstance(fill, list) else {}
        if tuple(path) in _LIST_KEYS and isinstance(node[part], dict):
            node[part] = [node[part]]  # one table: the list of one term it stands for
        node = node[part]
        default = default.get(part) if isinstance(default, dict) else None
    raise AssertionError("unreachable")  # pragma: no cover


def _at(default: Any, index: int) -> Any:
    return default[index] if isinstance(default, list) and index < len(default) else None


def parse_value(text: str) -> Any:
    """Parse a ``--set`` value as TOML (``1.5``, ``[0.1, 0.2]``, ``"eeso"``); bare words are strings.

    Examples
    --------
    >>> parse_value("1.5"), parse_value("[1, 2]"), parse_value("eeso"), parse_value(str(2**64))
    (1.5, [1, 2], 'eeso', 18446744073709551616)
    """
    try:
        return parse_toml(f"v = {text}", "value")["v"]
    except InputError:  # not TOML, or nested too deep: the text, refused by the key's type
        return text


def validate(
    data: dict[str, Any],
    base_dir: str | Path | None = None,
    names: Mapping[Loc, str] | None = None,
) -> S.Scenario:
    """Validate a scenario mapping, raising :class:`ScenarioError` with every offending key.

    ``base_dir`` resolves relative file paths in the scenario (``reference.path``);
    ``names`` maps resolved locations to the keys as the user typed them.
    """
    try:
        return S.Scenario.model_validate(data, context={"base_dir": base_dir})
    except ValidationError as err:
        raise ScenarioError(format_error(err, names)) from None


def read_toml(path: str | Path, what: str = "scenario file") -> dict[str, Any]:
    """Read a TOML file as a mapping (:func:`eeso._io.read_toml_file`).

    A missing or unreadable file, a folder, a device or named pipe, a file above
    :data:`eeso._io.MAX_TOML_BYTES`, a non-UTF-8, malformed or too deeply nested one is a
    :class:`ScenarioError` saying so (``what`` names the file's role).
    """
    try:
        return read_toml_file(path, what)[0]
    except InputError as err:
        raise ScenarioError(str(err)) from None


def _overrides(overrides: Any) -> Mapping[str, Any]:
    if overrides is None:
        return {}
    if not isinstance(overrides, Mapping):
        raise ScenarioError(
            "overrides: expected a mapping of dotted keys to values, such as "
            f"{{'robot.l': 0.8}}; got {type(overrides).__name__}"
        )
    for key in overrides:
        if not isinstance(key, str):
            raise ScenarioError(
                f"overrides: keys are dotted strings such as 'robot.l'; got {key!r}"
            )
    return overrides


def load_scenario(
    path: str | Path | None = None, overrides: Mapping[str, Any] | None = None
) -> S.Scenario:
    """Load and validate a scenario; no path gives the paper scenario.

    Parameters
    ----------
    path : str or pathlib.Path or None
        TOML scenario file, or None for the defaults (the paper scenario, its §4).
    overrides : mapping of str to value, optional
        Dotted keys to values, applied on top of the file (``{"robot.l": 0.8}``).

    Returns
    -------
    Scenario
        The validated, frozen scenario.

    Raises
    ------
    ScenarioError
        A ``ValueError`` naming every refused key (as typed) and its allowed values; also
        for a missing, unreadable or non-UTF-8 file or a directory.

    Examples
    --------
    >>> load_scenario(overrides={"robot.l": 0.8}).robot.l
    0.8
    >>> load_scenario(overrides={"disturbance.v.0.omega": 2.0}).disturbance.v[0].omega
    2.0
    """
    if path is not None and not isinstance(path, (str, os.PathLike)):
        raise ScenarioError(
            f"path: expected a TOML file path (str or pathlib.Path) or None; got {type(path).__name__}"
        )
    items = _overrides(overrides)
    data = read_toml(path) if path is not None else {}
    names = {set_dotted(data, key, value): key for key, value in items.items()}
    return validate(data, Path(path).parent if path is not None else None, names)


def with_overrides(sc: S.Scenario, overrides: Mapping[str, Any]) -> S.Scenario:
    """A copy of ``sc`` with dotted-key overrides applied and validated.

    Examples
    --------
    >>> with_overrides(load_scenario(), {"controller.kp": 50.0}).controller.kp
    50.0
    """
    data = sc.model_dump(exclude_none=True, by_alias=True)
    names = {}
    for key, value in _overrides(overrides).items():
        _check_key(key)
        names[set_dotted(data, key, value)] = key
    return validate(data, names=names)


def _check_key(key: str) -> None:
    section = key.split(".")[0]
    if section not in S.Scenario.model_fields:
        raise ScenarioError(
            f"{key}: unknown section {section!r}; allowed: {sorted(S.Scenario.model_fields)}"
        )


__all__ = [
    "format_error",
    "load_scenario",
    "parse_value",
    "read_toml",
    "set_dotted",
    "validate",
    "with_overrides",
]
