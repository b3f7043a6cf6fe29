"""The explorer against hostile page input (issue 27): file reads, long runs, the event loop.

Defects reproduced: ``reference.type = "csv"`` with ``reference.path = "/etc/shadow"`` in the
keys box printed the file's first line in the page; one ``simulation.dt = 1e-5`` change kept
the server's event loop busy for about 100 s (and 3.2 GB resident); an older change's run was
drawn after a newer one's. The page-level tests build the real page on a Bokeh ``Document``
and run its event-loop callbacks by hand, with a simulation that waits on an event.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import Any

import pytest
from click.testing import CliRunner

from eeso.cli import cli
from eeso.explore.core import Explorer
from eeso.explore.guard import MAX_STEPS, LatestRunner
from eeso.scenario import ScenarioError

SHORT = {"simulation.duration": 2.0, "simulation.steady_state_from": 1.0}
SECRET = "root:$6$secret-hash:19000:0:99999:7:::"


@pytest.fixture()
def scenario_dir(tmp_path: Path) -> Path:
    folder = tmp_path / "project"
    folder.mkdir()
    (folder / "robot.toml").write_text("[simulation]\nduration = 2.0\nsteady_state_from = 1.0\n")
    (folder / "path.csv").write_text("t,x,y\n0,5,0\n1,5,1\n2,4,2\n")
    (folder / "secret.csv").write_text(SECRET + "\n")
    (tmp_path / "outside.csv").write_text(SECRET + "\n")
    return folder


def _refused(ex: Explorer, extra: str) -> str:
    with pytest.raises(ScenarioError) as err:
        ex.scenario({}, extra)
    return str(err.value)


@pytest.mark.parametrize(
    "extra",
    [
        'reference.type = "csv"\nreference.path = "{outside}"',
        'reference = {{type = "csv", path = "{outside}"}}',
        'reference.type = "csv"\nreference.path = "../outside.csv"',
        'reference.type = "csv"\nreference.path = "/etc/shadow"',
        'reference.type = "csv"\nreference.path = "/etc/passwd"',
    ],
)
def test_files_outside_the_scenario_folder_are_refused(scenario_dir: Path, extra: str) -> None:
    ex = Explorer(scenario_dir / "robot.toml", backend="numpy")
    msg = _refused(ex, extra.format(outside=scenario_dir.parent / "outside.csv"))
    assert "reference.path" in msg and "only under" in msg and str(scenario_dir) in msg
    assert "secret-hash" not in msg and "root:" not in msg


def test_a_link_out_of_the_folder_is_refused(scenario_dir: Path) -> None:
    (scenario_dir / "link.csv").symlink_to(scenario_dir.parent / "outside.csv")
    ex = Explorer(scenario_dir / "robot.toml", backend="numpy")
    msg = _refused(ex, 'reference.type = "csv"\nreference.path = "link.csv"')
    assert "only under" in msg and "secret-hash" not in msg


def test_a_refused_file_inside_the_folder_shows_nothing_it_holds(scenario_dir: Path) -> None:
    """Inside the folder the file is read, but a message never quotes it (the loader's own
    message names the CSV header it found)."""
    ex = Explorer(scenario_dir / "robot.toml", backend="numpy")
    msg = _refused(ex, 'reference.type = "csv"\nreference.path = "secret.csv"')
    assert "reference.path" in msg and "not a readable CSV" in msg
    assert "secret-hash" not in msg and "root:" not in msg
    sc = ex.scenario({}, 'reference.type = "csv"\nreference.path = "path.csv"')
    assert sc.reference.type == "csv"


def test_data_dir_and_no_scenario(scenario_dir: Path) -> None:
    ex = Explorer(overrides=SHORT, backend="numpy")  # the paper scenario: no folder at all
    msg = _refused(ex, f'reference.type = "csv"\nreference.path = "{scenario_dir / "path.csv"}"')
    assert "--data-dir" in msg
    ex = Explorer(overrides=SHORT, backend="numpy", data_dir=scenario_dir)
    extra = f'reference.type = "csv"\nreference.path = "{scenario_dir / "path.csv"}"'
    assert ex.scenario({}, extra).reference.type == "csv"
    outside = scenario_dir.parent / "outside.csv"
    msg = _refused(ex, f'reference.type = "csv"\nreference.path = "{outside}"')
    assert "only under" in msg


def test_a_run_over_the_step_budget_is_refused_before_it_runs(scenario_dir: Path) -> None:
    ex = Explorer(scenario_dir / "robot.toml", backend="numpy")

    def never(*args: Any, **kwargs: Any) -> None:
        raise AssertionError("simulated a refused scenario")

    ex.run = never  # type: ignore[method-assign]
    msg = _refused(ex, "simulation.dt = 1e-5\nsimulation.duration = 20.0")  # the defect
    assert "simulation.dt" in msg and f"{MAX_STEPS:.0e}" in msg and "2e+06 steps" in msg
    assert ex.scenario({}, "simulation.dt = 1e-4").simulation.dt == 1e-4  # 2e4 steps: fine
    with pytest.raises(ScenarioError, match="simulation.dt"):
        Explorer(overrides={**SHORT, "simulation.duration": 30.0, "simulation.dt": 1e-4})


def test_cli_refuses_a_start_over_the_budget_and_a_missing_data_dir(tmp_path: Path) -> None:
    pytest.importorskip("bokeh", reason="bokeh is not installed (eeso[explore])")
    res = CliRunner().invoke(cli, ["explore", "--no-browser", "--set", "simulation.dt=1e-5"])
    assert res.exit_code == 2 and "simulation.dt" in res.output and "Traceback" not in res.output
    res = CliRunner().invoke(cli, ["explore", "--no-browser", "--data-dir", str(tmp_path / "no")])
    assert res.exit_code == 2 and "--data-dir" in res.output


# -- the worker and its cancellation --------------------------------------------------------


def test_latest_runner_cancels_and_supersedes() -> None:
    r = LatestRunner()
    go = threading.Event()
    ran: list[str] = []
    threads: list[str] = []

    def job(name: str) -> str:
        threads.append(threading.current_thread().name)
        if name == "first":
            assert go.wait(30)
        ran.append(name)
        return name

    first = r.submit("page", job, "first")
    second = r.submit("page", job, "second")
    third = r.submit("page", job, "third")
    assert second.cancelled()  # never started: a newer change came
    assert not r.is_latest("page", first) and r.is_latest("page", third)
    go.set()
    assert third.result(30) == "third" and first.result(30) == "first"
    assert ran == ["first", "third"]
    assert all(t.startswith("eeso-explore") for t in threads)
    assert threading.current_thread().name not in threads
    other = r.submit("other page", job, "x")  # pages do not cancel each other
    assert other.result(30) == "x" and r.is_latest("page", third)
    r.shutdown()


def _pump(doc: Any, until: Any, timeout: float = 60.0) -> None:
    """Run the document's next-tick callbacks (what the server's event loop does) until
    ``until()`` holds."""
    deadline = time.monotonic() + timeout
    while not until():
        for cb in list(doc.session_callbacks):
            doc.remove_next_tick_callback(cb)
            cb.callback()
        if time.monotonic() > deadline:
            raise AssertionError("the page never got there")
        time.sleep(0.01)


@pytest.mark.slow
def test_the_page_simulates_off_the_event_loop_and_newer_changes_win() -> None:
    pytest.importorskip("bokeh", reason="bokeh is not installed (eeso[explore])")
    from bokeh.document import Document

    from eeso.explore.app import Page

    ex = Explorer(overrides=SHORT, backend="numpy")
    real_run = ex.run
    release = threading.Event()
    calls: list[tuple[float, str | None, str, bool]] = []

    def slow_run(sc: Any, controller: str | None = None) -> Any:
        released = release.wait(30) if not calls else True
        calls.append((sc.controller.kp, controller, threading.current_thread().name, released))
        return real_run(sc, controller)

    ex.run = slow_run  # type: ignore[method-assign]
    doc = Document()
    page = Page(doc, ex)  # its first run waits for `release`: Page must return anyway
    assert 'data-state="running"' in page.status.text
    page.sliders["kp"].value = 50.0
    page.refresh()  # a change while the first run is still going: queued
    page.sliders["kp"].value = 60.0
    page.refresh()  # and a newer one: the queued run is cancelled, never simulated
    release.set()
    _pump(doc, lambda: 'data-state="ok"' in page.status.text)
    _pump(doc, lambda: len(page.results) == 4)
    chosen = [c for c in calls if c[1] is None]
    assert [c[0] for c in chosen] == [103.0, 60.0]  # 50 never ran
    assert chosen[0][3] is True  # the first run was released, so Page() had returned
    assert all(c[2].startswith("eeso-explore") for c in calls)
    assert page.scenario.controller.kp == 60.0 and 'data-run="1"' in page.status.text
    assert page.results["eeso"].metrics == real_run(page.scenario).metrics
    ex.runner.shutdown()


def idle(ex: Explorer) -> None:
    """Wait until the explorer's one worker thread has run every job given before."""
    ex.runner._pool.submit(lambda: None).result(timeout=60)


