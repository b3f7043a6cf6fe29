"""The sweep output folder: manifest, Parquet chunk files written atomically, resume.

Layout of ``OUT``::

    manifest.json          sweep digest, run count, columns, backend; written before any chunk
    sweep.toml             a copy of the sweep file of the first run
    digests.jsonl          one line per chunk file: its name, sha256, rows and run ids
    results/part-*.parquet one file per finished chunk (a Parquet dataset: read the folder)
    log.jsonl              one line per session start, chunk written and session end

A chunk file appears by ``os.replace`` of a fully written, fsynced temporary file whose
name starts with ``.`` (Parquet readers skip such names), so a reader or a resumed run
sees a chunk whole or not at all; its sha256 is recorded (and fsynced) in
``digests.jsonl`` before the rename. On resume every chunk file is checked against its
digest: one whose bytes changed, one with no digest (a copied or foreign file), and one
that repeats run ids of another are *set aside* (renamed ``.part-....parquet.<why>``,
never deleted) and their runs computed again; the runs of the good files are kept and
never recomputed. A chunk that was in flight when the process died has no file and is
simply run again. An ``OUT`` made by a different sweep (another digest) or with another
backend is refused.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
from numpy.typing import NDArray

from eeso._io import MAX_CSV_BYTES, InputError, file_sha256, fsync_dir, read_input, read_text
from eeso.metrics import BOOL_METRICS, METRIC_NAMES
from eeso.scenario import ScenarioError
from eeso.sweep.plan import Chunk
from eeso.sweep.spec import Sweep

MANIFEST = "manifest.json"
RESULTS = "results"
LOG = "log.jsonl"
DIGESTS = "digests.jsonl"
STORE_FORMAT = 2  # 2: digests.jsonl and the backend in the manifest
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
    fields += [pa.field(m, pa.bool_() if m in BOOL_METRICS else pa.float64()) for m in METRIC_NAMES]
    return pa.schema(fields)


def chunk_table(sweep: Sweep, chunk: Chunk, metrics: pd.DataFrame, schema: pa.Schema) -> pa.Table:
    """One chunk's rows: run ids and parameters from the sweep, metrics from the engine."""
    if len(metrics) != chunk.n:
        raise RuntimeError(f"chunk {chunk.first}: {len(metrics)} result rows for {chunk.n} runs")
    return runs_table(sweep, chunk.run_ids, {m: metrics[m].to_numpy() for m in METRIC_NAMES},
                      schema)  # fmt: skip


def runs_table(
    sweep: Sweep, run_ids: NDArray[np.int64], metrics: Mapping[str, Any], schema: pa.Schema
) -> pa.Table:
    """The rows of the runs ``run_ids`` (of any controllers): parameters from the sweep.

    ``metrics`` maps every metric name to its values, one per run, in the order of
    ``run_ids``.
    """
    run_ids = np.asarray(run_ids, dtype=np.int64)
    c, _, s = sweep.decompose(run_ids)
    cols: dict[str, Any] = {"run_id": run_ids}
    cols.update(sweep.values(run_ids))
    cols["controller"] = [sweep.controllers[int(k)] for k in c]
    cols["seed"] = np.full(run_ids.size, sweep.seed, dtype=np.int64)
    cols["sample"] = s
    for m in METRIC_NAMES:
        cols[m] = np.asarray(metrics[m], dtype=bool if m in BOOL_METRICS else float)
    return pa.table(cols, schema=schema)


