"""Reading input files, atomic file writes and JSON-ready values.

Every file eeso reads (scenario, suite, sweep, CSV reference) goes through :func:`read_input`:
regular files only (a folder, a device such as ``/dev/zero`` or a named pipe is refused
without reading or waiting), at most a documented size, UTF-8 errors named with the byte
and offset; :func:`read_toml_file` also bounds the nesting depth. Every output goes through
:func:`write_atomic` (a finished output appears whole or not at all); :func:`os_reason`
words an ``OSError`` for a one-line message (a symbolic link loop named as such).

Used by every layer that reads or writes files (the scenario loader, the sweep, the CLI),
so it sits below all of them.
"""

from __future__ import annotations

import errno
import math
import os
import re
import stat
import tempfile
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

MAX_TOML_BYTES = 16 * 2**20
"""Largest TOML file eeso reads (scenario, suite, sweep): 16 MiB, about 100 times a
1000-case suite."""
MAX_CSV_BYTES = 256 * 2**20
"""Largest CSV reference eeso reads: 256 MiB, room for the 10^6 samples a reference may have."""
MAX_DEPTH = 32
"""Deepest nesting of tables and arrays in a TOML file (a scenario needs 4)."""
MAX_WORD = 200
"""Longest word a message shows whole (:func:`clip_message`)."""


class OutputError(OSError):
    """An output could not be written (full disk, no permission); the CLI exits 1 with one line."""


class InputError(ValueError):
    """An input file was refused (missing, not a regular file, too big, not UTF-8, not TOML)."""


