"""Sweeps on Dask (docs/guide/sweeps.md): sweep-file validation, run ids and chunking, Parquet results equal
to single runs, resume after SIGKILL, determinism across chunking, workers and clusters."""

from __future__ import annotations

import importlib
import itertools
import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

import eeso
from eeso.cli import cli
from eeso.sweep import (
    build_sweep,
    grid_on_dask,
    load_results,
    load_sweep,
    make_chunks,
    run_sweep,
)
from eeso.sweep.runner import connect
from eeso.sweep.spec import Normal, Uniform

if TYPE_CHECKING:
    from distributed import Client

BASE = "[simulation]\nduration = 1.5\ndt = 2e-3\nsteady_state_from = 1.0\n"
# 2 x 2 grid x 2 samples x 2 controllers = 16 runs of 750 steps
MAIN = """
base = "base.toml"
controllers = ["eeso", "eso"]
seed = 7
samples = 2
[grid]
"robot.l" = [0.8, 1.2]
"controller.kp" = { start = 80.0, stop = 103.0, num = 2 }
[random]
"initial.x" = { dist = "uniform", low = -3.0, high = 3.0 }
"initial.y" = { dist = "normal", mean = 0.0, std = 1.0 }
"""
N_MAIN = 16
METRICS = list(eeso.METRIC_NAMES)


def write_sweep(folder: Path, text: str = MAIN, name: str = "sweep.toml") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "base.toml").write_text(BASE)
    path = folder / name
    path.write_text(text)
    return path


def invoke(*args: str):  # type: ignore[no-untyped-def]
    return CliRunner().invoke(cli, list(args))


@pytest.fixture(scope="module")
def client() -> Iterator[Client]:
    """One in-process cluster (2 single-threaded workers) for the whole module."""
    with connect(workers=2, processes=False) as c:
        yield c


@pytest.fixture(scope="module")
def main_run(tmp_path_factory: pytest.TempPathFactory, client: Client) -> tuple[Path, pd.DataFrame]:
    """The main sweep run once on the module cluster, chunk size 3."""
    folder = tmp_path_factory.mktemp("main")
    path = write_sweep(folder)
    report = run_sweep(load_sweep(path), folder / "out", scheduler=client, chunk_size=3)
    assert (report.computed, report.chunks) == (N_MAIN, 6)  # per controller 8 runs: 3 + 3 + 2
    return path, load_results(folder / "out")


# -- the sweep file -------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("sed = 3\n", "sed: unknown key"),
        ('[grid]\n"robot.foo" = [1.0]\n', "robot.foo"),
        ('[grid]\n"robots.l" = [1.0]\n', "unknown section 'robots'"),
        ('[grid]\n"robot" = [1.0]\n', 'grid."robot" = 1.0'),
        ('[grid]\n"robot.l" = { start = 0.5, stop = 1.0, num = 0 }\n', "empty range"),
        ('[grid]\n"robot.l" = { start = 0.5, stop = 1.0, nun = 3 }\n', "nun: unknown key"),
        ('[grid]\n"robot.l" = []\n', "empty range"),
        (
            'samples = 3\n[random]\n"initial.x" = { dist = "uniform", low = 1.0, high = 1.0 }\n',
            "empty range",
        ),
        ('samples = 3\n[random]\n"initial.x" = { dist = "normal", std = 0.0 }\n', "std"),
        ('samples = 3\n[random]\n"initial.x" = { dist = "cauchy" }\n', "dist"),
        ('[grid]\n"robot.l" = [0.0, 1.0]\n', "robot.l"),
        ('[random]\n"initial.x" = { dist = "normal", std = 1.0 }\n', "samples: required"),
        (
            'samples = 2\n[random]\n"simulation.steady_state_from" = { dist = "uniform", low = 0.5, high = 1.5 }\n',
            "cannot vary within one batch",
        ),
        ('[grid]\n"controller.type" = ["eeso", "eso"]\n', "controllers = [...]"),
        ('controllers = ["eeso", "nope"]\n', "unknown controller 'nope'"),
        (
            'samples = 2\n[grid]\n"initial.x" = [1.0]\n[random]\n"initial.x" = { dist = "normal", std = 1.0 }\n',
            "both in [grid] and in [random]",
        ),
        (
            'base = "base.toml"\n[grid]\n"simulation.duration" = [1.5, 1.2]\n"simulation.steady_state_from" = [1.0, 1.3]\n',
            "grid point (simulation.duration = 1.2, simulation.steady_state_from = 1.3)",
        ),
        ('base = "missing.toml"\n', "not found"),
    ],
)
def test_bad_sweep_files_are_refused_naming_the_key(
    tmp_path: Path, text: str, expected: str
) -> None:
    path = write_sweep(tmp_path, text)
    with pytest.raises(eeso.ScenarioError) as err:
        load_sweep(path)
    assert expected in str(err.value)


