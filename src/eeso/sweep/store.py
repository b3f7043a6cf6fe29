"""The sweep output folder: manifest, Parquet chunk files written atomically, resume.

Layout of ``OUT``::

    manifest.json          sweep digest, run count, columns; written before any chunk
    sweep.toml             a copy of the sweep file of the first run
    results/part-*.parquet one file per finished chunk (a Parquet dataset: read the folder)
    log.jsonl              one line per session start, chunk written and session end

A chunk file appears by ``os.replace`` of a fully written, fsynced temporary file whose
name starts with ``.`` (Parquet readers skip such names), so a reader or a resumed run
sees a chunk whole or not at all. On resume the run ids already in ``results/`` are
kept and never recomputed; a chunk that was in flight when the process died has no file
and is simply run again. An ``OUT`` made by a different sweep (another digest) is refused.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
from numpy.typing import NDArray

from eeso.metrics import METRIC_NAMES
from eeso.scenario import ScenarioError
from eeso.sweep.plan import Chunk
from eeso.sweep.spec import Sweep

MANIFEST = "manifest.json"
RESULTS = "results"
LOG = "log.jsonl"
STORE_FORMAT = 1
META_COLUMNS = ("controller", "seed", "sample")


def arrow_schema(sweep: Sweep) -> pa.Schema:
    """Columns of every chunk file: ``run_id``, varied keys, controller, seed, sample, metrics."""
    fields = [pa.field("run_id", pa.int64())]
    for key, vals in sweep.grid:
        try:
            kind = pa.array(list(vals)).type
        except (pa.ArrowInvalid, pa.ArrowTypeError):
            raise ScenarioError(f'grid."{key}": the values must share one type') from None
        fields.append(pa.field(key, kind))
    fields += [pa.field(key, pa.float64()) for key, _ in sweep.random]
    fields += [
        pa.field("controller", pa.string()),
        pa.field("seed", pa.int64()),
        pa.field("sample", pa.int64()),
    ]
    fields += [pa.field(m, pa.bool_() if m == "diverged" else pa.float64()) for m in METRIC_NAMES]
    return pa.schema(fields)


def chunk_table(sweep: Sweep, chunk: Chunk, metrics: pd.DataFrame, schema: pa.Schema) -> pa.Table:
    """One chunk's rows: run ids and parameters from the sweep, metrics from the engine."""
    if len(metrics) != chunk.n:
        raise RuntimeError(f"chunk {chunk.first}: {len(metrics)} result rows for {chunk.n} runs")
    _, _, s = sweep.decompose(chunk.run_ids)
    cols: dict[str, Any] = {"run_id": chunk.run_ids}
    cols.update(chunk.vary(sweep))
    cols["controller"] = [chunk.controller] * chunk.n
    cols["seed"] = np.full(chunk.n, sweep.seed, dtype=np.int64)
    cols["sample"] = s
    for m in METRIC_NAMES:
        cols[m] = metrics[m].to_numpy(dtype=bool if m == "diverged" else float)
    return pa.table(cols, schema=schema)


