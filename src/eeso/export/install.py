"""Put the generated files into a user's folder: all or none, never over a user's file.

:func:`install` writes ``eeso_controller.h`` and ``.c`` into a staging folder inside the
target folder, then moves both in, one rename right after the other (a failed second rename
puts the first file back as it was). A file already there is replaced only when it starts
with :data:`eeso.export.templates.MARKER` (eeso wrote it) or when ``force`` is given.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterable
from pathlib import Path

from eeso._io import fsync_dir
from eeso.export.codegen import CCode
from eeso.export.templates import MARKER


def is_generated(path: str | Path) -> bool:
    """Whether the file at ``path`` starts with the marker line of ``eeso export c``.

    A symbolic link is never taken for a generated file (replacing it would replace the
    link, not what it points to, and the user made it).
    """
    p = Path(path)
    if p.is_symlink() or not p.is_file():
        return False
    try:
        with open(p, "rb") as f:
            head = f.read(len(MARKER) + 2)
    except OSError:
        return False
    return head.split(b"\n", 1)[0].rstrip(b"\r") == MARKER.encode()


def check_folder(folder: str | Path, names: Iterable[str], *, force: bool = False) -> None:
    """``ValueError`` if ``folder`` cannot take the files ``names``.

    Refused: a ``folder`` that is a file; a name that is a folder; without ``force``, an
    existing file that eeso did not write (no marker line, see :func:`is_generated`).
    """
    out = Path(folder)
    if out.exists() and not out.is_dir():
        raise ValueError(f"folder: {out} exists and is not a directory")
    foreign = []
    for name in names:
        p = out / name
        if p.is_dir() and not p.is_symlink():
            raise ValueError(f"folder: {p} is a directory; it cannot be replaced by a file")
        if (p.exists() or p.is_symlink()) and not is_generated(p):
            foreign.append(name)
    if foreign and not force:
        raise ValueError(
            f"folder: {out} already holds {', '.join(foreign)}, not written by eeso export c "
            "(its first line is not the eeso marker); pass force=True to overwrite, or "
            "choose another folder"
        )


def install(code: CCode, folder: str | Path, *, force: bool = False) -> list[Path]:
    """Write the files of ``code`` into ``folder`` together; return their paths.

    Parameters
    ----------
    code : CCode
        The generated controller.
    folder : path
        Target folder (created if needed).
    force : bool
        Replace files that eeso did not write.

    Returns
    -------
    list of Path
        The files, header first.

    Raises
    ------
    ValueError
        See :func:`check_folder`; nothing is written then.
    OSError
        A write failed; the folder is left as it was.
    """
    out = Path(folder)
    check_folder(out, code.files, force=force)
    created = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=".eeso-export-", dir=out))
    moved: list[str] = []
    try:
        for name, text in code.files.items():
            with open(stage / name, "w", encoding="ascii", newline="\n") as f:
                f.write(text)
                f.flush()
                os.fsync(f.fileno())
            if (out / name).is_file() and not (out / name).is_symlink():
                shutil.copy2(out / name, stage / f"{name}.old")  # to put back on failure
        try:
            for name in code.files:
                os.replace(stage / name, out / name)
                moved.append(name)
        except OSError:
            for name in moved:  # put back what was there (or nothing)
                old = stage / f"{name}.old"
                if old.exists():
                    os.replace(old, out / name)
                else:
                    (out / name).unlink(missing_ok=True)
            raise
        fsync_dir(out)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        if created:
            shutil.rmtree(out, ignore_errors=True)
        raise
    shutil.rmtree(stage, ignore_errors=True)
    return [out / name for name in code.files]


__all__ = ["check_folder", "install", "is_generated"]