def test_cli_refuses_a_bad_sweep_before_any_work(tmp_path: Path) -> None:
    path = write_sweep(tmp_path, '[grid]\n"robot.l" = [1.0]\n"robot.foo" = [1.0]\n')
    out = tmp_path / "out"
    r = invoke("sweep", str(path), "--out", str(out))
    assert r.exit_code == 2 and "robot.foo" in r.output
    assert not out.exists()
    r = invoke(
        "sweep",
        str(write_sweep(tmp_path, MAIN, "ok.toml")),
        "--out",
        str(out),
        "--workers",
        "2",
        "--scheduler",
        "tcp://127.0.0.1:1",
    )
    assert r.exit_code == 2 and "--workers" in r.output and not out.exists()
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "notes.txt").write_text("mine")
    r = invoke("sweep", str(tmp_path / "ok.toml"), "--out", str(tmp_path / "busy"))
    assert r.exit_code == 2 and "not an eeso sweep folder" in r.output
    assert sorted(p.name for p in (tmp_path / "busy").iterdir()) == ["notes.txt"]


def test_example_sweep_files_are_valid() -> None:
    examples = Path(__file__).resolve().parents[1] / "examples"
    mc = load_sweep(examples / "sweep_monte_carlo.toml")
    grid = load_sweep(examples / "sweep_grid.toml")
    assert (mc.n_runs, mc.controllers, mc.keys) == (
        128,
        ("eeso", "eso"),
        ("initial.x", "initial.y", "initial.phi"),
    )
    assert (grid.n_runs, grid.grid_shape, grid.base.simulation.duration) == (48, (8, 6), 10.0)


def test_two_sweeps_never_write_one_folder(tmp_path: Path) -> None:
    from eeso.sweep import SweepStore

    sw = load_sweep(write_sweep(tmp_path))
    with (
        SweepStore(tmp_path / "out").lock(),
        pytest.raises(eeso.ScenarioError, match="another eeso sweep"),
    ):
        run_sweep(sw, tmp_path / "out")
    assert not (tmp_path / "out" / "results").exists()


# -- run ids, draws, chunks -----------------------------------------------------------------


def test_run_ids_enumerate_controller_grid_sample(tmp_path: Path) -> None:
    sw = load_sweep(write_sweep(tmp_path))
    assert sw.n_runs == N_MAIN and sw.keys == ("robot.l", "controller.kp", "initial.x", "initial.y")
    ids = np.arange(sw.n_runs)
    vals = sw.values(ids)
    # documented order: controller, then grid row-major (last key fastest), then sample
    order = list(itertools.product(["eeso", "eso"], [0.8, 1.2], [80.0, 103.0], range(2)))
    for rid, (c, l, kp, s) in enumerate(order):
        assert sw.controller_of(rid) == c
        assert (vals["robot.l"][rid], vals["controller.kp"][rid]) == (l, kp)
        assert vals["initial.x"][rid] == vals["initial.x"][s]  # same draws at every point
    sc = sw.scenario(5)  # eeso, l = 1.2, kp = 80, sample 1
    assert (sc.robot.l, sc.controller.kp, sc.initial.x) == (1.2, 80.0, vals["initial.x"][1])


def test_draws_are_seeded_per_key_and_have_the_stated_law() -> None:
    u = Uniform(dist="uniform", low=-3.0, high=3.0)
    nrm = Normal(dist="normal", mean=2.0, std=0.5)
    base = eeso.load_scenario()
    a = build_sweep(base, random={"initial.x": u}, samples=4000, seed=1)
    b = build_sweep(base, random={"initial.y": nrm, "initial.x": u}, samples=4000, seed=1)
    c = build_sweep(base, random={"initial.x": u}, samples=4000, seed=2)
    xa, xb, xc = (dict(s.random)["initial.x"] for s in (a, b, c))
    assert np.array_equal(xa, xb)  # another key does not change this key's draws
    assert not np.array_equal(xa, xc)
    assert xa.min() >= -3.0 and xa.max() < 3.0
    assert abs(xa.mean()) < 4 * 6 / math.sqrt(12 * 4000)  # uniform: std 6/sqrt(12)
    y = dict(b.random)["initial.y"]
    assert abs(y.mean() - 2.0) < 4 * 0.5 / math.sqrt(4000) and abs(y.std() - 0.5) < 0.03


