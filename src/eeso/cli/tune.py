"""``eeso tune``: search observer and controller bandwidths, print a scenario fragment."""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from typing import Any

import click

from eeso.analysis.tuning import tunable
from eeso.cli.common import (
    backend_option,
    controller_option,
    fail,
    force_option,
    out_option,
    progress_option,
    scenario_from_cli,
    scenario_options,
    value_option,
)
from eeso.cli.outputs import OutFolder
from eeso.cli.progress import Progress
from eeso.cli.provenance import provenance, scenario_toml
from eeso.controllers import CONTROLLERS
from eeso.scenario import ScenarioError


def _range_option(name: str, help_text: str) -> Callable[..., Any]:
    """``NAME LOW:HIGH``, a search range in rad/s (read by :func:`_range`)."""
    return click.option(name, default=None, metavar="LOW:HIGH", help=help_text)


def _range(text: str | None, name: str) -> tuple[float, float] | None:
    if text is None:
        return None
    lo, sep, hi = text.partition(":")
    try:
        if not sep:
            raise ValueError
        low, high = float(lo), float(hi)
    except ValueError:
        fail(f"{name} expects LOW:HIGH in rad/s (e.g. 10:120); got {text!r}")
    if not (math.isfinite(low) and math.isfinite(high) and 0.0 < low < high):
        fail(f"{name}: need 0 < LOW < HIGH (finite, rad/s); got {text!r}")
    return low, high


@click.command()
@scenario_options
@controller_option(
    "Controller to tune (default: controller.type of the scenario). Tuning applies to "
    f"{', '.join(tunable())}; the gains of {', '.join(sorted(set(CONTROLLERS) - set(tunable())))} "
    "are not these two bandwidths, and they are refused (exit 2): search their own keys "
    "with eeso map or eeso sweep.",
)
@value_option(
    "--weight",
    float,
    1e-4,
    "Weight W of the control energy: cost = steady RMS error [m] + W x control energy.",
)
@value_option(
    "--torque-limit", float, None, "Largest allowed peak wheel torque [N m] (default: none)."
)
@_range_option(
    "--wo-range",
    "Search range of observer.bandwidth [rad/s] (default: x/4 .. x4 the scenario's, "
    "at most 0.4/Ts).",
)
@_range_option(
    "--wc-range",
    "Search range of the controller bandwidth w_c [rad/s], kp = w_c^2 and kd = 2 zeta w_c "
    "(default: x/4 .. x4 the scenario's).",
)
@value_option(
    "--observer-damping",
    float,
    None,
    "Observer damping (default: the scenario's; 1 = all poles at -observer.bandwidth).",
)
@value_option(
    "--controller-damping",
    float,
    None,
    "Controller damping (default: the scenario's, 0.985 for the paper).",
)
@value_option("--maxiter", click.IntRange(min=1), 12, "Differential-evolution generations.")
@value_option(
    "--popsize", click.IntRange(min=2), 8, "Population per parameter (2 x popsize runs per batch)."
)
@value_option("--seed", int, 0, "Seed of the search.")
@out_option(
    "Write tuned.toml (the fragment), tune.json (costs, metrics, provenance) and "
    "scenario.toml (the scenario tuned on) here.",
)
@force_option
@backend_option()
@progress_option
def tune(
    *,  # click passes every option by name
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
    force: bool,
    backend: str,
    no_progress: bool,
) -> None:
    """Tune observer and controller bandwidths of SCENARIO (default: the paper scenario).

    Minimises steady RMS error + W x control energy, with the peak torque limited, over
    (w_o, w_c) at fixed dampings, by differential evolution whose every generation is one
    batched simulation; the scenario's own gains seed the search, so the result never
    costs more. Prints a TOML fragment to paste into a scenario file; progress (one
    batched simulation per generation) goes to stderr. Exit status 0 on success, 2 on bad
    input (nothing written).
    """
    from eeso.analysis.tuning import tune as run_tune

    sc = scenario_from_cli(scenario, sets)
    name = controller or sc.controller.type
    if name not in tunable():
        flag = "--controller" if controller else "controller.type"
        fail(
            f"{flag}: tuning applies to {', '.join(tunable())} (it searches the observer "
            f"bandwidth and kp, kd); the gains of {name!r} are other ones: search its keys "
            "with eeso map or eeso sweep"
        )
    folder = OutFolder(out, force=force) if out is not None else None
    if folder is not None:
        folder.check(["tuned.toml", "tune.json", "scenario.toml"])
    wo, wc = _range(wo_range, "--wo-range"), _range(wc_range, "--wc-range")
    # one batched simulation per generation, plus the first population and the final check
    with Progress("eeso tune", maxiter + 2, unit="batches", enabled=not no_progress) as bar:
        report = bar.callback()

        def progress(done: int, total: int) -> None:
            if done == 1:
                step = "first population simulated"
            elif done < total:
                step = f"generation {done - 1}/{maxiter} simulated"
            else:
                step = "best and scenario gains checked"
            report(done, total, step)

        bar.update(0, label=f"differential evolution, {maxiter} generations")
        try:
            res = run_tune(
                sc,
                controller=controller,
                weight=weight,
                torque_limit=torque_limit,
                observer_range=wo,
                controller_range=wc,
                observer_damping=observer_damping,
                controller_damping=controller_damping,
                maxiter=maxiter,
                popsize=popsize,
                seed=seed,
                backend=backend,
                progress=progress,
            )
        except (ValueError, ScenarioError) as err:
            fail(str(err))
    fragment = res.fragment()
    if folder is not None:
        prov = provenance(
            backend, sc, weight=weight, torque_limit=torque_limit, maxiter=maxiter,
            popsize=popsize, seed=seed, wo_range=wo, wc_range=wc,
        )  # fmt: skip
        with folder.staging() as stage:
            (stage / "tuned.toml").write_text(fragment)
            doc = {**res.to_dict(), "provenance": prov}
            (stage / "tune.json").write_text(json.dumps(doc, indent=2) + "\n")
            (stage / "scenario.toml").write_text(scenario_toml(sc, prov["command"]))
    click.echo(fragment, nl=False)


__all__ = ["tune"]
