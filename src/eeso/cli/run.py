"""``eeso run``: simulate one scenario; with ``--out``, write its series, metrics and scenario."""

from __future__ import annotations

import json
import sys
from collections.abc import Iterator
from contextlib import contextmanager, nullcontext
from pathlib import Path
from typing import Any

import click

from eeso.api import simulate
from eeso.cli.common import (
    EXIT_DIVERGED,
    RegistryChoice,
    backend_option,
    controller_option,
    fail,
    force_option,
    out_option,
    progress_option,
    require_extra,
    scenario_from_cli,
    scenario_options,
    value_option,
)
from eeso.cli.outputs import OutFolder
from eeso.cli.progress import Progress
from eeso.cli.provenance import provenance, scenario_toml
from eeso.metrics import CONVERGED, DIVERGED, outcomes, verdict_reason
from eeso.plants import PLANTS
from eeso.plants.mjcf import GRAVITY, INTEGRATORS, MujocoOptions
from eeso.plotting.result import PANELS
from eeso.scenario import Scenario
from eeso.sim import simulate_metrics, simulate_to_csv, simulate_to_parquet
from eeso.sim.series_io import FORMATS, PRECISIONS, estimated_bytes

C_PRECISIONS = ("double", "single", "fixed")  # --controller-impl c: eeso export c --precision

MUJOCO_LOG = "mujoco_log.txt"
#: what --plot writes under --out (the panels of eeso.plotting.result.PANELS)
FIGURES = ("figures/overview.png", *(f"figures/{p}.png" for p in PANELS))


@contextmanager
def mujoco_warnings(enabled: bool) -> Iterator[list[str]]:
    """Collect MuJoCo's warnings instead of printing them and writing ``MUJOCO_LOG.TXT``."""
    messages: list[str] = []
    if not enabled:
        yield messages
        return
    import mujoco

    old = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(messages.append)
    try:
        yield messages
    finally:
        mujoco.set_mju_user_warning(old)


def mujoco_hint(sc: Scenario, res: Any) -> str:
    """Why a MuJoCo run is lost, most often: the start torque is more than the tyres transmit.

    The paper's gains ask for tens of N m at t = 0; a wheel transmits about
    ``friction * m g / 2 * r`` before it slips (less when the casters carry weight).
    """
    mu = float(getattr(sc.plant, "friction", None) or MujocoOptions().friction)
    per_wheel = mu * float(sc.robot.m) * GRAVITY / 2.0 * float(sc.robot.r)
    start = float(abs(res.tau[0]).max()) if len(res.tau) else float("nan")
    suggest = float(f"{0.8 * per_wheel:.1g}")
    return (
        f"hint: on the MuJoCo plant the first torque command is {start:.3g} N m per wheel, "
        f"while a tyre transmits about {per_wheel:.2g} N m (friction {mu:g} x m g / 2 x r) "
        "before it slips; the wheels spin and the loop loses the reference. Limit the "
        f"torque, e.g. --set actuator.torque_limit={suggest:g}, or lower the gains."
    )


