"""The Dask client a sweep runs on: an embedded ``LocalCluster`` or a scheduler by address.

:func:`connect` also keeps an interrupted sweep quiet. Ctrl-C (or SIGTERM raised as
``KeyboardInterrupt``) cuts Dask calls short, and the client, the workers and tornado log
errors about them while the cluster is torn down; those would follow the one line the
command prints. So the shutdown runs with those loggers silenced
(:func:`_silence_shutdown`, their levels put back after), and the one traceback that
``distributed`` logs from its own event loop thread, possibly before the interrupt
reaches :func:`connect`, is filtered out (:func:`interrupted_sync_cancel`).
"""

from __future__ import annotations

import logging
import os
import urllib.parse
from collections.abc import Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING

from eeso.sweep.scratch import record_own_temp, scratch_folder

if TYPE_CHECKING:
    from distributed import Client

CONNECT_TIMEOUT_S = 20.0
SCHEDULER_SCHEMES = ("tcp", "tls", "ws", "wss", "ucx", "inproc")


class SweepError(RuntimeError):
    """A chunk failed on the cluster, or the cluster could not be reached."""


def check_scheduler_address(address: str) -> str:
    """A Dask scheduler address (``tcp://host:port``; ``host:port`` means tcp), or ValueError.

    Checked before any connection is tried, so a typo fails at once instead of after the
    connection timeout.

    Examples
    --------
    >>> check_scheduler_address("localhost:8786")
    'tcp://localhost:8786'
    >>> check_scheduler_address("not a url")
    Traceback (most recent call last):
    ...
    ValueError: scheduler: 'not a url' is not a Dask scheduler address; expected SCHEME://HOST:PORT with SCHEME one of tcp, tls, ws, wss, ucx, inproc (such as tcp://127.0.0.1:8786)
    """
    text = address.strip() if isinstance(address, str) else ""
    full = text if "://" in text else f"tcp://{text}"
    parts = urllib.parse.urlsplit(full)
    try:
        port = parts.port
    except ValueError:
        port = -1
    ok = (
        bool(text)
        and not any(c.isspace() for c in text)
        and parts.scheme in SCHEDULER_SCHEMES
        and (parts.scheme == "inproc" or bool(parts.hostname))
        and port != -1
        and not parts.query
        and parts.path in ("", "/")
    )
    if not ok:
        raise ValueError(
            f"scheduler: {address!r} is not a Dask scheduler address; expected "
            f"SCHEME://HOST:PORT with SCHEME one of {', '.join(SCHEDULER_SCHEMES)} "
            "(such as tcp://127.0.0.1:8786)"
        )
    return full


# where Dask and tornado log a cluster's shutdown: an interrupted sweep's is not news
SHUTDOWN_LOGGERS = ("distributed", "tornado")


def shutdown_loggers() -> list[str]:
    """:data:`SHUTDOWN_LOGGERS` and every logger below them.

    Dask sets levels of its own on some (``tornado.application``), which a parent's level
    does not override.
    """
    known = [name for name in logging.root.manager.loggerDict if "." in name]
    below = [n for n in known if n.split(".", 1)[0] in SHUTDOWN_LOGGERS]
    return [*SHUTDOWN_LOGGERS, *sorted(below)]


@contextmanager
def _log_levels_kept() -> Iterator[None]:
    """Put the shutdown loggers' levels back on exit (see :func:`_silence_shutdown`)."""
    levels = {name: logging.getLogger(name).level for name in shutdown_loggers()}
    try:
        yield
    finally:
        for name, level in levels.items():
            logging.getLogger(name).setLevel(level)


def _silence_shutdown() -> None:
    """Silence Dask's and tornado's logs while an interrupted client or cluster closes."""
    for name in shutdown_loggers():
        logging.getLogger(name).setLevel(logging.CRITICAL + 1)


def interrupted_sync_cancel(record: logging.LogRecord) -> bool:
    """False for the one traceback Ctrl-C makes ``distributed`` log, True for anything else.

    Interrupted inside ``Client`` calls, ``distributed.utils.sync`` schedules a ``cancel``
    callback that can read its future before assigning it; tornado then logs a ``NameError``
    about ``future`` from the event loop's thread. The sweep stops as it should; only that
    log record is dropped.
    """
    exc = record.exc_info[1] if record.exc_info else None
    return not (isinstance(exc, NameError) and "'future'" in str(exc))


@contextmanager
def connect(
    scheduler: str | Client | None = None, workers: int | None = None, processes: bool = True
) -> Iterator[Client]:
    """A Dask client, on ``scheduler`` or on an embedded cluster.

    ``scheduler`` is an address or a :class:`distributed.Client`; without it, an embedded
    ``LocalCluster`` of ``workers`` single-threaded workers.

    ``processes=False`` runs the embedded workers as threads of this process (fast to
    start; the engine is NumPy, so threads still overlap only partly).

    Interrupted (``KeyboardInterrupt`` through the ``with`` body), the client and the
    embedded cluster close with Dask's and tornado's logs silenced, so the command's one
    line about it is all that shows.
    """
    from distributed import Client, LocalCluster

    logging.getLogger("tornado.application").addFilter(interrupted_sync_cancel)  # once
    if workers is not None and workers < 1:
        raise ValueError(f"workers: must be >= 1; got {workers}")
    if isinstance(scheduler, Client):
        yield scheduler
        return
    if scheduler is not None:
        scheduler = check_scheduler_address(scheduler)
        if workers is not None:
            raise ValueError(
                "workers: sizes the embedded cluster; with a scheduler the cluster has "
                "the workers started for it"
            )
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT_S, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as err:
            raise SweepError(f"scheduler: cannot connect to {scheduler}: {err}") from None
        with _log_levels_kept():
            try:
                try:
                    client.wait_for_workers(1, timeout=CONNECT_TIMEOUT_S)
                except TimeoutError:
                    raise SweepError(f"scheduler: no worker connected to {scheduler}") from None
                yield client
            except KeyboardInterrupt:
                _silence_shutdown()  # until _log_levels_kept, once the client is closed
                raise
            finally:
                client.close()
        return
    import dask

    n = workers or os.cpu_count() or 1
    with (
        scratch_folder() as scratch,  # also removes what killed runs left (eeso.sweep.scratch)
        dask.config.set({"temporary-directory": scratch}),
        _log_levels_kept(),
        LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=processes,
            dashboard_address=":0",  # a free port: the scheduler serves HTTP even so
            silence_logs=logging.ERROR,
            local_directory=scratch,
        ) as cluster,
        Client(cluster, set_as_default=False) as client,
    ):
        record_own_temp(scratch)
        try:
            yield client
        except KeyboardInterrupt:
            _silence_shutdown()  # until _log_levels_kept, once the cluster is closed
            raise


__all__ = [
    "CONNECT_TIMEOUT_S",
    "SCHEDULER_SCHEMES",
    "SHUTDOWN_LOGGERS",
    "SweepError",
    "check_scheduler_address",
    "connect",
    "interrupted_sync_cancel",
    "shutdown_loggers",
]
