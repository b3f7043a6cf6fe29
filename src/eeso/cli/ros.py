"""``eeso ros controller | sim | run``: the controller and the simulated robot as ROS 2 nodes.

The scenario (file, ``--set``, ``--controller``) is validated before any node starts: a bad
one exits 2 with the message of ``eeso run``. Needs ``pip install "eeso[ros]"``.
"""

from __future__ import annotations

import json
import sys
from typing import Any

import click

from eeso.cli.common import (
    EXIT_DIVERGED,
    controller_option,
    fail,
    force_option,
    out_option,
    scenario_from_cli,
    scenario_options,
    value_option,
)
from eeso.cli.outputs import OutFolder
from eeso.cli.provenance import provenance
from eeso.cli.run import decay_rate, not_converged_reason, print_summary, write_records
from eeso.metrics import CONVERGED, outcomes
from eeso.scenario import Scenario
from eeso.sim.series_io import estimated_bytes

OUT_FILES = ("series.csv", "metrics.json", "scenario.toml", "run.mcap")


_controller_option = controller_option("Method (overrides controller.type); any but 'ideal'.")


def _timeout_option(f: Any) -> Any:
    return value_option("--odom-timeout", float, 0.05, "No odometry for this long [s]: zero "
                        "efforts, status ERROR (the parameter odom_timeout).")(f)  # fmt: skip


def _remap_option(f: Any) -> Any:
    return click.option("--remap", "remaps", multiple=True, metavar="FROM:=TO",
                        help="ROS remapping rule for the nodes (repeatable), e.g. "
                        "odom:=/diff_cont/odom or effort_controller/commands:="
                        "/wheel_efforts/commands.")(f)  # fmt: skip


def _check_remaps(remaps: tuple[str, ...]) -> None:
    for rule in remaps:
        src, sep, dst = rule.partition(":=")
        if not (sep and src.strip() and dst.strip()):
            fail(f"--remap: expected FROM:=TO; got {rule!r}")


def _realtime_option(f: Any) -> Any:
    return click.option("--realtime", type=click.IntRange(1, 98), default=None, metavar="PRIO",
                        help="Once started, run the node's threads under SCHED_FIFO at this "
                        "priority, as ros2_control runs its loop (needs root or "
                        "CAP_SYS_NICE; a warning if refused).")(f)  # fmt: skip


def _go_realtime(priority: int | None) -> None:
    if priority is not None:
        from eeso.ros.session import set_realtime

        why = set_realtime(priority)
        if why is not None:
            click.echo(f"warning: --realtime: {why}; running at the normal priority", err=True)


def _drop_option(f: Any) -> Any:
    return click.option("--drop-odom", default=None, metavar="START:STOP",
                        help="Fault injection: publish no odometry from START to STOP "
                        "[s of simulated time].")(f)  # fmt: skip


def _scenario(path: str | None, sets: tuple[str, ...], controller: str | None,
              *, node: str) -> Scenario:  # fmt: skip
    """The validated scenario, checked for what the nodes ``node`` need (exit 2 otherwise)."""
    try:
        from eeso.ros import require

        require()
    except ModuleNotFoundError as err:
        fail(str(err))
    sc = scenario_from_cli(path, sets, **{"controller.type": controller})
    try:
        if node in ("controller", "run"):
            from eeso.ros.controller_node import controller_of

            controller_of(sc)
        if node in ("sim", "run"):
            from eeso.ros.plant import check_plant

            check_plant(sc)
    except ValueError as err:
        fail(str(err))
    return sc


def _drop(text: str | None) -> tuple[float, float] | None:
    if text is None:
        return None
    start, sep, stop = text.partition(":")
    try:
        window = (float(start), float(stop))
    except ValueError:
        window = (float("nan"), float("nan"))
    if not sep or not 0.0 <= window[0] < window[1] < float("inf"):
        fail(f"--drop-odom: expected START:STOP with 0 <= START < STOP [s]; got {text!r}")
    return window


