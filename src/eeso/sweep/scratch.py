"""The private temporary folder of an embedded Dask cluster, and what killed runs left.

:func:`scratch_folder` makes ``eeso-dask-<pid>-*`` in the temp folder for the cluster's
scratch space and points the worker processes' own temporary folders (multiprocessing's
``pymp-*``) into it; this process's ``pymp-*`` folder is listed in it
(:func:`record_own_temp`). Normally all of it is removed when the sweep ends. A run killed
by SIGKILL cannot clean up, so each new start first removes the ``eeso-dask-<pid>-*``
folders whose process ``<pid>`` is dead, with the ``pymp-*`` folders they list
(:func:`clean_stale`); a folder of a live process, or one without a pid, is left alone.
"""

from __future__ import annotations

import multiprocessing
import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from eeso._io import pid_alive as alive

PREFIX = "eeso-dask-"
#: File in the scratch folder naming this process's multiprocessing temp folder.
OWNED = "pymp-folders.txt"


def _owner(name: str) -> int | None:
    """The pid in ``eeso-dask-<pid>-...``, or None (another naming)."""
    head = name[len(PREFIX) :].split("-", 1)[0]
    return int(head) if name.startswith(PREFIX) and head.isdigit() else None


def clean_stale(root: str | Path | None = None) -> list[Path]:
    """Remove the ``eeso-dask-<pid>-*`` folders of dead processes; return what was removed.

    They are looked for in ``root`` (default the temp folder); the ``pymp-*`` folders they
    list go too.
    """
    top = Path(root if root is not None else tempfile.gettempdir())
    removed: list[Path] = []
    for folder in sorted(top.glob(PREFIX + "*")):
        pid = _owner(folder.name)
        if pid is None or pid == os.getpid() or alive(pid) or not folder.is_dir():
            continue
        try:
            listed = (folder / OWNED).read_text().split("\n")
        except OSError:
            listed = []
        for line in listed:
            p = Path(line.strip())
            if line.strip() and p.parent == top and p.name.startswith("pymp-") and p.is_dir():
                shutil.rmtree(p, ignore_errors=True)
                removed.append(p)
        shutil.rmtree(folder, ignore_errors=True)
        removed.append(folder)
    return removed


def record_own_temp(folder: str | Path) -> None:
    """List this process's multiprocessing temp folder (``pymp-*``), if any, in ``folder``.

    A later start can then remove it should this process be killed.
    """
    own = multiprocessing.current_process()._config.get("tempdir")  # type: ignore[attr-defined]
    if own:
        with open(Path(folder) / OWNED, "a") as f:
            f.write(f"{own}\n")


@contextmanager
def scratch_folder() -> Iterator[str]:
    """A fresh ``eeso-dask-<pid>-*`` folder (stale ones cleaned first), removed at the end.

    While it exists, ``TMPDIR`` names it, so worker processes started meanwhile keep their
    temporary folders inside it.
    """
    clean_stale()
    folder = tempfile.mkdtemp(prefix=f"{PREFIX}{os.getpid()}-")
    before = os.environ.get("TMPDIR")
    os.environ["TMPDIR"] = folder
    try:
        yield folder
    finally:
        if before is None:
            os.environ.pop("TMPDIR", None)
        else:
            os.environ["TMPDIR"] = before
        shutil.rmtree(folder, ignore_errors=True)


__all__ = ["OWNED", "PREFIX", "alive", "clean_stale", "record_own_temp", "scratch_folder"]
