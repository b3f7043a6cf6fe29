"""Shared fixtures: the paper scenario run once per controller for the whole session.

The NumPy engine takes about 9 s for the paper's 20 s, so the session runs it for the
paper's methods (the three and ``ideal``) only; the other methods' engine comparison
(``tests/test_numba.py``) runs the paper scenario over its first 5 s.
"""

from __future__ import annotations

import pytest

import eeso


@pytest.fixture(scope="session")
def paper() -> eeso.Scenario:
    return eeso.load_scenario()


@pytest.fixture(scope="session")
def paper_results(paper: eeso.Scenario) -> dict[str, eeso.Result]:
    return {c: eeso.simulate(paper, controller=c, backend="numpy") for c in PAPER_METHODS}


PAPER_METHODS = ("eeso", "eso", "eso-ff", "ideal")
