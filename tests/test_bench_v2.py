"""``eeso bench`` version 2: variants and stress cases, the criteria, the dataset commands.

Scores are checked against ratios worked out by hand; the shipped reference results are
checked for the suite's promises (every scored case solved, no twin cases) and reproduced by
running part of the suite again (all of it under ``slow``). The runs of the CLI tests use
short cases of 1.5 s at 2 ms, unlike the standard ones.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from eeso.bench import load_suite, standard_suite
from eeso.bench.criteria import board, twins
from eeso.bench.dataset import compare
from eeso.bench.figures import pareto, tradeoff
from eeso.bench.leaderboard import suite_board
from eeso.bench.reference import reference_results
from eeso.bench.suite import SuiteError
from eeso.cli import cli
from eeso.metrics import METRIC_NAMES

ROOT = Path(__file__).resolve().parents[1]
SHORT = '"simulation.duration" = 1.5, "simulation.dt" = 2e-3, "simulation.steady_state_from" = 1.0'
#: a suite in the documented format, unlike the standard one: a scenario file, variants
#: over starts and over noise seeds, a stress case
HIDDEN = f"""
[suite]
name = "hidden"
version = "7"

[[case]]
id = "eight-starts"
family = "shapes"
description = "a figure eight from a file, from three starts"
scenario = "eight.toml"
variants = [{{ "initial.x" = 0.5 }}, {{ "initial.x" = -0.5, "initial.phi" = 1.0 }}, {{ "initial.y" = 1.0 }}]

[[case]]
id = "line"
family = "shapes"
description = "a line at 1 m/s"
overrides = {{ {SHORT}, "reference.type" = "line", "reference.speed" = 1.0, "initial.x" = 0.2 }}

[[case]]
id = "noisy"
family = "sensing"
description = "pose noise of 1 cm, two seeds"
overrides = {{ {SHORT}, "sensor.noise_std" = [0.01, 0.01, 0.005] }}
variants = [{{ "sensor.seed" = 4 }}, {{ "sensor.seed" = 5 }}]

[[case]]
id = "slow-period"
family = "sensing"
description = "controller at 100 Hz"
overrides = {{ {SHORT}, "controller.sample_period" = 0.01 }}

