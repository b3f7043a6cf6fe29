"""Shared fixtures: the paper scenario run once per controller for the whole session."""

from __future__ import annotations

import pytest

import eeso


@pytest.fixture(scope="session")
def paper() -> eeso.Scenario:
    return eeso.load_scenario()


@pytest.fixture(scope="session")
def paper_results(paper: eeso.Scenario) -> dict[str, eeso.Result]:
    return {c: eeso.simulate(paper, controller=c, backend="numpy") for c in eeso.CONTROLLERS}
