"""eeso ros: the controller and simulator nodes over DDS give the metrics of ``eeso run``.

Reference values come from the simulator's own loop (``eeso run`` / :func:`eeso.simulate`),
an independent route: there the controller is a function call; here it is another ROS node
and every measurement and command is a DDS message. Skipped without ``eeso[ros]``.
"""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys

import pytest

pytest.importorskip("rclpy")
pytest.importorskip("rosbags")

from click.testing import CliRunner  # noqa: E402

import eeso  # noqa: E402
from eeso.cli import cli  # noqa: E402
from eeso.plants import PLANTS  # noqa: E402
from eeso.ros import messages as M  # noqa: E402
from eeso.ros import params as P  # noqa: E402
from ros_helpers import assert_same_metrics, isolate, read_bag, short  # noqa: E402

isolate()


def _run_json(args: list[str]) -> dict:
    res = CliRunner().invoke(cli, args)
    assert res.exit_code == 0, res.output
    return json.loads(res.stdout)


@pytest.mark.slow
def test_ros_run_paper_eeso_gives_eeso_run_metrics_and_a_full_bag(tmp_path) -> None:
    """The paper scenario, EESO, full horizon: the metrics of eeso run to 1e-9; every topic bagged."""
    out = tmp_path / "ros"
    got = _run_json(["ros", "run", "--out", str(out), "--json"])
    want = _run_json(["run", "--json"])
    assert_same_metrics(got, want)
    assert got["converged"] is True
    n = eeso.load_scenario().simulation.n_steps + 1
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == [
        "metrics.json", "run.mcap", "scenario.toml", "series.csv"]  # fmt: skip
    assert sum(1 for _ in open(out / "series.csv")) == n + 1  # header + one row per sample
    counts, statuses = read_bag(out / "run.mcap")
    ros = got["provenance"]["options"]["ros"]
    assert counts == {"/odom": n, "/joint_states": n, "/clock": n,
                      "/effort_controller/commands": n,
                      "/eeso_controller/status": ros["controller"]["statuses"]}  # fmt: skip
    assert ros["controller"]["statuses"] >= 199  # 10 Hz over 20 s of simulated time
    assert {s.status[0].level for _, s in statuses} == {0}  # OK throughout
    rerun = _run_json(["run", str(out / "scenario.toml"), "--json"])
    assert_same_metrics(got, rerun)


@pytest.mark.parametrize("method", ["eso", "kinematic"])
def test_lockstep_two_more_methods_match(method: str) -> None:
    """Two more methods, one of them reading wheel speeds from joint_states, 2 s horizon."""
    from eeso.ros.session import run_lockstep

    sc = eeso.load_scenario(overrides=short(2.0, **{"controller.type": method}))
    run = run_lockstep(sc)
    assert_same_metrics(dict(run.result.metrics), dict(eeso.simulate(sc).metrics))
    assert run.controller["samples"] == sc.simulation.n_steps + 1
    assert run.controller["late_samples"] == 0


@pytest.mark.slow
def test_lockstep_across_two_processes_matches() -> None:
    """``eeso ros controller --use-sim-time`` and ``eeso ros sim --lockstep``: two processes."""
    cmd = [sys.executable, "-m", "eeso", "ros"]
    sets = [x for kv in short(1.0).items() for x in ("--set", f"{kv[0]}={kv[1]}")]
    ctrl = subprocess.Popen([*cmd, "controller", "--use-sim-time"], stderr=subprocess.PIPE)
    try:
        sim = subprocess.run([*cmd, "sim", "--lockstep", *sets, "--json", "--wait", "120"],
                             capture_output=True, text=True, timeout=300)  # fmt: skip
    finally:
        ctrl.send_signal(signal.SIGINT)
        ctrl.communicate(timeout=60)
    assert sim.returncode == 0, sim.stderr
    got = json.loads(sim.stdout)
    assert_same_metrics(got, dict(eeso.simulate(eeso.load_scenario(overrides=short(1.0))).metrics))
    assert got["ros"]["commands"] == 1001


@pytest.mark.skipif("motor" not in PLANTS, reason="the motor-driven plant is not registered")
def test_lockstep_motor_driven_plant_matches() -> None:
    """The motor-driven plant behind the sim node: the metrics of eeso.simulate, 2 s."""
    from eeso.ros.session import run_lockstep

    sc = eeso.load_scenario(overrides=short(2.0, **{"plant.type": "motor"}))
    run = run_lockstep(sc)
    assert_same_metrics(dict(run.result.metrics), dict(eeso.simulate(sc).metrics))


def test_lockstep_is_deterministic_with_sensor_noise_and_delay() -> None:
    """Noise and delay are the simulator's: the series of two runs over DDS are identical."""
    from eeso.ros.session import run_lockstep

    sc = eeso.load_scenario(overrides=short(1.0, **{"sensor.noise_std": [1e-3, 1e-3, 1e-3],
                                                    "sensor.delay_samples": 3}))  # fmt: skip
    a, b = run_lockstep(sc).result, run_lockstep(sc).result
    assert (a.tau == b.tau).all() and (a.state == b.state).all()
    assert_same_metrics(dict(a.metrics), dict(eeso.simulate(sc).metrics))


