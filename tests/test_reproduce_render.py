"""Drawing the reproduction fast: one process or two give the same files; a worker that
fails or is interrupted leaves nothing behind; GIF frames are blitted on one palette; a PNG
drawn once has the pixels of matplotlib's own ``savefig``.

Independent references: matplotlib's ``savefig`` (the PNG route it replaces), Pillow's
decoder (the GIF's colours), and a sequential run (``workers=1``) for the two-process one
(a consistency check, labelled so).
"""

from __future__ import annotations

import filecmp
import io
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import matplotlib
import numpy as np
import pytest
from matplotlib.figure import Figure
from PIL import Image, ImageSequence

import eeso
from eeso._io import OutputError
from eeso.plotting import paper as pp
from eeso.plotting.animation import PALETTE_COLORS, animate
from eeso.reproduce import reproduce, work_units
from eeso.reproduce.render import Job, default_workers, render, split

needs_fork = pytest.mark.skipif(default_workers() < 2, reason="needs fork and two CPUs")


@pytest.fixture(scope="module")
def run() -> eeso.Result:
    return eeso.simulate(eeso.load_scenario(overrides={"simulation.duration": 6.0}))


def test_split_balances_costs() -> None:
    jobs = [Job(n, c, lambda r: None) for n, c in (("a", 1.0), ("gif", 6.0), ("b", 2.0))]
    here, there = split(jobs)
    assert [j.name for j in there] == ["gif"] and [j.name for j in here] == ["a", "b"]
    jobs = [Job(str(k), 1.0, lambda r: None) for k in range(12)] + [Job("gif", 6.0, lambda r: None)]
    here, there = split(jobs)
    assert sum(j.cost for j in here) == sum(j.cost for j in there) == 9.0
    with pytest.raises(ValueError, match="workers"):
        render(jobs, lambda n, f: None, workers=3)


@needs_fork
def test_worker_failure_is_an_error_naming_its_jobs(tmp_path: Path) -> None:
    def boom(report: object) -> None:
        raise ZeroDivisionError("a bug")

    def full_disk(report: object) -> None:
        raise OutputError("no space left on the device writing x.png")

    seen: list[tuple[str, float]] = []
    jobs = [Job("fine", 1.0, lambda r: None), Job("bad", 5.0, boom)]
    with pytest.raises(RuntimeError, match=r"(?s)\['bad'\].*ZeroDivisionError: a bug"):
        render(jobs, lambda n, f: seen.append((n, f)), workers=2)
    assert ("fine", 1.0) in seen and ("bad", 1.0) not in seen
    # a write error stays one: the CLI turns it into one "error:" line and exit status 1
    with pytest.raises(OutputError, match="no space left"):
        render([Job("fine", 1.0, lambda r: None), Job("disk", 5.0, full_disk)],
               lambda n, f: None, workers=2)  # fmt: skip


@pytest.mark.slow
@needs_fork
def test_interrupt_stops_the_worker_before_it_writes(tmp_path: Path) -> None:
    late = tmp_path / "late.txt"

    def slow(report: object) -> None:  # the worker's job: writes only after 3 s
        time.sleep(3.0)
        late.write_text("too late")

    def ctrl_c(report: object) -> None:
        time.sleep(0.2)  # let the worker start
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        render([Job("slow", 5.0, slow), Job("here", 1.0, ctrl_c)], lambda n, f: None, workers=2)
    # the worker was stopped, not waited for: had it been, its file would be there now;
    # had it been left running, it would be there once its 3 s are over
    assert not late.exists()
    time.sleep(4.0)
    assert not late.exists()


