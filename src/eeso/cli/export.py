"""``eeso export c``: the scenario's controller as dependency-free C99 code (docs/c_export.md)."""

from __future__ import annotations

import shlex
import sys
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

import click

from eeso.cli.common import (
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
from eeso.embedded import embeddable

if TYPE_CHECKING:
    from eeso.export import CCode
    from eeso.scenario import Scenario

EXIT_VERIFY_FAILED = 4


@click.group(name="export")
def export_group() -> None:
    """Export the controller for a robot (c: C99 source generated from the control law)."""


@export_group.command(name="c")
@scenario_options
@controller_option(
    "Controller to export (overrides controller.type; 'ideal' needs the true state).",
    embeddable,
)
@value_option(
    "--precision",
    click.Choice(["double", "single", "fixed"]),
    "double",
    "Arithmetic and interface type: double; single (float, for an FPU without "
    "doubles); fixed (int32 Q formats chosen from a run of the scenario, integers only, "
    "for a core without FPU; prints the a-priori bound of the torque error it adds).",
)
@out_option(
    "Folder for eeso_controller.h and eeso_controller.c.",
    required=True,
)
@click.option(
    "--verify",
    is_flag=True,
    help="Compile with the system C compiler ($CC, default cc), run it in lockstep with "
    "eeso.Controller over the scenario and report the largest torque difference.",
)
@force_option
@progress_option
def export_c(
    scenario: str | None,
    sets: tuple[str, ...],
    controller: str | None,
    precision: str,
    out: str,
    verify: bool,
    force: bool,
    no_progress: bool,
) -> None:
    """Write OUT/eeso_controller.h and OUT/eeso_controller.c for SCENARIO (C99).

    Beside them, OUT/eeso_controller_misra.txt: the MISRA C:2012 deviation list (the rules
    cppcheck's MISRA addon reports, where and why; any other finding is a bug).

    The code (eeso.export.generate_c) is printed by sympy from the kernels the
    simulator runs, with the scenario's gains, observer discretisation, sample period,
    nominal model ([controller.model]) and actuator limits as constants. It uses no
    heap, no I/O, no mutable globals and from libm only sin, cos, sqrt and fabs. Every
    constant must fit the chosen precision (a key whose value does not is refused).

    The files are written together (staged, then moved in). A file in OUT that this
    command did not write (its first line is not the eeso marker) is not replaced
    unless --force is given.

    --verify compiles it (eeso.export.CController), drives it and eeso.Controller with
    the measurements of a simulated run of the scenario and reports the largest torque
    difference; double precision must agree to 1e-9 of the largest torque, fixed
    precision to its a-priori bound at every sample. Nothing is written unless the check
    passes.

    --precision fixed simulates the scenario (NumPy engine) and steps eeso.Controller over
    it to find every value's range: each value is an int32 in the Q format that holds 4
    times its largest magnitude; the interface formats are the EESO_Q_* macros of the
    header, time is integer nanoseconds. Only methods whose law has an integer form
    (eeso, eso, eso-ff, pid; smc without a bound) export in fixed point, and no
    actuator.torque_limit or torque_rate_limit.

    Exit status: 0 written, 2 bad input, a file in OUT not written by eeso (without
    --force), or no working compiler for --verify, 4 the lockstep check failed (nothing
    written in either case).
    """
    require_extra("eeso export c", "export")
    from eeso.export import generate_c
    from eeso.export.install import check_folder, install

    sc = scenario_from_cli(scenario, sets, **{"controller.type": controller})
    folder = Path(out)
    if folder.exists() and not folder.is_dir():
        fail(f"--out: {out} exists and is not a directory (it is a file)")
    words = ["eeso", "export", "c", *([scenario] if scenario else [])]
    words += [w for s in sets for w in ("--set", s)]
    words += [*(["--controller", controller] if controller else []), "--precision", precision]
    try:
        code = generate_c(sc, precision=precision, command=shlex.join([*words, "--out", out]))
        check_folder(folder, code.files, force=force)
    except ValueError as err:
        fail(_as_option(str(err)))
    if verify:
        _verify(sc, code)
    try:
        paths = install(code, folder, force=force)
    except ValueError as err:
        fail(_as_option(str(err)))
    except OSError as err:
        fail(f"--out: cannot write into {out}: {err.strerror or err}")
    for path in paths:
        click.echo(f"wrote {path}")
    if code.fixed is not None:
        click.echo(code.fixed.line())


def _verify(sc: Scenario, code: CCode) -> None:
    """--verify: compile, run in lockstep; one line and exit 2 (compiler) or 4 (check)."""
    from eeso.export import CController, CompilerError, find_compiler, lockstep

    try:
        find_compiler()
        with tempfile.TemporaryDirectory(prefix="eeso-export-") as tmp:
            report = lockstep(sc, c_controller=CController(code, sc.reference.build(), folder=tmp))
    except CompilerError as err:
        fail(f"--verify: {err}; nothing written")
    except (ValueError, OSError) as err:  # a library that loads but does not behave
        msg = " ".join(str(err).split())
        click.echo(
            f"error: --verify: the compiled controller failed: {msg}; nothing written", err=True
        )
        sys.exit(EXIT_VERIFY_FAILED)
    for line in report.lines():
        click.echo(line)
    if not report.passed:
        click.echo("error: lockstep check failed; nothing written", err=True)
        sys.exit(EXIT_VERIFY_FAILED)


def _as_option(message: str) -> str:
    """The library's argument names in the command line's terms."""
    for lib, cli in (
        ("folder: ", "--out: "),
        ("force=True", "--force"),
        ("precision 'double'", "--precision double"),
        ("precision 'single'", "--precision single"),
        ("precision 'fixed'", "--precision fixed"),
    ):
        message = message.replace(lib, cli)
    return message


__all__ = ["export_group"]
