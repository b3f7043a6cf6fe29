"""The bound study: ``l1_bound`` against the simulated steady max error on random scenarios.

:func:`bound_study` draws seeded random scenarios (observer bandwidth, controller
bandwidth and damping, circle radius and rate, disturbance amplitudes) for every
observer controller, both controller periods (1 ms, 5 ms) and both observer
discretisations, simulates each group in one :func:`simulate_batch` call and
analyses every run with :func:`eeso.analysis.analyze`. ``tests/test_bounds_study.py``
asserts the bound on every row; :func:`plot_bound_study` draws bound / observed
(``docs/bounds.md``).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from eeso.analysis.l1 import OBSERVER_CONTROLLERS
from eeso.analysis.sampled import sampled_loop
from eeso.observers import bandwidth_gains

if TYPE_CHECKING:
    import pandas as pd
    from matplotlib.figure import Figure

SAMPLE_PERIODS = (1e-3, 5e-3)
DISCRETISATIONS = ("euler", "zoh")
#: study horizon and steady window [s]
DURATION = 10.0
STEADY_FROM = 5.0
#: slowest decay [1/s] a drawn loop must have, so the transient is spent by STEADY_FROM
MIN_DECAY = 6.0


def _draw(rng: np.random.Generator, ts: float, disc: str, controller: str) -> dict[str, float]:
    """One set of random keys whose sampled loop is stable and decays fast enough."""
    while True:
        w_o = float(np.exp(rng.uniform(np.log(10.0), np.log(150.0))))
        w_c = float(np.exp(rng.uniform(np.log(8.0), np.log(30.0))))
        zeta = float(rng.uniform(0.7, 1.2))
        kp, kd = w_c * w_c, 2.0 * zeta * w_c
        try:
            loop = sampled_loop(controller, *bandwidth_gains(w_o), kp, kd, ts, disc)
        except ValueError:
            continue
        if loop.spectral_radius < 1.0 and loop.decay_rate >= MIN_DECAY:
            break
    radius = float(rng.uniform(3.0, 8.0))
    omega = float(rng.uniform(0.5, 1.5))
    return {
        "observer.bandwidth": w_o,
        "controller.kp": kp,
        "controller.kd": kd,
        "reference.radius": radius,
        "reference.omega": omega,
        "disturbance.v.amplitude": float(rng.uniform(0.0, 3.0)),
        "disturbance.w.amplitude": float(rng.uniform(-3.0, 3.0)),
        # start on the reference (heading point at r(0), body moving with it)
        "initial.x": radius,
        "initial.y": -1.0,
        "initial.phi": math.pi / 2,
        "initial.v": radius * omega,
        "initial.w": omega,
    }


def study_groups() -> list[tuple[str, float, str]]:
    """Every ``(controller, sample_period, discretisation)`` the study covers (12)."""
    return list(itertools.product(OBSERVER_CONTROLLERS, SAMPLE_PERIODS, DISCRETISATIONS))


def bound_study(
    n: int = 204,
    *,
    seed: int = 0,
    backend: str = "auto",
    groups: Sequence[tuple[str, float, str]] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> pd.DataFrame:
    """Simulate ``n`` random scenarios (spread over ``groups``) and bound each one.

    Parameters
    ----------
    n : int
        Number of scenarios in all, at least one per group.
    seed : int
        Seed of the draws; the same seed gives the same scenarios.
    backend : str
        Simulation engine, as in :func:`simulate_batch`.
    groups : sequence of (controller, sample_period, discretisation), optional
        Default :func:`study_groups`.
    progress : callable, optional
        Called as ``progress(done_groups, total_groups)``.

    Returns
    -------
    pandas.DataFrame
        One row per scenario: the group, the drawn keys, ``max_error`` (simulated),
        ``l1_bound``, ``l1_bound_continuous``, their ratios to ``max_error`` and the
        assumptions the scenario breaks (``violations``, empty for every drawn one).

    Examples
    --------
    >>> df = bound_study(2, groups=[("eeso", 1e-3, "euler")])  # doctest: +SKIP
    >>> bool((df.l1_bound >= df.max_error).all())  # doctest: +SKIP
    True
    """
    import pandas as pd

    from eeso.analysis.report import analyze
    from eeso.scenario import load_scenario
    from eeso.sim import simulate_batch

    groups = list(groups) if groups is not None else study_groups()
    if n < len(groups):
        raise ValueError(f"n must be at least the number of groups ({len(groups)}); got {n}")
    rng = np.random.default_rng(seed)
    per_group = [n // len(groups) + (i < n % len(groups)) for i in range(len(groups))]
    rows: list[dict[str, Any]] = []
    for g, ((controller, ts, disc), count) in enumerate(zip(groups, per_group, strict=True)):
        fixed = {
            "controller.sample_period": ts,
            "observer.discretisation": disc,
            "simulation.duration": DURATION,
            "simulation.steady_state_from": STEADY_FROM,
        }
        base = load_scenario(overrides=fixed)
        draws = [_draw(rng, ts, disc, controller) for _ in range(count)]
        vary = {k: [d[k] for d in draws] for k in draws[0]}
        batch = cast(
            Any,
            simulate_batch(base, vary, controller=controller, backend=backend, keep="series"),
        )
        for i, d in enumerate(draws):
            sc = load_scenario(overrides={**fixed, **d})
            an = analyze(sc, controller=controller, result=batch.result(i), certificate=False)
            sim = an.simulated or {}
            rows.append(
                {
                    "controller": controller,
                    "sample_period": ts,
                    "discretisation": disc,
                    **d,
                    "w_o_ts": d["observer.bandwidth"] * ts,
                    "max_error": sim.get("max_error"),
                    "diverged": sim.get("diverged"),
                    "l1_bound": an.l1_bound,
                    "l1_bound_continuous": an.l1_bound_continuous,
                    "ratio": an.ratios["l1_over_simulated"],
                    "ratio_continuous": an.ratios["l1_continuous_over_simulated"],
                    "violations": "; ".join(an.violations),
                }
            )
        if progress is not None:
            progress(g + 1, len(groups))
    return pd.DataFrame(rows)


def plot_bound_study(df: pd.DataFrame) -> Figure:
    """Bound / observed against ``w_o Ts``: the sampled-loop bound and the continuous one.

    Each marker is one scenario of :func:`bound_study`; the dashed line is 1 (below it a
    "bound" is violated). Colours are the controllers, filled markers the sampled-loop
    bound, open ones the continuous-time bound.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8.0, 4.8), layout="constrained")
    ax = fig.add_subplot()
    colours = {"eeso": "tab:blue", "eso": "tab:red", "eso-ff": "tab:green"}
    for c, colour in colours.items():
        sel = df[df.controller == c]
        if sel.empty:
            continue
        ax.scatter(sel.w_o_ts, sel.ratio, s=14, color=colour, label=f"{c}: l1_bound (as simulated)")
        ax.scatter(
            sel.w_o_ts,
            sel.ratio_continuous,
            s=14,
            facecolors="none",
            edgecolors=colour,
            label=f"{c}: l1_bound_continuous",
        )
    ax.axhline(1.0, color="black", linestyle="--", linewidth=1.0)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("observer bandwidth x controller period, w_o Ts")
    ax.set_ylabel("bound / simulated steady max error")
    med = float(np.median(df.ratio))
    ax.set_title(
        f"{len(df)} random scenarios: l1_bound / observed >= {df.ratio.min():.3g} "
        f"(median {med:.3g})\ncontinuous-time bound down to {df.ratio_continuous.min():.2g}"
    )
    ax.set_title(ax.get_title(), fontsize=10)
    ax.legend(fontsize=7, ncol=2)
    return fig


__all__ = [
    "DISCRETISATIONS",
    "SAMPLE_PERIODS",
    "bound_study",
    "plot_bound_study",
    "study_groups",
]
