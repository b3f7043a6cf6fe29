"""``eeso bench``: suites, the standard suite, running, resuming, scoring and the leaderboard.

The runs use a three-case suite of 1.5 s at 2 ms (cases unlike the standard ones); a PID
written by hand below in plain Python is scored beside the built-in methods (``--policy``).
"""

from __future__ import annotations

import json
import math
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from eeso.bench import load_suite, resolve_methods, score, standard_suite
from eeso.bench.figures import heatmap
from eeso.bench.leaderboard import suite_board
from eeso.bench.suite import SuiteError
from eeso.cli import cli
from eeso.controllers import CONTROLLERS
from eeso.metrics import METRIC_NAMES
from eeso.plotting.style import DIVERGED_COLOR, UNCONVERGED_COLOR

SHORT = '"simulation.duration" = 1.5, "simulation.dt" = 2e-3, "simulation.steady_state_from" = 1.0'
SUITE = f"""
[suite]
name = "test-suite"
version = "0.1"

[[case]]
id = "circle"
family = "plain"
description = "the paper circle, 1.5 s"
overrides = {{ {SHORT} }}

[[case]]
id = "eight-noisy"
family = "odd"
description = "a figure eight from a scenario file, with pose noise"
scenario = "eight.toml"
overrides = {{ "sensor.noise_std" = [0.01, 0.01, 0.0], "sensor.seed" = 3 }}

[[case]]
id = "starved"
family = "odd"
description = "0.5 N m of torque: nobody catches the circle"
overrides = {{ {SHORT}, "actuator.torque_limit" = 0.5 }}
"""
EIGHT = """[reference]
type = "lemniscate"
amplitude = 3.0
[initial]
x = 0.5
y = -0.5
[simulation]
duration = 1.5
dt = 2e-3
steady_state_from = 1.0
"""
CASES = ("circle", "eight-noisy", "starved")
BUILTIN = ("eeso", "eso", "ideal")
POLICY = "test_bench:HandPID"


class HandPID:
    """A PID on the heading point, written out by hand: no eeso code.

    ``e = p - r`` with ``p = (x + l cos phi, y + l sin phi)``; filtered difference
    ``d = (T_f d + (e - e_prev)) / (T_f + Ts)``; ``U = r'' - k_p e - k_i I - k_d d``;
    ``I += Ts e``; torques ``tau_{r,l} = m r u_f / 2 +- j r u_n / (2 l R)`` with ``u_f``,
    ``u_n`` the parts of ``U`` along and across the heading (the paper's eq. 33).
    """

    m, j, r, R, l = 10.0, 0.5, 0.05, 0.25, 1.0
    kp, ki, kd, tf = 103.0, 200.0, 20.0, 0.01
    runs: list[HandPID] = []  # every instance, in order: one per case

    def __init__(self) -> None:
        self.calls: list[tuple[float, list[float], list[float]]] = []
        self.resets: list[tuple[float, list[float], list[float]]] = []
        self.errors: list[tuple[float, float]] = []  # (t, |e|) as this controller saw it
        HandPID.runs.append(self)

    def reset(self, t0: float, pose: np.ndarray, ref: np.ndarray) -> None:
        self.resets.append((t0, list(pose), list(ref)))
        self.integral = [0.0, 0.0]
        self.d = [0.0, 0.0]
        self.e_prev: list[float] | None = None
        self.t_prev = t0

    def __call__(self, t: float, pose: np.ndarray, ref: np.ndarray) -> tuple[float, float]:
        self.calls.append((t, list(pose), list(ref)))
        x, y, phi = (float(v) for v in pose)
        px, py = x + self.l * math.cos(phi), y + self.l * math.sin(phi)
        e = [px - float(ref[0]), py - float(ref[1])]
        self.errors.append((t, math.hypot(*e)))
        ts = t - self.t_prev if self.e_prev is not None else 0.0
        prev = self.e_prev if self.e_prev is not None else e
        u = []
        for i in range(2):
            if ts > 0:
                self.d[i] = (self.tf * self.d[i] + (e[i] - prev[i])) / (self.tf + ts)
            u.append(
                float(ref[4 + i])
                - self.kp * e[i]
                - self.ki * self.integral[i]
                - self.kd * self.d[i]
            )
            self.integral[i] += ts * e[i]
        self.e_prev, self.t_prev = e, t
        c, s = math.cos(phi), math.sin(phi)
        u_f, u_n = c * u[0] + s * u[1], c * u[1] - s * u[0]
        common = 0.5 * self.m * self.r * u_f
        diff = 0.5 * self.j * self.r * u_n / (self.l * self.R)
        return common + diff, common - diff


