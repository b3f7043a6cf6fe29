"""Benchmark suites: a versioned list of cases, each one scenario, read from a TOML file.

A suite file::

    [suite]
    name = "my-suite"
    version = "1"

    [[case]]
    id = "fast-circle"                  # letters, digits, '-', '_' and '.'; unique
    family = "reference"                # cases are scored per family, then overall
    description = "radius 2 m at 1.5 rad/s"
    overrides = { "reference.radius" = 2.0, "reference.omega" = 1.5 }   # on the paper scenario

    [[case]]
    id = "from-file"
    family = "mine"
    description = "a scenario file of my own"
    scenario = "robot.toml"             # relative to the suite file; overrides apply on top

    [[case]]
    id = "noisy"
    family = "sensing"
    description = "pose noise of 2 cm, five seeds"
    overrides = { "sensor.noise_std" = [0.02, 0.02, 0.01] }
    variants = [{ "sensor.seed" = 1 }, { "sensor.seed" = 2 }, { "sensor.seed" = 3 }]

    [[case]]
    id = "starved"
    family = "actuation"
    description = "0.5 N m of torque: nobody catches the circle"
    overrides = { "actuator.torque_limit" = 0.5 }
    stress = true                       # shown on the leaderboard, kept out of the score

A case with ``variants`` (seeds, starts: up to :data:`MAX_VARIANTS` tables of dotted keys
applied on top of ``overrides``) is run once per variant, as the cases ``<id>.1``,
``<id>.2``, ... of the group ``<id>``; the score takes the group's mean and its spread.

:func:`load_suite` validates every case (each one a whole scenario, checked like
``eeso run`` checks a file) before anything runs, and names the case and the key of the
first fault. :func:`standard_suite` is the suite that ships with eeso
(``standard_v2.toml`` beside this module, ``standard_v1.toml`` its first version; their
CSV path under ``data/``).
"""

from __future__ import annotations

import copy
import hashlib
import json
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from eeso._io import InputError, read_toml_file
from eeso.scenario import Scenario, ScenarioError, read_toml, set_dotted, validate
from eeso.scenario.toml import resolved_scenario

#: the suite that ships with the package, by version
STANDARD_SUITES = {v: Path(__file__).with_name(f"standard_v{v}.toml") for v in ("1", "2")}
STANDARD_VERSION = "2"
CASE_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,63}$")
SUITE_KEYS = ("name", "version")
CASE_KEYS = ("id", "family", "description", "overrides", "scenario", "variants", "stress")
MAX_CASES = 1000
MAX_VARIANTS = 100


class SuiteError(ScenarioError):
    """A suite file that cannot be run: the message names the case and the key at fault."""


@dataclass(frozen=True)
class Case:
    """One benchmark case: a validated scenario with an id, a family and a one-line purpose."""

    id: str
    family: str
    description: str
    scenario: Scenario
    overrides: Mapping[str, Any]
    source: str | None = None
    """The ``scenario`` file the case starts from, as written in the suite (None: the paper)."""
    group: str = ""
    """The suite case this run belongs to: the id as written (``id`` itself without variants)."""
    variant: int = 0
    """1, 2, ... for the variants of a group; 0 for a case without variants."""
    stress: bool = False
    """A stress case: run and shown, kept out of the score."""

    def __post_init__(self) -> None:
        if not self.group:
            object.__setattr__(self, "group", self.id)


@dataclass(frozen=True)
class Suite:
    """A validated suite: its name, version, cases (in file order) and where it came from."""

    name: str
    version: str
    cases: tuple[Case, ...]
    path: Path | None
    text: str
    """The suite file's text, copied to ``OUT/suite.toml`` by a benchmark run."""

    @property
    def families(self) -> tuple[str, ...]:
        """The families in order of their first case."""
        return tuple(dict.fromkeys(c.family for c in self.cases))

    def case(self, case_id: str) -> Case:
        """The case called ``case_id``."""
        for c in self.cases:
            if c.id == case_id:
                return c
        raise KeyError(case_id)

    def group_case(self, group: str) -> Case:
        """The first case of ``group`` (the case itself where it has no variants)."""
        for c in self.cases:
            if c.group == group:
                return c
        raise KeyError(group)

    @property
    def groups(self) -> tuple[str, ...]:
        """The scored units: each suite case once (its variants together), in file order."""
        return tuple(dict.fromkeys(c.group for c in self.cases))

    @property
    def digest(self) -> str:
        """sha256 of every case's resolved scenario, id and family: what the results depend on.

        A variant's group and a stress label enter it too (a suite without them keeps the
        digest of the first suite format, so its folders still resume).
        """
        payload = []
        for c in self.cases:
            item: dict[str, Any] = {
                "id": c.id,
                "family": c.family,
                "scenario": _portable(c.scenario),
            }
            if c.group != c.id or c.stress:
                item.update(group=c.group, stress=c.stress)
            payload.append(item)
        text = json.dumps(
            {"name": self.name, "version": self.version, "cases": payload}, sort_keys=True
        )
        return hashlib.sha256(text.encode()).hexdigest()


