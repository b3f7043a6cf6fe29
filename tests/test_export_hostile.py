"""Hostile input against ``eeso export c`` (issue 27): code injection through text, numbers
outside the precision's range, a user's files in ``--out``, a compiler that makes nothing.

Each test reproduces a defect found by hand: a command line, a scenario path or an ``--out``
folder that put live C into the header; ``controller.model.m = 1e-300`` with single
precision; ``eeso_controller.c`` of a user overwritten; ``--verify`` with ``CC=true`` ending
in a traceback. The injected code is looked for in what the C preprocessor keeps once
comments are removed (``gcc -fpreprocessed -E``), an independent reading of the text.
"""

from __future__ import annotations

import os
import shlex
import shutil
import subprocess
from pathlib import Path

import pytest
from click.testing import CliRunner

import eeso
from eeso.cli import cli
from eeso.export import MARKER, c_text, check_range, generate_c, install, is_generated
from eeso.export.templates import TEXT_SAFE

CC = shlex.split(os.environ.get("CC", "cc"))[0]
GCC = shutil.which("gcc")
needs_gcc = pytest.mark.skipif(GCC is None, reason="gcc is not installed: cannot compile")
STRICT = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wtrigraphs"]
SHORT = ["--set", "simulation.duration=2.0", "--set", "simulation.steady_state_from=1.0"]

HOSTILE = [
    "robot.l=0.5 # */ int injected = 1; /*",
    "x\n#error injected\n",
    "x\r\n#define injected 1",
    "x */ int injected; /* y",
    "end with a line splice \\",
    "??/\n#error injected",
    "??= ??( ??) ??' ??< ??> ??! ??-",
    'a "string" \\x41 \\n',
    "\x00\x01\x1b[31m\x7f",
    "unicode é ∗/ \u2028 \u0085 \ufeff",
    "%2A/ already escaped",
    "/" + "*" * 50 + "/",
    "x" * 5000 + "*/ int injected;",
]


def _code_only(path: Path, cwd: Path) -> str:
    """The C text of ``path`` with comments removed by the preprocessor itself."""
    assert GCC is not None
    out = subprocess.run(
        [GCC, "-fpreprocessed", "-dD", "-E", "-P", str(path)],
        cwd=cwd, capture_output=True, text=True, check=True,
    )  # fmt: skip
    return out.stdout


def _compile(folder: Path) -> None:
    """Compile the source and a file that includes the header, both with -Werror."""
    assert GCC is not None
    (folder / "use.c").write_text(
        '#include "eeso_controller.h"\n'
        "int use(void);\n"
        "int use(void)\n{\n    static eeso_controller c;\n"
        "    const eeso_real pose[3] = {0, 0, 0}, ref[6] = {0, 0, 0, 0, 0, 0};\n"
        "    eeso_real tau[2];\n"
        "    if (eeso_controller_init(&c, 0.0, pose, ref) != EESO_OK) {\n        return -1;\n    }\n"
        "    return eeso_controller_step(&c, 0.0, pose, ref, tau);\n}\n"
    )
    for src in ("eeso_controller.c", "use.c"):
        proc = subprocess.run(
            [GCC, *STRICT, "-c", src, "-o", src + ".o"],
            cwd=folder, capture_output=True, text=True, check=False,
        )  # fmt: skip
        assert proc.returncode == 0, proc.stderr


# -- the escaping function ----------------------------------------------------------------


@pytest.mark.parametrize("text", HOSTILE)
def test_c_text_leaves_nothing_c_could_read(text: str) -> None:
    out = c_text(text)
    assert set(out) <= TEXT_SAFE | {"%"}
    assert all(0x20 <= ord(ch) < 0x7F for ch in out)
    for bad in ("*", "/*", "*/", "??", "\\", '"', "\n", "\r"):
        assert bad not in out
    assert len(out) <= 600


def test_c_text_every_pair_of_characters() -> None:
    """No two adjacent characters of any input form a comment opener or closer (all pairs of
    ASCII characters, and each followed by a newline)."""
    chars = [chr(i) for i in range(128)]
    for a in chars:
        for b in chars:
            out = c_text(a + b)
            assert "*" not in out and "\\" not in out and "?" not in out and '"' not in out


@pytest.mark.parametrize("text", HOSTILE[:-1])
def test_c_text_is_percent_encoding(text: str) -> None:
    """Nothing is lost: the standard library's URL decoder gives the text back."""
    from urllib.parse import unquote

    assert unquote(c_text(text)) == text
    plain = "eeso export c robot.toml --set robot.l=0.8 --out firmware/eeso"
    assert c_text(plain) == plain


# -- injection through the command line, paths and --out ---------------------------------


@needs_gcc
@pytest.mark.parametrize("text", HOSTILE[:8])
def test_hostile_command_line_compiles_and_injects_nothing(tmp_path: Path, text: str) -> None:
    code = generate_c(eeso.load_scenario(), command=text)
    code.write(tmp_path)
    _compile(tmp_path)
    for name in code.files:
        assert "injected" not in _code_only(tmp_path / name, tmp_path)
    assert code.header.startswith(MARKER + "\n")


