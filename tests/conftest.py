"""Shared fixtures, and the timing summary the suite prints at its end.

The paper scenario is simulated at most once per controller and engine for the whole session:
``paper_results`` (compiled engine, milliseconds a run) and ``paper_numpy`` (the NumPy engine,
about 9 s for the paper's 20 s, used only where the engines are compared) compute a controller's
run when a test first asks for it. The other methods' engine comparison
(``tests/test_numba.py``) runs the paper scenario over its first 5 s.

Order and timing: the tests not marked ``slow`` run first, so the time at which the last of them
finished is what ``python -m pytest -m "not slow"`` takes; both times are printed at the end.
"""

from __future__ import annotations

import time
from collections.abc import Iterator, Mapping

import pytest

import eeso

PAPER_METHODS = ("eeso", "eso", "eso-ff", "ideal")


class PaperRuns(Mapping[str, eeso.Result]):
    """The paper scenario's run for each of :data:`PAPER_METHODS`, simulated on first use."""

    def __init__(self, scenario: eeso.Scenario, backend: str) -> None:
        self._scenario, self._backend = scenario, backend
        self._runs: dict[str, eeso.Result] = {}

    def __getitem__(self, controller: str) -> eeso.Result:
        if controller not in PAPER_METHODS:
            raise KeyError(controller)
        if controller not in self._runs:
            self._runs[controller] = eeso.simulate(
                self._scenario, controller=controller, backend=self._backend
            )
        return self._runs[controller]

    def __contains__(self, controller: object) -> bool:
        return controller in PAPER_METHODS

    def __iter__(self) -> Iterator[str]:
        return iter(PAPER_METHODS)

    def __len__(self) -> int:
        return len(PAPER_METHODS)


@pytest.fixture(scope="session")
def paper() -> eeso.Scenario:
    return eeso.load_scenario()


@pytest.fixture(scope="session")
def paper_results(paper: eeso.Scenario) -> PaperRuns:
    return PaperRuns(paper, "numba")


@pytest.fixture(scope="session")
def paper_numpy(paper: eeso.Scenario) -> PaperRuns:
    return PaperRuns(paper, "numpy")


# -- order and timing ----------------------------------------------------------------------------
def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """The quick tests first, the ``slow`` ones after (each group in its collected order)."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is not None)


_CLOCK: dict[str, float] = {}


def pytest_sessionstart(session: pytest.Session) -> None:
    _CLOCK["start"] = time.monotonic()


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    """Runs where results are gathered (the controller process under pytest-xdist)."""
    if report.when == "teardown" and "slow" not in report.keywords:
        _CLOCK["quick_done"] = time.monotonic()


def pytest_terminal_summary(terminalreporter) -> None:  # type: ignore[no-untyped-def]
    if "start" not in _CLOCK:
        return
    whole = time.monotonic() - _CLOCK["start"]
    line = f"eeso: the whole run took {whole:.0f} s"
    if "quick_done" in _CLOCK:
        line += (
            f"; the tests not marked slow had all finished after "
            f"{_CLOCK['quick_done'] - _CLOCK['start']:.0f} s"
        )
    terminalreporter.write_line(line)