def test_a_refused_value_outlives_the_run_still_going() -> None:
    """A run started before a refused change does not clear the refusal when it ends."""
    pytest.importorskip("bokeh", reason="bokeh is not installed (eeso[explore])")
    from bokeh.document import Document

    from eeso.explore.app import Page

    ex = Explorer(overrides=SHORT, backend="numpy")
    real_run = ex.run
    release = threading.Event()

    def slow_run(sc: Any, controller: str | None = None) -> Any:
        release.wait(30)
        return real_run(sc, controller)

    doc = Document()
    page = Page(doc, ex)
    ex.run = slow_run  # type: ignore[method-assign]
    _pump(doc, lambda: 'data-state="ok"' in page.status.text)
    page.sliders["kp"].value = 50.0
    page.refresh()  # valid: runs on the worker, held there
    page.sliders["period_ms"].value = 3.0  # 2 s is no whole multiple of 3 ms: refused
    page.refresh()
    assert 'data-state="refused"' in page.status.text
    release.set()
    idle(ex)  # the held run has ended and handed its result to the page
    for cb in list(doc.session_callbacks):  # what it hands to the page
        doc.remove_next_tick_callback(cb)
        cb.callback()
    assert 'data-state="refused"' in page.status.text and page.error.text
    assert page.scenario.controller.kp == 103.0  # the last valid run stays on screen
    ex.runner.shutdown()
