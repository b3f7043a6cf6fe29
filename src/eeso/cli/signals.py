"""Clean ends for every command: SIGINT -> exit 130, SIGTERM -> exit 143, one line, no traceback.

:class:`EesoGroup` (the ``eeso`` group) turns SIGTERM into :class:`Interrupted` (a
``KeyboardInterrupt``, so every ``finally`` and cleanup that handles Ctrl-C handles it
too), ignores further signals while the command cleans up, and prints one line. Output
folders are staged (:mod:`eeso.cli.outputs`), so an interrupted command leaves no
partial output. A full disk or a refused write (:class:`~eeso.cli.common.OutputError`, or
any ``OSError`` a command did not handle itself) ends with one ``error:`` line naming the
path and the reason, and exit 1.
"""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType
from typing import Any

import click

from eeso._io import output_message
from eeso.cli.common import EXIT_FAILED, EXIT_SIGINT, EXIT_SIGTERM, as_option

SIGNALS = (signal.SIGINT, signal.SIGTERM)
#: where :class:`EesoGroup` keeps the arguments it was given (``click.Context.meta``)
ARGV_KEY = "eeso.argv"


class Interrupted(KeyboardInterrupt):
    """The command was stopped by ``signum`` (SIGINT or SIGTERM)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def exit_code(err: BaseException) -> int:
    """130 for SIGINT (Ctrl-C), 143 for SIGTERM: 128 + the signal number."""
    return EXIT_SIGTERM if getattr(err, "signum", signal.SIGINT) == signal.SIGTERM else EXIT_SIGINT


def _raise(signum: int, frame: FrameType | None) -> None:
    for s in SIGNALS:  # the first signal wins; the cleanup it starts is not interrupted
        signal.signal(s, signal.SIG_IGN)
    raise Interrupted(signum)


@contextmanager
def signals_raise() -> Iterator[None]:
    """While inside, SIGINT and SIGTERM raise :class:`Interrupted` (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {s: signal.getsignal(s) for s in SIGNALS}
    for s in SIGNALS:
        signal.signal(s, _raise)
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def interrupted_message(command: str, err: BaseException, note: str = "") -> str:
    """``eeso run: interrupted by SIGINT; nothing was written`` (or ``note``)."""
    name = signal.Signals(getattr(err, "signum", signal.SIGINT)).name
    return f"{command}: interrupted by {name}; {note or 'no partial output was written'}"


@contextmanager
def resumable(command: str, kept: str) -> Iterator[None]:
    """A resumable run on Dask that ends in one line: exit 1 if a task failed, 130/143 if stopped.

    The line says that the finished ``kept`` (``"runs"``, ``"chunks"``) are kept and that the
    same command resumes. Needs the sweep extra.
    """
    from eeso.sweep import SweepError

    try:
        yield
    except SweepError as err:
        click.echo(
            f"error: {as_option(str(err))}\nfinished {kept} are kept; rerun to resume", err=True
        )
        sys.exit(EXIT_FAILED)
    except KeyboardInterrupt as err:
        note = f"finished {kept} are kept; rerun the same command to resume"
        click.echo(interrupted_message(command, err, note), err=True)
        sys.exit(exit_code(err))


class EesoGroup(click.Group):
    """The ``eeso`` command group: clean exits on signals and write errors."""

    def parse_args(self, ctx: click.Context, args: list[str]) -> list[str]:
        """Keep the command line as typed (for provenance), then parse it as click does."""
        ctx.meta[ARGV_KEY] = list(args)  # the command line as typed, for provenance
        return super().parse_args(ctx, args)

    def invoke(self, ctx: click.Context) -> Any:
        """Run the command; an interrupt, a termination or a write error exits cleanly."""
        with signals_raise():
            try:
                return super().invoke(ctx)
            except KeyboardInterrupt as err:
                sub = ctx.invoked_subcommand or ""
                click.echo(interrupted_message(f"eeso {sub}".strip(), err), err=True)
                sys.exit(exit_code(err))
            except OSError as err:  # OutputError, and any write a command left unguarded
                click.echo(f"error: {output_message(err)}", err=True)
                sys.exit(EXIT_FAILED)


__all__ = [
    "EesoGroup",
    "Interrupted",
    "exit_code",
    "interrupted_message",
    "resumable",
    "signals_raise",
]