def invoke(*args: str) -> Any:
    return CliRunner().invoke(cli, list(args))


def write_suite(folder: Path, text: str = SUITE) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "eight.toml").write_text(EIGHT)
    path = folder / "suite.toml"
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def first_run(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Path, Path, Any]]:
    """The test suite with eeso, eso (ideal added) and the hand PID, on the compiled engine."""
    folder = tmp_path_factory.mktemp("bench")
    suite = write_suite(folder)
    out = folder / "out"
    HandPID.runs.clear()
    r = invoke("bench", str(suite), "--out", str(out), "--methods", "eeso,eso", "--policy",
               POLICY, "--backend", "numba", "--workers", "1", "--no-progress")  # fmt: skip
    assert r.exit_code == 0, r.output
    yield suite, out, list(HandPID.runs)


def read(out: Path) -> pd.DataFrame:
    return pd.read_parquet(out / "results.parquet")


# -- suites ---------------------------------------------------------------------------------


def test_standard_suite_has_the_promised_cases() -> None:
    s = standard_suite("1")  # the first version stays runnable (the default is version 2)
    assert (s.name, s.version) == ("eeso-standard", "1")
    assert len(s.cases) >= 24 and len(s.families) >= 6
    assert set(s.families) == {
        "paper",
        "reference",
        "disturbance",
        "sensing",
        "mismatch",
        "actuation",
    }
    assert len({c.id for c in s.cases}) == len(s.cases)
    assert all(c.description and "\n" not in c.description for c in s.cases)
    paper = [c for c in s.cases if c.family == "paper"]
    starts = {
        (c.scenario.initial.x, c.scenario.initial.y, round(c.scenario.initial.phi, 12))
        for c in paper
    }
    half = round(math.pi / 2, 12)
    assert starts == {
        (-2.0, 0.0, 0.0),
        (0.0, -2.0, half),
        (0.0, 0.0, 0.0),
        (0.0, 2.0, -half),
        (3.0, 1.0, 0.0),
    }
    kinds = {c.scenario.reference.type for c in s.cases}
    assert {"circle", "lemniscate", "line", "waypoints", "csv"} <= kinds
    csv = next(c for c in s.cases if c.scenario.reference.type == "csv")
    assert Path(csv.scenario.reference.path).is_file()  # shipped inside the package
    terms = {
        t.type for c in s.cases for t in [*c.scenario.disturbance.v, *c.scenario.disturbance.w]
    }
    assert {"sine", "step", "constant", "ou", "slip"} <= terms
    delays = {c.scenario.sensor.delay_samples for c in s.cases}
    assert {1, 3, 5} <= delays
    periods = {c.scenario.sample_period for c in s.cases}
    assert {0.002, 0.005} <= periods
    models = {(k, getattr(c.scenario.controller.model, k)) for c in s.cases for k in "mjr"}
    assert {("m", 12.0), ("m", 8.0), ("j", 0.6), ("j", 0.4), ("r", 0.06), ("r", 0.04)} <= models
    assert any(c.scenario.actuator.torque_limit for c in s.cases)
    assert any(c.scenario.actuator.torque_rate_limit for c in s.cases)


