"""Stability maps (eeso map) against single runs, and the tuner (eeso tune) against the paper's gains."""

from __future__ import annotations

import json
import sys

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

import eeso
from eeso.analysis import Axis, stability_map, tune
from eeso.analysis.maps import boundary, map_summary, sampled_cells
from eeso.analysis.tuning import cost_of
from eeso.cli import cli
from eeso.metrics import CONVERGED, DIVERGED, NOT_CONVERGED, outcomes

SHORT = [
    "--set",
    "simulation.duration=6.0",
    "--set",
    "simulation.steady_state_from=3.0",
    "--set",
    "simulation.divergence_threshold=20.0",
]


def test_axis_parse_and_errors() -> None:
    ax = Axis.parse("observer.bandwidth=10:200:3")
    assert ax.key == "observer.bandwidth" and ax.values.tolist() == [10.0, 105.0, 200.0]
    for bad in ("robot.l", "robot.l=0.1:2.0", "robot.l=a:2:3", "robot.l=0.1:2.0:0"):
        with pytest.raises(ValueError, match="robot.l|KEY=START"):
            Axis.parse(bad)


@pytest.fixture(scope="module")
def small_map(tmp_path_factory: pytest.TempPathFactory) -> tuple[pd.DataFrame, str]:
    out = tmp_path_factory.mktemp("map")
    args = [
        "map",
        "--x",
        "robot.l=0.2:1.0:3",
        "--y",
        "observer.bandwidth=20:60:2",
        "--out",
        str(out),
        *SHORT,
    ]
    res = CliRunner().invoke(cli, args)
    assert res.exit_code == 0, res.output
    assert (out / "map.png").stat().st_size > 1000
    return pd.read_csv(out / "map.csv"), res.output


def test_map_csv_columns_and_grid(small_map: tuple[pd.DataFrame, str]) -> None:
    df, _ = small_map
    assert list(df.columns[:3]) == ["robot.l", "observer.bandwidth", "controller"]
    assert set(eeso.METRIC_NAMES) <= set(df.columns)
    assert df["robot.l"].tolist() == [0.2, 0.6, 1.0, 0.2, 0.6, 1.0]
    assert df["observer.bandwidth"].tolist() == [20.0, 20.0, 20.0, 60.0, 60.0, 60.0]
    # l = 0.2 with the paper's gains (w_o = 20 here) loses the reference; l = 1.0 converges.
    assert df["diverged"].iloc[0]
    assert not df.loc[df["robot.l"] == 1.0, "diverged"].any()


@pytest.mark.parametrize("cell", sorted({0, *sampled_cells(6, 2, seed=1)}))
def test_map_cells_agree_with_single_runs(small_map: tuple[pd.DataFrame, str], cell: int) -> None:
    df, _ = small_map
    row = df.iloc[cell]
    args = [
        "run",
        "--set",
        f"robot.l={row['robot.l']}",
        "--set",
        f"observer.bandwidth={row['observer.bandwidth']}",
        "--json",
        *SHORT,
    ]
    res = CliRunner().invoke(cli, args)
    assert res.exit_code == (0 if row["converged"] else 3), res.output
    metrics = json.loads(res.stdout)
    assert metrics["diverged"] == bool(row["diverged"])
    if not row["diverged"]:
        assert metrics["rms_error"] == pytest.approx(row["rms_error"], rel=1e-6)
        assert metrics["max_error"] == pytest.approx(row["max_error"], rel=1e-6)


def test_boundary_and_classes_read_the_converged_metric() -> None:
    df = pd.DataFrame(
        {
            "a": [0.1, 0.5, 1.0, 0.1, 0.5, 1.0],
            "b": [1.0, 1.0, 1.0, 2.0, 2.0, 2.0],
            "diverged": [True, False, False, True, True, True],
            "converged": [False, False, True, False, False, False],
            # deliberately inconsistent with `converged`: nothing may recompute it from here
            "max_error": [np.nan, 1e-3, 9.0, np.nan, np.nan, np.nan],
        }
    )
    assert outcomes(df).tolist() == [DIVERGED, NOT_CONVERGED, CONVERGED, 0, 0, 0]
    assert boundary(df, "a", "b") == {1.0: 1.0, 2.0: None}
    summary = map_summary(df, "a", "b")
    assert (summary["diverged"], summary["not_converged"], summary["converged"]) == (4, 1, 1)
    with pytest.raises(ValueError, match="converged"):
        outcomes(df.drop(columns="converged"))