def _check_timeout(value: float) -> None:
    if not 0.0 < value <= 1e6:
        fail(f"--odom-timeout: must be in (0, 1e+06] s; got {value:g}")


@click.group("ros")
def ros_group() -> None:
    """ROS 2 nodes: the controller, a simulated robot, runs of both over DDS.

    The controller sits in front of ros2_control's effort interface (pip install
    "eeso[ros]"). Topics: odom, joint_states, effort_controller/commands, /clock,
    /eeso_controller/status.
    """


@ros_group.command("controller")
@scenario_options
@_controller_option
@_timeout_option
@click.option("--use-sim-time", is_flag=True, help="Run the node's timers on /clock.")
@_remap_option
@_realtime_option
def controller_command(scenario: str | None, sets: tuple[str, ...], controller: str | None,
                       odom_timeout: float, use_sim_time: bool, remaps: tuple[str, ...],
                       realtime: int | None) -> None:  # fmt: skip
    """Run node eeso_controller until stopped (Ctrl-C: exit 130, SIGTERM: 143).

    Subscribes odom (nav_msgs/Odometry) and joint_states (sensor_msgs/JointState, for
    methods that read wheel speeds; joints named by the parameters right_wheel_joint,
    left_wheel_joint); publishes effort_controller/commands (std_msgs/Float64MultiArray,
    [right, left] N m) every controller.sample_period and ~/status
    (diagnostic_msgs/DiagnosticArray, 10 Hz). Every [controller] and [observer] key is a
    parameter (ros2 param set /eeso_controller controller.kp 80); a value the scenario
    refuses is refused with the message eeso run --set prints, and the old value stays.
    """
    sc = _scenario(scenario, sets, controller, node="controller")
    _check_timeout(odom_timeout)
    _check_remaps(remaps)
    from eeso.ros.controller_node import ControllerNode
    from eeso.ros.session import executor, ros_session

    with ros_session(remaps):
        node = ControllerNode(sc, use_sim_time=use_sim_time, odom_timeout=odom_timeout)
        ex = executor()
        ex.add_node(node)
        _go_realtime(realtime)
        try:
            while True:  # spin_once returns to Python: Ctrl-C and SIGTERM are handled
                ex.spin_once(timeout_sec=0.1)
        finally:
            med, p99 = node.latency_ms()
            click.echo(f"eeso ros controller: {node.samples} samples, {node.late} late, "
                       f"{node.timeouts} odometry timeouts; latency median {med:.3f} ms, "
                       f"99th percentile {p99:.3f} ms", err=True)  # fmt: skip
            ex.shutdown()
            node.destroy_node()


@ros_group.command("sim")
@scenario_options
@click.option("--lockstep", is_flag=True,
              help="Start each period only once its command (labelled with the sample time) "
              "has arrived: deterministic. Default: run against the wall clock.")  # fmt: skip
@_drop_option
@value_option("--wait", float, 60.0, "Seconds to wait for a controller to appear on the graph.")
@click.option("--json", "as_json", is_flag=True, help="Print the metrics JSON to stdout.")
@out_option("Also write series.csv, metrics.json and scenario.toml here (as eeso run --out).")
@force_option
@_remap_option
@_realtime_option
def sim_command(scenario: str | None, sets: tuple[str, ...], lockstep: bool,
                drop_odom: str | None, wait: float, as_json: bool, out: str | None,
                force: bool, remaps: tuple[str, ...], realtime: int | None) -> None:  # fmt: skip
    """Run node eeso_sim over the scenario's horizon, then print the metrics.

    Publishes odom (the measured pose, with [sensor] delay, noise and bias), joint_states
    (wheel speeds, held torques) and /clock every controller period; holds the newest
    effort_controller/commands. Exit status as eeso run (3: not converged).
    """
    sc = _scenario(scenario, sets, None, node="sim")
    window = _drop(drop_odom)
    _check_remaps(remaps)
    folder = OutFolder(out, force=force) if out is not None else None
    if folder is not None:
        folder.check(OUT_FILES[:3])
    from eeso.ros.session import executor, ros_session
    from eeso.ros.sim_node import SimNode, warm_up

    with ros_session(remaps):
        node = SimNode(sc, lockstep=lockstep, drop_odom=window)
        ex = executor()
        ex.add_node(node)
        try:
            warm_up(sc)  # compiled before the priority is raised
            _go_realtime(realtime)
            if not node.wait_for_peers(ex, wait):
                fail(f"--wait: no controller on {node.resolve_topic_name('effort_controller/commands')}"
                     f" within {wait:g} s")  # fmt: skip
            try:
                res = node.run(ex, warm=False)
            except TimeoutError as err:
                fail(str(err))
        finally:
            ex.shutdown()
            node.destroy_node()
    metrics = {**res.metrics, "ros": node.summary()}
    text = json.dumps(metrics, indent=2, allow_nan=False)
    if folder is not None:
        with folder.staging() as stage:
            res.to_csv(stage / "series.csv")
            doc = {
                **res.metrics,
                "linearised_decay_rate": decay_rate(sc),
                "provenance": provenance("auto", sc, ros={"sim": node.summary()}),
            }
            write_records(stage, sc, doc, json.dumps(doc, indent=2, allow_nan=False), [])
    _report(sc, metrics, text if as_json else None)


