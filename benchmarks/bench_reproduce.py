"""Benchmark ``eeso reproduce`` (issue 12): end to end, per stage, and against the usual routes.

One run measures, on this machine:

- end to end: ``eeso reproduce --out TMP --force --no-progress`` as a user runs it, after
  one warm-up run that fills the Numba cache; the median of ``--repeats`` runs, with one
  drawing process (``--workers 1``) and with the default (two where two CPUs exist);
- per stage, in this process with one drawing process: interpreter start and imports,
  the simulations (first call, which loads the compiled kernels from the cache, and
  again), the matched-performance search, each figure, the GIF, the report;
- the anchors a user would otherwise pick, in the same run: every figure saved with
  ``fig.savefig`` under eeso's style (``bbox_inches="tight"``, a dry layout draw first),
  and the GIF written by ``matplotlib.animation.FuncAnimation`` with ``PillowWriter``
  (the whole figure drawn for every frame).

    python benchmarks/bench_reproduce.py                # full (about a minute)
    python benchmarks/bench_reproduce.py --quick        # the --quick reproduction (harness check)
    python benchmarks/bench_reproduce.py --json out.json

The machine is shared and noisy: compare numbers of one run only.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

EESO = Path(sys.executable).with_name("eeso")


def _cli(args: list[str]) -> tuple[float, float]:
    """Wall and CPU (user + sys, children) seconds of one ``eeso ARGS``."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([str(EESO), *args], check=True, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def end_to_end(out: Path, quick: bool, repeats: int) -> list[dict[str, Any]]:
    """Median wall time of ``eeso reproduce`` with one drawing process and the default."""
    base = ["reproduce", "--out", str(out), "--force", "--no-progress"] + (["--quick"] * quick)
    _cli(base)  # warm-up: fills the Numba cache and the font cache
    rows = []
    for label, extra in (("--workers 1", ["--workers", "1"]), ("default workers", [])):
        runs = [_cli(base + extra) for _ in range(repeats)]
        rows.append({
            "case": f"eeso reproduce{' --quick' * quick} ({label})",
            "median_s": statistics.median(w for w, _ in runs),
            "min_s": min(w for w, _ in runs),
            "cpu_s": statistics.median(c for _, c in runs),
        })  # fmt: skip
    return rows


def _timed(fn: Callable[[], Any]) -> tuple[float, Any]:
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def stages(folder: Path, quick: bool) -> list[dict[str, Any]]:
    """Seconds of each stage of the reproduction, in this process, one drawing process."""
    code = "import time; t = time.perf_counter(); import eeso.cli; print(time.perf_counter() - t)"
    t0 = time.perf_counter()
    imports = float(subprocess.run([sys.executable, "-c", code], check=True,
                                   capture_output=True, text=True).stdout)  # fmt: skip
    start = time.perf_counter() - t0
    from eeso import reproduce as R
    from eeso.plotting.animation import animate
    from eeso.reproduce.render import figure_jobs

    rows = [
        {
            "stage": "interpreter start + import eeso.cli",
            "s": start,
            "note": f"imports {imports:.2f} s",
        }
    ]
    s, rep = _timed(lambda: R.run_paper(quick=quick))
    rows.append({"stage": "simulations, first call (kernels from the cache)", "s": s})
    s, rep = _timed(lambda: R.run_paper(quick=quick))
    rows.append({"stage": "simulations (3 batches x 5 starts + ideal)", "s": s})
    s, matched = _timed(lambda: R.match_paper(rep.scenario))
    rows.append({"stage": "matched performance (4 searches)", "s": s})
    s, _ = _timed(lambda: [rep.result(c, i) for c in R.CONTROLLERS for i in range(5)])
    rows.append({"stage": "split the batches into runs", "s": s})
    for job in figure_jobs(rep, folder / "figures", matched=matched):
        s, _ = _timed(lambda job=job: job.run(lambda f: None))
        rows.append({"stage": f"  figure {job.name}", "s": s})
    fps, secs = R.QUICK_ANIMATION if quick else R.ANIMATION
    s, n = _timed(lambda: animate(rep.result("eeso"), folder / "a.gif", rep.robot, fps=fps,
                                  seconds=secs))  # fmt: skip
    rows.append({"stage": f"animation ({n} frames, blitted, one palette)", "s": s})

    def report() -> str:
        claims = R.check_claims(rep, matched)
        figures = {f.name: f"figures/{f.name}.png" for f in R.figure_list()}
        R.report_markdown(rep, claims, figures, matched)
        return json.dumps(R.metrics_document(rep, claims, figures, matched), default=str)

    s, _ = _timed(report)
    rows.append({"stage": "claims + report + metrics.json", "s": s})
    from eeso.reproduce.render import default_workers, render

    jobs = figure_jobs(rep, folder / "figures2", matched=matched)
    s, _ = _timed(lambda: render(jobs, lambda n, f: None, workers=default_workers()))
    rows.append({"stage": f"figures on {default_workers()} process(es), no GIF", "s": s})
    return rows


