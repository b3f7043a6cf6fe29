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
IMPORT_TIMEOUT = 60.0
"""Seconds the import of a policy's module may take when its calls have a time limit."""
MAX_SHOWN = 400
"""Most characters of a user's exception message shown."""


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
    limit = _limit(timeout)
    on_main = threading.current_thread() is threading.main_thread()
    own = limit is not None and on_main and not _watchdog  # outside time_limits()
    old_handler = signal.signal(signal.SIGALRM, _tick) if own else None
    stdout, sys.stdout = sys.stdout, sys.stderr  # what the user's code prints is not output
    start = time.perf_counter()
    try:
        if limit is not None and on_main:
            _watch[:] = (start, limit)
            if own:  # outside time_limits(): a timer for this call alone
                signal.setitimer(signal.ITIMER_REAL, limit, limit / 4)
        out = fn(*args)
        _watch.clear()
    except KeyboardInterrupt:
        raise
    except _Overrun:
        raise error(f"{where} took longer than its time limit of {limit:g} s") from None
    except UserCodeError:
        raise
    except BaseException as err:  # SystemExit, GeneratorExit and every Exception
        raise error(f"{where} raised {type(err).__name__}: {_text(err)}") from err
    finally:
        _watch.clear()
        if own:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, old_handler)
        sys.stdout = stdout
    if limit is not None and time.perf_counter() - start > limit:  # not interrupted (thread)
        raise error(f"{where} took longer than its time limit of {limit:g} s")
    return out


@contextlib.contextmanager
def time_limits(timeout: float | None) -> Iterator[None]:
    """One watchdog for a block of many guarded calls with time limit ``timeout``.

    A call to the user's code (a policy is called at every sample) then costs no system
    call: the watchdog, a ``SIGALRM`` every quarter of the limit, stops a guarded call that
    has run longer than its limit (within a quarter of it).
    """
    limit = _limit(timeout)
    if limit is None or threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGALRM, _tick)
    signal.setitimer(signal.ITIMER_REAL, limit / 4, limit / 4)
    _watchdog.append(True)
    try:
        yield
    finally:
        _watchdog.pop()
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
        _watch.clear()


_watch: list[float] = []  # (start, limit) of the guarded call in progress on the main thread
_watchdog: list[bool] = []  # non-empty inside time_limits() (signal.getsignal costs 6 us)


def _tick(signum: int, frame: Any) -> None:
    if _watch and time.perf_counter() - _watch[0] > _watch[1]:
        _watch.clear()
        raise _Overrun


def _limit(timeout: float | None) -> float | None:
    ok = timeout is not None and timeout > 0 and math.isfinite(timeout)
    return float(timeout) if ok else None  # type: ignore[arg-type]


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
    """The message of the user's exception, at most :data:`MAX_SHOWN` characters of it."""
    try:
        text = str(err) or repr(err)
    except Exception:  # a user's exception whose __str__ (or __repr__) raises  # noqa: BLE001
        text = type(err).__name__
    if len(text) > MAX_SHOWN:
        text = f"{text[: MAX_SHOWN // 2]} ... {text[-40:]} ({len(text)} characters)"
    return " ".join(text.split())  # one line


__all__ = [
    "DEFAULT_TIMEOUT",
    "IMPORT_TIMEOUT",
    "UserCodeError",
    "call_member",
    "call_user",
    "time_limits",
]
