"""The one guard around code a user hands to eeso (a ``--policy``, a registered member's hook).

:func:`call_member` applies it to the hooks of registered members (an observer's or a
law's parameter rows, a plant's runner) that are not eeso's own.

:func:`call_user` runs such code so that nothing it does can end eeso without a message:
any exception it raises, ``SystemExit`` included (a ``sys.exit()`` in a policy must not
end the benchmark silently with that status), becomes a :class:`UserCodeError` naming the
callable and what it raised; only ``KeyboardInterrupt`` (Ctrl-C, SIGTERM) passes through,
so an interrupt still interrupts. What the code prints goes to stderr, so that it cannot
mix into a command's results on stdout. An optional per-call time limit stops a call that
runs longer (on the main thread with ``SIGALRM``; elsewhere the call is measured and
refused when it returns).
"""

from __future__ import annotations

import contextlib
import math
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any, TypeVar

T = TypeVar("T")

DEFAULT_TIMEOUT = 5.0
"""Seconds one call of a user's policy may take unless told otherwise (``--policy-timeout``)."""


class UserCodeError(ValueError):
    """The user's code raised (``SystemExit`` included) or ran past its time limit."""


class _Overrun(BaseException):  # noqa: N818 - a signal, not an error a user handles
    """Raised by SIGALRM inside the user's call.

    A BaseException, so that an ``except Exception`` in the user's code does not swallow it.
    """


def call_user(
    fn: Callable[..., T],
    where: str,
    *args: Any,
    timeout: float | None = None,
    error: type[UserCodeError] = UserCodeError,
) -> T:
    """``fn(*args)``, any exception but ``KeyboardInterrupt`` turned into ``error``.

    Parameters
    ----------
    fn : callable
        The user's code.
    where : str
        What it is, for the message (``"policy ctrl:step: its call at t = 0.5 s"``).
    *args
        Its arguments.
    timeout : float or None
        Seconds one call may take (None or 0: no limit).
    error : type
        The :class:`UserCodeError` subclass to raise.

    Raises
    ------
    UserCodeError
        ``"{where} raised SystemExit: 3"``, ``"{where} took longer than its time limit of 0.5 s"``.

    Examples
    --------
    >>> import sys
    >>> call_user(sys.exit, "my hook", 3)
    Traceback (most recent call last):
    ...
    eeso._user.UserCodeError: my hook raised SystemExit: 3
    >>> call_user(max, "max", 1, 2)
    2
    """
    limit = timeout if timeout is not None and timeout > 0 and math.isfinite(timeout) else None
    start = time.perf_counter()
    try:
        with contextlib.redirect_stdout(sys.stderr), _alarm(limit):
            out = fn(*args)
    except KeyboardInterrupt:
        raise
    except _Overrun:
        raise error(f"{where} took longer than its time limit of {limit:g} s") from None
    except UserCodeError:
        raise
    except BaseException as err:  # SystemExit, GeneratorExit and every Exception
        raise error(f"{where} raised {type(err).__name__}: {_text(err)}") from err
    if limit is not None and time.perf_counter() - start > limit:
        raise error(f"{where} took longer than its time limit of {limit:g} s")
    return out


def call_member(fn: Callable[..., T], where: str, *args: Any) -> T:
    """A registered member's hook ``fn(*args)``, guarded when it is a user's.

    A user's hook runs in :func:`call_user`; eeso's own is called as it is (its errors
    are already eeso's messages).

    Examples
    --------
    >>> call_member(eval, "observer 'mine': its rows", "1/0")
    Traceback (most recent call last):
    ...
    eeso._user.UserCodeError: observer 'mine': its rows raised ZeroDivisionError: division by zero
    """
    module = getattr(fn, "__module__", None)
    if isinstance(module, str) and (module == "eeso" or module.startswith("eeso.")):
        return fn(*args)
    return call_user(fn, where, *args)


def _text(err: BaseException) -> str:
    try:
        text = str(err)
    except Exception:  # a user's exception whose __str__ raises  # noqa: BLE001
        text = ""
    return text or repr(err)


@contextlib.contextmanager
def _alarm(seconds: float | None) -> Iterator[None]:
    """Raise :class:`_Overrun` in this (main) thread after ``seconds``."""
    if (
        seconds is None
        or threading.current_thread() is not threading.main_thread()
        or not hasattr(signal, "setitimer")
    ):
        yield
        return

    def overrun(signum: int, frame: Any) -> None:
        raise _Overrun

    old = signal.signal(signal.SIGALRM, overrun)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


__all__ = ["DEFAULT_TIMEOUT", "UserCodeError", "call_member", "call_user"]
