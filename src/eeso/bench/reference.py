r"""The reference results of the standard suite, shipped with eeso: a dataset to check against.

``data/reference/eeso-standard-<version>/`` beside this module holds the ``results.parquet``
and ``manifest.json`` of one ``eeso bench`` run of that suite version with every registered
method (the manifest names the eeso version, machine, backend and date). Made by::

    eeso bench --suite-version 2 --out runs/reference --backend numba
    cp runs/reference/results.parquet runs/reference/manifest.json \
       src/eeso/bench/data/reference/eeso-standard-2/

Version 1's results were made by eeso 0.3.0 before suite version 2 existed (the code of the
first benchmark), so a rerun of version 1 that matches them shows that version 2 changed none
of version 1's numbers; that table has no ``group``, ``variant`` and ``stress`` columns.

``eeso bench --out DIR --compare`` against a copy of that folder, or :func:`reference_results`
compared with a run's table (:func:`eeso.bench.dataset.compare`), says what moved.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pandas as pd

from eeso.bench.suite import STANDARD_VERSION

FOLDER = Path(__file__).with_name("data") / "reference"


def reference_folder(version: str = STANDARD_VERSION) -> Path:
    """The folder of the shipped reference results of standard suite ``version``."""
    path = FOLDER / f"eeso-standard-{version}"
    if not (path / "results.parquet").is_file():
        shipped = sorted(p.name.rpartition("-")[2] for p in FOLDER.glob("eeso-standard-*"))
        raise ValueError(f"version: reference results ship for versions {shipped}")
    return path


def reference_results(version: str = STANDARD_VERSION) -> pd.DataFrame:
    """The shipped ``results.parquet`` of standard suite ``version``.

    Examples
    --------
    >>> df = reference_results()
    >>> sorted(set(df["method"]))[:3], int(df["stress"].sum()) > 0
    (['eeso', 'eso', 'eso-ff'], True)
    """
    return pd.read_parquet(reference_folder(version) / "results.parquet")


def reference_manifest(version: str = STANDARD_VERSION) -> dict[str, Any]:
    """The shipped ``manifest.json`` of standard suite ``version``."""
    text = (reference_folder(version) / "manifest.json").read_text(encoding="utf-8")
    return dict(json.loads(text))


__all__ = ["reference_folder", "reference_manifest", "reference_results"]
