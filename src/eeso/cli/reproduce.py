"""``eeso reproduce``: the paper's §4 simulation, every figure, a report and an animation."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from eeso.cli.common import backend_option, fail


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
def reproduce(
    out: str, fmt: str, quick: bool, report_name: str, animation: bool, backend: str
) -> None:
    """Reproduce the paper's simulation (SPEC §5) for eeso, eso and eso-ff.

    Runs the paper scenario from the five initial conditions of its Fig. 5 and writes
    into OUT: figures/ (Figs. 2-8 of the paper for the EESO and the ESO, plus wheel
    torques, disturbance estimates and a log-scale error comparison), the report (the
    parameters, a metrics table, the paper's claims checked with numbers, the figures),
    metrics.json (the same numbers) and figures/animation_eeso.gif.

    \b
    Example:
      eeso reproduce --out docs --report reproduction.md
    """
    from eeso.reproduce import reproduce as run_reproduction
    from eeso.reproduce import step_count

    folder = Path(out)
    if folder.exists() and not folder.is_dir():
        fail(f"--out: {out} exists and is not a directory")
    if not report_name.endswith(".md") or "/" in report_name or report_name.startswith("."):
        fail(f"--report: a plain file name ending in .md; got {report_name!r}")
    err = sys.stderr
    with click.progressbar(
        length=step_count(animation),
        label="eeso reproduce",
        item_show_func=lambda label: label,
        file=err,
    ) as bar:

        def progress(done: int, total: int, label: str) -> None:
            if err.isatty():
                bar.update(1, current_item=label)
            else:  # no terminal (CI logs, pipes): one line per step instead of a bar
                click.echo(f"[{done}/{total}] {label}", err=True)

        written = run_reproduction(
            folder,
            fmt=fmt,
            quick=quick,
            animation=animation,
            report_name=report_name,
            backend=backend,
            progress=progress,
        )
    click.echo(f"wrote {written.report}, {written.metrics} and {len(written.figures)} figures")
    if written.animation is not None:
        click.echo(f"wrote {written.animation} ({written.animation_frames} frames)")
    for c in written.claims:
        click.echo(f"  {c.verdict:>13}: {c.paper}")


__all__ = ["reproduce"]
