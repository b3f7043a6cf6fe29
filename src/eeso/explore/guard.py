"""What the explorer refuses before it simulates, and where it simulates.

The page is reachable by anyone who can open its address, so a value typed there is
untrusted. :func:`check_files` lets the scenario read files only under one folder (the
start scenario's, or ``eeso explore --data-dir``) and :func:`scrub` keeps what a refused
file holds out of the message shown; :func:`check_budget` refuses a run longer than
:data:`MAX_STEPS` before it starts; :class:`LatestRunner` runs the simulations on a worker
thread, off the server's event loop, and lets a newer change cancel an older one.
"""

from __future__ import annotations

import copy
import math
import threading
from collections.abc import Callable, Iterator, Mapping
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Any

from eeso.scenario import Scenario, ScenarioError
from eeso.scenario.loading import read_toml, set_dotted

#: Most integration steps (``simulation.duration / simulation.dt * simulation.substeps``)
#: one change in the page may simulate: ten times the paper scenario (20 s at 1 ms), about
#: 0.1 GB of recorded series per controller. ``eeso run`` has no such limit.
MAX_STEPS = 200_000

#: Scenario keys whose value is a file to read (as found in any section).
FILE_KEYS = ("path",)


def _file_values(node: Any, prefix: str = "") -> Iterator[tuple[str, str]]:
    if isinstance(node, Mapping):
        for k, v in node.items():
            key = f"{prefix}{k}"
            if k in FILE_KEYS and isinstance(v, str):
                yield key, v
            else:
                yield from _file_values(v, key + ".")
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _file_values(v, f"{prefix}{i}.")


def referenced_files(
    path: str | None, overrides: Mapping[str, Any], base: Mapping[str, Any] | None = None
) -> list[tuple[str, Path]]:
    """``(key, file)`` for every file the scenario ``path`` with ``overrides`` would read.

    ``base`` is the file's content, read once by the caller (default: read ``path``).
    Relative files are resolved against the scenario's folder, as the loader does.
    """
    data = copy.deepcopy(dict(base)) if base is not None else (read_toml(path) if path else {})
    for key, value in overrides.items():
        try:
            set_dotted(data, key, value)
        except (ScenarioError, TypeError, ValueError):
            pass  # the loader refuses it, with its own message
    folder = Path(path).parent if path else None
    out = []
    for key, value in _file_values(data):
        p = Path(value)
        if not p.is_absolute() and folder is not None:
            p = folder / p
        out.append((key, p))
    return out


def check_files(
    files: list[tuple[str, Path]], allowed: Path | None, trusted: frozenset[Path] = frozenset()
) -> None:
    """:class:`ScenarioError` for a file outside the folder ``allowed``.

    Symbolic links are followed first. ``trusted`` files (those of the start scenario) are
    always allowed.
    """
    for key, p in files:
        real = p.resolve()
        if real in trusted:
            continue
        if allowed is None:
            raise ScenarioError(
                f"invalid scenario:\n  {key}: the explorer reads no files when it was started "
                f"without a scenario file; start it with one, or with --data-dir FOLDER "
                f"(got {str(p)!r})"
            )
        if not real.is_relative_to(allowed):
            raise ScenarioError(
                f"invalid scenario:\n  {key}: the explorer reads files only under {allowed} "
                f"(the start scenario's folder, or --data-dir); {str(p)!r} is outside it"
            )


def scrub(message: str, files: list[tuple[str, Path]]) -> str:
    """``message`` with every line about a file key replaced by one that shows nothing of the file.

    Nothing the file holds (a CSV's header, a value) is shown: the page only says the file
    was not usable.
    """
    keys = {key for key, _ in files}
    if not keys:
        return message
    lines = []
    for line in message.splitlines():
        head = line.strip().split(":", 1)[0]
        if head in keys or any(head == k.rsplit(".", 1)[0] for k in keys):
            shown = next(str(p) for k, p in files if head in (k, k.rsplit(".", 1)[0]))
            line = (
                f"  {head}: {shown!r} is not a readable CSV file with columns t, x, y "
                "(the explorer does not show what the file holds; eeso run tells more)"
            )
        lines.append(line)
    return "\n".join(dict.fromkeys(lines))


def check_budget(sc: Scenario, limit: int = MAX_STEPS) -> None:
    """:class:`ScenarioError` if ``sc`` takes more than ``limit`` integration steps."""
    sim = sc.simulation
    steps = sim.duration / sim.dt * sim.substeps
    if not math.isfinite(steps) or steps > limit:
        raise ScenarioError(
            "invalid scenario:\n  simulation.dt: simulation.duration / simulation.dt"
            + (" x simulation.substeps" if sim.substeps > 1 else "")
            + f" = {steps:.3g} steps, more than the {limit:.0e} the explorer simulates per "
            "change; raise simulation.dt or shorten simulation.duration (eeso run has no "
            "such limit)"
        )


class LatestRunner:
    """Runs jobs one at a time on a worker thread; a newer job of the same ``key`` wins.

    It cancels the older ones (not started: never run; running: its result is marked stale).

    Examples
    --------
    >>> r = LatestRunner()
    >>> fut = r.submit("page", lambda: 2 + 2)
    >>> fut.result(), r.is_latest("page", fut)
    (4, True)
    >>> r.shutdown()
    """

    def __init__(self) -> None:
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="eeso-explore")
        self._latest: dict[Any, Future[Any]] = {}
        self._lock = threading.Lock()

    def submit(self, key: Any, fn: Callable[..., Any], *args: Any) -> Future[Any]:
        """Run ``fn(*args)`` on the worker; cancel the previous job of ``key`` if pending."""
        with self._lock:
            old = self._latest.get(key)
            if old is not None:
                old.cancel()
            fut = self._pool.submit(fn, *args)
            self._latest[key] = fut
        return fut

    def is_latest(self, key: Any, fut: Future[Any]) -> bool:
        """Whether ``fut`` is the newest job of ``key`` (an older one's result is stale)."""
        with self._lock:
            return self._latest.get(key) is fut

    def forget(self, key: Any) -> None:
        """Cancel and drop the jobs of ``key`` (a closed page)."""
        with self._lock:
            old = self._latest.pop(key, None)
        if old is not None:
            old.cancel()

    def shutdown(self) -> None:
        """Stop the worker after the job it runs; pending jobs are cancelled."""
        self._pool.shutdown(wait=False, cancel_futures=True)


__all__ = [
    "FILE_KEYS",
    "MAX_STEPS",
    "LatestRunner",
    "check_budget",
    "check_files",
    "referenced_files",
    "scrub",
]