@needs_gcc
def test_cli_set_with_a_comment_terminator(tmp_path: Path) -> None:
    """The defect: ``--set 'robot.l=0.5 # */ int injected = 1; /*'`` put live C in the header."""
    out = tmp_path / "out"
    res = CliRunner().invoke(
        cli, ["export", "c", "--set", "robot.l=0.5 # */ int injected = 1; /*", "--out", str(out)]
    )
    assert res.exit_code == 0, res.output
    header = (out / "eeso_controller.h").read_text()
    assert "injected" in header  # the command is quoted (escaped), for regeneration
    assert "injected" not in _code_only(out / "eeso_controller.h", out)
    _compile(out)


@needs_gcc
def test_cli_newlines_in_scenario_path_and_out(tmp_path: Path) -> None:
    """The defect: a newline in the scenario's path or in --out injected ``#error``/``#define``."""
    folder = tmp_path / "in\n#error injected\n ??*"  # the path holds "??*/" and "*/"
    folder.mkdir()
    scen = folder / "robot\n#define injected 1\n.toml"
    scen.write_text("[robot]\nl = 0.8\n")
    out = tmp_path / "out\n#error injected\n"
    res = CliRunner().invoke(cli, ["export", "c", str(scen), "--out", str(out)])
    assert res.exit_code == 0, res.output
    for name in ("eeso_controller.h", "eeso_controller.c"):
        assert "#error" not in _code_only(out / name, out)
        assert "injected" not in _code_only(out / name, out)
    _compile(out)


@needs_gcc
def test_hostile_values_in_scenario_strings(tmp_path: Path) -> None:
    """Scenario-derived text (the reference file's path, through its key) and extreme but
    valid numbers compile under -Werror in both precisions."""
    csv = tmp_path / "ref ??* #error\n.csv"
    csv.write_text("t,x,y\n0,0,0\n10,1,1\n20,2,0\n")
    sc = eeso.load_scenario(
        overrides={
            "reference.type": "csv",
            "reference.path": str(csv),
            "controller.model.m": 1e-30,
            "controller.kp": 1e12,
            "actuator.torque_limit": 1e-30,
            "simulation.duration": 20.0,
        }
    )
    for precision in ("double", "single"):
        folder = tmp_path / precision
        generate_c(sc, precision=precision, command=f"eeso export c {csv}").write(folder)
        _compile(folder)


# -- numbers against the precision's range ---------------------------------------------


def test_single_precision_refuses_a_mass_it_cannot_hold(tmp_path: Path) -> None:
    """The defect: ``controller.model.m = 1e-300`` with single precision gave a header that
    fails -Werror (and without it a zero mass)."""
    sc = eeso.load_scenario(overrides={"controller.model.m": 1e-300})
    with pytest.raises(ValueError, match=r"controller\.model\.m = 1e-300 .*'single'"):
        generate_c(sc, precision="single")
    assert "NOM_M = 1e-300;" in generate_c(sc, precision="double").source
    out = tmp_path / "c"
    res = CliRunner().invoke(
        cli,
        ["export", "c", "--set", "controller.model.m=1e-300", "--precision", "single",
         "--out", str(out)],
    )  # fmt: skip
    assert res.exit_code == 2, res.output
    assert "controller.model.m = 1e-300" in res.output and "--precision single" in res.output
    assert "Traceback" not in res.output
    assert not out.exists()


@pytest.mark.parametrize(
    "overrides, key",
    [
        ({"robot.m": 1e-39}, "robot.m"),  # the nominal model falls back to the robot
        ({"controller.model.j": 1e-45}, "controller.model.j"),
        ({"actuator.torque_limit": 1e-40}, "actuator.torque_limit"),
        (
            {"actuator.torque_rate_limit": 1e-36},  # x Ts = 1e-39: a float subnormal
            "actuator.torque_rate_limit * controller.sample_period",
        ),
    ],
)
def test_range_errors_name_the_key(overrides: dict[str, float], key: str) -> None:
    sc = eeso.load_scenario(overrides=overrides)
    with pytest.raises(ValueError, match="outside the range") as err:
        generate_c(sc, precision="single")
    assert str(err.value).startswith(key)
    generate_c(sc, precision="double")  # a double holds them


def test_check_range_bounds() -> None:
    """The limits are those of IEEE single (numpy's finfo, an independent source)."""
    import numpy as np

    fi = np.finfo(np.float32)
    assert check_range(float(fi.tiny), "single", "k") == float(fi.tiny)
    assert check_range(float(fi.max), "single", "k") == float(fi.max)
    assert check_range(0.0, "single", "k") == 0.0
    for bad in (float(fi.tiny) / 2, float(fi.max) * 2, float("inf"), float("nan")):
        with pytest.raises(ValueError, match="k = "):
            check_range(bad, "single", "k")
    with pytest.raises(ValueError, match="'double'"):
        check_range(5e-324, "double", "k")


