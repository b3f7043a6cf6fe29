"""``eeso reproduce``: the paper's §4 simulation, every figure, a report and an animation."""

from __future__ import annotations

import json

import click

from eeso.cli.common import backend_option, fail, force_option, progress_option
from eeso.cli.outputs import OutFolder
from eeso.cli.progress import Progress
from eeso.cli.provenance import provenance, scenario_toml


@click.command()
@click.option(
    "--out",
    type=click.Path(file_okay=False),
    default="reproduction",
    show_default=True,
    help="Output folder: figures/, the report, metrics.json.",
)
@click.option(
    "--format",
    "fmt",
    type=click.Choice(["png", "svg", "pdf"]),
    default="png",
    show_default=True,
    help="Figure file format.",
)
@click.option(
    "--quick",
    is_flag=True,
    help="Shorten the runs to 6 s and the animation to 20 frames (smoke test; not the paper's numbers).",
)
@click.option(
    "--report",
    "report_name",
    default="report.md",
    show_default=True,
    metavar="NAME.md",
    help="File name of the Markdown report inside --out (e.g. reproduction.md for docs/).",
)
@click.option(
    "--animation/--no-animation",
    default=True,
    show_default=True,
    help="Also write figures/animation_eeso.gif.",
)
@backend_option()
@force_option
@progress_option
def reproduce(
    out: str,
    fmt: str,
    quick: bool,
    report_name: str,
    animation: bool,
    backend: str,
    force: bool,
    no_progress: bool,
) -> None:
    """Reproduce the paper's simulation (SPEC §5) for eeso, eso and eso-ff.

    Runs the paper scenario from the five initial conditions of its Fig. 5 and writes
    into OUT: figures/ (Figs. 2-8 of the paper for the EESO and the ESO, plus wheel
    torques, disturbance estimates and a log-scale error comparison), the report (the
    parameters, a metrics table, the paper's claims checked with numbers, the figures),
    metrics.json (the same numbers and a provenance block: eeso version, backend,
    command line, the resolved scenario), scenario.toml and figures/animation_eeso.gif.

    Everything is written into a staging folder first and moved into OUT only when the
    reproduction has finished: an interrupted run (exit 130 / 143) leaves no partial
    figures/. Files of OUT that eeso did not write are not overwritten without --force.

    \b
    Example:
      eeso reproduce --out docs --report reproduction.md
    """
    from eeso.reproduce import figure_list, paper_scenario, step_count
    from eeso.reproduce import reproduce as run_reproduction

    if not report_name.endswith(".md") or "/" in report_name or report_name.startswith("."):
        fail(f"--report: a plain file name ending in .md; got {report_name!r}")
    folder = OutFolder(out, force=force)
    names = [f"figures/{f.name}.{fmt}" for f in figure_list()]
    names += ["metrics.json", "scenario.toml", report_name]
    if animation:
        names.append("figures/animation_eeso.gif")
    folder.check(names)
    steps = step_count(animation)
    weights = ProgressWeights(steps, animation_weight=(2 if quick else 12) if animation else 0)
    with (
        Progress("eeso reproduce", weights.total, unit="%", enabled=not no_progress) as bar,
        folder.staging() as stage,
    ):

        def progress(done: float, total: int, label: str) -> None:
            bar.update(weights.units(done), label=label)

        written = run_reproduction(
            stage,
            fmt=fmt,
            quick=quick,
            animation=animation,
            report_name=report_name,
            backend=backend,
            progress=progress,
        )
        sc = paper_scenario(quick=quick)
        doc = json.loads(written.metrics.read_text())
        doc["provenance"] = provenance(backend, sc, quick=quick, format=fmt, animation=animation)
        doc["scenario"] = doc["provenance"]["scenario"]
        written.metrics.write_text(json.dumps(doc, indent=2, allow_nan=False) + "\n")
        (stage / "scenario.toml").write_text(scenario_toml(sc, doc["provenance"]["command"]))
    click.echo(
        f"wrote {folder.path / report_name}, {folder.path / 'metrics.json'}, "
        f"{folder.path / 'scenario.toml'} and {len(written.figures)} figures"
    )
    if written.animation is not None:
        gif = folder.path / written.animation.relative_to(stage)
        click.echo(f"wrote {gif} ({written.animation_frames} frames)")
    for c in written.claims:
        click.echo(f"  {c.verdict:>13}: {c.paper}")


class ProgressWeights:
    """Steps of ``eeso reproduce`` -> work units: the animation weighs as much as ~12 steps.

    Measured: a figure or a simulation takes 0.1-0.4 s, the 120-frame GIF about 5 s, so
    counting steps alone would show a 0:00:00 ETA during the longest step.

    Examples
    --------
    >>> w = ProgressWeights(17, animation_weight=12)
    >>> w.total, w.units(15), w.units(15.5), w.units(16), w.units(17)
    (28, 15, 21.0, 27.0, 28.0)
    """

    def __init__(self, steps: int, animation_weight: int) -> None:
        self.anim = animation_weight
        # the animation is the step before the last one (report and metrics)
        self.before = steps - 2 if animation_weight else steps
        self.total = steps - 1 + animation_weight if animation_weight else steps

    def units(self, done: float) -> float:
        """Work units for ``done`` steps (fractional inside the animation)."""
        if not self.anim or done <= self.before:
            return done
        inside = min(done - self.before, 1.0) * self.anim
        return self.before + inside + max(0.0, done - self.before - 1.0)


__all__ = ["reproduce"]