def _portable(sc: Scenario) -> dict[str, Any]:
    """The resolved scenario with a CSV reference named by its file's name and content.

    The path itself depends on where the suite (or eeso) is installed, so it must not enter the
    digest: two copies of the same suite and track file have one digest.
    """
    data = resolved_scenario(sc)
    ref = data.get("reference", {})
    if ref.get("type") == "csv" and ref.get("path"):
        path = Path(ref["path"])
        data["reference"] = {
            **ref,
            "path": path.name,
            "sha256": hashlib.sha256(path.read_bytes()).hexdigest(),
        }
    return data


def standard_suite(version: str = STANDARD_VERSION) -> Suite:
    """The standard suite shipped with eeso (version ``version``).

    Examples
    --------
    >>> s = standard_suite()
    >>> s.name, s.version, len(s.groups) >= 24, len(s.families) >= 6
    ('eeso-standard', '2', True, True)
    """
    if version not in STANDARD_SUITES:
        raise SuiteError(f"version: the standard suite has versions {sorted(STANDARD_SUITES)}")
    return load_suite(STANDARD_SUITES[version])


def load_suite(path: str | Path) -> Suite:
    r"""Read and validate the suite file ``path``; nothing is simulated or written.

    Parameters
    ----------
    path : str or pathlib.Path
        The suite file (TOML, format in the module docstring).

    Returns
    -------
    Suite
        Every case resolved to a validated scenario.

    Raises
    ------
    SuiteError
        A :class:`~eeso.scenario.ScenarioError` naming the file, the case id and the key:
        an unknown or missing key, a duplicate or malformed id, a scenario key or value the
        scenario schema refuses, a scenario file that cannot be read.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "suite.toml"
    >>> _ = p.write_text('[suite]\nname = "s"\nversion = "1"\n[[case]]\nid = "a"\n'
    ...                  'family = "f"\ndescription = "short"\n'
    ...                  'overrides = { "robot.m" = -1.0 }\n')
    >>> load_suite(p)
    Traceback (most recent call last):
    ...
    eeso.bench.suite.SuiteError: suite file ...: case "a": invalid scenario:
      robot.m: Input should be greater than 0; ...
    """
    p = Path(path)
    where = f"suite file {p}"
    data, text = _read(p)
    head = data.get("suite")
    if not isinstance(head, dict):
        raise SuiteError(f"{where}: [suite]: required, with name and version")
    _no_unknown(head, SUITE_KEYS, f"{where}: [suite]")
    name, version = head.get("name"), head.get("version")
    for key, value in (("name", name), ("version", version)):
        if not isinstance(value, str) or not value.strip():
            raise SuiteError(f"{where}: [suite]: {key}: required, a non-empty string")
    extra = [k for k in data if k not in ("suite", "case")]
    if extra:
        raise SuiteError(f"{where}: {extra[0]}: unknown table; allowed: [suite], [[case]]")
    raw = data.get("case")
    if isinstance(raw, dict):
        raise SuiteError(f"{where}: [case]: cases are an array of tables; write [[case]]")
    if not isinstance(raw, list) or not raw:
        raise SuiteError(f"{where}: [[case]]: at least one case is required")
    if len(raw) > MAX_CASES:
        raise SuiteError(f"{where}: [[case]]: at most {MAX_CASES} cases; got {len(raw)}")
    cases: list[Case] = []
    seen: set[str] = set()
    for index, item in enumerate(raw):
        for case in _cases(item, index, p.parent, where):
            if case.id in seen:
                raise SuiteError(f'{where}: case "{case.id}": id: used by an earlier case')
            seen.add(case.id)
            cases.append(case)
    return Suite(name=name.strip(), version=version.strip(), cases=tuple(cases), path=p, text=text)  # type: ignore[union-attr]


def _read(path: Path) -> tuple[dict[str, Any], str]:
    """The suite file's table and text, read once (:func:`eeso._io.read_toml_file`)."""
    try:
        return read_toml_file(path, "suite file")
    except InputError as err:
        raise SuiteError(str(err)) from None


