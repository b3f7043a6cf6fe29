"""eeso ros under faults: odometry stopping, parameters refused at run time, real-time runs.

Skipped without ``eeso[ros]``. The runs are shortened (3 s of the paper scenario).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import numpy as np
import pytest

pytest.importorskip("rclpy")
pytest.importorskip("rosbags")

from click.testing import CliRunner  # noqa: E402

import eeso  # noqa: E402
from eeso.cli import cli  # noqa: E402
from ros_helpers import assert_same_metrics, isolate, read_bag, short  # noqa: E402

isolate()

DROP = (1.0, 1.2)  # s: no odometry in between
TIMEOUT = 0.05  # s: the default odom_timeout


def test_odometry_stopped_zeroes_the_efforts_says_error_and_tracking_resumes(tmp_path) -> None:
    from eeso.ros.session import run_lockstep

    sc = eeso.load_scenario(overrides=short(3.0))
    ts = sc.simulation.dt
    run = run_lockstep(sc, bag=tmp_path / "drop.mcap", drop_odom=DROP)
    res = run.result
    t, tau = res.t, res.tau
    last_odom = DROP[0] - ts  # the last sample with odometry before the drop
    zero = np.all(tau == 0.0, axis=1)
    first_zero = t[np.argmax(zero & (t >= DROP[0]))]
    # zero within odom_timeout of the last odometry (the first tick past it, held from there)
    assert last_odom + TIMEOUT <= first_zero <= last_odom + TIMEOUT + 2 * ts
    assert zero[(t >= first_zero) & (t < DROP[1])].all()  # and zero until odometry returns
    assert not zero[(t > DROP[1] + ts) & (t < DROP[1] + 0.1)].any()  # then torques again
    assert run.controller["timeouts"] == 1

    _, statuses = read_bag(tmp_path / "drop.mcap")
    errors = [(stamp, s.status[0]) for stamp, s in statuses if s.status[0].level == 2]
    assert errors, "no ERROR status during the drop"
    assert all(DROP[0] + TIMEOUT <= stamp * 1e-9 <= DROP[1] + 0.1 for stamp, _ in errors)
    assert "no odometry" in errors[0][1].message and "odom_timeout 0.05 s" in errors[0][1].message
    assert statuses[-1][1].status[0].level == 0  # OK again at the end

    # tracking resumes: by the end of the run the error is back to that of a run without the drop
    clean = eeso.simulate(sc)
    end = t >= 2.5
    assert np.abs(res.heading_error[end]).max() < 3 * np.abs(clean.heading_error[end]).max()
    assert res.metrics["converged"] is True


def test_parameter_out_of_range_is_refused_with_the_set_message_and_the_run_goes_on() -> None:
    """Set over the parameter service mid-run: refused, old value kept, metrics unchanged."""
    import rclpy
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    from eeso.ros.controller_node import ControllerNode
    from eeso.ros.session import executor, ros_session, spin_until
    from eeso.ros.sim_node import SimNode

    sc = eeso.load_scenario(overrides=short(1.0))
    futures: dict = {}
    with ros_session():
        ctrl = ControllerNode(sc, use_sim_time=True)
        sim = SimNode(sc, lockstep=True)
        tester = rclpy.create_node("eeso_tester")
        ex = executor()
        for n in (ctrl, sim, tester):
            ex.add_node(n)
        client = AsyncParameterClient(tester, "eeso_controller")
        assert spin_until(ex, lambda: client.services_are_ready()
                          and sim.odom_pub.get_subscription_count() > 0
                          and ctrl.odom_sub.get_publisher_count() > 0, 30.0)  # fmt: skip
        exchange = sim._exchange

        def with_requests(t, pose, speeds):
            if abs(t - 0.5) < 1e-9:
                futures["kp"] = client.set_parameters([Parameter("controller.kp", value=-1.0)])
                futures["timeout"] = client.set_parameters([Parameter("odom_timeout", value=0)])
            return exchange(t, pose, speeds)

        sim._exchange = with_requests
        res = sim.run(ex)
        assert spin_until(ex, lambda: all(f.done() for f in futures.values()), 10.0)
        kept = client.get_parameters(["controller.kp", "odom_timeout"])
        accepted = client.set_parameters([Parameter("controller.kp", value=80)])
        assert spin_until(ex, lambda: kept.done() and accepted.done(), 10.0)
        kp_now = ctrl.ctrl.kp
        for n in (ctrl, sim, tester):
            ex.remove_node(n)
            n.destroy_node()
        ex.shutdown()

    refused = futures["kp"].result().results[0]
    assert not refused.successful
    cli_error = CliRunner().invoke(cli, ["run", "--set", "controller.kp=-1.0"])
    assert cli_error.exit_code == 2
    assert "error: " + refused.reason + "\n" == cli_error.stderr  # the message of --set
    assert not futures["timeout"].result().results[0].successful
    assert "odom_timeout" in futures["timeout"].result().results[0].reason
    values = kept.result().values
    assert (values[0].double_value, values[1].double_value) == (103.0, TIMEOUT)
    assert_same_metrics(dict(res.metrics), dict(eeso.simulate(sc).metrics))  # ran on the old kp
    assert accepted.result().results[0].successful and kp_now == 80.0  # an integer, as --set


@pytest.mark.slow
def test_free_running_nodes_in_separate_processes_converge() -> None:
    """``eeso ros controller`` and ``eeso ros sim`` as two processes on the wall clock, 1 kHz.

    Only convergence is asserted (rate and latency depend on the machine: see
    benchmarks/bench_ros.py); a run that did not converge because the simulator kept up
    with less than 70 % of the periods is skipped, saying so (a 1 kHz loop in Python
    cannot be judged on a machine that does not give it the time). Both processes run with
    ``--realtime 50`` where the tests may (root), as ros2_control runs its loop: on a
    heavily shared machine at the default priority they are descheduled for milliseconds.
    """
    cmd = [sys.executable, "-m", "eeso", "ros"]
    realtime = ["--realtime", "50"] if os.geteuid() == 0 else []  # as ros2_control runs
    over = ["--set", "simulation.duration=4.0", "--set", "simulation.steady_state_from=2.0"]
    ctrl = subprocess.Popen([*cmd, "controller", *realtime], stderr=subprocess.PIPE, text=True)
    try:
        time.sleep(0.5)
        sim = subprocess.run([*cmd, "sim", *over, *realtime, "--json", "--wait", "120"],
                             capture_output=True, text=True, timeout=300)  # fmt: skip
    finally:
        ctrl.send_signal(2)  # SIGINT: the node prints its summary and exits 130
        _, err = ctrl.communicate(timeout=60)
    m = json.loads(sim.stdout)
    published = m["ros"]["odom"] / 4001  # the share of periods the simulator kept up with
    if not m["converged"] and published < 0.7:
        pytest.skip(f"machine too loaded for 1 kHz: odometry at {1000 * published:.0f} Hz")
    assert sim.returncode == 0, sim.stderr
    assert m["converged"] is True
    assert m["ros"]["commands"] > 0
    assert ctrl.returncode == 130
    assert "samples" in err and "latency median" in err