@pytest.mark.slow
@needs_fork
def test_two_workers_write_the_same_files(tmp_path: Path) -> None:
    """Consistency check (the same code on one process or two), with the progress contract."""
    outs = {}
    for w in (1, 2):
        log: list[tuple[float, float, str]] = []
        outs[w] = tmp_path / f"w{w}"
        reproduce(outs[w], quick=True, workers=w, progress=lambda *a, log=log: log.append(a))
        done = [d for d, _, _ in log]
        total = work_units(quick=True)
        assert all(t == total for _, t, _ in log)
        assert done == sorted(done) and done[-1] == total  # monotone, ends at the total
        frames = [lab for _, _, lab in log if lab.startswith("animation frame")]
        assert frames[-1] == "animation frame 20/20" and len(frames) == 20
        assert {lab for _, _, lab in log} >= {"figure torques", "figure matched_performance"}
    files = sorted(p.relative_to(outs[1]) for p in outs[1].rglob("*") if p.is_file())
    assert len(files) == 15  # 12 figures, the GIF, report.md, metrics.json
    for f in files:
        assert filecmp.cmp(outs[1] / f, outs[2] / f, shallow=False), f


def test_gif_blits_one_full_draw_and_one_palette(
    tmp_path: Path, run: eeso.Result, monkeypatch: pytest.MonkeyPatch
) -> None:
    draws = []
    full_draw = Figure.draw

    def counted(self: Figure, renderer: object) -> None:
        draws.append(1)
        full_draw(self, renderer)

    monkeypatch.setattr(Figure, "draw", counted)
    path = tmp_path / "a.gif"
    n = animate(run, path, eeso.load_scenario().robot.build(), fps=10, seconds=3.0)
    assert n == 30 and len(draws) == 1  # the background once; each frame only blits
    with Image.open(path) as im:
        frames = [np.asarray(f.convert("RGB")) for f in ImageSequence.Iterator(im)]
    assert len(frames) == 30
    packed = [np.unique(f.astype(np.int32) @ np.array([1 << 16, 1 << 8, 1])) for f in frames]
    colours = np.unique(np.concatenate(packed))
    assert 16 < colours.size <= PALETTE_COLORS  # one shared palette, not one per frame
    # the clock changes in every frame: consecutive frames differ
    assert all(np.any(a != b) for a, b in zip(frames, frames[1:], strict=False))


@pytest.mark.parametrize("name", ["errors", "trajectory"])
def test_png_drawn_once_has_savefig_pixels(tmp_path: Path, run: eeso.Result, name: str) -> None:
    robot = eeso.load_scenario().robot.build()

    def make() -> Figure:
        if name == "errors":
            return pp.plot_errors(run, phi_offset=-0.2014)
        return pp.plot_trajectory(run, robot)

    buf = io.BytesIO()
    fig = make()  # eeso's style sets savefig.bbox = "tight": keep matplotlib's full frame
    with matplotlib.rc_context({"savefig.bbox": "standard"}):
        fig.savefig(buf, format="png", dpi=150)
    want = np.asarray(Image.open(buf).convert("RGBA"))
    pp.save_figure(make(), tmp_path / "f.png")
    with Image.open(tmp_path / "f.png") as im:
        got = np.asarray(im.convert("RGBA"))
        assert im.info["dpi"] == pytest.approx((150, 150), abs=0.05)
    assert got.shape == want.shape and np.array_equal(got, want)
    with pytest.raises(ValueError, match="fmt"):
        pp.save_figure(make(), tmp_path / "f.jpg", "jpg")


@pytest.mark.slow
def test_interrupt_while_drawing_leaves_nothing(tmp_path: Path) -> None:
    """SIGINT to the process group (as Ctrl-C) at the first progress line, while the
    figures and the GIF are drawn (on two processes where there are two CPUs)."""
    out = tmp_path / "rep"
    p = subprocess.Popen(
        [str(Path(sys.executable).with_name("eeso")), "reproduce", "--out", str(out)],
        cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
        start_new_session=True,
    )  # fmt: skip
    assert p.stderr is not None
    first = p.stderr.readline()  # about 1 s in: the simulations are done, drawing starts
    os.killpg(p.pid, signal.SIGINT)
    rest = p.stderr.read().splitlines()
    assert p.wait(timeout=60) == 130, (first, rest)
    assert rest == ["eeso reproduce: interrupted by SIGINT; no partial output was written"]
    time.sleep(0.3)  # a worker left running would write its figure now
    assert not out.exists() and not list(tmp_path.glob(".*"))
