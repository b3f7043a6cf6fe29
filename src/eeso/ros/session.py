"""Both nodes on one DDS graph in lockstep: ``eeso ros run`` without the files.

The controller node (on ``/clock``), the simulator node (lockstep) and, when asked, the bag
recorder are separate ROS nodes in one process, spun by one executor: every message goes
through DDS as between processes, and the single thread keeps the run deterministic.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import rclpy
from rclpy.executors import Executor, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from eeso.ros.controller_node import ODOM_TIMEOUT, ControllerNode
from eeso.ros.sim_node import SimNode
from eeso.scenario import Scenario
from eeso.sim.result import Result

DISCOVERY_TIMEOUT = 30.0  # s (wall) for the nodes to find each other


@contextmanager
def ros_session(remaps: Sequence[str] = ()) -> Iterator[None]:
    """Rclpy initialised for the block (SIGINT and SIGTERM left to eeso), shut down after.

    ``remaps`` are ROS remapping rules (``"odom:=/diff_cont/odom"``) for every node.
    """
    args = ["eeso", "--ros-args", *(a for r in remaps for a in ("-r", r))] if remaps else ["eeso"]
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    try:
        yield
    finally:
        rclpy.try_shutdown()


def set_realtime(priority: int) -> str | None:
    """Run every thread of this process under ``SCHED_FIFO`` at ``priority`` (1-98).

    As ros2_control runs its control loop (priority 50), so that a loaded machine does not
    deschedule the node for milliseconds. Needs the right to (root, or ``CAP_SYS_NICE`` /
    an ``rtprio`` limit). Returns None, or why it could not be done.
    """
    try:
        param = os.sched_param(priority)
        for tid in os.listdir("/proc/self/task"):
            os.sched_setscheduler(int(tid), os.SCHED_FIFO, param)
    except (OSError, AttributeError) as err:
        return f"SCHED_FIFO {priority}: {getattr(err, 'strerror', None) or err}"
    return None


def executor() -> Executor:
    """Rclpy's events executor (C++, several times faster than the Python one) where it has one."""
    try:
        from rclpy.experimental import EventsExecutor
    except ImportError:
        return SingleThreadedExecutor()
    saved = sys.stderr  # it enables faulthandler on sys.stderr, which needs a real file
    sys.stderr = sys.__stderr__ or saved
    try:
        return EventsExecutor()
    finally:
        sys.stderr = saved


def spin_until(executor: Executor, done: Callable[[], bool], timeout: float) -> bool:
    """Spin ``executor`` until ``done()`` (True) or ``timeout`` seconds of wall time (False)."""
    end = time.monotonic() + timeout
    while not done():
        if time.monotonic() > end:
            return False
        executor.spin_once(timeout_sec=0.01)
    return True


@dataclass(frozen=True)
class LockstepRun:
    """What a lockstep run gives: the plant's result and the nodes' counts."""

    result: Result
    controller: dict[str, Any]
    sim: dict[str, Any]
    bag: dict[str, int] = field(default_factory=dict)


def run_lockstep(sc: Scenario, *, bag: Path | None = None, odom_timeout: float = ODOM_TIMEOUT,
                 drop_odom: tuple[float, float] | None = None,
                 remaps: Sequence[str] = ()) -> LockstepRun:  # fmt: skip
    """Run ``sc`` with the controller and simulator nodes in lockstep over DDS.

    Parameters
    ----------
    sc : Scenario
        A validated scenario (its method must be embeddable, its plant one the sim runs).
    bag : Path, optional
        Record every topic into this MCAP file (it must not exist).
    odom_timeout : float
        The controller's ``odom_timeout`` [s].
    drop_odom : tuple of float, optional
        ``(start, stop)`` [s]: the simulator publishes no odometry in between.
    remaps : sequence of str
        ROS remapping rules for the nodes (``"odom:=/robot/odom"``).

    Returns
    -------
    LockstepRun
    """
    from eeso.ros.bag import BagRecorder

    with ros_session(remaps):
        ctrl = ControllerNode(sc, use_sim_time=True, odom_timeout=odom_timeout)
        sim = SimNode(sc, lockstep=True, drop_odom=drop_odom)
        rec = BagRecorder(bag) if bag is not None else None
        ex = executor()
        nodes = [n for n in (ctrl, sim, rec) if n is not None]
        for n in nodes:
            ex.add_node(n)
        try:
            peers = 2 if rec is not None else 1

            def matched() -> bool:
                return (sim.odom_pub.get_subscription_count() >= peers
                        and sim.clock_pub.get_subscription_count() >= peers
                        and ctrl._pub.get_subscription_count() >= peers
                        and ctrl.odom_sub.get_publisher_count() >= 1
                        and sim.commands_sub.get_publisher_count() >= 1
                        and (rec is None or rec.matched()))  # fmt: skip

            if not spin_until(ex, matched, DISCOVERY_TIMEOUT):
                raise TimeoutError(
                    f"the nodes did not discover each other in {DISCOVERY_TIMEOUT:g} s"
                )
            res = sim.run(ex)
            counts: dict[str, int] = {}
            if rec is not None:  # what was published but not yet recorded arrives now

                def recorded() -> bool:
                    want = sum(sim.published.values()) + ctrl.commands + ctrl.statuses
                    return sum(rec.counts.values()) >= want

                spin_until(ex, recorded, 5.0)
                ex.spin_once(timeout_sec=0.05)
                counts = dict(rec.counts)
                rec.close()
            info = {"samples": ctrl.samples, "late_samples": ctrl.late,
                    "timeouts": ctrl.timeouts, "statuses": ctrl.statuses,
                    "commands": ctrl.commands}  # fmt: skip
            return LockstepRun(res, info, sim.summary(), counts)
        finally:
            for n in nodes:
                ex.remove_node(n)
                n.destroy_node()
            ex.shutdown()


__all__ = [
    "DISCOVERY_TIMEOUT",
    "LockstepRun",
    "executor",
    "ros_session",
    "run_lockstep",
    "spin_until",
]
