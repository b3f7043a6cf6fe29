"""The runs of the reproduction: the paper scenario, its five starts, the batches per controller.

The bottom of :mod:`eeso.reproduce`: :class:`Reproduction` and the constants every other
module of the package reads (the starts of the paper's Fig. 5, the controllers compared)
live here, so the claims, the report and the figures import it and it imports none of them.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, cast

from eeso.model import RobotParams
from eeso.scenario import Scenario, with_overrides
from eeso.sim import BatchResult, Result, simulate, simulate_batch

if TYPE_CHECKING:
    import pandas as pd

    from eeso.analysis.matching import MatchResult

#: the five initial conditions of the paper's Fig. 5, ``(label, x, y, phi)``; q5 is the
#: start of Figs. 2-4 and 6-8
PAPER_INITIAL_CONDITIONS: tuple[tuple[str, float, float, float], ...] = (
    ("q1", -2.0, 0.0, 0.0),
    ("q2", 0.0, -2.0, math.pi / 2),
    ("q3", 0.0, 0.0, 0.0),
    ("q4", 0.0, 2.0, -math.pi / 2),
    ("q5", 3.0, 1.0, 0.0),
)
PAPER_START = 4
#: the observer-based controllers the reproduction compares
CONTROLLERS = ("eeso", "eso", "eso-ff")
QUICK_DURATION = 6.0

Progress = Callable[[float, float, str], None]


def _no_progress(done: float, total: float, label: str) -> None:
    return None


def paper_scenario(*, quick: bool = False) -> Scenario:
    """The paper scenario (paper §4); ``quick`` shortens it to :data:`QUICK_DURATION` s."""
    sc = Scenario()
    if quick:
        sc = with_overrides(sc, {"simulation.duration": QUICK_DURATION})
    return sc


@dataclass(frozen=True)
class Reproduction:
    """The runs of a reproduction: one batch (five initial conditions) per controller."""

    scenario: Scenario
    quick: bool
    batches: Mapping[str, BatchResult]
    ideal: Result
    _cache: dict[tuple[str, int], Result] = field(default_factory=dict, repr=False, compare=False)

    @property
    def robot(self) -> RobotParams:
        """The scenario's robot parameters."""
        return self.scenario.robot.build()

    def result(self, controller: str, ic: int = PAPER_START) -> Result:
        """Run of ``controller`` from initial condition ``ic`` (index into the Fig. 5 list)."""
        if controller == "ideal" and ic == PAPER_START:
            return self.ideal
        if controller not in self.batches:
            raise ValueError(f"controller: one of {sorted(self.batches)}; got {controller!r}")
        key = (controller, ic)
        if key not in self._cache:
            self._cache[key] = self.batches[controller].result(ic)
        return self._cache[key]

    def runs(self) -> list[dict[str, Any]]:
        """One JSON-ready row per controller and initial condition: the pose, then every metric."""
        rows = []
        for c in self.batches:
            for i, (label, x, y, phi) in enumerate(PAPER_INITIAL_CONDITIONS):
                row: dict[str, Any] = {
                    "controller": c,
                    "initial_condition": label,
                    "x0": x,
                    "y0": y,
                    "phi0": phi,
                }
                row.update(self.result(c, i).metrics)
                rows.append(row)
        return rows

    def table(self) -> pd.DataFrame:
        """:meth:`runs` as a DataFrame (one row per run)."""
        import pandas as pd

        return pd.DataFrame(self.runs())


def run_paper(
    scenario: Scenario | None = None,
    *,
    quick: bool = False,
    backend: str = "auto",
    progress: Progress = _no_progress,
    total: float | None = None,
) -> Reproduction:
    """Simulate the paper scenario for every controller from the five initial conditions.

    Parameters
    ----------
    scenario : base scenario; default :func:`paper_scenario` (``quick`` applied).
    quick : shorten the runs to :data:`QUICK_DURATION` s (a smoke test, not the paper's numbers).
    backend : simulation engine, as in :func:`eeso.simulate`.
    progress : called as ``progress(done, total, label)`` after each run.
    total : the ``total`` passed to ``progress`` (default: the number of runs here).
    """
    sc = scenario if scenario is not None else paper_scenario(quick=quick)
    vary = {
        "initial.x": [ic[1] for ic in PAPER_INITIAL_CONDITIONS],
        "initial.y": [ic[2] for ic in PAPER_INITIAL_CONDITIONS],
        "initial.phi": [ic[3] for ic in PAPER_INITIAL_CONDITIONS],
    }
    n = total if total is not None else float(len(CONTROLLERS) + 1)
    batches: dict[str, BatchResult] = {}
    for k, c in enumerate(CONTROLLERS):
        batch = simulate_batch(sc, vary, controller=c, backend=backend, keep="series")
        batches[c] = cast(BatchResult, batch)  # keep="series" always returns a BatchResult
        progress(k + 1, n, f"simulated {c} (5 initial conditions)")
    start = PAPER_INITIAL_CONDITIONS[PAPER_START]
    sc_start = with_overrides(
        sc, {"initial.x": start[1], "initial.y": start[2], "initial.phi": start[3]}
    )
    ideal = simulate(sc_start, controller="ideal", backend=backend)
    progress(len(CONTROLLERS) + 1, n, "simulated ideal")
    return Reproduction(scenario=sc, quick=quick, batches=batches, ideal=ideal)


def match_paper(scenario: Scenario | None = None, *, backend: str = "auto") -> MatchResult:
    """Matched performance on the paper scenario from (3, 1, 0) (``eeso.analysis.matching``)."""
    from eeso.analysis.matching import match_performance

    return match_performance(
        scenario if scenario is not None else paper_scenario(), backend=backend
    )


__all__ = [
    "CONTROLLERS",
    "PAPER_INITIAL_CONDITIONS",
    "PAPER_START",
    "QUICK_DURATION",
    "Progress",
    "Reproduction",
    "match_paper",
    "paper_scenario",
    "run_paper",
]
