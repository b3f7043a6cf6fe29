"""Progress reporting for every long command: a live bar on a terminal, plain lines elsewhere.

On a terminal (``stream.isatty()``) a rich bar is drawn and refreshed by rich itself, when
rich is installed (``pip install "eeso[all]"``; the core install leaves it out). On
anything else, or without rich, (CI logs, pipes, notebooks) a heartbeat thread prints one plain line at
least every ``interval`` seconds, even while one long step runs::

    eeso sweep: 120/1000 runs (12 %), elapsed 0:00:04, ETA 0:00:29 - chunk done

The ETA is time-based: elapsed time x (work left / work done), with the work counted in
the caller's units (runs, frames, or steps weighted by their expected cost), so a slow
last step does not show ``0:00:00`` while it runs.
"""

from __future__ import annotations

import os
import sys
import threading
import time
from collections.abc import Callable
from typing import Any, TextIO

DEFAULT_INTERVAL = 2.0
#: the one line a command prints when it is about to compile the engine (a cold disk cache)
COMPILE_NOTICE = (
    "{what}: compiling the simulation engine (only after an install or an upgrade: about "
    "5 s for each method on a quiet 2-core machine, about 8 s more for a batch of over 32 "
    "robots; the machine code is then cached on disk)"
)
_notice_shown = False


def engine_cache_cold() -> bool:
    """Whether the compiled engine has no machine code on disk for this eeso and Numba yet.

    The compiled functions are cached under names carrying a stamp of the kernel sources
    (:data:`eeso.sim.compiled.STAMP`); no cached index with the stamp means the next
    simulation compiles. Any doubt (no Numba, another cache layout) answers ``False``.
    """
    try:
        from eeso.sim import compiled

        folder = compiled.sin_array._cache._cache_path
        stamp = compiled.STAMP
        return not any(stamp in n and n.endswith(".nbi") for n in os.listdir(folder))
    except Exception:  # noqa: BLE001 - a notice is never worth a failure
        return False


def compile_notice(what: str, stream: TextIO | None = None) -> bool:
    """Print :data:`COMPILE_NOTICE` once per process if the running command will compile.

    The command is read from click's current context: a ``--backend`` of ``auto`` or
    ``numba`` and no ``--no-progress``. Returns whether the line was printed.
    """
    global _notice_shown
    if _notice_shown:
        return False
    import click

    ctx = click.get_current_context(silent=True)
    params = ctx.params if ctx is not None else {}
    if params.get("backend") not in ("auto", "numba") or params.get("no_progress"):
        return False
    if not engine_cache_cold():
        return False
    _notice_shown = True
    print(COMPILE_NOTICE.format(what=what), file=stream or sys.stderr, flush=True)
    return True


def _seconds(variable: str, default: float, given: float | None) -> float:
    """``given``, else the environment variable ``variable`` (seconds >= 0), else ``default``."""
    if given is not None:
        return float(given)
    text = os.environ.get(variable)
    try:
        value = float(text) if text is not None else default
    except ValueError:
        value = default
    return value if value >= 0.0 else default


def clock_text(seconds: float | None) -> str:
    """``h:mm:ss`` (``"?"`` for an unknown duration).

    Examples
    --------
    >>> clock_text(3725.2)
    '1:02:05'
    >>> clock_text(None)
    '?'
    """
    if seconds is None or seconds != seconds or seconds < 0:
        return "?"
    s = int(round(seconds))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"


def eta_seconds(elapsed: float, done: float, total: float) -> float | None:
    """Time left from the rate so far: ``elapsed * (total - done) / done`` (``None`` before any work).

    Examples
    --------
    >>> eta_seconds(10.0, 25.0, 100.0)
    30.0
    >>> eta_seconds(1.0, 0.0, 100.0) is None
    True
    """
    if done <= 0 or total <= 0:
        return None
    return max(0.0, elapsed * (total - done) / done)