def test_chunks_cover_each_run_once_and_share_grouping_keys(tmp_path: Path) -> None:
    text = MAIN.replace('"robot.l" = [0.8, 1.2]', '"simulation.dt" = [1e-3, 2e-3]')
    sw = load_sweep(write_sweep(tmp_path, text))
    assert sw.grouping == {"simulation.dt"}
    for size in (1, 3, 5, 16):
        chunks = make_chunks(sw, np.arange(sw.n_runs), size)
        ids = np.concatenate([c.run_ids for c in chunks])
        assert sorted(ids.tolist()) == list(range(sw.n_runs))
        for c in chunks:
            assert c.n <= size
            v = c.vary(sw)
            assert len(set(v["simulation.dt"])) == 1
            assert {sw.controller_of(int(r)) for r in c.run_ids} == {c.controller}
    # resuming: only the runs still to do are chunked
    todo = np.array([1, 2, 3, 9, 15])
    assert (
        sorted(np.concatenate([c.run_ids for c in make_chunks(sw, todo, 2)]).tolist())
        == todo.tolist()
    )


# -- results ----------------------------------------------------------------------------------


def test_parquet_rows_equal_single_runs(main_run: tuple[Path, pd.DataFrame]) -> None:
    path, df = main_run
    assert df["run_id"].tolist() == list(range(N_MAIN))
    assert list(df.columns) == [
        "run_id", "robot.l", "controller.kp", "initial.x", "initial.y",
        "controller", "seed", "sample", *METRICS,
    ]  # fmt: skip
    assert (df["seed"] == 7).all() and df["sample"].tolist() == [0, 1] * 8
    base = eeso.load_scenario(path.parent / "base.toml")
    keys = ["robot.l", "controller.kp", "initial.x", "initial.y"]
    for r in df.iloc[[0, 3, 5, 10, 12, 15]].to_dict("records"):  # both controllers, every point
        params = {k: r[k] for k in keys}
        single = eeso.simulate(eeso.with_overrides(base, params), controller=r["controller"])
        for m in METRICS:
            want, got = single.metrics[m], r[m]
            if want is None:
                assert np.isnan(got), m
            else:
                assert got == pytest.approx(want, rel=1e-9, abs=1e-12), m
    # and one through the `eeso run` command itself
    row = df.iloc[13]
    sets = [a for k in keys for a in ("--set", f"{k}={float(row[k])!r}")]
    r = invoke(
        "run", str(path.parent / "base.toml"), *sets, "--controller", row["controller"], "--json"
    )
    assert r.exit_code == 0, r.output
    metrics = json.loads(r.stdout)
    assert row["rms_error"] == pytest.approx(metrics["rms_error"], rel=1e-9)
    assert row["control_energy"] == pytest.approx(metrics["control_energy"], rel=1e-9)
    # the physics came through: EESO beats the paper's ESO comparison on every grid point
    wide = df.pivot_table(
        index=["robot.l", "controller.kp", "sample"], columns="controller", values="rms_error"
    )
    ratio = wide["eso"] / wide["eeso"]
    assert ratio.min() > 1.5 and ratio.median() > 3, ratio


def test_same_results_whatever_chunk_size_or_workers(
    tmp_path: Path, main_run: tuple[Path, pd.DataFrame], client: Client
) -> None:
    path, ref = main_run
    sw = load_sweep(path)
    for size in (1, 16):
        run_sweep(sw, tmp_path / f"c{size}", scheduler=client, chunk_size=size)
        pd.testing.assert_frame_equal(load_results(tmp_path / f"c{size}"), ref, check_exact=True)
    with connect(workers=1, processes=False) as c1:
        run_sweep(sw, tmp_path / "w1", scheduler=c1)  # default chunk size for 1 worker: 4
    pd.testing.assert_frame_equal(load_results(tmp_path / "w1"), ref, check_exact=True)


