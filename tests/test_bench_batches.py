"""The benchmark's runs in batches (eeso.bench.batches): which cases share an engine call, each
robot's metrics equal to its run alone (``eeso.simulate_batch``, one case at a time), a failed
run reported as that run, resume of a half-finished case, nothing left when a policy fails."""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

import eeso
from eeso.bench import batches as B
from eeso.bench import load_suite, run_bench
from eeso.bench.policy import Policy, PolicyError
from eeso.bench.run import bench_manifest, case_sweep, check_out, resolve_methods
from eeso.metrics import METRIC_NAMES
from eeso.scenario import ScenarioError
from eeso.sweep import SweepError, SweepStore
from eeso.sweep.runner import connect
from eeso.sweep.store import arrow_schema, runs_table

SHORT = {"simulation.duration": 1.0, "simulation.dt": 2e-3, "simulation.steady_state_from": 0.5}
SUITE = """[suite]
name = "batches"
version = "0"
[[case]]
id = "starts"
family = "a"
description = "three starts"
overrides = { "simulation.duration" = 1.0, "simulation.dt" = 2e-3, "simulation.steady_state_from" = 0.5 }
variants = [{ "initial.x" = -2.0 }, { "initial.x" = 0.0, "initial.phi" = 1.0 }, { "initial.y" = 2.0 }]
[[case]]
id = "heavy"
family = "a"
description = "a heavier robot, a smaller circle"
overrides = { "simulation.duration" = 1.0, "simulation.dt" = 2e-3, "simulation.steady_state_from" = 0.5, "robot.m" = 12.0, "reference.radius" = 3.0 }
[[case]]
id = "delayed"
family = "b"
description = "a sensor delay: a batch of its own"
overrides = { "simulation.duration" = 1.0, "simulation.dt" = 2e-3, "simulation.steady_state_from" = 0.5, "sensor.delay_samples" = 2 }
"""
METHODS = ["eeso", "pid"]


def scenario(**keys: Any) -> eeso.Scenario:
    return eeso.load_scenario(overrides={**SHORT, **keys})


def test_cases_that_differ_only_in_per_robot_values_share_a_key() -> None:
    base = B.batch_key(scenario())
    for keys in ({"initial.x": -2.0, "initial.phi": 0.4}, {"robot.m": 12.0, "robot.l": 0.8},
                 {"controller.model.j": 0.6}, {"reference.radius": 2.0, "reference.omega": 1.5},
                 {"sensor.seed": 4}, {"disturbance.v": {"type": "sine", "amplitude": 3.0}}):  # fmt: skip
        assert B.batch_key(scenario(**keys)) == base, keys
    noisy = B.batch_key(scenario(**{"sensor.noise_std": [0.01, 0.01, 0.0]}))
    assert noisy == B.batch_key(scenario(**{"sensor.noise_std": [0.03, 0.02, 0.0]}))
    limited = B.batch_key(scenario(**{"actuator.torque_limit": 10.0}))
    assert limited == B.batch_key(scenario(**{"actuator.torque_limit": 1.0}))
    apart = [noisy, limited]
    for keys in ({"sensor.delay_samples": 1}, {"controller.sample_period": 0.004},
                 {"observer.bandwidth": 40.0}, {"reference.type": "lemniscate"},
                 {"simulation.duration": 2.0}, {"disturbance.v": {"type": "step"}},
                 {"controller.kp": 90.0}):  # fmt: skip
        apart.append(B.batch_key(scenario(**keys)))
    assert base not in apart and len(set(apart)) == len(apart)


def test_groups_keep_the_order_and_the_batch_limit(monkeypatch: pytest.MonkeyPatch) -> None:
    a, b = scenario(), scenario(**{"sensor.delay_samples": 1})
    items = [(0, a), (1, b), (2, a), (3, a), (4, b)]
    assert B.group_runs(items) == [[0, 2, 3], [1, 4]]
    monkeypatch.setattr(B, "MAX_BATCH", 2)
    assert B.group_runs(items) == [[0, 2], [3], [1, 4]]


