"""``eeso reproduce``: the paper's §4 simulation, every figure, a report and an animation."""

from __future__ import annotations

import json

import click

from eeso.cli.common import (
    backend_option,
    fail,
    force_option,
    out_option,
    progress_option,
    value_option,
)
from eeso.cli.outputs import OutFolder
from eeso.cli.progress import Progress
from eeso.cli.provenance import provenance, scenario_toml


@click.command()
@out_option(
    "Output folder: figures/, the report, metrics.json.",
    default="reproduction",
    show_default=True,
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
@value_option(
    "--workers",
    click.IntRange(1, 2),
    None,
    "Processes that draw the figures and the GIF, 1 or 2 (the files are the same) "
    "[default: 2 where fork and two CPUs are available, else 1].",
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
    workers: int | None,
    backend: str,
    force: bool,
    no_progress: bool,
) -> None:
    """Reproduce the paper's simulation (paper §4) for eeso, eso and eso-ff.

    Runs the paper scenario from the five initial conditions of its Fig. 5 and writes
    into OUT: figures/ (Figs. 2-8 of the paper for the EESO and the ESO, plus wheel
    torques, disturbance estimates and a log-scale error comparison), the report (the
    parameters, a metrics table, the paper's claims checked with numbers, the figures),
    metrics.json (the same numbers and a provenance block: eeso version, backend,
    command line, the resolved scenario), scenario.toml and figures/animation_eeso.gif.

    Everything is written into a staging folder first and moved into OUT only when the
    reproduction has finished: an interrupted run (exit 130 / 143) leaves no partial
    figures/. Files of OUT that eeso did not write are not overwritten without --force.
    The figures and the GIF are drawn on two processes where two CPUs are free (--workers);
    the GIF's frames are blitted (the figure is drawn once) and counted in the progress.

    \b
    Example:
      eeso reproduce --out docs --report reproduction.md
    """  # noqa: D301 - click's \b (no rewrap) marker is the escape itself
    from eeso.reproduce import figure_list, paper_scenario, work_units
    from eeso.reproduce import reproduce as run_reproduction

    if not report_name.endswith(".md") or "/" in report_name or report_name.startswith("."):
        fail(f"--report: a plain file name ending in .md; got {report_name!r}")
    folder = OutFolder(out, force=force)
    names = [f"figures/{f.name}.{fmt}" for f in figure_list()]
    names += ["metrics.json", "scenario.toml", report_name]
    if animation:
        names.append("figures/animation_eeso.gif")
    folder.check(names)
    with (
        Progress(
            "eeso reproduce", work_units(animation, quick=quick), unit="%", enabled=not no_progress
        ) as bar,
        folder.staging() as stage,
    ):

        def progress(done: float, total: float, label: str) -> None:
            bar.update(done, label=label)

        written = run_reproduction(
            stage,
            fmt=fmt,
            quick=quick,
            animation=animation,
            report_name=report_name,
            backend=backend,
            progress=progress,
            workers=workers,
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


__all__ = ["reproduce"]