def test_methods_come_from_the_registry(monkeypatch: pytest.MonkeyPatch) -> None:
    assert resolve_methods() == tuple(CONTROLLERS)
    monkeypatch.setitem(CONTROLLERS, "newcomer", CONTROLLERS["eeso"])
    assert "newcomer" in resolve_methods()
    assert resolve_methods(["eeso"]) == ("eeso", "ideal")  # the reference is always run


@pytest.mark.parametrize(
    ("case", "key"),
    [
        ('overrides = { "robot.m" = -1.0 }', "robot.m"),
        ('overrides = { "robot.mass" = 1.0 }', "robot.mass"),
        ('overrides = { "controller.type" = "eso" }', "controller.type"),
        ('overides = { "robot.m" = 1.0 }', "overides: unknown key"),
        ('scenario = "missing.toml"', "scenario"),
        ('overrides = { "reference.type" = "csv", "reference.path" = "no.csv" }', "reference.path"),
    ],
)
def test_a_bad_case_exits_2_naming_the_case_and_key(tmp_path: Path, case: str, key: str) -> None:
    text = SUITE + f'\n[[case]]\nid = "broken"\nfamily = "odd"\ndescription = "bad"\n{case}\n'
    path = write_suite(tmp_path, text)
    with pytest.raises(SuiteError) as err:
        load_suite(path)
    assert 'case "broken"' in str(err.value) and key in str(err.value)
    r = invoke("bench", str(path), "--out", str(tmp_path / "out"), "--no-progress")
    assert r.exit_code == 2, r.output
    assert 'case "broken"' in r.output and key in r.output
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ('[suite]\nname = "s"\n[[case]]\nid = "a"\nfamily = "f"\ndescription = "d"\n', "version"),
        (
            SUITE + '[[case]]\nid = "circle"\nfamily = "f"\ndescription = "d"\n',
            'case "circle": id: used',
        ),
        (SUITE + '[[case]]\nid = "x y"\nfamily = "f"\ndescription = "d"\n', "id: required"),
        (SUITE + '[[case]]\nid = "nofamily"\ndescription = "d"\n', 'case "nofamily": family'),
    ],
)
def test_bad_suite_tables_are_refused(tmp_path: Path, text: str, expected: str) -> None:
    with pytest.raises(SuiteError, match=expected):
        load_suite(write_suite(tmp_path, text))


def test_bad_methods_and_policy_exit_2_writing_nothing(tmp_path: Path) -> None:
    path = write_suite(tmp_path)
    out = tmp_path / "out"
    r = invoke("bench", str(path), "--out", str(out), "--methods", "eeso,nosuch")
    assert r.exit_code == 2 and "--methods" in r.output and "nosuch" in r.output
    assert all(m in r.output for m in CONTROLLERS)  # the allowed names
    r = invoke("bench", str(path), "--out", str(out), "--policy", "no_such_module_here:f")
    assert r.exit_code == 2 and "--policy" in r.output
    r = invoke("bench", str(path), "--out", str(out), "--policy", "math")
    assert r.exit_code == 2 and "--policy" in r.output and "MODULE:CALLABLE" in r.output
    assert not out.exists()


# -- score ----------------------------------------------------------------------------------