class Progress:
    """Progress of one command: ``with Progress("eeso sweep", 1000, unit="runs") as p: p.update(10)``.

    Parameters
    ----------
    what : str
        What is running, the start of every line (``"eeso sweep"``).
    total : float
        Total work, in ``unit``.
    unit : str
        Name of the work unit (``"runs"``, ``"frames"``, ``"steps"``).
    enabled : bool
        ``False`` prints nothing (``--no-progress``, ``--json``).
    stream : TextIO or None
        Where to report; default ``sys.stderr``.
    interval : float, optional
        Seconds between the plain lines when ``stream`` is not a terminal; default the
        environment variable ``EESO_PROGRESS_INTERVAL``, else 2.
    live : bool or None
        Force the live bar (``True``) or the plain lines (``False``); default
        ``stream.isatty()``.
    delay : float, optional
        Seconds before the first plain line: a command done sooner prints none; default
        ``EESO_PROGRESS_DELAY``, else 1.

    Examples
    --------
    >>> import io
    >>> buf = io.StringIO()
    >>> with Progress("demo", 4, unit="runs", stream=buf, interval=60, delay=0) as p:
    ...     p.update(4, label="all done")
    >>> buf.getvalue().splitlines()[-1].startswith("demo: 4/4 runs (100 %)")
    True
    """

    def __init__(
        self,
        what: str,
        total: float,
        *,
        unit: str = "steps",
        enabled: bool = True,
        stream: TextIO | None = None,
        interval: float | None = None,
        live: bool | None = None,
        delay: float | None = None,
    ) -> None:
        self.what, self.total, self.unit = what, float(total), unit
        self.enabled = enabled
        self.stream = stream if stream is not None else sys.stderr
        self.interval = _seconds("EESO_PROGRESS_INTERVAL", DEFAULT_INTERVAL, interval)
        self.delay = _seconds("EESO_PROGRESS_DELAY", 1.0, delay)
        self._printed = False
        self.live = (bool(self.stream.isatty()) if live is None else live) and _has_rich()
        self.done = 0.0
        self.label = ""
        self._t0 = time.monotonic()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._bar: Any = None
        self._task: Any = None
        self._last_line = ""

    # -- lifecycle -------------------------------------------------------------------------
    def __enter__(self) -> Progress:
        compile_notice(self.what, self.stream)
        self._t0 = time.monotonic()
        if not self.enabled:
            return self
        if self.live:
            self._start_bar()
        else:
            self._thread = threading.Thread(target=self._beat, name="eeso-progress", daemon=True)
            self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close(finished=exc[0] is None)

    def close(self, finished: bool = True) -> None:
        """Stop the bar or the heartbeat; a finished run prints its last line."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
            self._thread = None
            if finished and self._printed:
                self._emit(force=True)
        if self._bar is not None:
            self._bar.stop()
            self._bar = None

    # -- reporting -------------------------------------------------------------------------
    def update(self, done: float, total: float | None = None, label: str | None = None) -> None:
        """Set the work done so far (and optionally the total and what runs now)."""
        with self._lock:
            self.done = float(done)
            if total is not None:
                self.total = float(total)
            if label is not None:
                self.label = label
        if self._bar is not None:
            self._bar.update(
                self._task, completed=self.done, total=self.total, label=self.label or ""
            )

    def advance(self, amount: float = 1.0, label: str | None = None) -> None:
        """Add ``amount`` to the work done."""
        self.update(self.done + amount, label=label)

    def callback(self) -> Callable[..., None]:
        """``progress(done, total, label="")``: the signature the library functions call."""

        def progress(done: float, total: float | None = None, label: str = "") -> None:
            self.update(done, total, label or None)

        return progress

    def line(self) -> str:
        """The plain status line: what, done/total, percentage, elapsed, ETA, current step."""
        with self._lock:
            done, total, label = self.done, self.total, self.label
        elapsed = time.monotonic() - self._t0
        pct = 100.0 * done / total if total > 0 else 0.0
        amount = f"{pct:.0f} %" if self.unit == "%" else f"{done:.0f}/{total:.0f} {self.unit}"
        if self.unit != "%":
            amount += f" ({pct:.0f} %)"
        text = (
            f"{self.what}: {amount}, elapsed {clock_text(elapsed)}, "
            f"ETA {clock_text(eta_seconds(elapsed, done, total))}"
        )
        return f"{text} - {label}" if label else text

    def _emit(self, force: bool = False) -> None:
        text = self.line()
        if force or text != self._last_line:
            self._last_line = text
            self._printed = True
            print(text, file=self.stream, flush=True)

    def _beat(self) -> None:
        if self._stop.wait(self.delay):
            return
        self._emit(force=True)
        while not self._stop.wait(self.interval):
            self._emit(force=True)

    def _start_bar(self) -> None:
        from rich.console import Console
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )
        from rich.progress import Progress as RichProgress

        self._bar = RichProgress(
            TextColumn(self.what),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn(self.unit),
            TimeElapsedColumn(),
            TextColumn("ETA"),
            TimeRemainingColumn(),
            TextColumn("{task.fields[label]}"),
            console=Console(file=self.stream),
            transient=False,
        )
        self._bar.start()
        self._task = self._bar.add_task(self.what, total=self.total, label="")


def _has_rich() -> bool:
    """Whether rich (the live bar's library, an optional dependency) is installed."""
    import importlib.util

    return importlib.util.find_spec("rich") is not None


__all__ = [
    "COMPILE_NOTICE",
    "DEFAULT_INTERVAL",
    "Progress",
    "clock_text",
    "compile_notice",
    "engine_cache_cold",
    "eta_seconds",
]