[[case]]
id = "starved"
family = "sensing"
description = "0.3 N m: nobody catches the circle"
overrides = {{ {SHORT}, "actuator.torque_limit" = 0.3 }}
stress = true
"""
EIGHT = """[reference]
type = "lemniscate"
amplitude = 3.0
[initial]
y = -0.5
[simulation]
duration = 1.5
dt = 2e-3
steady_state_from = 1.0
"""
METHODS = "eeso,smc,pid"  # ideal is added
POLICY = "test_bench:HandPID"
V1_DIGEST = "a5b4a689b6c7a9ef844749cbe02ebec5292c4e2fdecb2ef265102043734074ad"  # portable digest


def invoke(*args: str) -> Any:
    return CliRunner().invoke(cli, list(args))


def hidden_suite(folder: Path, text: str = HIDDEN) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "eight.toml").write_text(EIGHT)
    (folder / "suite.toml").write_text(text)
    return folder / "suite.toml"


def env() -> dict[str, str]:
    path = os.pathsep.join([str(ROOT / "src"), str(ROOT / "tests")])
    return {**os.environ, "PYTHONPATH": path}


@pytest.fixture(scope="module")
def made(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """The hidden suite with three methods and the hand PID, run by another process."""
    folder = tmp_path_factory.mktemp("hidden")
    suite = hidden_suite(folder)
    out = folder / "out"
    cmd = [sys.executable, "-m", "eeso", "bench", str(suite), "--out", str(out), "--methods",
           METHODS, "--policy", POLICY, "--backend", "numba", "--workers", "1", "--no-progress",
           "--no-figures"]  # fmt: skip
    r = subprocess.run(cmd, env=env(), cwd=ROOT / "tests", capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return suite, out


# -- suites ---------------------------------------------------------------------------------


def test_the_default_suite_is_version_2_and_version_1_is_kept() -> None:
    s2, s1 = standard_suite(), standard_suite("1")
    assert (s2.version, s1.version) == ("2", "1")
    assert s1.digest == V1_DIGEST  # version 1's cases are what they were
    assert len(s1.cases) == 35 and len(s2.groups) == 31 and len(s2.cases) == 51
    paper = [c for c in s2.cases if c.group == "paper-starts"]
    assert [c.id for c in paper] == [f"paper-starts.{k}" for k in range(1, 6)]
    starts = {(c.scenario.initial.x, c.scenario.initial.y) for c in paper}
    assert starts == {(-2.0, 0.0), (0.0, -2.0), (0.0, 0.0), (0.0, 2.0), (3.0, 1.0)}
    noise = [c for c in s2.cases if c.group == "sense-noise-high"]
    assert len({c.scenario.sensor.seed for c in noise}) == 5
    assert {c.scenario.sensor.noise_std for c in noise} == {(0.02, 0.02, 0.01)}
    ou = [c.scenario.disturbance.v[0].seed for c in s2.cases if c.group == "dist-ou-b"]
    assert len(set(ou)) == 5
    assert [c.group for c in s2.cases if c.stress] == ["act-torque-1"]


@pytest.mark.parametrize(
    ("case", "expected"),
    [
        ('variants = [{ "sensor.seed" = 1 }]', "variants: expected a list of 2 to 100"),
        ('variants = "seeds"', "variants: expected a list"),
        ('variants = [{ "robot.m" = -1.0 }, {}]', 'case "v": variants[1]: invalid scenario'),
        ('variants = [{}, { "controller.type" = "eso" }]', "controller.type"),
        ("stress = 1", "stress: expected true or false"),
    ],
)
def test_bad_variants_and_stress_are_refused(tmp_path: Path, case: str, expected: str) -> None:
    text = HIDDEN + f'\n[[case]]\nid = "v"\nfamily = "f"\ndescription = "d"\n{case}\n'
    with pytest.raises(SuiteError, match=expected.replace("[", r"\[")):
        load_suite(hidden_suite(tmp_path, text))


def test_a_variant_id_may_not_repeat_a_case_id(tmp_path: Path) -> None:
    text = HIDDEN + '\n[[case]]\nid = "noisy.2"\nfamily = "f"\ndescription = "d"\n'
    with pytest.raises(SuiteError, match='case "noisy.2": id: used by an earlier case'):
        load_suite(hidden_suite(tmp_path, text))


# -- the criteria, by hand -------------------------------------------------------------------


def frame(rows: list[tuple[Any, ...]]) -> pd.DataFrame:
    cols = ["case", "group", "family", "method", "rms_error", "iae", "control_energy",
            "max_torque", "diverged", "converged"]  # fmt: skip
    return pd.DataFrame(rows, columns=cols)


def test_criteria_by_hand() -> None:
    rows = [  # case, group, family, method, rms, iae, energy, peak, diverged, converged
        ("a.1", "a", "f", "ideal", 1e-5, 1.0, 10.0, 5.0, False, True),
        ("a.2", "a", "f", "ideal", 1e-5, 1.0, 10.0, 5.0, False, True),
        ("a.1", "a", "f", "x", 1e-3, 2.0, 10.0, 5.0, False, True),
        ("a.2", "a", "f", "x", 3e-3, 2.0, 30.0, 6.0, False, True),
        ("a.1", "a", "f", "y", 4e-3, 1.0, 5.0, 4.0, False, True),
        ("a.2", "a", "f", "y", 4e-3, 3.0, 5.0, 4.0, False, True),
        ("a.1", "a", "f", "mine", 1e-3, 1.0, 5.0, 4.0, False, True),
        ("a.2", "a", "f", "mine", 1e-3, 1.0, 5.0, 4.0, False, True),
        ("b", "b", "g", "ideal", 1e-5, 1.0, 10.0, 5.0, False, True),
        ("b", "b", "g", "x", 2e-3, 1.0, 10.0, 5.0, False, True),
        ("b", "b", "g", "y", 0.4, 9.0, 1.0, 1.0, False, False),  # failed
        ("b", "b", "g", "mine", 1e-3, 1.0, 10.0, 5.0, False, True),
        ("c", "c", "g", "ideal", 1e-5, 1.0, 10.0, 5.0, False, True),  # only the oracle: unsolved
        ("c", "c", "g", "x", 2.0, 9.0, 10.0, 5.0, True, False),
        ("c", "c", "g", "y", 2.0, 9.0, 10.0, 5.0, False, False),
        ("c", "c", "g", "mine", 1e-3, 1.0, 10.0, 5.0, False, True),
        ("d", "d", "g", "ideal", 1.0, 1.0, 1.0, 1.0, False, False),  # labelled stress
        ("d", "d", "g", "x", 1.0, 1.0, 1.0, 1.0, False, False),
        ("d", "d", "g", "y", 1.0, 1.0, 1.0, 1.0, False, False),
        ("d", "d", "g", "mine", 1.0, 1.0, 1.0, 1.0, False, False),
    ]
    b = board(frame(rows), stress=["d"], reference_methods=["x", "y"])
    g = b.groups.set_index(["group", "method"])
    assert g.xs("c", level="group")["status"].unique().tolist() == ["unsolved"]
    assert g.xs("d", level="group")["status"].unique().tolist() == ["stress"]
    # a: x's mean error 2e-3 is the best of x, y (mine and ideal set no reference)
    assert g.loc[("a", "x"), "steady_ref"] == pytest.approx(2e-3)
    assert g.loc[("a", "x"), "steady_by"] == "x"
    expect = {  # (group, method): steady, transient, energy, peak, spread
        # spread: x's errors 1e-3, 3e-3 spread by 1e-3; the others' by 0, floored at 1 um
        ("a", "x"): (1.0, 1.0, 20.0 / 5.0, 6.0 / 4.0, 1e-3 / 1e-6),
        ("a", "y"): (2.0, 1.0, 1.0, 1.0, 1.0),
        ("a", "mine"): (0.5, 0.5, 1.0, 1.0, 1.0),
        ("a", "ideal"): (5e-3, 0.5, 2.0, 1.25, 1.0),
        ("b", "x"): (1.0, 1.0, 1.0, 1.0, math.nan),
        ("b", "mine"): (0.5, 1.0, 1.0, 1.0, math.nan),
    }
    for key, values in expect.items():
        got = [g.loc[key, f"{k}_q"] for k in ("steady", "transient", "energy", "peak", "spread")]
        np.testing.assert_allclose(got, values, rtol=1e-12, err_msg=str(key))
    # b: y failed; 10 x the worst ratio of those that passed (x, mine, ideal), per criterion
    assert g.loc[("b", "y"), "steady_q"] == pytest.approx(10.0 * 1.0)
    assert g.loc[("b", "y"), "outcome"] == "not converged"
    assert np.isnan(g.loc[("a", "ideal"), "steady_rank"])  # the oracle is not ranked
    assert [g.loc[("a", m), "steady_rank"] for m in ("mine", "x", "y")] == [1, 2, 3]
    fam = b.families.set_index(["family", "method"])
    # family f = group a: weights steady 2, the other four 1
    w = np.array([2.0, 1.0, 1.0, 1.0, 1.0])
    want_x = math.exp(np.dot(w, np.log([1.0, 1.0, 4.0, 1.5, 1000.0])) / w.sum())
    assert fam.loc[("f", "x"), "score"] == pytest.approx(want_x, rel=1e-12)
    want_y_g = math.exp(np.dot(w[:4], np.log([10.0] * 4)) / 5.0)  # b only (c, d not scored)
    assert fam.loc[("g", "y"), "score"] == pytest.approx(want_y_g, rel=1e-12)
    over = b.overall.set_index("method")
    assert over.loc["x", "score"] == pytest.approx(math.sqrt(want_x * 1.0), rel=1e-12)
    assert over.loc["y", "failed_groups"] == 1 and over.loc["x", "failed_groups"] == 0
    assert b.methods[-1] == "ideal" and np.isnan(over.loc["ideal", "rank"])


def test_twin_cases_are_found() -> None:
    base = [("ideal", 1e-5), ("x", 1e-3), ("y", 4e-3)]
    rows = [(c, c, "f", m, e * s, 1.0, 1.0, 1.0, False, True)
            for c, s in (("p", 1.0), ("q", 1.002), ("r", 1.0)) for m, e in base]  # fmt: skip
    rows[-1] = ("r", "r", "f", "y", 9e-3, 1.0, 1.0, 1.0, False, True)
    assert twins(board(frame(rows))) == [("p", "q")]  # within 1 %, same ranks; r differs


def test_compare_names_moved_cells_and_rows() -> None:
    old = pd.DataFrame({"case": ["a", "a", "b"], "method": ["x", "y", "x"],
                        "rms_error": [1e-3, 2e-3, np.nan], "converged": [True, True, False]})  # fmt: skip
    new = old.copy()
    assert compare(old, new, rtol=0.0, atol=0.0) == []
    new.loc[1, "rms_error"] = 2e-3 * (1 + 1e-6)
    new.loc[2, "converged"] = True
    moved = [(c.case, c.method, c.metric) for c in compare(old, new)]
    assert moved == [("a", "y", "rms_error"), ("b", "x", "converged")]
    assert compare(old, new, rtol=1e-5) != [] and len(compare(old, new, rtol=1e-5)) == 1
    extra = pd.concat([new, new.iloc[[0]].assign(case="c")])
    assert [(c.case, c.metric, c.old) for c in compare(new, extra)] == [("c", "row", None)]


def test_tradeoff_draws_each_family_score_and_its_front() -> None:
    rows = [("a", "a", "f", m, e, 1.0, en, 1.0, False, True)
            for m, e, en in (("ideal", 1e-5, 1.0), ("x", 1e-3, 4.0), ("y", 2e-3, 2.0),
                             ("z", 3e-3, 8.0))]  # fmt: skip
    b = board(frame(rows))
    fig = tradeoff(b, ["f"])
    ax = fig.axes[0]
    points = {c.get_label(): tuple(c.get_offsets()[0]) for c in ax.collections}
    assert points["x"] == pytest.approx((2.0, 1.0)) and points["z"] == pytest.approx((4.0, 3.0))
    assert "ideal" not in points  # the oracle is not on the trade-off
    front = ax.lines[0].get_xydata()
    assert front[:, 0].tolist() == [1.0, 2.0]  # y, then x; z is beaten by x
    assert pareto([(2.0, 1.0), (1.0, 2.0), (3.0, 3.0)]) == [1, 0]


# -- the shipped reference results ------------------------------------------------------------


def test_reference_results_keep_the_suite_s_promises() -> None:
    suite = standard_suite()
    ref = reference_results()
    assert set(ref["case"]) == {c.id for c in suite.cases}
    b = suite_board(suite, ref)
    status = b.groups.drop_duplicates("group").set_index("group")["status"]
    assert (status == "stress").sum() == 1 and "unsolved" not in set(status)
    stress = ref[ref["stress"]]
    assert not stress["converged"].any()  # no method solves a stress case, ideal included
    assert twins(b) == []
    first = b.groups.drop_duplicates("group").set_index("group")
    paper = first.loc["paper-starts", "steady_ref"]
    for group in ("sense-noise-high", "sense-delay-5", "mismatch-r-plus", "mismatch-j-double"):
        assert abs(first.loc[group, "steady_ref"] / paper - 1.0) > 0.05, group
    assert first.loc["dist-constant", "steady_ref"] > 1e-6  # the case's best, not a floor


def _subset(groups: tuple[str, ...], version: str = "2") -> Any:
    suite = standard_suite(version)
    return replace(suite, cases=tuple(c for c in suite.cases if c.group in groups))


@pytest.mark.parametrize(
    ("version", "groups"),
    [("2", ("sense-delay-3", "act-rate-100")), ("1", ("sense-noise-high", "act-torque-1-far"))],
)
def test_part_of_the_reference_results_reproduces(
    tmp_path: Path, version: str, groups: tuple[str, ...]
) -> None:
    """Version 1's reference was made by the code before version 2: its numbers are unchanged."""
    from eeso.bench import run_bench

    suite = _subset(groups, version)
    rep = run_bench(suite, tmp_path / "out", methods=["eeso", "pid"], backend="numba",
                    workers=1, processes=False, traces=False)  # fmt: skip
    ref = reference_results(version)
    ref = ref[ref["case"].isin(rep.results["case"]) & ref["method"].isin(rep.methods)]
    assert len(ref) == len(rep.results) == 6
    assert compare(ref, rep.results, rtol=1e-9, atol=1e-12) == []