@ros_group.command("run")
@scenario_options
@_controller_option
@out_option("Write series.csv, metrics.json, scenario.toml (as eeso run --out) and run.mcap, "
            "a rosbag2 MCAP file of every topic.", required=True)  # fmt: skip
@_timeout_option
@_drop_option
@force_option
@click.option("--json", "as_json", is_flag=True, help="Print the metrics JSON to stdout.")
@_remap_option
def run_command(scenario: str | None, sets: tuple[str, ...], controller: str | None, out: str,
                odom_timeout: float, drop_odom: str | None, force: bool, as_json: bool,
                remaps: tuple[str, ...]) -> None:  # fmt: skip
    """Run eeso_controller and eeso_sim in lockstep over DDS for the whole horizon.

    The two nodes (and a recorder) share one process and exchange every message through
    DDS; the metrics are those of eeso run for the same scenario, except
    disturbance_estimate_rms_error (the estimates stay in the controller: null). Exit
    status as eeso run.
    """
    sc = _scenario(scenario, sets, controller, node="run")
    _check_timeout(odom_timeout)
    window = _drop(drop_odom)
    _check_remaps(remaps)
    folder = OutFolder(out, force=force)
    folder.check(OUT_FILES)
    n_rows = sc.simulation.n_steps + 1
    folder.check_space(2 * estimated_bytes(n_rows, "csv", "float64"),
                       f"the series and the bag of {n_rows} samples", "shorten "
                       "simulation.duration or choose another folder")  # fmt: skip
    from eeso.ros.session import run_lockstep

    with folder.staging() as stage:
        try:
            run = run_lockstep(sc, bag=stage / "run.mcap", odom_timeout=odom_timeout,
                               drop_odom=window, remaps=remaps)  # fmt: skip
        except TimeoutError as err:
            fail(str(err))
        run.result.to_csv(stage / "series.csv")
        metrics = dict(run.result.metrics)
        ros = {"controller": run.controller, "sim": run.sim, "bag": run.bag}
        doc = {
            **metrics,
            "linearised_decay_rate": decay_rate(sc),
            "provenance": provenance("auto", sc, ros=ros),
        }
        text = json.dumps(doc, indent=2, allow_nan=False)
        write_records(stage, sc, doc, text, [])
    _report(sc, metrics, text if as_json else None)


def _report(sc: Scenario, metrics: dict[str, Any], text: str | None) -> None:
    """The summary (or the JSON) and the exit status of eeso run."""
    tol = sc.simulation.convergence_tolerance
    if text is not None:
        click.echo(text)
    else:
        print_summary(sc.controller.type, metrics, tol)
    if outcomes(metrics) != CONVERGED:
        click.echo(f"eeso ros: {not_converged_reason(metrics, tol)}", err=True)
        sys.exit(EXIT_DIVERGED)


__all__ = ["ros_group"]