# -- writing into --out -------------------------------------------------------------------


def test_a_users_file_is_not_overwritten_without_force(tmp_path: Path) -> None:
    """The defect: ``eeso export c`` overwrote a user's eeso_controller.c in --out."""
    mine = tmp_path / "eeso_controller.c"
    mine.write_text("/* my own controller */\nint x;\n")
    res = CliRunner().invoke(cli, ["export", "c", "--out", str(tmp_path)])
    assert res.exit_code == 2, res.output
    assert "eeso_controller.c" in res.output and "--force" in res.output
    assert mine.read_text() == "/* my own controller */\nint x;\n"
    assert not (tmp_path / "eeso_controller.h").exists()  # both or neither
    assert sorted(p.name for p in tmp_path.iterdir()) == ["eeso_controller.c"]

    res = CliRunner().invoke(cli, ["export", "c", "--out", str(tmp_path), "--force"])
    assert res.exit_code == 0, res.output
    assert is_generated(mine) and is_generated(tmp_path / "eeso_controller.h")
    # its own files are replaced without --force; no staging folder is left behind
    res = CliRunner().invoke(cli, ["export", "c", "--out", str(tmp_path), "--set", "robot.l=0.7"])
    assert res.exit_code == 0, res.output
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "eeso_controller.c",
        "eeso_controller.h",
        "eeso_controller_misra.txt",
    ]


def test_a_symlink_or_folder_in_out_is_refused(tmp_path: Path) -> None:
    target = tmp_path / "elsewhere.c"
    target.write_text(MARKER + "\n")  # even a file that looks generated, behind a link
    out = tmp_path / "out"
    out.mkdir()
    (out / "eeso_controller.h").symlink_to(target)
    res = CliRunner().invoke(cli, ["export", "c", "--out", str(out)])
    assert res.exit_code == 2 and "eeso_controller.h" in res.output
    assert target.read_text() == MARKER + "\n"
    (out / "eeso_controller.h").unlink()
    (out / "eeso_controller.c").mkdir()
    res = CliRunner().invoke(cli, ["export", "c", "--out", str(out), "--force"])
    assert res.exit_code == 2 and "is a directory" in res.output
    assert sorted(p.name for p in out.iterdir()) == ["eeso_controller.c"]


def test_install_moves_both_or_neither(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A failure while moving the second file puts the first one back as it was."""
    old = generate_c(eeso.load_scenario())
    install(old, tmp_path)
    before = {p.name: p.read_text() for p in tmp_path.iterdir()}
    new = generate_c(eeso.load_scenario(overrides={"robot.l": 0.7}))
    real_replace = os.replace
    calls: list[str] = []

    def flaky(src: object, dst: object) -> None:
        calls.append(str(dst))
        if len(calls) == 2:
            raise OSError(28, "No space left on device")
        real_replace(src, dst)  # type: ignore[arg-type]

    monkeypatch.setattr(os, "replace", flaky)
    with pytest.raises(OSError):
        install(new, tmp_path)
    monkeypatch.setattr(os, "replace", real_replace)
    assert {p.name: p.read_text() for p in tmp_path.iterdir()} == before
    install(new, tmp_path)
    assert (tmp_path / "eeso_controller.c").read_text() == new.source


# -- --verify with a compiler that does not work ----------------------------------------


@pytest.mark.parametrize(
    "cc, message",
    [
        ("false", "exited with status 1"),
        ("true", "made no libeeso_controller.so"),
    ],
)
def test_verify_with_a_broken_compiler_is_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, cc: str, message: str
) -> None:
    """The defect: ``--verify`` with a CC that makes no library ended in a traceback."""
    if shutil.which(cc) is None:
        pytest.skip(f"no {cc} on PATH")
    monkeypatch.setenv("CC", cc)
    out = tmp_path / "c"
    res = CliRunner().invoke(cli, ["export", "c", *SHORT, "--verify", "--out", str(out)])
    assert res.exit_code == 2, res.output
    assert "Traceback" not in res.output and isinstance(res.exception, SystemExit)
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: --verify:") and message in lines[0]
    assert not out.exists()


def test_verify_with_a_compiler_that_makes_garbage(tmp_path: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """A "compiler" that writes a file that is no shared library: one line, exit 2."""
    fake = tmp_path / "fakecc"
    fake.write_text('#!/bin/sh\nwhile [ "$1" != "-o" ]; do shift; done\necho not-elf > "$2"\n')
    fake.chmod(0o755)
    monkeypatch.setenv("CC", str(fake))
    out = tmp_path / "c"
    res = CliRunner().invoke(cli, ["export", "c", *SHORT, "--verify", "--out", str(out)])
    assert res.exit_code == 2, res.output
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and "cannot be loaded" in lines[0]
    assert not out.exists()
