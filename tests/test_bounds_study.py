"""The bound study: ``l1_bound`` is never below the simulated steady max error.

The simulator (nonlinear plant, RK4, the engine's own sampled loop) is the independent
reference for the analysis's linear sampled-loop model. A fast subset (one scenario per
controller, period and discretisation) runs by default; the full study (204 scenarios)
is marked slow.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from eeso.analysis.study import bound_study, plot_bound_study, study_groups


def _check(df, n: int) -> None:  # type: ignore[no-untyped-def]
    assert len(df) == n
    assert set(df.controller) == {"eeso", "eso", "eso-ff"}
    assert set(df.sample_period) == {1e-3, 5e-3}
    assert set(df.discretisation) == {"euler", "zoh"}
    assert not df.diverged.any()
    assert (df.violations == "").all()  # every drawn scenario meets the assumptions
    bad = df[df.l1_bound < df.max_error]
    assert bad.empty, bad[["controller", "sample_period", "discretisation", "ratio"]]


def test_bound_holds_on_one_scenario_per_group() -> None:
    df = bound_study(len(study_groups()), seed=3)
    _check(df, 12)
    assert float(df.ratio.median()) <= 1.3


@pytest.mark.slow
def test_bound_study_full() -> None:
    df = bound_study(204, seed=0)
    _check(df, 204)
    assert float(df.ratio.median()) <= 1.3
    # the continuous-time bound is what the issue found violated: the study must show it,
    # as often as docs/bounds.md (and the README) say
    below = int((df.ratio_continuous < 1.0).sum())
    assert below > 0
    docs = " ".join((Path(__file__).parents[1] / "docs" / "bounds.md").read_text().split())
    assert f"below the observed error in {below} of 204" in docs


def test_bound_study_figure_draws_the_ratios() -> None:
    import pandas as pd

    df = pd.DataFrame(
        {
            "controller": ["eeso", "eso", "eso-ff"],
            "w_o_ts": [0.03, 0.1, 0.5],
            "ratio": [1.05, 1.2, 1.1],
            "ratio_continuous": [1.04, 0.9, 0.02],
        }
    )
    fig = plot_bound_study(df)
    ax = fig.axes[0]
    assert ax.get_yscale() == "log" and ax.get_xscale() == "log"
    drawn = np.concatenate([c.get_offsets()[:, 1] for c in ax.collections])
    assert sorted(drawn) == sorted([1.05, 1.2, 1.1, 1.04, 0.9, 0.02])
    assert "median 1.1" in ax.get_title()
    assert [line.get_ydata()[0] for line in ax.lines] == [1.0]  # the violation line
