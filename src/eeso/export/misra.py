"""MISRA C:2012: the deviation list shipped with the generated C, and the check against it.

The generated files are checked with cppcheck's MISRA addon (``cppcheck --addon=misra
--std=c99``). Every finding it reports must be one of :data:`DEVIATIONS`: a rule, the place
in the files it is allowed (a function, the constants table, a header macro) and why. The
list is written beside the code as ``eeso_controller_misra.txt`` (:func:`deviation_text`)
and in docs/c_export.md; :func:`check` runs the addon and returns what is not covered.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import tempfile
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

#: Functions of the template that return early on refused input (rule 15.5).
EARLY_RETURN = (
    "eeso_all_finite",
    "eeso_controller_init",
    "eeso_sample_index",
    "eeso_controller_step",
)


@dataclass(frozen=True)
class Finding:
    """One finding of the addon: file name, line, rule, the line's text and its function."""

    file: str
    line: int
    rule: str
    text: str
    scope: str


@dataclass(frozen=True)
class Deviation:
    """A rule the generated code departs from, where, and why (``allows`` tells a finding)."""

    rule: str
    where: str
    why: str
    allows: Callable[[Finding], bool]


DEVIATIONS: tuple[Deviation, ...] = (
    Deviation(
        "2.5 (advisory: unused macro)",
        "eeso_controller.h: EESO_CONTROLLER_NAME, EESO_PRECISION and the EESO_Q_* "
        "formats of fixed point",
        "they describe the interface to the caller (which method, which precision, the "
        "fixed-point formats); the controller itself needs none of them.",
        lambda f: f.file.endswith(".h") and re.match(r"#define EESO_", f.text) is not None,
    ),
    Deviation(
        "8.9 (advisory: object used in one function defined at block scope)",
        "eeso_controller.c: the static const table of scenario constants (gains, nominal "
        "robot, limits, observer parameters) and the integer sine table",
        "kept together at the top of the file, each with the scenario key it comes from, so "
        "that a reviewer compares one table with the scenario; they are const, so no "
        "function can change them.",
        lambda f: f.scope == "" and f.text.startswith("static const "),
    ),
    Deviation(
        "15.5 (advisory: single point of exit)",
        "eeso_controller.c: " + ", ".join(EARLY_RETURN),
        "each refusal (NULL pointer, non-finite or off-grid input, error code) returns next "
        "to its check, before the state is touched; one exit would need a flag per check. "
        "Every return leaves the controller state as it was (tested).",
        lambda f: f.scope in EARLY_RETURN,
    ),
)

_FUNC = re.compile(r"^(?:static\s+)?[A-Za-z_][\w\s\*]*?\b([A-Za-z_]\w*)\s*\(")


def _scopes(lines: list[str]) -> list[str]:
    """The function each line is in ('' at file scope), from the layout the template prints."""
    out, pending, current, depth = [], "", "", 0
    for line in lines:
        if depth == 0:
            m = _FUNC.match(line)
            if m:
                pending = m.group(1)
            elif line.rstrip().endswith(";") and "(" not in line:
                pending = ""
        opened = depth + line.count("{") - line.count("}")
        if depth == 0 and "{" in line:
            current = pending
        out.append(current if depth > 0 or "{" in line else "")
        depth = opened
        if depth == 0:
            current = ""
    return out


def cppcheck() -> str | None:
    """The cppcheck command, or None where it is not installed."""
    return shutil.which("cppcheck")


def findings(folder: str | Path) -> list[Finding]:
    """Run the MISRA addon on ``eeso_controller.c`` (and the header it includes) in ``folder``."""
    exe = cppcheck()
    if exe is None:
        raise RuntimeError("cppcheck not found (apt-get install cppcheck)")
    folder = Path(folder)
    with tempfile.TemporaryDirectory(prefix="eeso-misra-") as build:
        proc = subprocess.run(
            [exe, "--addon=misra", "--std=c99", "-q", f"--cppcheck-build-dir={build}",
             "--template={file}\t{line}\t{id}", "eeso_controller.c"],
            cwd=folder, capture_output=True, text=True, check=False,
        )  # fmt: skip
    out = []
    texts: dict[str, list[str]] = {}
    for row in (proc.stderr + proc.stdout).splitlines():
        parts = row.split("\t")
        if len(parts) != 3 or not parts[1].isdigit():
            continue
        name, line, rule = Path(parts[0]).name, int(parts[1]), parts[2]
        if name not in texts:
            texts[name] = (folder / name).read_text().splitlines()
        src = texts[name]
        text = src[line - 1].strip() if 0 < line <= len(src) else ""
        scope = _scopes(src)[line - 1] if 0 < line <= len(src) else ""
        out.append(Finding(name, line, rule.removeprefix("misra-c2012-"), text, scope))
    return out


def undeviated(found: Iterable[Finding]) -> list[Finding]:
    """The findings no deviation of :data:`DEVIATIONS` allows."""
    return [
        f for f in found
        if not any(d.rule.split()[0] == f.rule and d.allows(f) for d in DEVIATIONS)
    ]  # fmt: skip


def deviation_text(marker: str) -> str:
    """``eeso_controller_misra.txt``: the deviation list, one entry per rule."""
    lines = [
        marker,
        "MISRA C:2012 deviations of eeso_controller.h / eeso_controller.c",
        "",
        "Checked with cppcheck's MISRA addon: cppcheck --addon=misra --std=c99 "
        "eeso_controller.c. Every finding it reports is one of these; any other is a bug.",
        "",
    ]
    for d in DEVIATIONS:
        lines += [f"Rule {d.rule}", f"  where: {d.where}", f"  why:   {d.why}", ""]
    return "\n".join(lines)


__all__ = ["DEVIATIONS", "Deviation", "Finding", "cppcheck", "deviation_text", "findings",
           "undeviated"]  # fmt: skip
