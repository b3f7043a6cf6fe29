"""Shared fixtures, and the timing summary the suite prints at its end.

The paper scenario is simulated at most once per controller and engine for the whole session:
``paper_results`` (every method on the compiled engine, milliseconds a run) and ``paper_numpy`` (the NumPy engine,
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
    """The paper scenario's run for each of ``methods``, simulated on first use."""

    def __init__(self, scenario: eeso.Scenario, backend: str, methods: tuple[str, ...]) -> None:
        self._scenario, self._backend, self._methods = scenario, backend, methods
        self._runs: dict[str, eeso.Result] = {}

    def __getitem__(self, controller: str) -> eeso.Result:
        if controller not in self._methods:
            raise KeyError(controller)
        if controller not in self._runs:
            self._runs[controller] = eeso.simulate(
                self._scenario, controller=controller, backend=self._backend
            )
        return self._runs[controller]

    def __contains__(self, controller: object) -> bool:
        return controller in self._methods

    def __iter__(self) -> Iterator[str]:
        return iter(self._methods)

    def __len__(self) -> int:
        return len(self._methods)


@pytest.fixture(scope="session")
def paper() -> eeso.Scenario:
    return eeso.load_scenario()


@pytest.fixture(scope="session")
def paper_results(paper: eeso.Scenario) -> PaperRuns:
    """Every registered method on the compiled engine."""
    return PaperRuns(paper, "numba", tuple(eeso.CONTROLLERS))


@pytest.fixture(scope="session")
def paper_numpy(paper: eeso.Scenario) -> PaperRuns:
    """The paper's methods on the NumPy engine."""
    return PaperRuns(paper, "numpy", PAPER_METHODS)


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