def test_remapped_topics_are_used_by_every_node(tmp_path) -> None:
    """--remap renames a topic for the controller, the simulator and the recorder alike."""
    out = tmp_path / "remap"
    args = ["ros", "run", "--out", str(out), "--json", "--remap", "odom:=/robot/odom",
            *(x for kv in short(1.0).items() for x in ("--set", f"{kv[0]}={kv[1]}"))]  # fmt: skip
    got = _run_json(args)
    counts, _ = read_bag(out / "run.mcap")
    assert counts["/robot/odom"] == 1001 and "/odom" not in counts
    sc = eeso.load_scenario(overrides=short(1.0))
    assert_same_metrics(got, dict(eeso.simulate(sc).metrics))
    bad = CliRunner().invoke(cli, ["ros", "run", "--out", str(tmp_path / "b"), "--remap", "odom"])
    assert bad.exit_code == 2 and "--remap" in bad.stderr


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["run", "--set", "controller.kp=-1", "--out", "{out}"], "controller.kp"),
        (["run", "--controller", "ideal", "--out", "{out}"], "controller.type"),
        (["run", "--set", "plant.type=mujoco", "--out", "{out}"], "plant.type"),
        (["run", "--drop-odom", "2:1", "--out", "{out}"], "--drop-odom"),
        (["run", "--odom-timeout", "0", "--out", "{out}"], "--odom-timeout"),
        (["sim", "--set", "robot.l=0"], "robot.l"),
        (["controller", "--set", "observer.alpha=2"], "observer.alpha"),
    ],
)
def test_bad_input_exits_2_before_any_node(tmp_path, monkeypatch, args, message) -> None:
    """A bad scenario or option: exit 2, the message names it, rclpy never initialised."""
    import rclpy

    def no_ros(*a, **k):  # pragma: no cover - reached only on failure
        raise AssertionError("rclpy.init called before the input was validated")

    monkeypatch.setattr(rclpy, "init", no_ros)
    out = tmp_path / "out"
    res = CliRunner().invoke(cli, ["ros", *(a.replace("{out}", str(out)) for a in args)])
    assert res.exit_code == 2, res.output
    assert message in res.stderr
    assert not out.exists()


def test_ros_help_names_every_command_and_option() -> None:
    text = CliRunner().invoke(cli, ["ros", "--help"]).output
    for name in ("controller", "sim", "run"):
        assert name in text
    run_help = CliRunner().invoke(cli, ["ros", "run", "--help"]).output
    for opt in ("--out", "--controller", "--set", "--odom-timeout", "--drop-odom", "--json"):
        assert opt in run_help
    sim_help = CliRunner().invoke(cli, ["ros", "sim", "--help"]).output
    for opt in ("--lockstep", "--drop-odom", "--wait"):
        assert opt in sim_help


# -- messages and parameters ---------------------------------------------------------------


@pytest.mark.parametrize("phi", [0.0, 1.0, -2.5, math.pi - 1e-9, 7.0, -40.0])
def test_odometry_round_trip_keeps_the_heading(phi: float) -> None:
    """The yaw read back is the heading (wrapped): cos and sin equal to rounding."""
    x, y, yaw = M.pose_of(M.odometry(123, (1.5, -2.0, phi), 0.3, 0.1))
    assert (x, y) == (1.5, -2.0)
    assert math.isclose(math.cos(yaw), math.cos(phi), abs_tol=1e-14)
    assert math.isclose(math.sin(yaw), math.sin(phi), abs_tol=1e-14)
    assert -math.pi <= yaw <= math.pi


def test_command_label_carries_the_sample_time() -> None:
    msg = M.command(12_345_000_001, (1.0, -2.0))
    assert list(msg.data) == [1.0, -2.0]
    assert M.command_of(msg) == (12_345_000_001, (1.0, -2.0))
    bare = M.Float64MultiArray(data=[1.0, float("nan")])
    assert M.command_of(bare) == (None, None)  # no label (another publisher), a NaN effort
    assert M.command_of(M.Float64MultiArray(data=[1.0, 2.0, 3.0]))[1] is None


def test_every_controller_and_observer_key_is_a_parameter() -> None:
    """Keys from the schema, with the scenario's values; nested ones and aliases included."""
    names = {k.name for k in P.keys()}
    sc = eeso.load_scenario()
    dumped = sc.model_dump(by_alias=True)

    def leaves(d: dict, prefix: str) -> set[str]:
        out: set[str] = set()
        for k, v in d.items():
            out |= leaves(v, f"{prefix}{k}.") if isinstance(v, dict) else {prefix + k}
        return out

    assert names == leaves(dumped["controller"], "controller.") | leaves(
        dumped["observer"], "observer."
    )
    assert P.value_of(sc, "controller.kp") == 103.0
    assert P.value_of(sc, "controller.smc.lambda") == sc.controller.smc.lambda_
    assert P.value_of(sc, "observer.bandwidth") is None  # unset: the default 30 applies
    kp = next(k for k in P.keys() if k.name == "controller.kp")
    assert kp.constraints == "(0, 1e+12]"
