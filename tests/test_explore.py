"""``eeso explore``: the controls-to-scenario logic, and the page driven in headless Chromium.

The browser test starts ``eeso explore --no-browser`` on a free port, moves the ``w_o``
slider with the keyboard and checks the steady RMS error shown against what
``eeso run --set observer.bandwidth=...`` prints (a separate process through the CLI), that
a value ``eeso run`` refuses is refused with the same message, that the TOML download runs
under ``eeso run`` to the same numbers, and that the console stays free of errors. It
saves the screenshot the docs show (docs/figures/explorer.png, with EESO_UPDATE_DOCS=1).
The layout test measures the element bounds at a 1400 px wide window: no figure past the
right edge, every slider value inside its slider, the command line labelled below the
figures, and the error legend listing only the methods with a line.
"""

from __future__ import annotations

import io
import math
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import eeso
from eeso.explore.controls import SLIDERS, control_values, method_sliders, overrides_for
from eeso.explore.core import (
    Explorer,
    command_line,
    decimate,
    figures_zip,
    map_classes,
    parse_overrides,
)
from eeso.scenario import scenario_toml

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
SCREENSHOT = Path(__file__).resolve().parents[1] / "docs" / "figures" / "explorer.png"
SHORT = {"simulation.duration": 6.0}  # the logic tests need no 20 s runs