def test_grid_on_dask_equals_simulate_batch(client: Client) -> None:
    sc = eeso.load_scenario(
        overrides={
            "simulation.duration": 1.5,
            "simulation.dt": 2e-3,
            "simulation.steady_state_from": 1.0,
        }
    )
    xv, yv = np.array([0.8, 1.0, 1.2]), np.array([80.0, 103.0])
    got = grid_on_dask(
        sc, "robot.l", xv, "controller.kp", yv, controller="eso", scheduler=client, chunk_size=4
    )  # type: ignore[arg-type]
    xs, ys = np.meshgrid(xv, yv)
    want = eeso.simulate_batch(
        sc, vary={"robot.l": xs.ravel(), "controller.kp": ys.ravel()}, controller="eso"
    )
    pd.testing.assert_frame_equal(got, want, check_exact=True)
    # simulation.dt cannot vary within one engine batch: the cells are grouped by it
    got = grid_on_dask(sc, "robot.l", [0.8, 1.2], "simulation.dt", [2e-3, 3e-3], scheduler=client)
    parts = [
        eeso.simulate_batch(
            eeso.with_overrides(sc, {"simulation.dt": dt}), vary={"robot.l": [0.8, 1.2]}
        )
        for dt in (2e-3, 3e-3)
    ]
    want = pd.concat(parts, ignore_index=True)
    want.insert(1, "simulation.dt", [2e-3, 2e-3, 3e-3, 3e-3])
    pd.testing.assert_frame_equal(got, want, check_exact=True)


def test_changed_sweep_file_is_refused_and_summary_written(
    tmp_path: Path, main_run: tuple[Path, pd.DataFrame], client: Client
) -> None:
    ref = main_run[1]
    path = write_sweep(tmp_path)
    out = tmp_path / "out"
    run_sweep(load_sweep(path), out, scheduler=client, chunk_size=8)
    files = {p: p.stat().st_mtime_ns for p in (out / "results").iterdir()}
    # a comment does not change the sweep: nothing to do, so no cluster is even needed
    path.write_text(MAIN + "# a comment\n")
    r = invoke("sweep", str(path), "--out", str(out), "--no-progress")
    assert r.exit_code == 0, r.output
    assert "16 kept from earlier sessions, 0 computed" in r.output
    assert not (out / ".lock").exists()  # the lock is on the folder: no file left behind
    summary = pd.read_csv(out / "summary.csv")
    for c in ("eeso", "eso"):
        s = summary[(summary["controller"] == c) & (summary["metric"] == "rms_error")].iloc[0]
        runs = ref[ref["controller"] == c]
        x = runs.loc[runs["converged"], "rms_error"]  # statistics over the converged runs
        assert len(x) > 1 and s["among"] == "converged" and s["count"] == len(x)
        assert (s["runs"], s["diverged"]) == (8, 0)
        assert (s["converged"], s["not_converged"]) == (len(x), 8 - len(x))
        assert s["mean"] == pytest.approx(float(x.mean()), rel=1e-12)
        assert s["median"] == pytest.approx(float(np.median(x)), rel=1e-12)
        assert s["p95"] == pytest.approx(float(np.quantile(x, 0.95)), rel=1e-12)
        assert s["std"] == pytest.approx(float(x.std(ddof=1)), rel=1e-12)
    for fig in ("steady_error_distribution.png", "heatmap_rms_error.png"):
        assert (out / "figures" / fig).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the seed changed: refused, nothing touched
    path.write_text(MAIN.replace("seed = 7", "seed = 8"))
    r = invoke("sweep", str(path), "--out", str(out))
    assert r.exit_code == 2 and "different sweep" in r.output
    # the base scenario changed: refused too
    path.write_text(MAIN)
    (path.parent / "base.toml").write_text(BASE.replace("duration = 1.5", "duration = 3.0"))
    r = invoke("sweep", str(path), "--out", str(out))
    assert r.exit_code == 2 and "different sweep" in r.output
    assert {p: p.stat().st_mtime_ns for p in (out / "results").iterdir()} == files


# -- processes: a separately started cluster, SIGKILL and resume -----------------------------


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture(scope="module")
def external_scheduler() -> Iterator[str]:
    """``dask scheduler`` and ``dask worker`` started as subprocesses on a free local port."""
    from distributed import Client

    address = f"tcp://127.0.0.1:{_free_port()}"
    dask = [sys.executable, "-m", "dask"]
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    procs = [
        subprocess.Popen(
            [
                *dask,
                "scheduler",
                "--host",
                "127.0.0.1",
                "--port",
                address.rsplit(":", 1)[1],
                "--no-dashboard",
            ],
            **quiet,
        ),  # type: ignore[call-overload]
        subprocess.Popen(
            [*dask, "worker", address, "--nthreads", "1", "--no-nanny", "--no-dashboard"], **quiet
        ),  # type: ignore[call-overload]
    ]
    try:
        with Client(address, timeout=120, set_as_default=False) as c:
            c.wait_for_workers(1, timeout=120)
            c.run(importlib.import_module, "eeso.sweep.runner")  # the worker's first import is slow
        yield address
    finally:
        for p in reversed(procs):
            p.kill()  # nothing to save: the results are in the client's folder
            p.wait()