@pytest.mark.slow
def test_all_of_the_reference_results_reproduce(tmp_path: Path) -> None:
    r = invoke("bench", "--out", str(tmp_path / "out"), "--backend", "numba", "--no-progress",
               "--no-figures", "--workers", "2")  # fmt: skip
    assert r.exit_code == 0, r.output
    new = pd.read_parquet(tmp_path / "out" / "results.parquet")
    assert compare(reference_results(), new, rtol=1e-9, atol=1e-12) == []


# -- a hidden suite, compare, verify -------------------------------------------------------


@pytest.mark.slow
def test_a_hidden_suite_runs_is_scored_and_each_case_file_gives_its_row(
    made: tuple[Path, Path],
) -> None:
    _, out = made
    df = pd.read_parquet(out / "results.parquet")
    ids = ["eight-starts.1", "eight-starts.2", "eight-starts.3", "line", "noisy.1", "noisy.2",
           "slow-period", "starved"]  # fmt: skip
    assert list(dict.fromkeys(df["case"])) == ids
    assert df.loc[df["case"] == "noisy.2", "group"].unique().tolist() == ["noisy"]
    text = (out / "leaderboard.md").read_text()
    assert "`starved` | stress" in text and "### shapes" in text
    doc = json.loads((out / "manifest.json").read_text())
    assert doc["suite"]["name"] == "hidden" and doc["policy"] == POLICY
    assert doc["files"]["results.parquet"] and "runs" not in {p.split("/")[0] for p in doc["files"]}
    rows = df.set_index(["case", "method"])
    for case in ids:
        for method in ("eeso", "smc", "pid", "ideal"):
            r = invoke("run", str(out / "cases" / f"{case}.toml"), "--controller", method,
                       "--json", "--backend", "numba", "--no-progress")  # fmt: skip
            assert r.exit_code in (0, 3), r.output
            got = json.loads(r.stdout[r.stdout.index("{") :])
            for name in METRIC_NAMES:
                want = rows.loc[(case, method), name]
                if isinstance(want, float) and math.isnan(want):
                    assert got[name] is None, (case, method, name)
                else:
                    assert got[name] == want, (case, method, name)