def test_score_by_hand() -> None:
    """Ratios, the failure penalty, the fallback reference and both geometric means."""
    rows = [  # case, family, method, rms, diverged, converged
        ("a", "f1", "ideal", 1e-4, False, True),
        ("a", "f1", "x", 4e-4, False, True),
        ("a", "f1", "y", 0.3, False, False),  # not converged: penalised to 10 x 0.5 m
        ("b", "f1", "ideal", 2e-4, False, True),
        ("b", "f1", "x", 2e-4, False, True),
        ("b", "f1", "y", 8e-4, False, True),
        ("c", "f2", "ideal", 9.0, False, False),  # ideal failed: reference = best converged
        ("c", "f2", "x", 0.02, False, True),
        ("c", "f2", "y", float("nan"), True, False),
    ]
    df = pd.DataFrame(
        rows, columns=["case", "family", "method", "rms_error", "diverged", "converged"]
    )
    sc = score(df, 0.5)
    q = sc.cases.set_index(["case", "method"])["ratio"]
    expect = {
        ("a", "ideal"): 1.0, ("a", "x"): 4.0, ("a", "y"): 5.0 / 1e-4,
        ("b", "ideal"): 1.0, ("b", "x"): 1.0, ("b", "y"): 4.0,
        ("c", "ideal"): 9.0 / 0.02, ("c", "x"): 1.0, ("c", "y"): 5.0 / 0.02,
    }  # fmt: skip
    for key, value in expect.items():
        assert q[key] == pytest.approx(value, rel=1e-12), key
    rank = sc.cases.set_index(["case", "method"])["rank"]
    assert [rank[("a", m)] for m in ("ideal", "x", "y")] == [1, 2, 3]
    assert [rank[("b", m)] for m in ("ideal", "x", "y")] == [1, 1, 3]  # ties share the rank
    fam = sc.families.set_index(["family", "method"])["score"]
    assert fam[("f1", "x")] == pytest.approx(math.sqrt(4.0 * 1.0))
    assert fam[("f1", "y")] == pytest.approx(math.sqrt(5e4 * 4.0))
    overall = sc.overall.set_index("method")
    assert overall.loc["x", "score"] == pytest.approx(math.sqrt(2.0 * 1.0))
    assert overall.loc["ideal", "score"] == pytest.approx(math.sqrt(1.0 * 450.0))
    assert sc.methods == ["x", "ideal", "y"]
    assert overall.loc["y", ["failed", "diverged", "not_converged"]].tolist() == [2, 1, 1]
    assert sc.cases.set_index(["case", "method"]).loc[("c", "x"), "reference"] == "x"


def test_heatmap_draws_ratios_and_failures() -> None:
    df = pd.DataFrame(
        [("a", "f", "ideal", 1e-4, False, True), ("a", "f", "x", 1e-2, False, True),
         ("a", "f", "y", 0.2, False, False), ("b", "f", "ideal", 1e-4, False, True),
         ("b", "f", "x", 1e-3, False, True), ("b", "f", "y", float("nan"), True, False)],
        columns=["case", "family", "method", "rms_error", "diverged", "converged"],
    )  # fmt: skip
    fig = heatmap(score(df), ["a", "b"])
    ax = fig.axes[0]
    assert [t.get_text() for t in ax.get_yticklabels()] == ["ideal", "x", "y"]
    assert [t.get_text() for t in ax.get_xticklabels()] == ["a", "b"]
    data = ax.images[0].get_array()
    assert data[1, 0] == pytest.approx(100.0) and data[1, 1] == pytest.approx(10.0)
    assert np.ma.is_masked(data[2, 0]) or np.isnan(data[2, 0])  # failed: drawn as a patch
    faces = {tuple(np.round(p.get_facecolor()[:3], 3)) for p in ax.patches}
    from matplotlib.colors import to_rgb

    assert faces == {tuple(np.round(to_rgb(c), 3)) for c in (DIVERGED_COLOR, UNCONVERGED_COLOR)}
    marks = sorted(t.get_text() for t in ax.texts)
    assert marks == ["1", "1", "2", "2", "D", "N"]


# -- running --------------------------------------------------------------------------------