def read_input(path: str | Path, what: str, max_bytes: int = MAX_TOML_BYTES) -> bytes:
    """The bytes of the regular file ``path``, at most ``max_bytes`` of them.

    The file is opened without blocking and checked before anything is read, so a folder,
    a device (``/dev/zero``), a named pipe or a socket is refused at once.

    Parameters
    ----------
    path : str or Path
        The file.
    what : str
        Its role, for messages (``"scenario file"``).
    max_bytes : int
        The size limit.

    Raises
    ------
    InputError
        One line naming ``what``, the path and the reason.

    Examples
    --------
    >>> read_input("/dev/zero", "scenario file")
    Traceback (most recent call last):
    ...
    eeso._io.InputError: scenario file /dev/zero is not a regular file (a character device); give a file
    """
    p = Path(path)
    try:
        fd = os.open(p, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise InputError(f"{what} not found: {p}") from None
    except OSError as err:
        raise InputError(f"{what} {p} cannot be read: {os_reason(err)}") from None
    try:
        mode = os.fstat(fd).st_mode
        if stat.S_ISDIR(mode):
            raise InputError(f"{what} {p} is a directory; give a file")
        if not stat.S_ISREG(mode):
            raise InputError(f"{what} {p} is not a regular file ({_kind(mode)}); give a file")
        chunks, size = [], 0
        while size <= max_bytes:  # the size stat reports may be wrong (/proc) or change
            chunk = os.read(fd, min(1 << 20, max_bytes + 1 - size))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
    except OSError as err:
        raise InputError(f"{what} {p} cannot be read: {os_reason(err)}") from None
    finally:
        os.close(fd)
    if size > max_bytes:
        raise InputError(
            f"{what} {p} is larger than the {human_size(max_bytes)} eeso reads; give a smaller file"
        )
    return b"".join(chunks)


def read_text(path: str | Path, what: str, max_bytes: int = MAX_TOML_BYTES) -> str:
    r""":func:`read_input` decoded as UTF-8; a decoding error names the byte and its offset.

    Examples
    --------
    >>> import tempfile
    >>> p = Path(tempfile.mkdtemp()) / "s.toml"
    >>> _ = p.write_bytes(b"# r\xe9glage")
    >>> read_text(p, "scenario file")
    Traceback (most recent call last):
    ...
    eeso._io.InputError: scenario file ... is not UTF-8 text (byte 0xe9 at offset 3); save it as UTF-8
    """
    raw = read_input(path, what, max_bytes)
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise InputError(
            f"{what} {path} is not UTF-8 text (byte 0x{raw[err.start]:02x} at offset "
            f"{err.start}); save it as UTF-8"
        ) from None


def parse_toml(text: str, where: str) -> dict[str, Any]:
    """``text`` parsed as TOML, its tables and arrays nested at most :data:`MAX_DEPTH` deep.

    ``where`` names the text in messages (``"scenario file s.toml"``, ``"--set value"``).

    Examples
    --------
    >>> parse_toml("x = " + "[" * 40 + "]" * 40, "scenario file s.toml")
    Traceback (most recent call last):
    ...
    eeso._io.InputError: scenario file s.toml nests tables or arrays more than 32 deep
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise InputError(f"{where} is not valid TOML: {err}") from None
    except RecursionError:  # deeper than the parser's own recursion allows
        data = None
    if data is None or _deeper_than(data, MAX_DEPTH):
        raise InputError(f"{where} nests tables or arrays more than {MAX_DEPTH} deep")
    return data


def read_toml_file(path: str | Path, what: str) -> tuple[dict[str, Any], str]:
    """The TOML file ``path`` (:func:`read_text`, :func:`parse_toml`) and its text."""
    text = read_text(path, what, MAX_TOML_BYTES)
    return parse_toml(text, f"{what} {path}"), text


def _deeper_than(node: Any, limit: int) -> bool:
    stack = [(node, 0)]
    while stack:
        item, depth = stack.pop()
        if isinstance(item, dict | list):
            if depth >= limit:
                return True
            stack.extend(
                (v, depth + 1) for v in (item.values() if isinstance(item, dict) else item)
            )
    return False


def _kind(mode: int) -> str:
    for test, name in ((stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISFIFO, "a named pipe"), (stat.S_ISSOCK, "a socket")):  # fmt: skip
        if test(mode):
            return name
    return "not a file"


def human_size(n: float) -> str:
    """``n`` bytes for a message, in binary units: ``"16 MiB"``."""
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024:
            return f"{n:.3g} {unit}"
        n /= 1024
    return f"{n:.3g} TiB"


_LONG_WORD = re.compile(r"\S{" + str(MAX_WORD + 1) + ",}")


def clip_message(text: str) -> str:
    """``text`` with every word longer than :data:`MAX_WORD` characters cut in the middle.

    A message that quotes a value (a 100 kB key or string) stays readable.

    Examples
    --------
    >>> clip_message("robot." + "a" * 500 + ": unknown key")
    'robot.aaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaa...aaaaaaaaaa (506 characters): unknown key'
    """

    def cut(m: re.Match[str]) -> str:
        word = m.group(0)
        tail = ":" if word.endswith(":") else ""
        word = word.removesuffix(tail)
        return f"{word[:60]}...{word[-10:]} ({len(word)} characters){tail}"

    return _LONG_WORD.sub(cut, text)


def os_reason(err: OSError) -> str:
    """Why an ``OSError`` happened, in words; a symbolic link loop is named as such.

    Examples
    --------
    >>> os_reason(OSError(errno.ELOOP, "Too many levels of symbolic links"))
    'a symbolic link loop (a link that points back to itself)'
    """
    if err.errno == errno.ELOOP:
        return "a symbolic link loop (a link that points back to itself)"
    return str(err.strerror or err)


def file_sha256(path: Path) -> str:
    """The sha256 of the file ``path`` (hex), read in blocks of 1 MiB."""
    import hashlib

    h = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def fsync_dir(folder: Path) -> None:
    """Flush a folder's entries (a rename into it) to disk; a file system without it is fine."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def pid_alive(pid: int) -> bool:
    """Whether a process ``pid`` exists (one of another user counts as alive)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # PermissionError: another user's process
        return True
    return True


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
    return f"cannot write {path}: {os_reason(err)}"


def output_message(err: OSError) -> str:
    """One line for an ``OSError`` raised while writing an output: the path and the reason."""
    if isinstance(err, OutputError):
        return str(err)
    where = err.filename if err.filename is not None else "the output"
    if err.errno in (errno.ENOSPC, errno.EDQUOT):
        return f"no space left on the device writing {where}; free some space and rerun"
    return f"cannot write {where}: {write_reason(err)}"


def write_reason(err: OSError) -> str:
    """:func:`os_reason` of a failed write; "file exists" on a broken link says why.

    Making a folder where a symbolic link loop or a link to nothing stands fails with
    ``FileExistsError``: the link is looked at to name the real cause.
    """
    if isinstance(err, FileExistsError) and err.filename is not None:
        try:
            os.stat(err.filename)
        except OSError as again:
            if again.errno == errno.ELOOP:
                return os_reason(again)
            return f"it is a symbolic link to nothing ({os_reason(again)})"
    return os_reason(err)


__all__ = [
    "MAX_CSV_BYTES",
    "MAX_DEPTH",
    "MAX_TOML_BYTES",
    "MAX_WORD",
    "InputError",
    "OutputError",
    "clip_message",
    "fsync_dir",
    "human_size",
    "json_ready",
    "os_reason",
    "output_message",
    "parse_toml",
    "pid_alive",
    "read_input",
    "read_text",
    "read_toml_file",
    "temp_prefix",
    "write_reason",
    "write_atomic",
    "write_text",
]