@click.command()
@scenario_options
@controller_option("Controller to use (overrides controller.type).")
@out_option(
    "Write series.csv (or series.parquet), metrics.json and scenario.toml (the resolved "
    "scenario) here. Without --out nothing is written.",
)
@click.option(
    "--format",
    "fmt",
    type=click.Choice(FORMATS),
    default="csv",
    show_default=True,
    help="With --out: the series file, series.csv (10 significant digits) or series.parquet "
    "(compressed, every value exact; read it with pandas.read_parquet).",
)
@value_option(
    "--precision",
    click.Choice([*PRECISIONS, *C_PRECISIONS]),
    "float64",
    "With --format parquet: float32 stores about 7 significant digits in less than "
    "half the file. With --controller-impl c: double (the default), single or fixed, the "
    "arithmetic of the generated controller (as eeso export c --precision).",
)
@force_option
@click.option("--json", "as_json", is_flag=True, help="Print the metrics JSON to stdout.")
@click.option(
    "--plot",
    is_flag=True,
    help="With --out: also write the standard figures of eeso.Result.plot under OUT/figures/ "
    "(overview.png with every panel, and tracking.png, errors.png, torques.png, estimates.png).",
)
@click.option(
    "--animate",
    "animate_to",
    type=click.Path(dir_okay=False),
    default=None,
    metavar="FILE.gif",
    help="Also write an animated GIF of the run (6 s at 20 frames/s, whatever dt).",
)
@backend_option("Simulation engine (ideal plant only).")
@value_option(
    "--controller-impl",
    click.Choice(["python", "c"]),
    "python",
    "c: close the loop with the generated C controller (eeso export c), compiled with the "
    "system compiler, in place of the built-in one: the metrics of the code you would flash "
    "(ideal plant; eeso, eso or eso-ff).",
)
@progress_option
@value_option(
    "--plant",
    RegistryChoice(lambda: list(PLANTS)),
    None,
    "Plant (sets plant.type; default the scenario's, 'ideal'): the paper's model or a "
    "MuJoCo robot (needs pip install 'eeso[mujoco]').",
)
@value_option(
    "--friction",
    float,
    None,
    "MuJoCo plant only (plant.friction): wheel-ground friction coefficient (default 1.5).",
)
@value_option(
    "--wheel-mass",
    float,
    None,
    "MuJoCo plant only (plant.wheel_mass): mass of each driven wheel [kg], part of robot.m "
    "(default 0.25).",
)
@value_option(
    "--integrator",
    click.Choice(list(INTEGRATORS)),
    None,
    "MuJoCo plant only (plant.integrator): MuJoCo integrator (default implicitfast).",
)
def run(
    *,  # click passes every option by name
    scenario: str | None,
    sets: tuple[str, ...],
    controller: str | None,
    out: str | None,
    fmt: str,
    precision: str,
    force: bool,
    as_json: bool,
    plot: bool,
    animate_to: str | None,
    backend: str,
    controller_impl: str,
    no_progress: bool,
    plant: str | None,
    friction: float | None,
    wheel_mass: float | None,
    integrator: str | None,
) -> None:
    """Simulate SCENARIO (a TOML file; default: the paper scenario).

    Prints the steady errors and the verdict: converged (not diverged, steady max error
    <= simulation.convergence_tolerance and not growing: the steady window's second half
    against its first, by max and RMS error, 20 % margin, the max rising quarter by
    quarter), not settled (growing, still
    decaying, or bounded above the tolerance) or diverged; the metrics growing,
    growth_rate [1/s] and late_max_error [m] are its evidence, and for the linear methods
    on a circle or a line linearised_decay_rate [1/s] is the loop linearised about the
    reference's decay rate (negative: unstable). With --out, writes OUT/series.csv (one row
    per sample; OUT/series.parquet with --format parquet), OUT/metrics.json (the metrics,
    converged, and a provenance block: eeso version, backend, command line, resolved
    scenario) and OUT/scenario.toml (rerun it with eeso run OUT/scenario.toml); without
    --out nothing is written. Files of OUT that eeso did not write are not overwritten
    without --force; a run without --plot removes the figures an earlier --plot wrote
    there, and a run removes the series an earlier run wrote in the other format (they
    would not be of this run). A series that would not fit in the free space of OUT's
    disk (estimated from simulation.duration) is refused before the run, exit status 2.

    Exit status 0 only for a converged run; 3 when the run did not converge (it
    diverged or has not settled; stderr
    says which, and the metrics are still written); 2 on bad input (nothing written);
    130/143 when interrupted (nothing written).

    --plant mujoco runs the same embedded controller (eeso.Controller) on a MuJoCo
    differential-drive robot built from [robot] (eeso.plants.mujoco); --friction,
    --wheel-mass and --integrator set that robot and are refused on the ideal plant.
    MuJoCo's warnings go to OUT/mujoco_log.txt (or nowhere), not to MUJOCO_LOG.TXT.

    The first run after an install or an upgrade compiles the simulation engine for its
    method (stderr says so): about 6 s for the paper scenario on a quiet 2-core machine,
    8 s with --out, against under 2 s once the machine code is cached on disk.
    """
    sc = scenario_from_cli(
        scenario,
        sets,
        **{
            "controller.type": controller,
            "plant.type": plant,
            "plant.friction": friction,
            "plant.wheel_mass": wheel_mass,
            "plant.integrator": integrator,
        },
    )
    folder = OutFolder(out, force=force) if out is not None else None
    if plot and folder is None:
        fail("--plot: needs --out DIR (the figures are written under DIR/figures/)")
    if fmt == "parquet":
        require_extra("eeso run --format parquet", "sweep")
    # -- --precision of the C controller (eeso export c): begin
    c_precision = precision if precision in C_PRECISIONS else "double"
    precision = "float64" if precision in C_PRECISIONS else precision
    if c_precision != "double" and controller_impl != "c":
        fail(
            f"--precision {c_precision}: for --controller-impl c only (the generated C's arithmetic)"
        )
    # -- --precision of the C controller: end
    if precision != "float64" and fmt != "parquet":
        fail(f"--precision {precision}: for --format parquet only (CSV prints 10 digits)")
    series = f"series.{fmt}"
    if folder is not None:
        folder.check([series, "metrics.json", "scenario.toml", *(FIGURES if plot else ())])
        n_rows = sc.simulation.n_steps + 1
        folder.check_space(
            estimated_bytes(n_rows, fmt, precision),
            f"the {fmt} series of {n_rows} samples (simulation.duration = "
            f"{sc.simulation.duration:g} s)",
            "shorten simulation.duration, write --format parquet, or choose another folder",
        )
    if animate_to is not None:
        if not animate_to.lower().endswith(".gif") or not Path(animate_to).name[:-4]:
            fail(f"--animate: the file name must end in .gif; got {animate_to!r}")
        gif_dir = Path(animate_to).parent
        if gif_dir.exists() and not gif_dir.is_dir():
            fail(f"--animate: {gif_dir} is not a folder")
        if Path(animate_to).exists() and not force:
            fail(f"--animate: {animate_to} exists; pass --force to overwrite it")
    on_mujoco = sc.plant.type == "mujoco"
    show = not no_progress and (animate_to is not None or on_mujoco)
    frames = _frame_count(sc) if animate_to is not None else 0
    sim_weight = max(1, frames // 3)  # a run costs about a third of its animation
    # without figures, an animation, MuJoCo or the C controller, no series is held in memory:
    # it streams to OUT/series.csv as it is computed (or is not kept at all without --out)
    streamed = not (plot or animate_to is not None or on_mujoco or controller_impl == "c")
    res: Any = None
    staging = folder.staging() if folder is not None else nullcontext()
    with Progress("eeso run", sim_weight + frames, unit="%", enabled=show) as bar, staging as stage:
        bar.update(0, label="simulating")
        with mujoco_warnings(on_mujoco) as warnings:
            try:
                if not streamed:
                    res = _simulate(sc, backend, controller_impl, c_precision)
                    metrics = dict(res.metrics)
                    if stage is not None and fmt == "parquet":
                        res.to_parquet(stage / series, precision=precision)
                    elif stage is not None:
                        res.to_csv(stage / series)
                elif stage is not None and fmt == "parquet":
                    path = stage / series
                    metrics = simulate_to_parquet(sc, path, backend=backend, precision=precision)
                elif stage is not None:
                    metrics = simulate_to_csv(sc, stage / series, backend=backend)
                else:
                    metrics = simulate_metrics(sc, backend=backend)
            except (ValueError, ModuleNotFoundError) as err:
                fail(str(err))
        bar.update(sim_weight, label="simulated")
        doc = {
            **metrics,
            "linearised_decay_rate": decay_rate(sc),
            "provenance": provenance(backend, sc),
        }
        text = json.dumps(doc, indent=2, allow_nan=False)
        if stage is not None:
            write_records(stage, sc, doc, text, warnings)
            if plot:
                _write_figures(res, stage)
        if animate_to is not None:
            from eeso.plotting.animation import animate

            def frame_done(k: int, n: int) -> None:
                bar.update(sim_weight + k, label=f"GIF frame {k}/{n}")

            assert res is not None  # an animation needs the series: never streamed
            animate(res, animate_to, sc.robot.build(), progress=frame_done)
    if folder is not None and not plot:  # an earlier --plot's figures are not of this run
        folder.remove_own(FIGURES)
    if folder is not None:  # nor is the series an earlier run wrote in the other format
        folder.remove_own([f"series.{f}" for f in FORMATS if f != fmt])
    if as_json:
        click.echo(text)
    else:
        print_summary(sc.controller.type, doc, sc.simulation.convergence_tolerance)
    outcome = outcomes(metrics)
    if on_mujoco and outcome != CONVERGED:
        click.echo(mujoco_hint(sc, res), err=True)
    if outcome != CONVERGED:  # a script tells success from failure by the status alone
        if as_json or outcome != DIVERGED:  # (a diverged summary already said so on stderr)
            click.echo(
                f"eeso run: {not_converged_reason(metrics, sc.simulation.convergence_tolerance)}",
                err=True,
            )
        sys.exit(EXIT_DIVERGED)  # 3: diverged, or steady max error above the tolerance


def decay_rate(sc: Any) -> float | None:
    """The linearised loop's decay rate [1/s] for the linear methods (None otherwise)."""
    from eeso.analysis.margins import linearised_decay_rate

    return linearised_decay_rate(sc) if sc.plant.type == "ideal" else None


def write_records(
    stage: Path, sc: Any, doc: dict[str, Any], text: str, warnings: list[str]
) -> None:
    """metrics.json, scenario.toml (and MuJoCo's log) into the staging folder."""
    (stage / "metrics.json").write_text(text + "\n")
    (stage / "scenario.toml").write_text(scenario_toml(sc, doc["provenance"]["command"]))
    if warnings:
        (stage / MUJOCO_LOG).write_text("\n".join(warnings) + "\n")


def _simulate(sc: Any, backend: str, impl: str, c_precision: str = "double") -> Any:
    """The run: the built-in loop, or the loop closed by the generated C controller."""
    if impl == "python":
        return simulate(sc, backend=backend)
    from eeso.export import CController, CompilerError
    from eeso.sim import run_external

    if sc.plant.type != "ideal":
        fail("--controller-impl c: runs on the ideal plant only (plant.type = 'ideal')")
    try:
        ctrl = CController.from_scenario(sc, precision=c_precision)
    except CompilerError as err:
        fail(f"--controller-impl c: {err}")
    return run_external(sc, ctrl)


def _write_figures(res: Any, stage: Path) -> None:
    (stage / "figures").mkdir()
    res.plot().savefig(stage / FIGURES[0])
    for panel in PANELS:
        res.plot(panel).savefig(stage / "figures" / f"{panel}.png")


def _frame_count(sc: Scenario) -> int:
    import numpy as np

    from eeso.plotting.animation import frame_indices

    return int(frame_indices(np.zeros(sc.simulation.n_steps + 1)).size)


def not_converged_reason(m: dict[str, Any], tol: float) -> str:
    """Why a run counts as not converged: it diverged, or it has not settled (the verdict)."""
    if outcomes(m) == DIVERGED:
        return f"not converged: diverged at t = {m['diverged_at']:.3f} s (exit status 3)"
    return f"not converged, {verdict_reason(m, tol)} (exit status 3)"


def print_summary(name: str, m: dict[str, Any], tol: float) -> None:
    """The run's summary line: on stderr when it diverged, else on stdout."""
    outcome = outcomes(m)
    if outcome == DIVERGED:
        click.echo(f"{name}: DIVERGED at t = {m['diverged_at']:.3f} s", err=True)
        return
    if outcome == CONVERGED:
        word = "converged"
    elif m.get("growing"):
        word = "NOT CONVERGED (not settled: growing)"
    else:
        word = f"NOT CONVERGED (not settled: steady max error > {tol:g} m)"
    rate = m.get("growth_rate")
    trend = "" if rate is None else f", growth rate {rate:.3g} 1/s"
    linear = m.get("linearised_decay_rate")
    lin = "" if linear is None else f" (linearised loop: decay rate {linear:.3g} 1/s)"
    click.echo(
        f"{name}: {word}; steady RMS error {m['rms_error']:.3e} m, "
        f"max {m['max_error']:.3e} m{trend}{lin}, peak torque {m['max_torque']:.3g} N m"
    )


__all__ = [
    "decay_rate",
    "mujoco_hint",
    "mujoco_warnings",
    "not_converged_reason",
    "print_summary",
    "run",
    "write_records",
]