@pytest.mark.slow
def test_results_table_has_a_row_per_case_and_method(first_run: tuple[Path, Path, Any]) -> None:
    _, out, _ = first_run
    df = read(out)
    assert list(df.columns) == ["case", "family", "method", *METRIC_NAMES, "group", "variant",
                                "stress"]  # fmt: skip
    assert (df["group"] == df["case"]).all() and (df["variant"] == 0).all()
    assert not df["stress"].any()
    assert list(zip(df["case"], df["method"], strict=True)) == [
        (c, m) for c in CASES for m in (*BUILTIN, POLICY)
    ]
    starved = df[df["case"] == "starved"]
    assert set(starved["converged"]) == {False}
    assert starved["max_torque"].max() <= 0.5  # the actuator binds the policy too
    circle = df[df["case"] == "circle"].set_index("method")
    assert circle.loc[["eeso", "ideal", POLICY], "converged"].all()
    for name in ("bench.json", "suite.toml", "leaderboard.md", "leaderboard.html", "manifest.json"):
        assert (out / name).is_file(), name
    assert sorted(p.name for p in (out / "figures").iterdir()) == [
        "families.png", "heatmap.png", "tradeoff.png", "trajectories.png"
    ]  # fmt: skip
    assert (out / "suite.toml").read_text() == SUITE


@pytest.mark.slow
@pytest.mark.parametrize("case", CASES)
def test_eeso_run_on_a_case_file_gives_its_row(
    first_run: tuple[Path, Path, Any], case: str
) -> None:
    _, out, _ = first_run
    df = read(out).set_index(["case", "method"])
    for method in BUILTIN:
        r = invoke("run", str(out / "cases" / f"{case}.toml"), "--controller", method, "--json",
                   "--backend", "numba", "--no-progress")  # fmt: skip
        assert r.exit_code in (0, 3), r.output
        got = json.loads(r.stdout[r.stdout.index("{") :])
        row = df.loc[(case, method)]
        for name in METRIC_NAMES:
            want = row[name]
            if isinstance(want, float) and math.isnan(want):
                assert got[name] is None, (case, method, name)
            else:
                assert got[name] == want, (case, method, name, got[name], want)


@pytest.mark.slow
def test_the_policy_gets_the_documented_inputs(first_run: tuple[Path, Path, Any]) -> None:
    _, out, runs = first_run
    assert len(runs) >= 3  # one fresh instance per case (more: the trajectory panels)
    circle = runs[0]
    assert len(circle.resets) == 1
    t0, pose, ref = circle.resets[0]
    assert t0 == 0.0 and pose == [3.0, 1.0, 0.0]
    # r = (5 cos t, 5 sin t): r(0) = (5, 0), r'(0) = (0, 5), r''(0) = (-5, 0)
    assert ref == pytest.approx([5.0, 0.0, 0.0, 5.0, -5.0, 0.0], abs=1e-12)
    assert circle.calls[0][0] == 0.0 and circle.calls[1][0] == pytest.approx(2e-3)
    t1, _, ref1 = circle.calls[1]
    assert ref1 == pytest.approx([5 * math.cos(t1), 5 * math.sin(t1), -5 * math.sin(t1),
                                  5 * math.cos(t1), -5 * math.cos(t1), -5 * math.sin(t1)], abs=1e-9)  # fmt: skip


@pytest.mark.slow
def test_the_policy_row_is_its_own_tracking_error(first_run: tuple[Path, Path, Any]) -> None:
    """The hand PID's steady RMS error from the errors it saw itself (exact sensor, l known)."""
    _, out, runs = first_run
    row = read(out).set_index(["case", "method"]).loc[("circle", POLICY)]
    e = np.array([err for t, err in runs[0].errors if t >= 1.0 - 1e-12])
    assert row["rms_error"] == pytest.approx(math.sqrt(np.mean(e**2)), rel=1e-9)
    assert row["max_error"] == pytest.approx(e.max(), rel=1e-9)
    assert row["converged"]  # within 0.5 m from t = 1 s on
    text = (out / "leaderboard.md").read_text()
    assert f"`{POLICY}`" in text