@pytest.mark.parametrize("backend", [pytest.param("numba", marks=pytest.mark.slow), "numpy"])
def test_a_batch_gives_each_robot_its_single_run_bit_for_bit(backend: str) -> None:
    if backend == "numba":
        pytest.importorskip("numba")  # a new batch shape may compile for a minute
    # a noisy batch (per-robot seeds and levels) with per-robot robots, starts and references
    runs = [scenario(**{"sensor.noise_std": [0.01, 0.01, 0.005], "sensor.seed": s,
                        "initial.x": x, "robot.m": m, "reference.radius": r})
            for s, x, m, r in ((1, 3.0, 10.0, 5.0), (2, -1.0, 12.0, 4.0), (3, 0.5, 9.0, 5.5))]  # fmt: skip
    if backend == "numpy":
        runs = [r.model_copy(update={"simulation": r.simulation.model_copy(
            update={"duration": 0.2, "steady_state_from": 0.1})}) for r in runs]  # fmt: skip
    assert len({B.batch_key(r) for r in runs}) == 1
    for method in ("eeso", "pid"):
        got = B.batch_task(runs, method, backend)
        for sc, row in zip(runs, got, strict=True):
            assert isinstance(row, dict)
            alone = eeso.simulate_batch(sc, vary={}, controller=method, backend=backend)
            for m in METRIC_NAMES:
                want = alone[m].iloc[0]
                assert row[m] == want or (np.isnan(row[m]) and np.isnan(want)), (method, m)


def test_a_run_that_raises_is_answered_alone(monkeypatch: pytest.MonkeyPatch) -> None:
    short = {"simulation.duration": 0.1, "simulation.steady_state_from": 0.05}
    runs = [scenario(**short), scenario(**short, **{"initial.x": -1.0}),
            scenario(**short, **{"initial.x": 1.0})]  # fmt: skip
    real = B._single

    def engine(*_: Any) -> None:
        raise FloatingPointError("the batch")

    def single(sc: eeso.Scenario, method: str, backend: str) -> pd.DataFrame:
        if sc.initial.x == -1.0:
            raise ZeroDivisionError("this run")
        return real(sc, method, backend)

    monkeypatch.setattr(B, "_engine", engine)
    monkeypatch.setattr(B, "_single", single)
    got = B.batch_task(runs, "eeso", "numpy")
    assert isinstance(got[1], ZeroDivisionError)
    assert isinstance(got[0], dict) and isinstance(got[2], dict)


@pytest.fixture(scope="module")
def suite(tmp_path_factory: pytest.TempPathFactory) -> Any:
    path = tmp_path_factory.mktemp("suite") / "suite.toml"
    path.write_text(SUITE)
    return load_suite(path)


