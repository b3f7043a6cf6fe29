"""A benchmark folder as a dataset: its manifest, a cell-by-cell comparison, a rerun that verifies it.

``OUT/manifest.json`` names what made the folder (eeso version, suite name, version and
digest, the sha256 of the suite file, machine, backend, date, methods, policy, every case
with its group, variant, family and stress label) and the sha256 of every file of the folder
but the resumable sweep store ``runs/`` (checked by its own digests) and the manifest itself.
:func:`compare` lists the cells (case x method x metric) of two results tables that moved
beyond a tolerance; :func:`rerun_suite` rebuilds the suite a folder ran from its
``cases/<id>.toml`` files, so that :func:`eeso.bench.run_bench` can run it again anywhere.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import platform
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np
import pandas as pd

from eeso._io import file_sha256, write_text
from eeso._version import __version__
from eeso.bench.policy import Policy
from eeso.bench.suite import Case, Suite, SuiteError
from eeso.metrics import BOOL_METRICS, METRIC_NAMES

FILE = "manifest.json"
FORMAT = 1
SKIPPED = ("runs", FILE)  # top-level entries the manifest does not hash
RTOL, ATOL = 1e-9, 1e-12  # default tolerance of a moved cell: |new - old| > ATOL + RTOL |old|


sha256 = file_sha256  # the sha256 of a file (hex)


def file_digests(folder: Path) -> dict[str, str]:
    """``{relative path: sha256}`` of every regular file of ``folder`` but :data:`SKIPPED`."""
    out = {}
    for path in sorted(folder.rglob("*")):
        rel = path.relative_to(folder)
        if rel.parts[0] in SKIPPED or not path.is_file() or path.is_symlink():
            continue
        out[rel.as_posix()] = sha256(path)
    return out


def machine() -> dict[str, Any]:
    """The machine a benchmark ran on: platform, CPU, cores, Python, NumPy."""
    return {
        "platform": platform.platform(),
        "machine": platform.machine(),
        "processor": platform.processor() or None,
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": np.__version__,
    }


def manifest(
    folder: str | Path,
    suite: Suite,
    methods: Sequence[str],
    backend: str,
    policy: Policy | None = None,
    date: str | None = None,
) -> dict[str, Any]:
    """The manifest of the finished benchmark folder ``folder`` (nothing is written).

    ``backend`` is the engine the runs used (``auto`` resolved by the caller); ``date`` an
    ISO 8601 time (default: now, UTC).
    """
    root = Path(folder)
    suite_file = root / "suite.toml"
    when = date or _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
    return {
        "format": FORMAT,
        "eeso_version": __version__,
        "suite": {
            "name": suite.name,
            "version": suite.version,
            "digest": suite.digest,
            "sha256": sha256(suite_file) if suite_file.is_file() else None,
        },
        "methods": list(methods),
        "policy": policy.name if policy is not None else None,
        "backend": backend,
        "machine": machine(),
        "date": when,
        "cases": [
            {
                "id": c.id,
                "group": c.group,
                "variant": c.variant,
                "family": c.family,
                "stress": c.stress,
                "description": c.description,
            }
            for c in suite.cases
        ],  # fmt: skip
        "files": file_digests(root),
    }


def write_manifest(folder: str | Path, doc: dict[str, Any]) -> Path:
    """Write ``doc`` as ``folder/manifest.json`` (atomically); the path written."""
    path = Path(folder) / FILE
    write_text(path, json.dumps(doc, indent=2) + "\n")
    return path


def read_manifest(folder: str | Path) -> dict[str, Any]:
    """``folder/manifest.json``; :class:`SuiteError` naming the folder when it is missing or bad."""
    path = Path(folder) / FILE
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        raise SuiteError(f"{path}: not a readable benchmark manifest ({err})") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT or "cases" not in doc:
        raise SuiteError(f"{path}: not a benchmark manifest of format {FORMAT}")
    return doc


def edited_files(folder: str | Path, doc: dict[str, Any]) -> dict[str, str]:
    """Files whose sha256 differs from the manifest's: ``{path: "changed" | "missing" | "added"}``."""
    now = file_digests(Path(folder))
    was = doc.get("files", {})
    out = {p: "changed" for p in was if p in now and now[p] != was[p]}
    out.update({p: "missing" for p in was if p not in now})
    out.update({p: "added" for p in now if p not in was})
    return dict(sorted(out.items()))


