"""``eeso tune``: search observer and controller bandwidths, print a scenario fragment."""

from __future__ import annotations

import json
from pathlib import Path

import click

from eeso.cli.common import fail, scenario_from_cli, scenario_options, write_atomic
from eeso.scenario import ScenarioError


def _range(text: str | None, name: str) -> tuple[float, float] | None:
    if text is None:
        return None
    lo, sep, hi = text.partition(":")
    try:
        if not sep:
            raise ValueError
        return float(lo), float(hi)
    except ValueError:
        fail(f"{name} expects LOW:HIGH in rad/s (e.g. 10:120); got {text!r}")


@click.command()
@scenario_options
@click.option(
    "--controller",
    type=click.Choice(["eeso", "eso", "eso-ff"]),
    default=None,
    help="Controller to tune (default: controller.type of the scenario).",
)
@click.option(
    "--weight",
    type=float,
    default=1e-4,
    show_default=True,
    help="Weight W of the control energy: cost = steady RMS error [m] + W x control energy.",
)
@click.option(
    "--torque-limit",
    type=float,
    default=None,
    help="Largest allowed peak wheel torque [N m] (default: none).",
)
@click.option(
    "--wo-range",
    default=None,
    metavar="LOW:HIGH",
    help="Search range of w_o [rad/s] (default: x/4 .. x4 the scenario's, w_o <= 0.4/Ts).",
)
@click.option(
    "--wc-range",
    default=None,
    metavar="LOW:HIGH",
    help="Search range of w_c [rad/s] (default: x/4 .. x4 the scenario's).",
)
@click.option(
    "--observer-damping",
    type=float,
    default=None,
    help="Observer damping (default: the scenario's; 1 = all poles at -w_o).",
)
@click.option(
    "--controller-damping",
    type=float,
    default=None,
    help="Controller damping (default: the scenario's, 0.985 for the paper).",
)
@click.option(
    "--maxiter",
    type=click.IntRange(min=1),
    default=12,
    show_default=True,
    help="Differential-evolution generations.",
)
@click.option(
    "--popsize",
    type=click.IntRange(min=2),
    default=8,
    show_default=True,
    help="Population per parameter (2 x popsize runs per batch).",
)
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the search.")
@click.option(
    "--out",
    type=click.Path(file_okay=False),
    default=None,
    help="Write tuned.toml (the fragment) and tune.json (costs, metrics) here.",
)
def tune(
    scenario: str | None,
    sets: tuple[str, ...],
    controller: str | None,
    weight: float,
    torque_limit: float | None,
    wo_range: str | None,
    wc_range: str | None,
    observer_damping: float | None,
    controller_damping: float | None,
    maxiter: int,
    popsize: int,
    seed: int,
    out: str | None,
) -> None:
    """Tune observer and controller bandwidths of SCENARIO (default: the paper scenario).

    Minimises steady RMS error + W x control energy, with the peak torque limited, over
    (w_o, w_c) at fixed dampings, by differential evolution whose every generation is one
    batched simulation; the scenario's own gains seed the search, so the result never
    costs more. Prints a TOML fragment to paste into a scenario file. Exit status 0 on
    success, 2 on bad input (nothing written).
    """
    from eeso.analysis.tuning import tune as run_tune

    sc = scenario_from_cli(scenario, sets)
    if out is not None and Path(out).exists() and not Path(out).is_dir():
        fail(f"--out: {out} exists and is not a directory")
    try:
        res = run_tune(
            sc,
            controller=controller,
            weight=weight,
            torque_limit=torque_limit,
            observer_range=_range(wo_range, "--wo-range"),
            controller_range=_range(wc_range, "--wc-range"),
            observer_damping=observer_damping,
            controller_damping=controller_damping,
            maxiter=maxiter,
            popsize=popsize,
            seed=seed,
        )
    except (ValueError, ScenarioError) as err:
        fail(str(err))
    fragment = res.fragment()
    if out is not None:
        folder = Path(out)
        write_atomic(folder / "tuned.toml", lambda p: None if p.write_text(fragment) else None)
        text = json.dumps(res.to_dict(), indent=2)
        write_atomic(folder / "tune.json", lambda p: None if p.write_text(text + "\n") else None)
    click.echo(fragment, nl=False)


__all__ = ["tune"]
