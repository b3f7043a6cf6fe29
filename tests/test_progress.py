"""Progress: a plain line at least every few seconds when stderr is not a terminal."""

from __future__ import annotations

import io
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from eeso.cli import progress
from eeso.cli.progress import Progress, clock_text, eta_seconds

LINE = re.compile(r"^(?P<what>eeso \w+): .*elapsed (\d+:\d\d:\d\d), ETA (\d+:\d\d:\d\d|\?)")


def test_eta_is_time_based() -> None:
    # a quarter of the work in 10 s leaves 30 s, whatever the number of steps
    assert eta_seconds(10.0, 25.0, 100.0) == 30.0
    assert eta_seconds(10.0, 0.0, 100.0) is None
    assert clock_text(61.0) == "0:01:01"


def test_heartbeat_lines_while_one_step_runs() -> None:
    buf = io.StringIO()
    with Progress("eeso demo", 10, unit="runs", stream=buf, interval=0.2, live=False, delay=0) as p:
        p.update(5, label="half")
        # one long step: the heartbeat still prints (waited for, however loaded the machine)
        for _ in range(1200):
            if len(buf.getvalue().splitlines()) >= 4:
                break
            time.sleep(0.05)
    lines = buf.getvalue().splitlines()
    assert len(lines) >= 4
    assert lines[-2].startswith("eeso demo: 5/10 runs (50 %)") and lines[-2].endswith("- half")
    eta = lines[-2].split("ETA ")[1].split(" ")[0]
    assert eta != "0:00:00"  # half done after ~1 s: about 1 s left


def test_disabled_prints_nothing() -> None:
    buf = io.StringIO()
    with Progress("eeso demo", 3, stream=buf, enabled=False, live=False) as p:
        p.update(3)
    assert buf.getvalue() == ""


@pytest.mark.slow
def test_run_animate_reports_progress_off_terminal(tmp_path: Path) -> None:
    exe = Path(sys.executable).with_name("eeso")
    gif = tmp_path / "run.gif"
    r = subprocess.run(
        [str(exe), "run", "--set", "simulation.duration=6.0", "--animate", str(gif)],
        capture_output=True,
        text=True,
        check=False,
        # the first line at once and one every 0.2 s, so that a fast machine prints some too
        env={**os.environ, "EESO_PROGRESS_DELAY": "0", "EESO_PROGRESS_INTERVAL": "0.2"},
    )
    assert r.returncode == 0, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if LINE.match(ln)]
    # off a terminal: progress lines (how many depends on the machine's speed, not tested
    # here; the heartbeat test above checks the interval), never going back, the last at 100 %
    assert len(lines) >= 2
    assert lines[-1].startswith("eeso run: 100 %")
    pct = [int(m.group(1)) for ln in lines if (m := re.search(r"(\d+) %", ln))]
    assert len(pct) == len(lines) and pct == sorted(pct)
    assert any("GIF frame" in ln for ln in lines)
    assert gif.stat().st_mode & 0o777 == 0o644


def _notice_in(params: dict[str, object], cold: bool, monkeypatch: pytest.MonkeyPatch) -> str:
    """What a command with ``params`` prints on entering its progress, the cache ``cold`` or not."""
    import click

    monkeypatch.setattr(progress, "_notice_shown", False)
    monkeypatch.setattr(progress, "engine_cache_cold", lambda: cold)
    buf = io.StringIO()
    with click.Context(click.Command("run"), obj=None) as ctx:
        ctx.params.update(params)
        with Progress("eeso run", 1, stream=buf, enabled=False):
            pass
        with Progress("eeso run", 1, stream=buf, enabled=False):  # once per process
            pass
    return buf.getvalue()


def test_compile_notice_once_when_the_engine_compiles(monkeypatch: pytest.MonkeyPatch) -> None:
    line = progress.COMPILE_NOTICE.format(what="eeso run") + "\n"
    assert _notice_in({"backend": "auto", "no_progress": False}, True, monkeypatch) == line
    assert _notice_in({"backend": "numba"}, True, monkeypatch) == line
    assert _notice_in({"backend": "auto"}, False, monkeypatch) == ""  # cached: nothing
    assert _notice_in({"backend": "numpy"}, True, monkeypatch) == ""  # nothing to compile
    assert _notice_in({"backend": "auto", "no_progress": True}, True, monkeypatch) == ""


def test_engine_cache_cold_reads_the_disk_cache(monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("numba")
    import eeso
    from eeso.sim import compiled

    short = {"simulation.duration": 0.02, "simulation.steady_state_from": 0.01}
    eeso.simulate(eeso.load_scenario(overrides=short), backend="numba")
    assert progress.engine_cache_cold() is False  # just compiled (or loaded): cached
    monkeypatch.setattr(compiled, "STAMP", "0123456789ab")  # kernels no run has compiled
    assert progress.engine_cache_cold() is True
