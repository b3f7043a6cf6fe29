"""``eeso scenario show``: the default or a resolved scenario printed as TOML.

Its output, saved and loaded again, gives the scenario that loading the same file with the
same overrides gives directly (compared field by field and by a short simulation), matches
the ``scenario.toml`` that ``eeso run --out`` writes, and bad input is one line, exit 2,
nothing on stdout.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from click.testing import CliRunner

import eeso
from eeso.cli import cli

QUICK = {"simulation.duration": 0.4, "simulation.steady_state_from": 0.2}


def invoke(*args: str):  # type: ignore[no-untyped-def]
    return CliRunner().invoke(cli, list(args))


def _body(toml_text: str) -> list[str]:
    """The TOML lines without the header comments (they name the command)."""
    return [line for line in toml_text.splitlines() if not line.startswith("#")]


def _loaded_back(text: str, tmp_path: Path) -> eeso.Scenario:
    path = tmp_path / "shown.toml"
    path.write_text(text)
    return eeso.load_scenario(path)


def test_default_is_the_paper_scenario(tmp_path: Path) -> None:
    r = invoke("scenario", "show")
    assert r.exit_code == 0, r.output
    assert r.stdout.startswith("# scenario resolved by eeso")
    back = _loaded_back(r.stdout, tmp_path)
    paper = eeso.load_scenario()
    assert back.robot == paper.robot and back.initial == paper.initial
    assert back.reference == paper.reference and back.disturbance == paper.disturbance
    assert back.controller.kp == 103.0 and back.controller.kd == 20.0
    assert back.observer.bandwidth == 30.0 and back.sample_period == paper.sample_period
    assert back.simulation == paper.simulation
    # nothing left to fill in: shown again, the loaded scenario prints the same text
    again = invoke("scenario", "show", str(tmp_path / "shown.toml"))
    assert _body(again.stdout) == _body(r.stdout)


def test_a_file_with_overrides_loads_back_to_the_same_run(tmp_path: Path) -> None:
    src = tmp_path / "mine.toml"
    src.write_text(
        '[reference]\ntype = "lemniscate"\namplitude = 3.0\n\n'
        "[observer]\nbandwidth = 45.0\n\n[sensor]\nnoise_std = [0.001, 0.001, 0.0]\nseed = 7\n"
    )
    sets = {"robot.l": 0.8, "controller.type": "eso", "actuator.torque_limit": 40.0, **QUICK}
    args = [a for k, v in sets.items() for a in ("--set", f"{k}={v}")]
    r = invoke("scenario", "show", str(src), *args)
    assert r.exit_code == 0, r.output
    assert f"# command: eeso scenario show {src}" in r.stdout
    back = _loaded_back(r.stdout, tmp_path)
    direct = eeso.load_scenario(src, sets)
    assert back.robot.l == 0.8 and back.controller.type == "eso"
    assert back.reference == direct.reference and back.reference.type == "lemniscate"
    assert back.sensor == direct.sensor and back.actuator == direct.actuator
    assert back.actuator.torque_limit == 40.0 and back.observer.bandwidth == 45.0
    a = eeso.simulate(back, backend="numpy")
    b = eeso.simulate(direct, backend="numpy")
    assert a.metrics == b.metrics and (a.state == b.state).all()


def test_the_same_text_as_eeso_run_out_writes(tmp_path: Path) -> None:
    keys = {"robot.l": 0.7, "simulation.convergence_tolerance": 5.0, **QUICK}  # 0.4 s: exit 0
    sets = [a for k, v in keys.items() for a in ("--set", f"{k}={v}")]
    out = tmp_path / "run"
    run = invoke("run", *sets, "--backend", "numpy", "--out", str(out))
    assert run.exit_code == 0, run.output
    shown = invoke("scenario", "show", *sets)
    assert shown.exit_code == 0, shown.output
    assert _body(shown.stdout) == _body((out / "scenario.toml").read_text())


@pytest.mark.parametrize(
    ("args", "names"),
    [
        (["--set", "robot.l=-1"], "robot.l"),
        (["--set", "robot.l"], "--set expects section.key=value"),
        (["--set", "nosuch.key=1"], "nosuch: unknown key"),
        (["--set", "controller.type=nosuch"], "controller.type"),
        (["no/such/file.toml"], "no/such/file.toml"),
    ],
)
def test_bad_input_one_line_exit_2_nothing_printed(args: list[str], names: str) -> None:
    r = invoke("scenario", "show", *args)
    assert r.exit_code == 2
    assert r.stdout == ""
    assert r.stderr.startswith("error: ") and names in r.stderr


def test_named_in_help() -> None:
    top = invoke("--help")
    assert "scenario" in top.stdout
    show = invoke("scenario", "show", "--help")
    assert show.exit_code == 0 and "--set" in show.stdout and "TOML" in show.stdout