@pytest.mark.slow
def test_compare_same_code_then_one_method_s_gain_changed(
    made: tuple[Path, Path], tmp_path: Path
) -> None:
    suite, out = made
    again = tmp_path / "again"
    r = invoke("bench", str(suite), "--out", str(again), "--methods", METHODS, "--policy", POLICY,
               "--backend", "numba", "--workers", "1", "--no-progress", "--no-figures",
               "--compare", str(out))  # fmt: skip
    assert r.exit_code == 0, r.output
    assert "compare: no cell moved" in r.output
    # the PID's integral gain is read by the PID alone: only its cells may move
    text = suite.read_text().replace('description = "a line at 1 m/s"\noverrides = { ',
                                     'description = "a line at 1 m/s"\noverrides = { '
                                     '"controller.ki" = 400.0, ')  # fmt: skip
    changed = hidden_suite(tmp_path / "ki", text)
    r = invoke("bench", str(changed), "--out", str(tmp_path / "ki" / "out"), "--methods",
               METHODS, "--policy", POLICY, "--backend", "numba", "--workers", "1",
               "--no-progress", "--no-figures", "--compare", str(again))  # fmt: skip
    assert r.exit_code == 4, r.output
    moved = [line for line in r.output.splitlines() if line.startswith("  moved: ")]
    assert moved and all(line.startswith("  moved: line / pid / ") for line in moved)
    assert any("/ rms_error:" in line for line in moved)