def anchors(folder: Path, quick: bool) -> list[dict[str, Any]]:
    """The usual routes, timed on the same runs: ``savefig`` and ``FuncAnimation``."""
    from matplotlib.animation import FuncAnimation, PillowWriter

    from eeso import reproduce as R
    from eeso.plotting.animation import _scene, frame_indices
    from eeso.plotting.paper import save_figure
    from eeso.reproduce.render import build_figure

    rep = R.run_paper(quick=quick)
    matched = R.match_paper(rep.scenario)
    names = [f.name for f in R.figure_list()]
    t_save = t_eeso = 0.0
    for name in names:
        fig = build_figure(rep, name, matched=matched)
        t_save += _timed(lambda fig=fig: fig.savefig(folder / "a.png"))[0]
        fig = build_figure(rep, name, matched=matched)
        t_eeso += _timed(lambda fig=fig: save_figure(fig, folder / "b.png"))[0]
    res = rep.result("eeso")
    fps, secs = R.QUICK_ANIMATION if quick else R.ANIMATION
    idx = frame_indices(res.t, fps, secs)
    fig, update, moving = _scene(res, rep.robot, 100)
    for artist in moving:  # FuncAnimation without blitting draws every artist each frame
        artist.set_animated(False)
    ani = FuncAnimation(fig, lambda k: update(int(idx[k])), frames=len(idx), blit=False)
    t_func, _ = _timed(lambda: ani.save(folder / "func.gif", writer=PillowWriter(fps=fps)))
    from eeso.plotting.animation import animate

    t_gif, _ = _timed(lambda: animate(res, folder / "eeso.gif", rep.robot, fps=fps, seconds=secs))
    return [
        {"case": f"{len(names)} figures: fig.savefig (tight bbox)", "s": t_save, "eeso_s": t_eeso},
        {"case": f"GIF, {len(idx)} frames: FuncAnimation + PillowWriter", "s": t_func, "eeso_s": t_gif},
    ]  # fmt: skip


def main(argv: list[str] | None = None) -> dict[str, Any]:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--quick", action="store_true", help="the --quick reproduction, 1 repeat")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--no-anchors", action="store_true")
    ap.add_argument("--json", dest="json_path", default=None)
    a = ap.parse_args(argv)
    repeats = 1 if a.quick else a.repeats
    print(f"eeso reproduce benchmark  (cpus: {os.cpu_count()}, load: {os.getloadavg()[0]:.1f})")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        e2e = end_to_end(folder / "out", a.quick, repeats)
        print(f"end to end, warm Numba cache, median of {repeats}:")
        for r in e2e:
            print(f"  {r['case']:48s} {r['median_s']:6.2f} s  (min {r['min_s']:.2f}, "
                  f"CPU {r['cpu_s']:.2f} s)")  # fmt: skip
        rows = stages(folder, a.quick)
        total = sum(r["s"] for r in rows if not r["stage"].startswith(("  ", "figures on")))
        total += sum(r["s"] for r in rows if r["stage"].startswith("  "))
        print("per stage, one drawing process (seconds, share of the sum):")
        for r in rows:
            share = "" if r["stage"].startswith("figures on") else f"{100 * r['s'] / total:5.1f} %"
            print(f"  {r['stage']:52s} {r['s']:6.3f}  {share}  {r.get('note', '')}")
        print(f"  {'sum':52s} {total:6.3f}")
        anchor_rows = [] if a.no_anchors else anchors(folder, a.quick)
        if anchor_rows:
            print("against the usual routes (same runs, this process):")
            for r in anchor_rows:
                print(f"  {r['case']:52s} {r['s']:6.2f} s   eeso {r['eeso_s']:5.2f} s   "
                      f"ratio {r['s'] / r['eeso_s']:5.1f}x")  # fmt: skip
    out = {"end_to_end": e2e, "stages": rows, "anchors": anchor_rows, "load": os.getloadavg()}
    if a.json_path:
        Path(a.json_path).write_text(json.dumps(out, indent=2))
    return out


if __name__ == "__main__":
    main(sys.argv[1:])