@pytest.mark.slow
def test_outcomes_agree_with_the_series() -> None:
    """Independent route: the class from each run's own time series (error |p - r| after
    steady_state_from against simulation.convergence_tolerance), not from the metrics code."""
    tol = 0.05
    sc = eeso.load_scenario(
        overrides={
            "simulation.duration": 6.0,
            "simulation.steady_state_from": 3.0,
            "simulation.divergence_threshold": 20.0,
            "simulation.convergence_tolerance": tol,
        }
    )
    ls = [0.15, 0.3, 1.0]
    want = []
    for length in ls:
        res = eeso.simulate(eeso.with_overrides(sc, {"robot.l": length}), backend="numpy")
        ts = res.to_pandas()
        steady = ts[ts["t"] >= 3.0 - 1e-12]
        err = np.hypot(steady["px"] - steady["rx"], steady["py"] - steady["ry"]).to_numpy()
        if res.metrics["diverged"]:
            want.append(DIVERGED)
        else:
            want.append(CONVERGED if np.nanmax(err) <= tol else NOT_CONVERGED)
        assert outcomes(res.metrics) == want[-1]
    df = eeso.simulate_batch(sc, {"robot.l": ls}, backend="numpy")
    assert outcomes(df).tolist() == want
    assert CONVERGED in want and len(set(want)) >= 2  # the case discriminates


def test_map_tolerance_sets_the_scenario_key(tmp_path) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "m"
    args = ["map", "--x", "robot.l=0.6:1.0:2", "--y", "observer.bandwidth=30:30:1",
            "--tolerance", "1e-4", "--out", str(out), *SHORT]  # fmt: skip
    res = CliRunner().invoke(cli, args)
    assert res.exit_code == 0, res.output
    df = pd.read_csv(out / "map.csv")
    # steady errors of millimetres: above 0.1 mm, so no cell converged at this tolerance
    assert (df["max_error"] > 1e-4).all() and not df["diverged"].any()
    assert not df["converged"].any()
    doc = json.loads((out / "map.json").read_text())
    assert (doc["converged"], doc["not_converged"], doc["tolerance"]) == (0, 2, 1e-4)
    assert eeso.load_scenario(out / "scenario.toml").simulation.convergence_tolerance == 1e-4
    assert "steady max error > 0.0001 m" in res.output


def test_map_split_into_batches_matches_one_batch() -> None:
    sc = eeso.load_scenario(
        overrides={"simulation.duration": 1.0, "simulation.steady_state_from": 0.5}
    )
    x, y = Axis.parse("robot.l=0.5:1.0:3"), Axis.parse("controller.kp=60:120:2")
    one = stability_map(sc, x, y)
    split = stability_map(sc, x, y, max_batch=4)
    assert one["rms_error"].to_numpy() == pytest.approx(split["rms_error"].to_numpy(), rel=1e-9)


def test_map_bad_input_exit_2(tmp_path) -> None:  # type: ignore[no-untyped-def]
    runner = CliRunner()
    same = runner.invoke(
        cli,
        ["map", "--x", "robot.l=0.5:1:2", "--y", "robot.l=0.5:1:2", "--out", str(tmp_path / "a")],
    )
    assert same.exit_code == 2 and "different keys" in same.output
    bad = runner.invoke(
        cli,
        [
            "map",
            "--x",
            "robot.l=0:1:2",
            "--y",
            "controller.kp=60:120:2",
            "--out",
            str(tmp_path / "b"),
        ],
    )
    assert bad.exit_code == 2 and "robot.l" in bad.output
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_map_dask_unavailable_exit_2(tmp_path, monkeypatch: pytest.MonkeyPatch) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.setitem(sys.modules, "eeso.sweep", None)  # import eeso.sweep -> ImportError
    args = [
        "map",
        "--x",
        "robot.l=0.5:1:2",
        "--y",
        "controller.kp=60:120:2",
        "--workers",
        "2",
        "--out",
        str(tmp_path / "m"),
    ]
    res = CliRunner().invoke(cli, args)
    assert res.exit_code == 2 and "grid_on_dask" in res.output
    assert not (tmp_path / "m").exists()


# --- tuner ------------------------------------------------------------------------------