@pytest.fixture(scope="module")
def finished(suite: Any, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    out = tmp_path_factory.mktemp("bench") / "out"
    run_bench(suite, out, methods=METHODS, backend="numba", workers=1, processes=False,
              traces=False)  # fmt: skip
    yield out


@pytest.mark.slow
def test_the_batched_benchmark_equals_the_plain_loop(suite: Any, finished: Path) -> None:
    pytest.importorskip("numba")
    df = pd.read_parquet(finished / "results.parquet").set_index(["case", "method"])
    assert len(df) == len(suite.cases) * 3  # eeso, pid and the oracle
    for c in suite.cases:
        for method in (*METHODS, "ideal"):
            alone = eeso.simulate_batch(c.scenario, vary={}, controller=method, backend="numba")
            for m in METRIC_NAMES:
                a, b = df.loc[(c.id, method), m], alone[m].iloc[0]
                assert a == b or (np.isnan(a) and np.isnan(b)), (c.id, method, m)
        # one chunk file per case, its three runs in it
        files = list((finished / "runs" / c.id / "results").glob("part-*.parquet"))
        assert [f.name for f in files] == ["part-0000000000-0000000002.parquet"]


@pytest.mark.slow
def test_a_half_finished_case_resumes(suite: Any, finished: Path, tmp_path: Path) -> None:
    copy = tmp_path / "copy"
    shutil.copytree(finished, copy)
    case = suite.case("heavy")
    store = SweepStore(copy / "runs" / case.id)
    old = pd.read_parquet(store.chunk_files()[0])
    for f in store.chunk_files():
        f.unlink()
    sweep = case_sweep(case, resolve_methods(METHODS))
    keep = old[old["run_id"] == 1]  # only pid's run is left
    store.write_chunk(runs_table(sweep, keep["run_id"].to_numpy(), keep, arrow_schema(sweep)))
    rep = run_bench(suite, copy, methods=METHODS, backend="numba", workers=1, processes=False,
                    traces=False)  # fmt: skip
    assert (rep.kept, rep.computed) == (rep.n_runs - 2, 2)
    pd.testing.assert_frame_equal(
        pd.read_parquet(copy / "results.parquet"), pd.read_parquet(finished / "results.parquet")
    )


@pytest.mark.slow
def test_a_failed_run_is_named_and_the_others_are_kept(
    suite: Any, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    real = B._single

    def single(sc: eeso.Scenario, method: str, backend: str) -> pd.DataFrame:
        if method == "pid" and sc.sensor.delay_samples == 2:
            raise FloatingPointError("overflow in the test")
        return real(sc, method, backend)

    monkeypatch.setattr(B, "_single", single)  # the batch of one "delayed" case runs alone
    out = tmp_path / "out"
    with pytest.raises(SweepError, match="case delayed, method pid: FloatingPointError"):
        run_bench(suite, out, methods=METHODS, backend="numba", workers=1, processes=False,
                  traces=False)  # fmt: skip
    ids = {c.id: SweepStore(out / "runs" / c.id).verify(3)[0].tolist() for c in suite.cases}
    assert ids["delayed"] == [0, 2] and all(
        v == [0, 1, 2] for k, v in ids.items() if k != "delayed"
    )
    monkeypatch.setattr(B, "_single", real)
    rep = run_bench(suite, out, methods=METHODS, backend="numba", workers=1, processes=False,
                    traces=False)  # fmt: skip
    assert rep.computed == 1


def test_scenario_errors_of_runs_name_the_case() -> None:
    class Fake:
        case = type("C", (), {"id": "odd"})()
        sweep = type("S", (), {"controllers": ("eeso",)})()

    with pytest.raises(ScenarioError, match="case odd, method eeso: robot.m: bad"):
        B._report([(Fake(), 0, ScenarioError("robot.m: bad"))])  # type: ignore[list-item]


def test_a_failing_policy_leaves_no_folder(suite: Any, tmp_path: Path) -> None:
    def policy(t: float, pose: Any, ref: Any) -> tuple[float, float]:
        raise RuntimeError("my controller is broken")

    out = tmp_path / "out"
    with connect(workers=1, processes=False) as client:
        with pytest.raises(PolicyError, match="broken"):
            run_bench(suite, out, methods=["eeso"], policy=Policy("mine:policy", policy),
                      backend="numpy", scheduler=client, traces=False)  # fmt: skip
    assert not out.exists()


def test_check_out_refuses_a_pipe_in_place_of_bench_json(suite: Any, tmp_path: Path) -> None:
    tmp_path.joinpath("out").mkdir()
    os.mkfifo(tmp_path / "out" / "bench.json")
    manifest = bench_manifest(suite, resolve_methods(METHODS), "numba", None)
    with pytest.raises(ScenarioError, match="out: .*bench.json is unreadable: .*not a regular"):
        check_out(tmp_path / "out", manifest)


@pytest.mark.slow
def test_the_sweep_benchmark_runs_and_its_sweep_equals_simulate_batch(tmp_path: Path) -> None:
    import importlib.util
    import sys

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_sweep.py"
    sys.path.insert(0, str(path.parent))
    spec = importlib.util.spec_from_file_location("bench_sweep", path)
    assert spec is not None and spec.loader is not None
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    out = bench.main(["--quick", "--workers", "1", "--json", str(tmp_path / "s.json")])
    assert out["identical"] and out["runs"] == 400
    assert set(out["ratios"]) == {"simulate_batch", "run_sweep, worker processes",
                                  "run_sweep, worker threads", "resume, nothing to run"}  # fmt: skip
    assert (tmp_path / "s.json").stat().st_size > 0