def eeso_cli(*args: str) -> subprocess.CompletedProcess[str]:
    """``eeso ARGS`` in a fresh process, as a user runs it."""
    code = "import sys; from eeso.cli import main; sys.argv[0] = 'eeso'; main()"
    return subprocess.run(
        [sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=120
    )


def printed_rms(stdout: str) -> str:
    """The steady RMS error text of ``eeso run``'s summary line."""
    m = re.search(r"steady RMS error (\S+) m", stdout)
    assert m, stdout
    return m.group(1)


# ---------------------------------------------------------------- controls -> scenario


def test_control_values_read_the_paper_scenario() -> None:
    v = control_values(eeso.load_scenario())
    assert v == {
        "kp": 103.0,
        "kd": 20.0,
        "w_o": 30.0,
        "l": 1.0,
        "d_v": 1.5,
        "d_w": -1.5,
        "noise_xy": 0.0,
        "noise_phi": 0.0,
        "torque_limit": 0.0,
        "period_ms": 1.0,
    }


def test_sliders_that_do_not_apply_are_none() -> None:
    sc = eeso.load_scenario(
        overrides={
            "observer.beta1": 90.0,
            "observer.beta2": 2700.0,
            "observer.beta3": 27000.0,
            "disturbance.v": [],
        }
    )
    v = control_values(sc)
    assert v["w_o"] is None and v["d_v"] is None and v["d_w"] == -1.5


def test_overrides_only_for_changed_controls() -> None:
    start = {**control_values(eeso.load_scenario()), "controller": "eeso"}
    moved = {**start, "w_o": 41.0, "noise_xy": 0.01, "torque_limit": 25.0, "controller": "eso"}
    assert overrides_for(moved, start) == {
        "observer.bandwidth": 41.0,
        "actuator.torque_limit": 25.0,
        "sensor.noise_std": [0.01, 0.01, 0.0],
        "controller.type": "eso",
    }
    assert overrides_for(start, start) == {}


def test_parse_overrides_matches_set_syntax() -> None:
    assert parse_overrides("robot.l=0.8\n\n# note\nsensor.noise_std = [0.1, 0.1, 0.0]") == {
        "robot.l": 0.8,
        "sensor.noise_std": [0.1, 0.1, 0.0],
    }
    with pytest.raises(eeso.ScenarioError, match="section.key=value"):
        parse_overrides("robot.l 0.8")


def test_refused_values_give_the_cli_message() -> None:
    ex = Explorer(overrides=SHORT)
    with pytest.raises(eeso.ScenarioError) as page:
        ex.scenario({"period_ms": 7.0})
    cli = eeso_cli(
        "run", "--set", "simulation.duration=6.0", "--set", "controller.sample_period=0.007"
    )
    assert cli.returncode == 2
    assert cli.stderr.strip() == f"error: {page.value}"
    assert "controller.sample_period (0.007)" in cli.stderr


def test_command_line_reruns_the_same_scenario() -> None:
    """The shown ``eeso run`` command, run through the CLI, gives the page's metrics."""
    ex = Explorer(overrides=SHORT)
    values = {"w_o": 45.0, "kp": 150.0, "controller": "eso-ff"}
    cmd = ex.command(values)
    assert cmd == (
        "eeso run --set simulation.duration=6.0 --set controller.kp=150.0 "
        "--set observer.bandwidth=45.0 --set controller.type=eso-ff"
    )
    res = ex.run(ex.scenario(values))
    out = eeso_cli(*cmd.split()[1:])
    assert out.returncode == 0, out.stderr
    assert printed_rms(out.stdout) == f"{res.metrics['rms_error']:.3e}"
    assert out.stdout.startswith("eso-ff:")


def test_command_line_quotes_and_skips_unset() -> None:
    assert command_line("my file.toml", {"actuator.torque_limit": None, "robot.l": 0.5}) == (
        "eeso run 'my file.toml' --set robot.l=0.5"
    )


def test_downloaded_toml_loads_back_to_the_same_scenario(tmp_path: Path) -> None:
    ex = Explorer(overrides=SHORT)
    sc = ex.scenario({"w_o": 55.0, "l": 0.7, "torque_limit": 40.0, "noise_xy": 0.002})
    path = tmp_path / "scenario.toml"
    path.write_text(scenario_toml(sc, ex.command({"w_o": 55.0})))
    back = eeso.load_scenario(path)
    assert back.observer.bandwidth == 55.0 and back.robot.l == 0.7
    assert back.actuator.torque_limit == 40.0 and back.sensor.noise_std == (0.002, 0.002, 0.0)
    assert eeso.simulate(back).metrics == eeso.simulate(sc).metrics


def test_decimate_keeps_first_and_last() -> None:
    idx = decimate(20001, 1500)
    assert idx[0] == 0 and idx[-1] == 20000 and len(idx) <= 1501
    assert np.all(np.diff(idx) > 0)
    assert decimate(5, 100).tolist() == [0, 1, 2, 3, 4]


def test_map_classes_three_outcomes() -> None:
    df = pd.DataFrame({"diverged": [True, False, False], "converged": [False, False, True]})
    assert map_classes(df).tolist() == ["diverged", "not converged", "converged"]


def test_start_map_marks_the_paper_point_converged_and_small_l_not() -> None:
    """With the paper's gains l = 1 converges, l = 0.2 and below does not."""
    ex = Explorer(overrides=SHORT)
    ex.compute_maps(num=3)
    assert set(ex.maps) == {"eeso", "eso", "eso-ff", "ideal"} and ex.map_error is None
    df = ex.maps["eeso"]
    assert sorted(df["robot.l"].unique()) == [0.1, 1.05, 2.0]
    assert np.allclose(sorted(df["observer.bandwidth"].unique()), [5.0, np.sqrt(1500.0), 300.0])
    cells = zip(df["robot.l"], df["observer.bandwidth"].round(3), strict=True)
    cls = dict(zip(cells, map_classes(df), strict=True))
    assert cls[(1.05, round(np.sqrt(1500.0), 3))] == "converged"
    # at the paper's observer speed and below, l = 0.1 loses the reference
    assert all(c != "converged" for (l, w), c in cls.items() if l == 0.1 and w < 50.0)


def test_figures_zip_holds_the_paper_figures() -> None:
    from PIL import Image

    sc = eeso.load_scenario(overrides=SHORT)
    results = {name: eeso.simulate(sc, controller=name) for name in ("eeso", "eso", "ideal")}
    data = figures_zip(results, sc, "eeso")
    with zipfile.ZipFile(io.BytesIO(data)) as zf:
        assert sorted(zf.namelist()) == [
            "disturbance.png",
            "errors.png",
            "torques.png",
            "trajectory.png",
        ]
        w, h = Image.open(io.BytesIO(zf.read("errors.png"))).size
    assert w > 400 and h > 250


# ---------------------------------------------------------------- the page in Chromium


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture(scope="module")
def server() -> object:
    """``eeso explore --no-browser`` on a free port; yields the URL."""
    if not CHROMIUM.exists():
        pytest.skip("no Chromium at /usr/bin/chromium (apt-get install chromium; .ci/run does)")
    pytest.importorskip("playwright.sync_api", reason="playwright is not installed (eeso[test])")
    pytest.importorskip("bokeh", reason="bokeh is not installed (eeso[explore])")
    port = _free_port()
    code = "import sys; from eeso.cli import main; sys.argv[0] = 'eeso'; main()"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-c",
            code,
            "explore",
            "--no-browser",
            "--port",
            str(port),
            "--map-points",
            "8",
        ],
        stderr=subprocess.PIPE,
        stdout=subprocess.DEVNULL,
        text=True,
    )
    lines: list[str] = []
    ready = threading.Event()

    def read() -> None:
        assert proc.stderr is not None
        for line in proc.stderr:
            lines.append(line)
            if "serving http" in line:
                ready.set()

    threading.Thread(target=read, daemon=True).start()
    try:
        if not ready.wait(180):
            pytest.fail("eeso explore did not start:\n" + "".join(lines))
        assert f"serving http://127.0.0.1:{port}/" in "".join(lines)
        yield f"http://127.0.0.1:{port}/"
    finally:
        proc.terminate()
        proc.wait(10)


