"""`eeso run`: the CLI contract of SPEC §6 (exit codes, outputs, refusals)."""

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
        (["controller.type=pid"], "controller.type"),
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
    assert all(v is None or isinstance(v, bool) or math.isfinite(v) for v in m.values())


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
