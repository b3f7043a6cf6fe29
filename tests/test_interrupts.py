"""SIGINT -> exit 130, SIGTERM -> 143: one line on stderr, no traceback, no partial output."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

EXE = str(Path(sys.executable).with_name("eeso"))
EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def interrupt(
    args: list[str], when: str, sig: int, cwd: Path, after: int = 0
) -> tuple[int, list[str]]:
    """Run ``eeso ARGS``, send ``sig`` to its process group once a stderr line contains
    ``when`` (and, with ``after``, reports at least that much work done: the middle of a run,
    not its start-up); return the exit status and the stderr lines that are not progress lines.
    Progress lines come every 0.1 s (``EESO_PROGRESS_INTERVAL``), so a fast command is still
    caught in the act."""
    env = {**os.environ, "EESO_PROGRESS_INTERVAL": "0.1", "EESO_PROGRESS_DELAY": "0"}
    p = subprocess.Popen(
        [EXE, *args], cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
        text=True, start_new_session=True, env=env,
    )  # fmt: skip
    assert p.stderr is not None
    lines = []
    for line in p.stderr:
        lines.append(line.rstrip("\n"))
        if when in line and _done(line) >= after:
            os.killpg(p.pid, sig)  # as Ctrl-C does: every process of the group
            break
    rest = p.stderr.read()
    rc = p.wait(timeout=120)
    lines += rest.splitlines()
    return rc, [ln for ln in lines if " elapsed " not in ln]


def _done(line: str) -> float:
    """The work done in a progress line (``what: 12/480 runs (...)``), 0 if it has none."""
    head = line.split(": ", 1)[-1].split("/", 1)[0].split(" ")[0]
    try:
        return float(head)
    except ValueError:
        return 0.0


@pytest.mark.slow
@pytest.mark.parametrize(("sig", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_run_animate_interrupted(tmp_path: Path, sig: int, code: int) -> None:
    gif = tmp_path / "a.gif"
    out = tmp_path / "out"
    args = ["run", "--out", str(out), "--animate", str(gif)]
    rc, err = interrupt(args, "GIF frame", sig, tmp_path)
    assert rc == code
    assert err == [
        f"eeso run: interrupted by {signal.Signals(sig).name}; no partial output was written"
    ]
    assert not gif.exists() and not list(tmp_path.glob(".*"))


@pytest.mark.slow
def test_reproduce_interrupted_leaves_no_figures(tmp_path: Path) -> None:
    out = tmp_path / "rep"
    rc, err = interrupt(
        ["reproduce", "--quick", "--out", str(out)], "figure ", signal.SIGINT, tmp_path
    )
    assert rc == 130 and len(err) == 1 and "Traceback" not in err[0]
    assert not out.exists() or not any(out.rglob("*.png"))


@pytest.mark.slow
def test_sweep_interrupted_without_worker_tracebacks(tmp_path: Path) -> None:
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(
        f'base = "{EXAMPLES / "sweep_base.toml"}"\ncontrollers = ["eeso", "eso"]\n[grid]\n'
        '"robot.l" = { start = 0.3, stop = 1.5, num = 40 }\n'
        '"observer.bandwidth" = [10.0, 15.0, 20.0, 30.0, 45.0, 60.0]\n'
    )
    args = [
        "sweep",
        str(sweep),
        "--out",
        str(tmp_path / "sw"),
        "--workers",
        "2",
        "--chunk-size",
        "2",
    ]
    rc, err = interrupt(args, "runs (", signal.SIGINT, tmp_path, after=20)
    assert rc == 130
    assert err == [
        "eeso sweep: interrupted by SIGINT; finished chunks are kept; rerun the same command "
        "to resume"
    ]


def test_a_failed_dask_task_ends_in_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    """``eeso sweep`` and ``eeso bench`` end a failed task the same way: one line, exit 1."""
    pytest.importorskip("distributed")
    from eeso.cli.signals import resumable
    from eeso.sweep import SweepError

    with pytest.raises(SystemExit) as end, resumable("eeso bench", "runs"):
        raise SweepError("chunk_size: a task failed")
    assert end.value.code == 1
    assert capsys.readouterr().err == (
        "error: --chunk-size: a task failed\nfinished runs are kept; rerun to resume\n"
    )


def test_python_m_eeso_is_the_eeso_command() -> None:
    r = subprocess.run(
        [sys.executable, "-m", "eeso", "--version"], capture_output=True, text=True, check=False
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == f"eeso, version {__import__('eeso').__version__}"


# Ctrl-C while Python is still importing (before any command runs), made deterministic: an
# import hook raises the interrupt when the CLI imports its `run` module, as a signal would.
STARTUP = """
import sys
sys.argv[0] = {argv0!r}
class Interrupt(KeyboardInterrupt):
    signum = {signum}
class Finder:
    def find_spec(self, name, path=None, target=None):
        if name == "eeso.cli.run":
            raise Interrupt()
sys.meta_path.insert(0, Finder())
from eeso.cli import main
main()
"""


@pytest.mark.parametrize(("sig", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_interrupt_while_starting_is_one_line(sig: int, code: int) -> None:
    script = STARTUP.format(argv0=EXE, signum=int(sig))
    r = subprocess.run(
        [sys.executable, "-c", script, "run"], capture_output=True, text=True, check=False
    )
    assert r.returncode == code
    name = signal.Signals(sig).name
    assert r.stderr == f"eeso: interrupted by {name} while starting; nothing was written\n"


def test_importing_eeso_as_a_library_keeps_python_s_interrupt() -> None:
    # not the eeso program: the traceback (and Python's own exit) are left alone
    script = STARTUP.format(argv0="my_script.py", signum=int(signal.SIGINT))
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=False)
    assert "Traceback" in r.stderr and r.stderr.endswith("Interrupt\n")


def test_interrupted_sync_cancel_record_is_dropped_and_nothing_else() -> None:
    import logging

    from eeso.sweep.cluster import interrupted_sync_cancel as _interrupted_sync_cancel

    def record(exc: BaseException | None) -> logging.LogRecord:
        info = (type(exc), exc, None) if exc is not None else None
        return logging.LogRecord("tornado.application", logging.ERROR, "", 0, "x", (), info)

    lost = NameError(
        "cannot access free variable 'future' where it is not associated with a value in "
        "enclosing scope"
    )
    assert not _interrupted_sync_cancel(record(lost))
    assert _interrupted_sync_cancel(record(NameError("name 'x' is not defined")))
    assert _interrupted_sync_cancel(record(RuntimeError("future")))
    assert _interrupted_sync_cancel(record(None))