def _slider_title(page: object, name: str) -> str:
    return page.locator(f".eeso-slider-{name} .bk-slider-title").inner_text()  # type: ignore[attr-defined]


@pytest.mark.slow
def test_page_in_chromium(server: str, tmp_path: Path) -> None:
    from playwright.sync_api import sync_playwright

    console: list[str] = []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        try:
            page = browser.new_page(viewport={"width": 1400, "height": 700}, accept_downloads=True)
            page.on("console", lambda m: console.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: console.append(f"pageerror: {e}"))
            page.goto(server)
            status = page.locator("[data-role=status][data-state=ok]")
            status.wait_for(timeout=30_000)
            rms = page.locator("[data-metric=rms_error]")
            start_value = float(rms.get_attribute("data-value"))

            # move the w_o slider five steps with the keyboard, as a user would
            handle = page.locator(".eeso-slider-w_o .noUi-handle")
            handle.focus()
            for _ in range(5):
                handle.press("ArrowRight")
            page.locator(".eeso-command", has_text="observer.bandwidth=35.0").wait_for(
                timeout=60_000
            )
            assert _slider_title(page, "w_o").endswith("35")
            shown = rms.inner_text()
            value = float(rms.get_attribute("data-value"))

            # consistency with the CLI (a separate process): the number eeso run prints
            out = eeso_cli("run", "--set", "observer.bandwidth=35.0")
            assert out.returncode == 0, out.stderr
            assert shown == printed_rms(out.stdout)
            # and physics: a faster observer tracks better (estimation error ~ 1/w_o)
            assert value < start_value
            # the page reports how long the simulation took (a number, not a limit)
            sim_ms = float(page.locator("[data-role=status]").get_attribute("data-sim-ms"))
            assert math.isfinite(sim_ms) and sim_ms >= 0.0

            # a period eeso run refuses (20 s is no whole multiple of 3 ms): same message
            period = page.locator(".eeso-slider-period_ms .noUi-handle")
            period.focus()
            period.press("ArrowRight")
            period.press("ArrowRight")
            error = page.locator("[data-role=error]")
            error.wait_for(timeout=10_000)
            refused = eeso_cli(
                "run", "--set", "observer.bandwidth=35.0", "--set", "controller.sample_period=0.003"
            )
            assert refused.returncode == 2
            assert error.inner_text().strip() == refused.stderr.strip()
            assert page.locator("[data-role=status]").get_attribute("data-state") == "refused"
            assert page.locator(".eeso-toml button").is_disabled()
            period.press("ArrowLeft")
            period.press("ArrowLeft")
            error.wait_for(state="detached", timeout=10_000)
            page.locator(".eeso-command", has_text="sample_period").wait_for(
                state="detached", timeout=10_000
            )
            assert rms.inner_text() == shown  # back at 1 ms: the same run, bit for bit

            # the TOML download runs under eeso run to the numbers shown
            page.locator("[data-role=status][data-state=ok]").wait_for(timeout=10_000)
            with page.expect_download() as dl:
                page.locator(".eeso-toml button").click()
            toml_path = tmp_path / "scenario.toml"
            dl.value.save_as(toml_path)
            rerun = eeso_cli("run", str(toml_path))
            assert rerun.returncode == 0, rerun.stderr
            assert printed_rms(rerun.stdout) == shown

            # the figures download: the paper's PNG figures of the current runs
            with page.expect_download() as dl:
                page.locator(".eeso-figures button").click()
            with zipfile.ZipFile(dl.value.path()) as zf:
                assert sorted(zf.namelist()) == [
                    "disturbance.png",
                    "errors.png",
                    "torques.png",
                    "trajectory.png",
                ]
                assert zf.read("errors.png")[:8] == b"\x89PNG\r\n\x1a\n"
            # the docs' screenshot is rewritten only when asked (EESO_UPDATE_DOCS=1)
            shot = SCREENSHOT if os.environ.get("EESO_UPDATE_DOCS") else tmp_path / "explorer.png"
            page.evaluate("window.scrollTo(0, 0)")  # the downloads scrolled the page
            page.screenshot(path=str(shot), full_page=True)
            assert shot.stat().st_size > 10_000
        finally:
            browser.close()
    assert console == [], console