@pytest.mark.slow
def test_verify_reproduces_another_process_s_folder_and_names_edits(
    made: tuple[Path, Path], tmp_path: Path
) -> None:
    import shutil

    _, out = made
    r = subprocess.run([sys.executable, "-m", "eeso", "bench", "verify", str(out), "--workers",
                        "1", "--no-progress"], env=env(), cwd=ROOT / "tests",
                       capture_output=True, text=True)  # fmt: skip
    assert r.returncode == 0, r.stdout + r.stderr
    assert "reproduces" in r.stdout and "does not" not in r.stdout
    edited = tmp_path / "edited"
    shutil.copytree(out, edited)
    df = pd.read_parquet(edited / "results.parquet")
    df.loc[(df["case"] == "noisy.1") & (df["method"] == "smc"), "iae"] *= 1.01
    df.to_parquet(edited / "results.parquet", index=False)
    r = invoke("bench", "verify", str(edited), "--policy", POLICY, "--workers", "1",
               "--no-progress")  # fmt: skip
    assert r.exit_code == 4, r.output
    assert "file changed since the manifest: results.parquet" in r.output
    assert "moved: noisy.1 / smc / iae:" in r.output
    assert r.output.count("moved: ") == 1
    # a case file edited: the PID's integral gain of "line"; only that case's PID cells move
    shutil.copyfile(out / "results.parquet", edited / "results.parquet")
    case = edited / "cases" / "line.toml"
    text = case.read_text()
    assert "\nki = 200.0\n" in text
    case.write_text(text.replace("\nki = 200.0\n", "\nki = 400.0\n"))
    r = invoke("bench", "verify", str(edited), "--policy", POLICY, "--workers", "1",
               "--no-progress")  # fmt: skip
    assert r.exit_code == 4, r.output
    assert "file changed since the manifest: cases/line.toml" in r.output
    moved = [line for line in r.output.splitlines() if line.startswith("  moved: ")]
    assert moved and all(line.startswith("  moved: line / pid / ") for line in moved)


def test_verify_and_compare_refuse_a_folder_that_is_not_a_benchmark(tmp_path: Path) -> None:
    empty = tmp_path / "empty"
    empty.mkdir()
    r = invoke("bench", "verify", str(empty), "--no-progress")
    assert r.exit_code == 2 and "DIR:" in r.output and "manifest.json" in r.output
    out = tmp_path / "out"
    r = invoke("bench", "--out", str(out), "--compare", str(empty), "--no-progress")
    assert r.exit_code == 2 and "--compare:" in r.output and "results.parquet" in r.output
    assert not out.exists()  # refused before anything ran
    r = invoke("bench", str(tmp_path / "x.toml"), "--suite-version", "1", "--out", str(out))
    assert r.exit_code == 2 and "--suite-version" in r.output