@pytest.mark.slow
def test_rerun_keeps_every_builtin_run_and_gives_the_same_table(
    first_run: tuple[Path, Path, Any], tmp_path: Path
) -> None:
    suite, out, _ = first_run
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    shutil.rmtree(copy / "runs" / "starved")  # as if interrupted before the last case
    r = invoke("bench", str(suite), "--out", str(copy), "--methods", "eeso,eso", "--policy",
               POLICY, "--backend", "numba", "--workers", "1", "--no-progress", "--no-figures")  # fmt: skip
    assert r.exit_code == 0, r.output
    assert "6 runs kept, 6 computed" in r.output  # 3 built-in of starved + the policy's 3
    pd.testing.assert_frame_equal(read(copy), read(out), check_exact=True)
    r = invoke("bench", str(suite), "--out", str(copy), "--methods", "eeso", "--backend", "numba")
    assert r.exit_code == 2 and "--out" in r.output and "methods" in r.output


@pytest.mark.slow
def test_numpy_backend_on_a_separate_scheduler_gives_the_same_results(
    first_run: tuple[Path, Path, Any], tmp_path: Path
) -> None:
    from distributed import LocalCluster

    suite, out, _ = first_run
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, protocol="tcp",
                      dashboard_address=":0") as lc:  # fmt: skip
        r = invoke("bench", str(suite), "--out", str(tmp_path / "np"), "--methods", "eeso,eso",
                   "--backend", "numpy", "--scheduler", lc.scheduler_address, "--no-progress",
                   "--no-figures")  # fmt: skip
    assert r.exit_code == 0, r.output
    ref = read(out)
    ref = ref[ref["method"] != POLICY].reset_index(drop=True)
    pd.testing.assert_frame_equal(read(tmp_path / "np"), ref, check_exact=True)


@pytest.mark.slow
def test_leaderboard_scores_are_the_hand_computed_ones(first_run: tuple[Path, Path, Any]) -> None:
    suite_path, out, _ = first_run
    df = read(out)
    sc = suite_board(load_suite(suite_path), df)
    # by hand: per case and criterion, the reference is the smallest value among eeso and
    # eso where they converged (not ideal, not the policy); a failure scores 10 x the worst
    # converged ratio; the family score weighs the steady ratio twice; "starved" is unsolved
    crit = {"steady": "rms_error", "transient": "iae", "energy": "control_energy",
            "peak": "max_torque"}  # fmt: skip
    weights = {"steady": 2.0, "transient": 1.0, "energy": 1.0, "peak": 1.0}
    logs: dict[str, dict[str, list[float]]] = {}
    for case, rows in df.groupby("case"):
        if case == "starved":
            assert set(rows["converged"]) == {False}
            continue
        refs = rows[rows["method"].isin(["eeso", "eso"]) & rows["converged"]]
        total = {m: 0.0 for m in rows["method"]}
        for k, metric in crit.items():
            best = refs[metric].min()
            q = {r.method: getattr(r, metric) / best for r in rows.itertuples() if r.converged}
            worst = max(q.values())
            for r in rows.itertuples():
                total[r.method] += weights[k] * math.log(q.get(r.method, 10.0 * worst))
        for m, value in total.items():
            logs.setdefault(m, {}).setdefault(rows["family"].iloc[0], []).append(value / 5.0)
    overall = sc.overall.set_index("method")
    for method, fams in logs.items():
        want = math.exp(np.mean([np.mean(v) for v in fams.values()]))
        assert overall.loc[method, "score"] == pytest.approx(want, rel=1e-12), method
    text = (out / "leaderboard.md").read_text()
    for row in sc.overall.itertuples():
        rank = "-" if row.method == "ideal" else str(int(row.rank))
        assert f"| {rank} | `{row.method}` | {row.score:.3g} |" in text
    assert "How the score is computed" in text and "Criteria per family" in text
    assert "`starved` | unsolved" in text
    page = (out / "leaderboard.html").read_text()
    assert '<img src="figures/heatmap.png"' in page and "<table>" in page
    assert '<img src="figures/tradeoff.png"' in page