class SweepStore:
    """The output folder of one sweep (see the module docstring)."""

    def __init__(self, out: str | Path) -> None:
        self.out = Path(out)
        self.results = self.out / RESULTS
        self.session = 0
        self.set_aside: list[str] = []

    # -- opening -----------------------------------------------------------------------
    def check(self, sweep: Sweep, backend: str | None = None) -> bool:
        """Refuse an ``OUT`` that belongs to another sweep or backend; True if it is a resume.

        Writes nothing; raises :class:`~eeso.scenario.ScenarioError` on a mismatch.
        ``backend`` (when given) must be the one recorded in the manifest.
        """
        if self.out.exists() and not self.out.is_dir():
            raise ScenarioError(f"out: {self.out} exists and is not a directory")
        manifest = self.out / MANIFEST
        if not manifest.exists():
            if self.out.exists() and any(not p.name.startswith(".") for p in self.out.iterdir()):
                raise ScenarioError(
                    f"out: {self.out} is not empty and holds no {MANIFEST}: not an eeso "
                    "sweep folder; give a new or empty folder"
                )
            return False
        try:
            info = json.loads(_text(manifest))
        except (OSError, json.JSONDecodeError) as err:
            raise ScenarioError(f"out: {manifest} is unreadable: {err}") from None
        if info.get("sweep_digest") != sweep.digest:
            first = info.get("sweep_file", "another sweep file")
            raise ScenarioError(
                f"out: {self.out} holds results of a different sweep (the sweep file or its "
                f"base scenario changed since the first run from {first}); refusing to mix "
                "them: give a new out folder, or restore the original sweep file"
            )
        first_backend = info.get("backend")
        if backend is not None and first_backend is not None and backend != first_backend:
            raise ScenarioError(
                f"backend: {self.out} was started with backend {first_backend!r}; "
                f"resume it with that backend (results of two engines are not "
                "mixed in one sweep), or give a new out folder"
            )
        return True

    def open(self, sweep: Sweep, backend: str | None = None) -> bool:
        """:meth:`check`, then create the folder and manifest if new; True if resuming."""
        resuming = self.check(sweep, backend)
        if not resuming:  # the manifest comes first: a folder holding anything else has one
            manifest = {
                "format": STORE_FORMAT,
                "sweep_digest": sweep.digest,
                "sweep_file": str(sweep.source) if sweep.source else None,
                "n_runs": sweep.n_runs,
                "columns": arrow_schema(sweep).names,
                "backend": backend,
                "digests": DIGESTS,
                "sweep": sweep.spec,
                "eeso_version": _version(),
            }
            _write_bytes(self.out / MANIFEST, (json.dumps(manifest, indent=2) + "\n").encode())
        if sweep.source is not None and not (self.out / "sweep.toml").exists():
            _write_bytes(self.out / "sweep.toml", read_input(sweep.source, "sweep file"))
        self.results.mkdir(parents=True, exist_ok=True)
        for stale in self.results.glob(".*.tmp"):
            stale.unlink(missing_ok=True)
        self.session = 1 + sum(1 for e in self.read_log() if e.get("event") == "start")
        return resuming

    @contextmanager
    def lock(self) -> Iterator[None]:
        """Hold a lock on the folder ``OUT`` itself so two sweeps never write it at once.

        The lock is on the folder (no lock file is left behind), and the kernel drops it
        when the holder dies, even by SIGKILL. (POSIX only; a no-op where ``fcntl`` is
        missing.)
        """
        try:
            import fcntl
        except ImportError:  # pragma: no cover - Windows
            yield
            return
        self.out.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.out, os.O_RDONLY)
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                raise ScenarioError(
                    f"out: another eeso sweep is writing to {self.out}; wait for it to end"
                ) from None
            old = self.out / ".lock"  # the empty lock file of earlier versions
            if old.is_file() and old.stat().st_size == 0:
                old.unlink(missing_ok=True)
            try:
                yield
            finally:
                fcntl.flock(fd, fcntl.LOCK_UN)
        finally:
            os.close(fd)

    # -- chunks ------------------------------------------------------------------------
    def chunk_files(self) -> list[Path]:
        """The chunk files in the results folder, sorted by name."""
        return sorted(self.results.glob("part-*.parquet")) if self.results.exists() else []

    def done_run_ids(self, n_runs: int | None = None) -> NDArray[np.int64]:
        """Run ids of every chunk file that passes its checks; the others are set aside.

        See :meth:`verify`; the files set aside, with the reason, are in :attr:`set_aside`.
        """
        ids, problems = self.verify(n_runs)
        for path, why in problems:
            target = _free_name(path.with_name(f".{path.name}.{why.split(':')[0]}"))
            path.rename(target)
            self.set_aside.append(f"{path.name}: {why}; set aside as {target.name}, rerun")
        return ids

    def verify(self, n_runs: int | None = None) -> tuple[NDArray[np.int64], list[tuple[Path, str]]]:
        """Check every chunk file, changing nothing.

        Returns the run ids of the good ones and ``(file, why)`` for the others.

        A file fails when it has no recorded digest (``foreign``: copied in, or written by
        another folder), when its sha256 differs from the recorded one (``corrupt``), when
        it cannot be read (``unreadable``), or when its run ids repeat another file's, its
        own, or fall outside ``0..n_runs-1`` (``duplicate``). A folder of the first format
        (no ``digests.jsonl``) is checked for duplicates only.
        """
        ledger = self._ledger()
        legacy = ledger is None
        taken = np.zeros(n_runs or 0, dtype=bool)  # run ids held by the good files so far
        good: list[NDArray[np.int64]] = []
        problems: list[tuple[Path, str]] = []
        for path in self.chunk_files():
            entry = None if legacy else (ledger or {}).get(path.name)
            if not legacy and entry is None:
                problems.append((path, "foreign: no digest recorded for it in " + DIGESTS))
                continue
            if entry is not None and file_sha256(path) != entry.get("sha256"):
                problems.append((path, "corrupt: its content does not match its sha256"))
                continue
            try:
                ids = pq.read_table(path, columns=["run_id"])["run_id"].to_numpy()
            except (OSError, pa.ArrowException):
                problems.append((path, "unreadable: not a Parquet file of this sweep"))
                continue
            ids = ids.astype(np.int64)
            rows = entry.get("rows", ids.size) if entry is not None else ids.size
            outside = ids.size and (ids.min() < 0 or (n_runs is not None and ids.max() >= n_runs))
            if outside or rows != ids.size:
                problems.append((path, "foreign: its run ids or row count are not this sweep's"))
                continue
            if ids.size and ids.max() >= taken.size:
                taken = np.concatenate([taken, np.zeros(int(ids.max()) + 1 - taken.size, bool)])
            if np.unique(ids).size != ids.size or taken[ids].any():
                problems.append((path, "duplicate: it repeats run ids held by another file"))
                continue
            taken[ids] = True
            good.append(ids)
        if not good:
            return np.zeros(0, dtype=np.int64), problems
        return np.concatenate(good), problems

    def _ledger(self) -> dict[str, dict[str, Any]] | None:
        """File name -> its last digest line; None for a first-format folder without one."""
        path = self.out / DIGESTS
        if not path.exists():
            manifest = self.out / MANIFEST
            try:
                fmt = json.loads(_text(manifest)).get("format", 1)
            except (OSError, json.JSONDecodeError):
                fmt = STORE_FORMAT
            return None if fmt < 2 else {}
        out: dict[str, dict[str, Any]] = {}
        for text in _text(path).splitlines():
            try:
                entry = json.loads(text)
            except json.JSONDecodeError:
                continue  # a line cut by a crash: its file (if any) fails as foreign
            if isinstance(entry, dict) and "file" in entry:
                out[str(entry["file"])] = entry
        return out

    def write_chunk(self, table: pa.Table) -> Path:
        """Write one chunk atomically as ``results/part-<first>-<last>.parquet``."""
        ids = table["run_id"].to_numpy()
        path = self.results / f"part-{int(ids[0]):010d}-{int(ids[-1]):010d}.parquet"
        tmp = self.results / f".{path.name}.{os.getpid()}.tmp"
        with _renamed(tmp, path):
            pq.write_table(table, tmp)
            with tmp.open("rb") as f:
                os.fsync(f.fileno())
            entry = {
                "file": path.name,
                "sha256": file_sha256(tmp),
                "rows": table.num_rows,
                "first_run_id": int(ids[0]),
                "last_run_id": int(ids[-1]),
            }
            with (self.out / DIGESTS).open("a") as f:  # recorded before the file appears
                f.write(json.dumps(entry) + "\n")
                f.flush()
                os.fsync(f.fileno())
        fsync_dir(self.results)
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
        for text in _text(path).splitlines():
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
    store = SweepStore(out)
    _, problems = store.verify()
    if problems:
        listed = "; ".join(f"{p.name}: {why}" for p, why in problems)
        raise ValueError(
            f"{store.results} holds chunk files that fail their checks ({listed}); rerun the "
            "sweep on this folder to set them aside and compute their runs again"
        )
    files = store.chunk_files()
    if not files:
        return pd.DataFrame()
    table = pa.concat_tables([pq.read_table(p) for p in files])
    df = table.to_pandas()
    return df.sort_values("run_id", kind="stable").reset_index(drop=True)


@contextmanager
def _renamed(tmp: Path, path: Path) -> Iterator[None]:
    """Rename ``tmp`` to ``path`` after the block that writes it; remove ``tmp`` if it fails."""
    try:
        yield
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _write_bytes(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with _renamed(tmp, path), tmp.open("wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())


def _free_name(path: Path) -> Path:
    """``path``, or ``path-2``, ``path-3``, ... : the first name not taken."""
    candidate, k = path, 1
    while candidate.exists():
        k += 1
        candidate = path.with_name(f"{path.name}-{k}")
    return candidate


def _version() -> str:
    from eeso._version import __version__

    return __version__


def _text(path: Path) -> str:
    """A bookkeeping file of the folder through the one reader (a pipe in its place is refused)."""
    try:
        return read_text(path, "sweep folder file", MAX_CSV_BYTES)
    except InputError as err:
        raise ScenarioError(f"out: {err}") from None


__all__ = [
    "META_COLUMNS",
    "SweepStore",
    "arrow_schema",
    "chunk_table",
    "load_results",
    "runs_table",
]