def _box(locator: object) -> dict[str, float]:
    box = locator.bounding_box()  # type: ignore[attr-defined]
    assert box is not None, locator
    return box


def _overlap(a: dict[str, float], b: dict[str, float]) -> bool:
    return (
        a["x"] < b["x"] + b["width"]
        and b["x"] < a["x"] + a["width"]
        and a["y"] < b["y"] + b["height"]
        and b["y"] < a["y"] + a["height"]
    )


LEGEND_JS = """() => {
  const legend = Bokeh.documents[0].get_model_by_name("eeso-err-legend");
  return legend === null ? null : legend.items.map((item) => [
    item.label.value, item.renderers.map((r) => r.data_source.data.t.length)]);
}"""


@pytest.mark.slow
def test_layout_fits_a_1400_px_window(server: str, tmp_path: Path) -> None:
    """At 1400 px: nothing clipped on the right, every slider value in view, the command
    line labelled and clear of the figures, the error legend only for drawn lines."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        try:
            page = browser.new_page(viewport={"width": 1400, "height": 900})
            page.goto(server)
            page.locator("[data-role=status][data-state=ok]").wait_for(timeout=30_000)
            # the other three methods are simulated after the chosen one: their lines come
            page.wait_for_function(f"() => ({LEGEND_JS})()?.length === 4", timeout=60_000)
            page.screenshot(path=str(tmp_path / "explorer-1400.png"), full_page=True)

            width = page.evaluate("document.documentElement.scrollWidth")
            assert width <= 1400, f"the page is {width} px wide: clipped at 1400"
            figs = {}
            for name in ("traj", "err", "map", "tau", "dist"):
                figs[name] = box = _box(page.locator(f".eeso-fig-{name}"))
                assert box["x"] >= 0 and box["x"] + box["width"] <= 1400, (name, box)

            sliders = page.locator("[class*=eeso-slider-], [class*=eeso-param-], .eeso-robot-t")
            assert sliders.count() == len(SLIDERS) + len(method_sliders()) + 1  # + robot time
            for k in range(sliders.count()):
                slider = sliders.nth(k)
                outer, value = _box(slider), _box(slider.locator(".bk-slider-value"))
                label = slider.locator(".bk-slider-title").inner_text()
                assert value["x"] + value["width"] <= outer["x"] + outer["width"], label
                assert value["width"] > 0 and value["x"] >= outer["x"], label

            command = page.locator(".eeso-command")
            assert (
                command.locator("div").first.inner_text().strip()
                == "The same run from the command line: eeso run"
            )
            cmd_box = _box(command)
            for name, box in figs.items():
                assert not _overlap(cmd_box, box), name
            assert cmd_box["y"] >= figs["tau"]["y"] + figs["tau"]["height"]
            assert cmd_box["x"] >= figs["tau"]["x"] - 20  # aligned with the figures

            items = page.evaluate(f"({LEGEND_JS})()")
            assert [label for label, _ in items] == ["eeso", "eso", "eso-ff", "ideal"]
            assert all(n > 0 for _, counts in items for n in counts), items
        finally:
            browser.close()


@pytest.mark.parametrize(("sig", "code"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_server_stops_on_a_signal_with_one_line(sig: int, code: int) -> None:
    pytest.importorskip("bokeh", reason="bokeh is not installed (eeso[explore])")
    port = _free_port()
    script = "import sys; from eeso.cli import main; sys.argv[0] = 'eeso'; main()"
    args = ["explore", "--no-browser", "--port", str(port), "--map-points", "2"]
    proc = subprocess.Popen(
        [sys.executable, "-c", script, *args],
        stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True,
    )  # fmt: skip
    assert proc.stderr is not None
    for line in proc.stderr:
        if "serving http" in line:
            break
    proc.send_signal(sig)
    rest = proc.stderr.read()
    assert proc.wait(120) == code
    name = signal.Signals(sig).name
    assert rest == f"eeso explore: interrupted by {name}; the server stopped\n"
    with socket.socket() as s:  # the port is free again
        s.bind(("127.0.0.1", port))


# ---------------------------------------------------------------- the methods' own controls


def test_every_method_is_a_choice_and_each_parameter_a_slider() -> None:
    from eeso.controllers import CONTROLLERS
    from eeso.explore.controls import method_names, method_sliders, method_uses, method_values

    assert set(method_names()) == set(CONTROLLERS)
    assert method_names()[:4] == ("eeso", "eso", "eso-ff", "ideal")
    sliders = {s.name: s for s in method_sliders()}
    values = method_values(eeso.load_scenario())
    for name, method in CONTROLLERS.items():
        for p in method.params:
            s = sliders[p.key]
            assert method_uses(name, p.key)
            assert p.low <= s.start < s.end <= p.high, p.key
            assert s.start <= p.default <= s.end, p.key  # the default is on the slider
            assert (p.default - s.start) / s.step == pytest.approx(
                round((p.default - s.start) / s.step), abs=1e-6
            ), p.key  # and on its grid
            assert values[p.key] == p.default
    assert not method_uses("eeso", "controller.smc.lambda")
    assert method_uses("smc", "controller.smc.lambda")


def test_a_method_parameter_slider_sets_its_key() -> None:
    short = {"simulation.duration": 0.2, "simulation.steady_state_from": 0.1}
    ex = Explorer(overrides=short)
    # unchanged: no override, as for the general sliders
    values = {"controller": "smc", "controller.smc.lambda": 10.0}
    assert ex.overrides(values) == {**short, "controller.type": "smc"}
    values["controller.smc.lambda"] = 20.0
    sc = ex.scenario(values)
    assert sc.controller.type == "smc" and sc.controller.smc.lambda_ == 20.0
    assert "--set controller.smc.lambda=20.0" in ex.command(values)


def test_page_enables_the_chosen_method_s_sliders() -> None:
    pytest.importorskip("bokeh", reason="bokeh is not installed (eeso[explore])")
    from bokeh.document import Document

    from eeso.explore.app import Page

    ex = Explorer(
        overrides={"simulation.duration": 0.2, "simulation.steady_state_from": 0.1},
        backend="numpy",
    )
    page = Page(Document(), ex)
    try:
        assert "smc" in page.controller.options
        assert page.params["controller.smc.lambda"].disabled
        page.controller.value = "smc"
        assert not page.params["controller.smc.lambda"].disabled
        assert page.params["observer.alpha"].disabled
        page.params["controller.smc.lambda"].value = 25.0
        values = page.values()
        assert values["controller.smc.lambda"] == 25.0 and "observer.alpha" not in values
        assert ex.scenario(values).controller.smc.lambda_ == 25.0
    finally:
        ex.runner.shutdown()


def test_error_legend_lists_only_the_drawn_lines() -> None:
    pytest.importorskip("bokeh", reason="bokeh is not installed (eeso[explore])")
    from eeso.explore.figures import PageFigures

    short = {"simulation.duration": 0.2, "simulation.steady_state_from": 0.1}
    ex = Explorer(overrides=short, backend="numpy")
    sc = ex.scenario({})
    runs = {name: ex.run(sc, name) for name in ("eeso", "eso", "smc")}
    figs = PageFigures(ex, "eeso")

    def listed() -> list[str]:
        return [item.label.value for legend in figs.err_fig.legend for item in legend.items]

    def drawn() -> list[str]:
        return [name for name, src in figs.err_src.items() if len(src.data["t"])]

    assert listed() == []
    figs.draw(runs["eeso"], sc)
    assert listed() == drawn() == ["eeso"]
    figs.draw_errors(runs["eso"])
    assert listed() == drawn() == ["eeso", "eso"]
    figs.draw(runs["smc"], sc)  # a method outside the compared four, chosen
    assert listed() == drawn() == ["eeso", "eso", "smc"]
    figs.draw(runs["eeso"], sc)  # chosen away from: its line and entry go
    assert listed() == drawn() == ["eeso", "eso"]