@pytest.mark.slow
def test_separately_started_scheduler_and_worker_give_the_same_results(
    tmp_path: Path, main_run: tuple[Path, pd.DataFrame], external_scheduler: str
) -> None:
    path, ref = main_run
    out = tmp_path / "out"
    r = invoke(
        "sweep",
        str(path),
        "--out",
        str(out),
        "--scheduler",
        external_scheduler,
        "--chunk-size",
        "5",
        "--no-progress",
        "--no-figures",
    )
    assert r.exit_code == 0, r.output
    pd.testing.assert_frame_equal(load_results(out), ref, check_exact=True)


@pytest.mark.slow
def test_sigkill_then_resume_keeps_finished_chunks(
    tmp_path: Path, main_run: tuple[Path, pd.DataFrame], external_scheduler: str
) -> None:
    path, ref = main_run
    out = tmp_path / "out"
    args = [
        "sweep",
        str(path),
        "--out",
        str(out),
        "--scheduler",
        external_scheduler,
        "--no-progress",
        "--no-figures",
    ]
    cmd = [sys.executable, "-c", "from eeso.cli import main; main()", *args, "--chunk-size", "2"]
    proc = subprocess.Popen(
        cmd, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    )
    try:
        deadline = time.monotonic() + 120
        while len(list((out / "results").glob("part-*.parquet"))) < 2:
            assert proc.poll() is None, proc.stderr.read().decode() if proc.stderr else ""
            if time.monotonic() > deadline:  # a guard against a hang, not a timing check
                pytest.fail("the sweep wrote no result chunk within 120 s")
            time.sleep(0.02)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    assert proc.returncode == -signal.SIGKILL
    before = {
        p.name: (p.stat().st_mtime_ns, p.stat().st_ino) for p in (out / "results").glob("part-*")
    }
    done = load_results(out)["run_id"].tolist()
    assert 4 <= len(done) < N_MAIN  # killed part way: 2 or more chunks of 2 finished, not all 8

    r = invoke(*args, "--chunk-size", "3")  # the same command, another chunk size
    assert r.exit_code == 0, r.output
    df = load_results(out)
    assert sorted(df["run_id"]) == list(range(N_MAIN))  # every run exactly once
    for name, stamp in before.items():  # finished chunks were kept, not rewritten
        p = out / "results" / name
        assert (p.stat().st_mtime_ns, p.stat().st_ino) == stamp
    log = [json.loads(line) for line in (out / "log.jsonl").read_text().splitlines()]
    rerun = [i for e in log if e["event"] == "chunk" and e["session"] == 2 for i in e["run_ids"]]
    assert sorted(rerun) == sorted(set(range(N_MAIN)) - set(done))  # only the rest was computed
    assert not list((out / "results").glob(".*"))
    pd.testing.assert_frame_equal(df, ref, check_exact=True)


def test_summary_averages_the_converged_runs_and_counts_the_others() -> None:
    from eeso.sweep import summarize

    df = pd.DataFrame(
        {
            "controller": ["eeso"] * 4,
            "rms_error": [1e-3, 2e-3, 9.46, np.nan],  # converged, converged, far off, diverged
            "diverged": [False, False, False, True],
            "converged": [True, True, False, False],
        }
    )
    row = summarize(df, ["rms_error"]).iloc[0]
    assert (row["runs"], row["converged"], row["not_converged"], row["diverged"]) == (4, 2, 1, 1)
    assert row["mean"] == pytest.approx(1.5e-3) and row["max"] == 2e-3  # 9.46 m not averaged in
    both = summarize(df, ["rms_error"], among="not diverged").iloc[0]
    assert both["mean"] == pytest.approx((1e-3 + 2e-3 + 9.46) / 3) and both["count"] == 3
    with pytest.raises(ValueError, match="among"):
        summarize(df, ["rms_error"], among="all")


def test_an_interrupted_cluster_closes_quietly_and_the_log_levels_come_back() -> None:
    import logging

    import distributed  # noqa: F401  (its import sets the levels of its loggers)

    from eeso.sweep.cluster import _log_levels_kept, _silence_shutdown, shutdown_loggers

    names = shutdown_loggers()
    assert "tornado.application" in names and "distributed.client" in names

    def levels() -> dict[str, int]:
        return {name: logging.getLogger(name).level for name in names}

    before = levels()
    with _log_levels_kept():
        _silence_shutdown()
        assert all(level > logging.CRITICAL for level in levels().values())
        assert not logging.getLogger("tornado.application").isEnabledFor(logging.CRITICAL)
    assert levels() == before
    with pytest.raises(KeyboardInterrupt), connect(workers=1, processes=False):
        raise KeyboardInterrupt
    assert levels() == before