class SweepStore:
    """The output folder of one sweep (see the module docstring)."""

    def __init__(self, out: str | Path) -> None:
        self.out = Path(out)
        self.results = self.out / RESULTS
        self.session = 0

    # -- opening -----------------------------------------------------------------------
    def check(self, sweep: Sweep) -> bool:
        """Refuse an ``OUT`` that belongs to another sweep; True if it is a resume.

        Writes nothing; raises :class:`~eeso.scenario.ScenarioError` on a mismatch.
        """
        if self.out.exists() and not self.out.is_dir():
            raise ScenarioError(f"--out: {self.out} exists and is not a directory")
        manifest = self.out / MANIFEST
        if not manifest.exists():
            if self.out.exists() and any(not p.name.startswith(".") for p in self.out.iterdir()):
                raise ScenarioError(
                    f"--out: {self.out} is not empty and holds no {MANIFEST}: not an eeso "
                    "sweep folder; give a new or empty folder"
                )
            return False
        try:
            info = json.loads(manifest.read_text())
        except (OSError, json.JSONDecodeError) as err:
            raise ScenarioError(f"--out: {manifest} is unreadable: {err}") from None
        if info.get("sweep_digest") != sweep.digest:
            first = info.get("sweep_file", "another sweep file")
            raise ScenarioError(
                f"--out: {self.out} holds results of a different sweep (the sweep file or its "
                f"base scenario changed since the first run from {first}); refusing to mix "
                "them: give a new --out, or restore the original sweep file"
            )
        return True

    def open(self, sweep: Sweep) -> bool:
        """:meth:`check`, then create the folder and manifest if new; True if resuming."""
        resuming = self.check(sweep)
        if not resuming:  # the manifest comes first: a folder holding anything else has one
            manifest = {
                "format": STORE_FORMAT,
                "sweep_digest": sweep.digest,
                "sweep_file": str(sweep.source) if sweep.source else None,
                "n_runs": sweep.n_runs,
                "columns": arrow_schema(sweep).names,
                "sweep": sweep.spec,
                "eeso_version": _version(),
            }
            _write_bytes(self.out / MANIFEST, (json.dumps(manifest, indent=2) + "\n").encode())
        if sweep.source is not None and not (self.out / "sweep.toml").exists():
            _write_bytes(self.out / "sweep.toml", Path(sweep.source).read_bytes())
        self.results.mkdir(parents=True, exist_ok=True)
        for stale in self.results.glob(".*.tmp"):
            stale.unlink(missing_ok=True)
        self.session = 1 + sum(1 for e in self.read_log() if e.get("event") == "start")
        return resuming

    @contextmanager
    def lock(self) -> Iterator[None]:
        """Hold ``OUT/.lock`` so two sweeps never write one folder at once.

        The kernel drops the lock when the holder dies, even by SIGKILL. (POSIX only; a
        no-op where ``fcntl`` is missing.)
        """
        try:
            import fcntl
        except ImportError:  # pragma: no cover - Windows
            yield
            return
        self.out.mkdir(parents=True, exist_ok=True)
        with (self.out / ".lock").open("a") as f:
            try:
                fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                raise ScenarioError(
                    f"--out: another eeso sweep is writing to {self.out}; wait for it to end"
                ) from None
            try:
                yield
            finally:
                fcntl.flock(f.fileno(), fcntl.LOCK_UN)

    # -- chunks ------------------------------------------------------------------------
    def chunk_files(self) -> list[Path]:
        return sorted(self.results.glob("part-*.parquet")) if self.results.exists() else []

    def done_run_ids(self) -> NDArray[np.int64]:
        """Run ids of every finished chunk; an unreadable chunk file is set aside and rerun."""
        ids = []
        for path in self.chunk_files():
            try:
                ids.append(pq.read_table(path, columns=["run_id"])["run_id"].to_numpy())
            except (OSError, pa.ArrowException):
                path.rename(path.with_name(f".{path.name}.unreadable"))
        if not ids:
            return np.zeros(0, dtype=np.int64)
        return np.concatenate(ids).astype(np.int64)

    def write_chunk(self, table: pa.Table) -> Path:
        """Write one chunk atomically as ``results/part-<first>-<last>.parquet``."""
        ids = table["run_id"].to_numpy()
        path = self.results / f"part-{int(ids[0]):010d}-{int(ids[-1]):010d}.parquet"
        tmp = self.results / f".{path.name}.{os.getpid()}.tmp"
        try:
            pq.write_table(table, tmp)
            with tmp.open("rb") as f:
                os.fsync(f.fileno())
            os.replace(tmp, path)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
        _fsync_dir(self.results)
        return path

    # -- log ---------------------------------------------------------------------------
    def log(self, event: str, **fields: Any) -> None:
        """Append one JSON line to ``log.jsonl`` (``time`` is wall-clock, for people)."""
        line = {"event": event, "session": self.session, "time": time.time(), **fields}
        with (self.out / LOG).open("a") as f:
            f.write(json.dumps(line) + "\n")

    def read_log(self) -> list[dict[str, Any]]:
        """Every complete line of ``log.jsonl`` (a line cut by a crash is skipped)."""
        path = self.out / LOG
        if not path.exists():
            return []
        out = []
        for text in path.read_text().splitlines():
            try:
                out.append(json.loads(text))
            except json.JSONDecodeError:
                continue
        return out


def load_results(out: str | Path) -> pd.DataFrame:
    """The results of a sweep folder as one DataFrame, one row per finished run, by ``run_id``.

    Examples
    --------
    >>> load_results("runs/sweep").groupby("controller")["rms_error"].median()  # doctest: +SKIP
    """
    files = SweepStore(out).chunk_files()
    if not files:
        return pd.DataFrame()
    table = pa.concat_tables([pq.read_table(p) for p in files])
    df = table.to_pandas()
    return df.sort_values("run_id", kind="stable").reset_index(drop=True)


def _write_bytes(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with tmp.open("wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _version() -> str:
    from eeso import __version__

    return __version__


__all__ = ["META_COLUMNS", "SweepStore", "arrow_schema", "chunk_table", "load_results"]
