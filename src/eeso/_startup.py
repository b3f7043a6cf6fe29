"""A clean end for Ctrl-C (or SIGTERM) while the ``eeso`` command is still starting up.

The command line turns SIGINT and SIGTERM into one line and exit 130 / 143
(:mod:`eeso.cli.signals`), but only once a command runs: before that, Python is still
importing NumPy, SciPy, pandas and eeso itself, and a Ctrl-C there would end in a
``KeyboardInterrupt`` traceback. :func:`install` (called first thing by ``eeso/__init__``)
covers that window, and only when this process *is* the ``eeso`` program (the ``eeso``
script or ``python -m eeso``): importing eeso as a library changes nothing.
"""

from __future__ import annotations

import os
import signal
import sys
from pathlib import Path
from types import FrameType, TracebackType

EXIT_SIGINT, EXIT_SIGTERM = 130, 143


class StartupInterrupted(KeyboardInterrupt):
    """SIGTERM while starting up (SIGINT raises a plain ``KeyboardInterrupt``)."""

    signum = signal.SIGTERM


def is_cli_process() -> bool:
    """Whether this process runs the ``eeso`` command (the script, or ``python -m eeso``)."""
    if Path(sys.argv[0]).name in ("eeso", "eeso.exe"):
        return True
    argv = list(getattr(sys, "orig_argv", []))
    return any(a == "-m" and b == "eeso" for a, b in zip(argv, argv[1:], strict=False))


def _terminate(signum: int, frame: FrameType | None) -> None:
    raise StartupInterrupted()


def _hook(
    previous: object,
) -> object:
    def hook(tp: type[BaseException], value: BaseException, tb: TracebackType | None) -> None:
        if issubclass(tp, KeyboardInterrupt):
            sigterm = getattr(value, "signum", signal.SIGINT) == signal.SIGTERM
            name = "SIGTERM" if sigterm else "SIGINT"
            sys.stderr.write(f"eeso: interrupted by {name} while starting; nothing was written\n")
            sys.stderr.flush()
            os._exit(EXIT_SIGTERM if sigterm else EXIT_SIGINT)
        previous(tp, value, tb)  # type: ignore[operator]

    return hook


def install() -> None:
    """In the ``eeso`` program only: SIGTERM raises, and an uncaught interrupt is one line."""
    if not is_cli_process() or getattr(sys.excepthook, "_eeso", False):
        return
    hook = _hook(sys.excepthook)
    hook._eeso = True  # type: ignore[attr-defined]
    sys.excepthook = hook  # type: ignore[assignment]
    if signal.getsignal(signal.SIGTERM) is signal.SIG_DFL:
        signal.signal(signal.SIGTERM, _terminate)


__all__ = ["StartupInterrupted", "install", "is_cli_process"]