@pytest.mark.slow
def test_tuner_no_worse_than_paper_gains(tmp_path) -> None:  # type: ignore[no-untyped-def]
    overrides = {"simulation.duration": 4.0, "simulation.steady_state_from": 2.0}
    sc = eeso.load_scenario(overrides=overrides)
    weight, limit = 1e-4, 60.0
    res = tune(sc, weight=weight, torque_limit=limit, maxiter=1, popsize=3, seed=3)
    # Independent route: one eeso.simulate per gain set, cost from its metrics.
    kp, kd = res.kp_kd
    tuned_sc = eeso.load_scenario(
        overrides={
            **overrides,
            "observer.bandwidth": res.observer_bandwidth,
            "controller.kp": kp,
            "controller.kd": kd,
        }
    )
    tuned = eeso.simulate(tuned_sc).metrics
    paper = eeso.simulate(sc).metrics

    def cost(m: dict) -> float:  # type: ignore[type-arg]
        assert not m["diverged"]
        return (
            m["rms_error"]
            + weight * m["control_energy"]
            + (1e3 if m["max_torque"] > limit else 0.0)
        )

    assert cost(tuned) <= cost(paper) * (1 + 1e-9)
    assert res.cost == pytest.approx(cost(tuned), rel=1e-6)
    assert res.baseline_cost == pytest.approx(cost(paper), rel=1e-6)
    assert float(cost_of(pd.DataFrame([paper]), weight, limit)[0]) == pytest.approx(cost(paper))
    frag = res.fragment()
    assert "[observer]" in frag and f"kp = {kp:.10g}" in frag


def test_tune_cli_writes_fragment(tmp_path) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "tune"
    args = [
        "tune",
        "--set",
        "simulation.duration=2.0",
        "--set",
        "simulation.steady_state_from=1.0",
        "--maxiter",
        "1",
        "--popsize",
        "2",
        "--torque-limit",
        "80",
        "--out",
        str(out),
    ]
    res = CliRunner().invoke(cli, args)
    assert res.exit_code == 0, res.output
    text = (out / "tuned.toml").read_text()
    assert text == res.output
    # The fragment is a valid scenario: load it and compare its gains with tune.json.
    path = tmp_path / "sc.toml"
    path.write_text(text)
    sc = eeso.load_scenario(path)
    info = json.loads((out / "tune.json").read_text())
    assert sc.controller.kp == pytest.approx(info["kp"], rel=1e-9)
    assert info["cost"] <= info["baseline_cost"]


def test_tune_bad_input_exit_2() -> None:
    res = CliRunner().invoke(cli, ["tune", "--weight", "-1"])
    assert res.exit_code == 2 and "weight" in res.output
    res = CliRunner().invoke(cli, ["tune", "--wo-range", "50"])
    assert res.exit_code == 2 and "LOW:HIGH" in res.output


def test_tune_reports_progress_per_batched_simulation(monkeypatch: pytest.MonkeyPatch) -> None:
    import eeso.analysis.tuning as tuning

    batches = []
    real = tuning.evaluate_gains

    def counted(*args, **kwargs):  # type: ignore[no-untyped-def]
        batches.append(len(np.atleast_1d(args[1])))
        return real(*args, **kwargs)

    monkeypatch.setattr(tuning, "evaluate_gains", counted)
    sc = eeso.load_scenario(
        overrides={"simulation.duration": 2.0, "simulation.steady_state_from": 1.0}
    )
    calls: list[tuple[int, int]] = []
    res = tune(sc, maxiter=2, popsize=2, seed=1, progress=lambda d, t: calls.append((d, t)))
    # one report per batched simulation, counting up to maxiter + 2 (first population,
    # two generations, the final check of the best against the scenario's gains)
    assert len(calls) == len(batches) == 4 and sum(batches) == res.evaluations
    assert calls == [(1, 4), (2, 4), (3, 4), (4, 4)]


def test_tune_cli_progress_lines(monkeypatch: pytest.MonkeyPatch, tmp_path) -> None:  # type: ignore[no-untyped-def]
    from eeso.cli.progress import Progress

    tune_cli = sys.modules["eeso.cli.tune"]  # the package's `tune` attribute is the command

    updates: list[tuple[float, float, str]] = []

    class Recording(Progress):
        def __init__(self, *args, **kwargs) -> None:  # type: ignore[no-untyped-def]
            super().__init__(*args, **{**kwargs, "delay": 0.0, "live": False})

        def update(self, done, total=None, label=None) -> None:  # type: ignore[no-untyped-def]
            super().update(done, total, label)
            updates.append((self.done, self.total, self.label))

    monkeypatch.setattr(tune_cli, "Progress", Recording)
    args = ["tune", "--set", "simulation.duration=2.0", "--set", "simulation.steady_state_from=1.0",
            "--maxiter", "2", "--popsize", "2"]  # fmt: skip
    res = CliRunner().invoke(cli, args)
    assert res.exit_code == 0, res.output
    assert [u[:2] for u in updates[1:]] == [(1, 4), (2, 4), (3, 4), (4, 4)]
    assert [u[2] for u in updates[1:3]] == [
        "first population simulated",
        "generation 1/2 simulated",
    ]
    last = res.stderr.strip().splitlines()[-1]
    assert last.startswith("eeso tune: 4/4 batches (100 %)"), res.stderr
    assert "[observer]" in res.stdout
