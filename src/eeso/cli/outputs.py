"""The ``--out`` folder of a command: staged writes, no overwriting of foreign files, cleanup.

Every command writes its files into a hidden staging folder ``OUT/.eeso-staging-PID`` and
moves them into ``OUT`` only when the whole command has succeeded, with SIGINT and
SIGTERM held back during the move: an interrupted or failed command leaves no partial
output. ``OUT/.eeso-written.json`` lists the files eeso wrote there (name and size); a
file of another name or size is not overwritten unless ``--force``. Leftovers of a killed
run (staging folders and temporary files of a dead process) are removed on the next run.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path

from eeso._io import os_reason, output_message, pid_alive, read_text
from eeso.cli.common import OutputError, fail

LEDGER = ".eeso-written.json"
STAGING_PREFIX = ".eeso-staging-"
_TEMP = re.compile(r"^\..+\.eeso(\d+)\..*\.tmp$")


def clean_stale(folder: Path) -> list[Path]:
    """Remove staging folders and temporary files of dead eeso processes under ``folder``.

    Returns the removed paths. Files of live processes (another eeso writing there now)
    and every other file are left alone.
    """
    removed: list[Path] = []
    if not folder.is_dir():
        return removed
    subs = [p for p in folder.iterdir() if p.is_dir() and not p.is_symlink()]
    for sub in (folder, *(p for p in subs if not p.name.startswith(STAGING_PREFIX))):
        for p in list(sub.iterdir()):
            if sub is folder and p.name.startswith(STAGING_PREFIX) and p.is_dir():
                pid = p.name[len(STAGING_PREFIX) :]
                if pid.isdigit() and not pid_alive(int(pid)):
                    shutil.rmtree(p, ignore_errors=True)
                    removed.append(p)
                continue
            m = _TEMP.match(p.name)
            if m and p.is_file() and not pid_alive(int(m.group(1))):
                p.unlink(missing_ok=True)
                removed.append(p)
    return removed


class OutFolder:
    """The ``--out`` folder of one command (see the module docstring).

    Parameters
    ----------
    path : str or Path
        The folder (created on commit).
    option : str
        The option as the user typed it, for messages (``"--out"``).
    force : bool
        Overwrite files that eeso did not write.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> out = OutFolder(pathlib.Path(tempfile.mkdtemp()) / "o")
    >>> with out.staging() as stage:
    ...     _ = (stage / "a.txt").write_text("x")
    >>> sorted(p.name for p in out.path.iterdir())
    ['.eeso-written.json', 'a.txt']
    """

    def __init__(self, path: str | Path, *, option: str = "--out", force: bool = False) -> None:
        self.path = Path(path)
        self.option = option
        self.force = force
        if str(path).strip() == "":
            fail(f"{option}: expected a folder name; got ''")
        if self.path.exists() and not self.path.is_dir():
            fail(f"{option}: {path} exists and is not a directory")
        clean_stale(self.path)

    def _ledger(self) -> dict[str, int]:
        try:
            data = json.loads(read_text(self.path / LEDGER, "ledger", 2**24))
            return {str(k): int(v) for k, v in data.get("files", {}).items()}
        except (OSError, ValueError, AttributeError):
            return {}

    def check(self, names: Iterable[str]) -> None:
        """Exit 2 if any of ``names`` (relative paths) exists and eeso did not write it."""
        if self.force:
            return
        ledger = self._ledger()
        for name in names:
            target = self.path / name
            if target.is_dir() and not target.is_symlink():
                fail(f"{self.option}: {target} is a folder where eeso writes a file")
            if target.exists() and ledger.get(name) != target.stat().st_size:
                fail(
                    f"{self.option}: {target} exists and was not written by eeso; "
                    "pass --force to overwrite it or choose another folder"
                )

    def check_space(self, need: int, what: str, advice: str) -> None:
        """Exit 2 if ``need`` bytes exceed the free space of the disk under :attr:`path`.

        ``need`` is the estimate of ``what``; the disk is that of the nearest existing
        folder of :attr:`path`; ``advice`` says what to change.
        """
        where = self.path.absolute()
        while not where.exists() and where != where.parent:
            where = where.parent
        try:
            free = shutil.disk_usage(where).free
        except OSError:
            return  # no figure to compare with: the write itself reports a full disk
        if need > free:
            fail(
                f"{self.option}: {what} may need {_size(need)}, and {where} has "
                f"{_size(free)} free; {advice}"
            )

    @contextmanager
    def staging(self) -> Iterator[Path]:
        """A fresh staging folder; its files move into :attr:`path` when the block succeeds.

        Any ``OSError`` of a write (a full disk, a read-only file system, a symbolic link
        loop in the path) is an :class:`~eeso.cli.common.OutputError` naming the path and
        the reason; the staging folder is removed, so no partial output remains.
        """
        created = not self.path.exists() and not self.path.is_symlink()
        stage = self.path / f"{STAGING_PREFIX}{os.getpid()}"
        try:
            self.path.mkdir(parents=True, exist_ok=True)
            shutil.rmtree(stage, ignore_errors=True)
            stage.mkdir()
        except OSError as err:
            raise OutputError(output_message(err)) from None
        try:
            yield stage
            self.commit(stage)
        except OutputError:
            raise
        except OSError as err:
            raise OutputError(output_message(err)) from None
        finally:
            shutil.rmtree(stage, ignore_errors=True)
            if created and self.path.is_dir() and not any(self.path.iterdir()):
                self.path.rmdir()  # a failed first run leaves no empty folder either

    def remove_own(self, names: Iterable[str]) -> list[Path]:
        """Remove those of ``names`` that eeso wrote here (ledger name and size).

        Such as the figures of an earlier ``--plot`` a run without it would leave beside new
        results; files of another size or name are left alone. Emptied subfolders go too.
        """
        ledger = self._ledger()
        removed = []
        for name in names:
            target = self.path / name
            if target.is_file() and ledger.get(name) == target.stat().st_size:
                target.unlink()
                removed.append(target)
                del ledger[name]
        if removed:
            for parent in {p.parent for p in removed} - {self.path}:
                if parent.is_dir() and not any(parent.iterdir()):
                    parent.rmdir()
            self._write_ledger(ledger)
        return removed

    def _write_ledger(self, ledger: dict[str, int]) -> None:
        """The ledger (name -> size of each file eeso wrote here), replaced in one rename."""
        tmp = self.path / f".{LEDGER}.eeso{os.getpid()}.ledger.tmp"
        tmp.write_text(json.dumps({"files": ledger}, indent=1, sort_keys=True) + "\n")
        os.replace(tmp, self.path / LEDGER)

    def commit(self, stage: Path) -> list[Path]:
        """Move every file of ``stage`` into :attr:`path` (signals held back meanwhile)."""
        files = sorted(p for p in stage.rglob("*") if p.is_file())
        names = [p.relative_to(stage).as_posix() for p in files]
        self.check(names)
        ledger = self._ledger()
        blocked = {signal.SIGINT, signal.SIGTERM}
        old = signal.pthread_sigmask(signal.SIG_BLOCK, blocked)
        try:
            for src, name in zip(files, names, strict=True):
                dest = self.path / name
                dest.parent.mkdir(parents=True, exist_ok=True)
                os.replace(src, dest)
                ledger[name] = dest.stat().st_size
            self._write_ledger(ledger)
        except OSError as err:
            raise OutputError(f"cannot write into {self.path}: {os_reason(err)}") from None
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)
        return [self.path / n for n in names]


def _size(n: float) -> str:
    """``n`` bytes for a message: ``"1.14 GB"``."""
    for unit in ("B", "kB", "MB"):
        if n < 1000:
            return f"{n:.3g} {unit}"
        n /= 1000
    return f"{n:.3g} GB"


__all__ = ["LEDGER", "STAGING_PREFIX", "OutFolder", "clean_stale"]
