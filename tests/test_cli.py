"""`eeso run`: the CLI contract (docs/reference/contracts.md: exit codes, outputs, refusals)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from eeso.cli import cli

SHORT = ["--set", "simulation.duration=6.0"]


def invoke(*args: str):  # type: ignore[no-untyped-def]
    return CliRunner().invoke(cli, list(args))


def test_run_writes_series_and_metrics(tmp_path: Path) -> None:
    out = tmp_path / "out"
    r = invoke("run", *SHORT, "--out", str(out), "--json")
    assert r.exit_code == 0, r.output
    metrics = json.loads(r.stdout)
    assert metrics == json.loads((out / "metrics.json").read_text())
    assert metrics["rms_error"] < 1e-2 and metrics["diverged"] is False
    lines = (out / "series.csv").read_text().splitlines()
    assert lines[0].startswith("t,x,y,phi,v,w,") and len(lines) == 6002
    assert not list(out.glob(".*tmp"))


def test_controller_option_and_set_override(tmp_path: Path) -> None:
    eso = json.loads(invoke("run", *SHORT, "--controller", "eso", "--json").stdout)
    eeso_ = json.loads(invoke("run", *SHORT, "--json").stdout)
    assert eso["rms_error"] > 5 * eeso_["rms_error"]
    fast = json.loads(invoke("run", *SHORT, "--set", "observer.bandwidth=60", "--json").stdout)
    assert fast["rms_error"] < eeso_["rms_error"]


def test_scenario_file_is_read(tmp_path: Path) -> None:
    f = tmp_path / "s.toml"
    f.write_text(
        '[reference]\ntype = "lemniscate"\namplitude = 4.0\n'
        "[simulation]\nduration = 6.0\n[disturbance]\nv = []\nw = []\n"
    )
    r = invoke("run", str(f), "--json")
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["rms_error"] < 1e-2


@pytest.mark.parametrize(
    ("sets", "key"),
    [
        (["robot.mass=1"], "robot.mass"),
        (['controller.kp="fast"'], "controller.kp"),
        (["robot.l=nan"], "robot.l"),
        (["robot.l=0"], "robot.l"),
        (["observer.beta1=-1", "observer.beta2=1", "observer.beta3=1"], "observer"),
        (["simulation.duration=-1"], "simulation.duration"),
        (["simulation.dt=30"], "simulation.dt"),
        (["reference.type=spiral"], "reference"),
        (["controller.type=mpc"], "controller.type"),  # no such controller
    ],
)
def test_bad_input_exit_2_and_nothing_written(tmp_path: Path, sets: list[str], key: str) -> None:
    out = tmp_path / "out"
    args = [a for s in sets for a in ("--set", s)]
    r = invoke("run", *args, "--out", str(out))
    assert r.exit_code == 2, r.output
    assert key in r.stderr
    assert not out.exists()


def test_non_hurwitz_names_eigenvalue() -> None:
    r = invoke(
        "run",
        "--set",
        "observer.beta1=-1",
        "--set",
        "observer.beta2=1",
        "--set",
        "observer.beta3=1",
    )
    assert r.exit_code == 2
    assert "not Hurwitz: eigenvalue" in r.stderr


def test_bad_files_exit_2(tmp_path: Path) -> None:
    assert invoke("run", str(tmp_path / "missing.toml")).exit_code == 2
    broken = tmp_path / "broken.toml"
    broken.write_text("[robot\nl = 1")
    r = invoke("run", str(broken))
    assert r.exit_code == 2 and "not valid TOML" in r.stderr
    assert invoke("run", "--set", "novalue").exit_code == 2


def test_divergence_exit_3_metrics_written(tmp_path: Path) -> None:
    out = tmp_path / "out"
    r = invoke("run", "--set", "robot.l=0.2", "--out", str(out), "--json")
    assert r.exit_code == 3
    text = (out / "metrics.json").read_text()
    assert "NaN" not in text and "Infinity" not in text
    m = json.loads(text)
    assert m["diverged"] is True and 0 < m["diverged_at"] < 20
    metrics = {k: v for k, v in m.items() if k != "provenance"}
    assert all(v is None or isinstance(v, bool) or math.isfinite(v) for v in metrics.values())
    assert m["converged"] is False
    assert "not converged: diverged at t = " in r.stderr


def test_not_converged_exits_3_and_says_why(tmp_path: Path) -> None:
    # finite but far off (the robot.l = 0.05: hundreds of metres, 1e6 N m), and a
    # converging run held to a tolerance below its own steady error: both exit 3
    out = tmp_path / "far"
    r = invoke("run", "--set", "robot.l=0.05", "--out", str(out))
    m = json.loads((out / "metrics.json").read_text())
    assert m["diverged"] is False and m["max_error"] > 0.5  # above the default tolerance
    assert r.exit_code == 3 and "NOT CONVERGED" in r.stdout
    assert m["growing"] is True and m["growth_rate"] > 0.0  # the verdict: not settled
    assert "not settled: the error is growing" in r.stderr
    sets = ["--set", "simulation.duration=6.0", "--json"]
    ok = invoke("run", *sets)
    steady = json.loads(ok.stdout)["max_error"]
    assert ok.exit_code == 0 and ok.stderr == ""
    strict = invoke("run", *sets, "--set", f"simulation.convergence_tolerance={steady / 2}")
    assert strict.exit_code == 3 and json.loads(strict.stdout)["converged"] is False
    assert f"steady max error {steady:.3g} m is above" in strict.stderr


@pytest.mark.slow
def test_installed_command_runs_paper_scenario() -> None:
    exe = Path(sys.executable).with_name("eeso")
    r = subprocess.run(
        [str(exe), "run", *SHORT, "--json"], capture_output=True, text=True, check=False
    )
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["diverged"] is False
    help_text = subprocess.run([str(exe), "run", "--help"], capture_output=True, text=True).stdout
    for option in ("--controller", "--set", "--out", "--json", "--backend"):
        assert option in help_text


def test_out_holds_a_scenario_that_reruns_exactly(tmp_path: Path) -> None:
    out = tmp_path / "out"
    args = ["--set", "robot.l=0.8", "--set", "observer.bandwidth=40"]
    r = invoke("run", *SHORT, *args, "--out", str(out), "--json")
    assert r.exit_code == 0, r.output
    first = json.loads((out / "metrics.json").read_text())
    prov = first.pop("provenance")
    assert prov["eeso_version"] and prov["backend"] == "auto" and prov["backend_resolved"]
    assert "run" in prov["command"]
    # the values used, defaults included (no nulls for defaults)
    assert prov["scenario"]["controller"]["sample_period"] == 0.001
    assert prov["scenario"]["controller"]["model"]["l"] == 0.8
    assert "null" not in json.dumps(prov["scenario"])
    again = invoke("run", str(out / "scenario.toml"), "--json")
    assert again.exit_code == 0, again.output
    second = json.loads(again.stdout)
    second.pop("provenance")
    assert second == first  # bit-identical metrics from the written scenario
    assert first["converged"] is True


def test_run_without_out_writes_nothing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    assert invoke("run", *SHORT).exit_code == 0
    assert list(tmp_path.iterdir()) == []


def test_empty_or_folder_scenario_exit_2(tmp_path: Path) -> None:
    for arg in ("", str(tmp_path)):
        r = invoke("run", arg)
        assert r.exit_code == 2 and "SCENARIO" in r.stderr and "Traceback" not in r.output


def test_out_refuses_foreign_files_unless_force(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "metrics.json").write_text("mine")
    r = invoke("run", *SHORT, "--out", str(out))
    assert r.exit_code == 2 and "--force" in r.stderr
    assert (out / "metrics.json").read_text() == "mine"
    assert invoke("run", *SHORT, "--out", str(out), "--force").exit_code == 0
    assert json.loads((out / "metrics.json").read_text())["diverged"] is False
    # a rerun may replace what eeso wrote itself
    assert invoke("run", *SHORT, "--out", str(out)).exit_code == 0


def test_stale_temporary_files_are_cleaned(tmp_path: Path) -> None:
    out = tmp_path / "out"
    stage = out / ".eeso-staging-999999999"
    stage.mkdir(parents=True)
    (stage / "series.csv").write_text("half")
    stale = out / ".metrics.json.eeso999999999.abc.tmp"
    stale.write_text("half")
    keep = out / "notes.txt"
    keep.write_text("user file")
    assert invoke("run", *SHORT, "--out", str(out)).exit_code == 0
    assert not stage.exists() and not stale.exists() and keep.read_text() == "user file"


def test_full_disk_one_line_exit_1(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import errno
    import os

    def full(src, dst):  # type: ignore[no-untyped-def]
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "replace", full)
    out = tmp_path / "out"
    r = invoke("run", *SHORT, "--out", str(out))
    assert r.exit_code == 1, r.output
    assert "no space" in r.stderr.lower() or "No space" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert not out.exists() or not [p for p in out.rglob("*") if p.is_file()]


@pytest.mark.parametrize(
    ("args", "option"),
    [
        (["analyze", "--a", "1.5"], "--a"),
        (["tune", "--wo-range", "50:10"], "--wo-range"),
        (["map", "--x", "robot.l=0.1:2.0"], "--x"),
        (["map", "--y", "robot.l=0.1:2.0:0"], "--y"),
    ],
)
def test_messages_name_the_option_as_typed(args: list[str], option: str) -> None:
    r = invoke(*args)
    assert r.exit_code == 2
    assert r.stderr.startswith(f"error: {option}")


def test_help_lists_each_command_once() -> None:
    text = invoke("--help").output
    for name in ("run", "sweep", "analyze", "map", "tune", "reproduce"):
        assert sum(line.split()[:1] == [name] for line in text.splitlines()) == 1, name
    for name in ("run", "reproduce", "map", "tune", "sweep", "analyze"):
        assert "--backend" in invoke(name, "--help").output, name


def test_mujoco_divergence_names_cause_and_key(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    pytest.importorskip("mujoco")
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "out"
    r = invoke("run", "--plant", "mujoco", "--out", str(out))
    assert r.exit_code == 3
    assert "actuator.torque_limit" in r.stderr and "tyre" in r.stderr
    assert "WARNING" not in r.output
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()
    assert "QACC" in (out / "mujoco_log.txt").read_text()


def test_layers_point_down_nothing_below_the_cli_imports_it() -> None:
    """The CLI is the top layer; library modules import eeso._io, eeso.scenario."""
    import ast

    src = Path(__file__).resolve().parents[1] / "src" / "eeso"
    offenders = []
    for path in sorted(src.rglob("*.py")):
        if (src / "cli") in path.parents or path == src / "__main__.py":
            continue  # the command line itself, and python -m eeso, which runs it
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = []
            if isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            offenders += [
                f"{path.relative_to(src)}:{node.lineno} {n}"
                for n in names
                if n == "eeso.cli" or n.startswith("eeso.cli.")
            ]
    assert offenders == []
    assert len(list(src.rglob("*.py"))) > 50  # the walk saw the package


def test_outcome_and_write_helpers_have_one_home() -> None:
    import eeso._io
    import eeso.cli.common as common
    import eeso.cli.provenance as provenance
    import eeso.scenario

    assert common.write_atomic is eeso._io.write_atomic
    assert common.OutputError is eeso._io.OutputError
    assert provenance.scenario_toml is eeso.scenario.scenario_toml
    for gone in ("converged", "outcome_codes", "DEFAULT_CONVERGENCE_TOLERANCE"):
        assert not hasattr(common, gone)


def test_run_without_plot_leaves_no_stale_figures(tmp_path: Path) -> None:
    out = tmp_path / "p"
    short = ["--set", "simulation.duration=1.0", "--set", "simulation.steady_state_from=0.5"]
    assert invoke("run", *short, "--out", str(out), "--plot").exit_code == 0
    assert (out / "figures" / "tracking.png").is_file()
    # a second run without --plot: the figures of the first would sit beside other metrics
    r = invoke("run", *short, "--set", "simulation.duration=2.0", "--out", str(out))
    assert r.exit_code == 0, r.output
    assert not (out / "figures").exists()
    assert sorted(p.name for p in out.iterdir()) == [
        ".eeso-written.json", "metrics.json", "scenario.toml", "series.csv",
    ]  # fmt: skip
    ledger = json.loads((out / ".eeso-written.json").read_text())["files"]
    assert sorted(ledger) == ["metrics.json", "scenario.toml", "series.csv"]
    # a figure eeso did not write (here: one the user edited) is left alone
    assert invoke("run", *short, "--out", str(out), "--plot").exit_code == 0
    (out / "figures" / "errors.png").write_bytes(b"my notes")
    assert invoke("run", *short, "--out", str(out)).exit_code == 0
    assert sorted(p.name for p in (out / "figures").iterdir()) == ["errors.png"]


# -- rough edges of issue 33 ------------------------------------------------------------------

TINY = ["--set", "simulation.duration=0.2", "--set", "simulation.steady_state_from=0.1"]


def test_bench_with_a_missing_suite_file_is_one_line_exit_2(tmp_path: Path) -> None:
    out = tmp_path / "X"
    r = invoke("bench", str(tmp_path / "nosuch.toml"), "--out", str(out))
    assert r.exit_code == 2 and isinstance(r.exception, SystemExit), r.output
    assert r.stderr.strip().splitlines() == [
        f"error: SUITE: suite file not found: {tmp_path / 'nosuch.toml'}"
    ]
    assert not out.exists()


@pytest.mark.parametrize(
    "args",
    [["analyze", "--no-sim", "--h-bar", "2"], ["export", "c", "--out", "OUT"]],
    ids=["analyze", "export-c"],
)
def test_every_command_takes_no_progress(tmp_path: Path, args: list[str]) -> None:
    args = [str(tmp_path / a) if a == "OUT" else a for a in args]
    r = invoke(*args, "--no-progress")
    assert r.exit_code == 0, r.output
    assert "--no-progress" in invoke(*args[: 2 if args[0] == "export" else 1], "--help").output


def test_map_without_out_writes_nothing_and_prints_the_result(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    r = invoke("map", "--x", "robot.l=0.6:1.0:2", "--y", "observer.bandwidth=30:30:1", *TINY,
               "--no-progress")  # fmt: skip
    assert r.exit_code == 0, r.output
    assert "2 cells over robot.l x observer.bandwidth" in r.stdout and "wrote" not in r.stdout
    assert list(tmp_path.iterdir()) == []
