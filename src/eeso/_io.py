"""Atomic file writes (a finished output appears whole or not at all) and JSON-ready values.

Used by every layer that writes files (the reproduction, the sweep summary, the CLI), so it
sits below all of them.
"""

from __future__ import annotations

import errno
import math
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np


class OutputError(OSError):
    """An output could not be written (full disk, no permission); the CLI exits 1 with one line."""


def write_atomic(path: Path, write: Callable[[Path], None]) -> None:
    """Write through a temporary file in the same folder, then rename into place.

    Parameters
    ----------
    path : Path
        The file to write (its folder is created if needed).
    write : callable
        ``write(tmp)`` writes the whole content to the temporary path ``tmp``.

    Raises
    ------
    OutputError
        A full disk or a refused write, naming the file; the temporary file is removed
        whatever happens, so no partial output remains.

    Examples
    --------
    >>> import tempfile
    >>> folder = Path(tempfile.mkdtemp())
    >>> write_atomic(folder / "a.txt", lambda p: None if p.write_text("hi") else None)
    >>> (folder / "a.txt").read_text(), [p.name for p in folder.iterdir()]
    ('hi', ['a.txt'])
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=temp_prefix(path), suffix=".tmp")
    except OSError as err:
        raise OutputError(_os_message(err, path)) from None
    os.close(fd)
    try:
        write(Path(tmp))
        os.chmod(tmp, 0o644)  # mkstemp creates owner-only files
        os.replace(tmp, path)
    except OSError as err:
        Path(tmp).unlink(missing_ok=True)
        raise OutputError(_os_message(err, path)) from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def temp_prefix(path: Path) -> str:
    """Prefix of this process's temporary files for ``path``: ``.NAME.eesoPID.``.

    The process id lets the next run tell a killed run's leftovers from a live run's files.
    """
    return f".{Path(path).name}.eeso{os.getpid()}."


def write_text(path: Path, text: str) -> None:
    """:func:`write_atomic` of a UTF-8 text."""
    write_atomic(path, lambda p: None if p.write_text(text, encoding="utf-8") else None)


def json_ready(obj: Any) -> Any:
    """``obj`` as plain JSON values: NumPy scalars as Python ones, non-finite floats as None.

    Parameters
    ----------
    obj : Any
        A value, or dicts, lists and tuples of values (nested to any depth).

    Returns
    -------
    Any
        The same structure (tuples become lists) that ``json.dumps(..., allow_nan=False)``
        accepts wherever ``obj`` holds only numbers, strings, booleans and None.

    Examples
    --------
    >>> json_ready({"a": np.float64("nan"), "b": (np.int64(2), np.bool_(True), float("inf"))})
    {'a': None, 'b': [2, True, None]}
    """
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: json_ready(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_ready(v) for v in obj]
    return obj


def _os_message(err: OSError, path: Path) -> str:
    if err.errno in (errno.ENOSPC, errno.EDQUOT):
        return f"no space left on the device writing {path}; free some space and rerun"
    return f"cannot write {path}: {err.strerror or err}"


__all__ = ["OutputError", "json_ready", "temp_prefix", "write_atomic", "write_text"]