def _dotted_keys(table: Mapping[str, Any], prefix: str = "") -> list[str]:
    """Every key of ``table`` spelled in full, nested tables included.

    ``{ controller.type = ... }`` (TOML's dotted, unquoted key: a nested table) and
    ``{ "controller.type" = ... }`` both give ``controller.type``.
    """
    keys = []
    for key, value in table.items():
        keys.append(prefix + key)
        if isinstance(value, Mapping):
            keys.extend(_dotted_keys(value, f"{prefix}{key}."))
    return keys


def _no_unknown(table: Mapping[str, Any], allowed: tuple[str, ...], where: str) -> None:
    for key in table:
        if key not in allowed:
            raise SuiteError(f"{where}: {key}: unknown key; allowed: {', '.join(allowed)}")


def _cases(item: Any, index: int, folder: Path, where: str) -> list[Case]:
    """One ``[[case]]`` table validated into its :class:`Case` (or one per variant)."""
    if not isinstance(item, dict):
        raise SuiteError(f"{where}: case #{index + 1}: expected a table")
    cid = item.get("id")
    if not isinstance(cid, str) or not CASE_ID.match(cid):
        raise SuiteError(
            f"{where}: case #{index + 1}: id: required, 1-64 letters, digits, '.', '-' or '_' "
            f"starting with a letter or digit; got {cid!r}"
        )
    here = f'{where}: case "{cid}"'
    _no_unknown(item, CASE_KEYS, here)
    for key in ("family", "description"):
        value = item.get(key)
        if not isinstance(value, str) or not value.strip() or "\n" in value:
            raise SuiteError(f"{here}: {key}: required, a non-empty one-line string")
    overrides = item.get("overrides", {})
    if not isinstance(overrides, dict):
        raise SuiteError(
            f"{here}: overrides: expected an inline table of dotted scenario keys, such as "
            '{ "robot.l" = 0.8 }'
        )
    source = item.get("scenario")
    if source is not None and (not isinstance(source, str) or not source.strip()):
        raise SuiteError(f"{here}: scenario: expected the path of a scenario file")
    stress = item.get("stress", False)
    if not isinstance(stress, bool):
        raise SuiteError(f"{here}: stress: expected true or false; got {stress!r}")
    variants = item.get("variants")
    if variants is not None and (
        not isinstance(variants, list)
        or not 2 <= len(variants) <= MAX_VARIANTS
        or not all(isinstance(v, dict) for v in variants)
    ):
        raise SuiteError(
            f"{here}: variants: expected a list of 2 to {MAX_VARIANTS} inline tables of dotted "
            'scenario keys, such as [{ "sensor.seed" = 1 }, { "sensor.seed" = 2 }]'
        )
    data: dict[str, Any] = {}
    base_dir = folder
    if source is not None:
        file = Path(source) if Path(source).is_absolute() else folder / source
        try:
            data = read_toml(file, "scenario file")
        except ScenarioError as err:
            raise SuiteError(f"{here}: scenario: {err}") from None
        base_dir = file.parent
    common = dict(id=cid, family=item["family"].strip(), description=item["description"].strip(),
                  source=source, stress=stress)  # fmt: skip
    if variants is None:
        return [Case(**common, scenario=_scenario(data, overrides, base_dir, here),
                     overrides=dict(overrides))]  # fmt: skip
    out = []
    for k, extra in enumerate(variants, start=1):
        merged = {**overrides, **extra}
        scenario = _scenario(data, merged, base_dir, f"{here}: variants[{k}]")
        out.append(Case(**{**common, "id": f"{cid}.{k}"}, scenario=scenario, overrides=merged,
                        group=cid, variant=k))  # fmt: skip
    return out


def _scenario(
    data: dict[str, Any], overrides: Mapping[str, Any], base_dir: Path, here: str
) -> Scenario:
    """The scenario of ``data`` (a copy) with the dotted ``overrides`` applied, validated."""
    if "controller.type" in _dotted_keys(overrides):
        raise SuiteError(
            f"{here}: controller.type: the methods are chosen per run, not per case; leave it out"
        )
    data = copy.deepcopy(data)
    names = {}
    try:
        for key, value in overrides.items():
            names[set_dotted(data, key, value)] = key
        return validate(data, base_dir, names)
    except ScenarioError as err:
        raise SuiteError(f"{here}: {err}") from None


__all__ = [
    "Case",
    "MAX_VARIANTS",
    "STANDARD_SUITES",
    "Suite",
    "SuiteError",
    "load_suite",
    "standard_suite",
]