@dataclass(frozen=True)
class Change:
    """One cell that moved: its case, method and metric, the old and the new value."""

    case: str
    method: str
    metric: str
    old: Any
    new: Any

    def __str__(self) -> str:
        return (
            f"{self.case} / {self.method} / {self.metric}: {_show(self.old)} -> {_show(self.new)}"
        )


def _show(value: Any) -> str:
    if value is None:
        return "absent"
    if isinstance(value, bool | np.bool_):
        return str(bool(value)).lower()
    return f"{float(value):.10g}"


def compare(
    old: pd.DataFrame, new: pd.DataFrame, rtol: float = RTOL, atol: float = ATOL
) -> list[Change]:
    """The cells of ``new`` that moved from ``old`` (two ``results.parquet`` tables).

    A number moved when ``|new - old| > atol + rtol |old|`` or one of them is NaN and the
    other not; a flag when it differs; a row (case x method) present in one table only is a
    change of its ``row`` (old or new ``absent``). Rows in the order of ``old``, then the new.
    The metrics compared are ``old``'s: a metric that only ``new`` has (added by a later
    version, such as ``growing``) has nothing to move from; one that ``new`` lost is a change.

    Examples
    --------
    >>> import pandas as pd
    >>> a = pd.DataFrame({"case": ["c"], "method": ["m"], "rms_error": [1e-3], "converged": [True]})
    >>> [str(c) for c in compare(a, a.assign(rms_error=[1.1e-3]))]
    ['c / m / rms_error: 0.001 -> 0.0011']
    >>> compare(a, a.assign(rms_error=[1e-3 * (1 + 1e-12)]))
    []
    """
    key = ["case", "method"]
    a, b = old.set_index(key), new.set_index(key)
    metrics = [m for m in METRIC_NAMES if m in a.columns]
    out: list[Change] = []
    for idx in [*a.index, *(i for i in b.index if i not in a.index)]:
        case, method = cast(tuple[str, str], idx)
        if idx not in a.index or idx not in b.index:
            present = "present"
            out.append(Change(case, method, "row", present if idx in a.index else None,
                              present if idx in b.index else None))  # fmt: skip
            continue
        ra, rb = a.loc[idx], b.loc[idx]
        for m in metrics:
            va, vb = ra.get(m), rb.get(m)
            if m in BOOL_METRICS:
                if va is None or vb is None or bool(va) != bool(vb):
                    out.append(Change(case, method, m, va, vb))
                continue
            fa = float("nan") if va is None else float(va)
            fb = float("nan") if vb is None else float(vb)
            if np.isnan(fa) and np.isnan(fb):
                continue
            if np.isnan(fa) != np.isnan(fb) or abs(fb - fa) > atol + rtol * abs(fa):
                out.append(Change(case, method, m, va, vb))
    return out


def rerun_suite(folder: str | Path, doc: dict[str, Any]) -> Suite:
    """The suite of the benchmark folder ``folder`` from its ``cases/<id>.toml`` files.

    Each case file holds the case's whole resolved scenario, so the rerun does not depend
    on where the suite file's own scenario or CSV files were.
    """
    from eeso.scenario import ScenarioError, load_scenario

    root = Path(folder)
    cases = []
    for item in doc["cases"]:
        path = root / "cases" / f"{item['id']}.toml"
        try:
            scenario = load_scenario(path)
        except (OSError, ScenarioError) as err:
            raise SuiteError(f"{path}: {err}") from None
        cases.append(Case(id=item["id"], family=item["family"], description=item["description"],
                          scenario=scenario, overrides={}, group=item["group"],
                          variant=int(item["variant"]), stress=bool(item["stress"])))  # fmt: skip
    text_path = root / "suite.toml"
    text = text_path.read_text(encoding="utf-8") if text_path.is_file() else ""
    head = doc["suite"]
    return Suite(name=head["name"], version=head["version"], cases=tuple(cases), path=None,
                 text=text)  # fmt: skip


__all__ = [
    "ATOL",
    "Change",
    "FILE",
    "RTOL",
    "compare",
    "edited_files",
    "file_digests",
    "machine",
    "manifest",
    "read_manifest",
    "rerun_suite",
    "sha256",
    "write_manifest",
]
