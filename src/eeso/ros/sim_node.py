"""``eeso_sim``: the scenario's robot as a ROS 2 node (odometry, joint states and ``/clock`` out).

Every controller period (``controller.sample_period``) of the plant's time ``t`` the node
publishes ``joint_states`` (the encoders' wheel speeds, the held torques), ``odom`` (the
measured pose, with the scenario's sensor delay, noise and bias) and ``/clock``, all
stamped ``t`` (plus the wall time at the start when not in lockstep), and holds the newest
command of ``effort_controller/commands`` over the period. The plant itself is
:func:`eeso.ros.plant.run_plant`.

- ``lockstep``: a period starts only once the command labelled with its sample time has
  arrived; the run is deterministic and as fast as the two nodes exchange messages.
  While odometry is withheld (``drop_odom``) a period waits at most ``grace`` seconds
  (wall) for its command and then holds the newest one.
- otherwise the plant runs against the wall clock: period ``k`` starts at wall time
  ``start + k Ts`` and holds the newest command that had arrived by then: a command
  computed from the odometry of period ``k`` acts from period ``k + 1``. A period that
  starts more than one period late (the machine could not keep up) is integrated at once
  without publishing anything (an *overrun*, counted), so the plant keeps the wall clock's
  time. The run starts when the controller answers: the first odometry is published
  (stamped with the wall time) until a command arrives, and that command's stamp is
  ``t = 0``.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

from rclpy.executors import Executor
from rclpy.node import Node

from eeso.ros import messages as M
from eeso.ros.plant import check_plant, run_plant
from eeso.scenario import Scenario, ScenarioError, with_overrides
from eeso.sim.result import Result

REPLY_TIMEOUT = 10.0  # s (wall) a lockstep period waits for its command before giving up
RESEND = 1.0  # s (wall) after which a lockstep period publishes its messages again
GRACE = 0.005  # s (wall) a lockstep period without odometry waits for its command


def spin_until_time(ex: Executor, end: float, done: Any) -> None:
    """Spin ``ex`` until ``done()`` or the monotonic time ``end``."""
    while not done() and (left := end - time.monotonic()) > 0.0:
        ex.spin_once(timeout_sec=left)


def warm_up(sc: Scenario) -> None:
    """Run two samples of ``sc`` with zero torque: the plant's kernels compiled beforehand.

    Compiled, or loaded from the cache, before the first period of a real-time run starts.
    """
    ts = sc.controller.sample_period or sc.simulation.dt
    try:
        short = with_overrides(sc, {"simulation.duration": 2 * ts,
                                    "simulation.steady_state_from": ts})  # fmt: skip
    except ScenarioError:
        return  # the first period of the run compiles them instead
    run_plant(short, lambda t, pose, speeds: (0.0, 0.0))


class SimNode(Node):
    """The simulator node (see the module docstring).

    Parameters
    ----------
    scenario : Scenario
        A validated scenario on a plant :func:`eeso.ros.plant.check_plant` accepts.
    lockstep : bool
        Wait for each sample's command (deterministic) instead of running in real time.
    drop_odom : tuple of float, optional
        ``(start, stop)`` [s of plant time]: no odometry is published in between (a fault
        to try the controller's timeout on).
    joints : tuple of str
        The wheel joints' names in ``joint_states`` (right, left).
    name : str
        The node name.
    """

    def __init__(self, scenario: Scenario, *, lockstep: bool = True,
                 drop_odom: tuple[float, float] | None = None,
                 joints: tuple[str, str] = ("right_wheel_joint", "left_wheel_joint"),
                 name: str = "eeso_sim") -> None:  # fmt: skip
        check_plant(scenario)
        super().__init__(name)
        self.scenario, self.lockstep, self.drop_odom, self.joints = (
            scenario, lockstep, drop_odom, joints)  # fmt: skip
        self.odom_pub = self.create_publisher(M.Odometry, M.ODOM, 10)
        self.joints_pub = self.create_publisher(M.JointState, M.JOINT_STATES, 10)
        self.clock_pub = self.create_publisher(M.Clock, M.CLOCK, 10)
        self.commands_sub = self.create_subscription(
            M.Float64MultiArray, M.COMMANDS, self._on_command, 100
        )
        self._held = (0.0, 0.0)
        self._held_ns: int | None = None  # sample time of the held command
        self._offset: int | None = 0 if lockstep else None  # stamp of t = 0 [ns]
        self.published = {"odom": 0, "joint_states": 0, "clock": 0}
        self.commands = self.refused = self.overruns = 0
        self._executor: Executor | None = None

    def _on_command(self, msg: M.Float64MultiArray) -> None:
        ns, tau = M.command_of(msg)
        if tau is None:
            self.refused += 1
            self.get_logger().warning(f"command refused: {list(msg.data)} is not 2 finite efforts")
            return
        self.commands += 1
        if ns is not None and self._held_ns is not None and ns < self._held_ns:
            return  # a late answer to an earlier sample: the newer command stays
        self._held, self._held_ns = tau, ns

    def run(self, executor: Executor, *, warm: bool = True) -> Result:
        """Simulate the whole horizon, spinning ``executor`` (which holds this node) meanwhile.

        ``warm``: first compile the plant's kernels (:func:`warm_up`; False if done already).
        """
        self._executor = executor
        if warm:
            warm_up(self.scenario)
        return run_plant(self.scenario, self._exchange)

    def wait_for_peers(self, executor: Executor, timeout: float | None) -> bool:
        """Spin until a subscriber of ``odom`` and a publisher of commands exist (False: timeout)."""
        end = None if timeout is None else time.monotonic() + timeout
        while (
            self.odom_pub.get_subscription_count() < 1
            or self.count_publishers(self.resolve_topic_name(M.COMMANDS)) < 1
        ):
            if end is not None and time.monotonic() > end:
                return False
            executor.spin_once(timeout_sec=0.05)
        return True

    def _publish(self, ns: int, pose: Sequence[float], speeds: Sequence[float], t: float) -> None:
        r, R = self.scenario.robot.r, self.scenario.robot.R
        v, w = 0.5 * r * (speeds[0] + speeds[1]), 0.5 * r * (speeds[0] - speeds[1]) / R
        self.joints_pub.publish(M.joint_state(ns, self.joints, speeds, self._held))
        self.published["joint_states"] += 1
        if self.drop_odom is None or not self.drop_odom[0] <= t < self.drop_odom[1]:
            self.odom_pub.publish(M.odometry(ns, pose, v, w))
            self.published["odom"] += 1
        self.clock_pub.publish(M.clock(ns))
        self.published["clock"] += 1

    def _exchange(
        self, t: float, pose: Sequence[float], speeds: Sequence[float]
    ) -> tuple[float, float]:
        ex = self._executor
        assert ex is not None
        if self._offset is None:  # a real-time run starts when the controller answers
            return self._first_answer(pose, speeds)
        ns = self._offset + round(t * 1e9)
        if not self.lockstep:
            while (now := time.time_ns()) < ns:
                ex.spin_once(timeout_sec=(ns - now) * 1e-9)
            held = self._held
            if now - ns > self._ts_ns():  # a period behind: catch up, publishing nothing
                self.overruns += 1
                return held
            self._publish(ns, pose, speeds, t)
            return held
        self._publish(ns, pose, speeds, t)
        dropped = self.drop_odom is not None and self.drop_odom[0] <= t < self.drop_odom[1]
        start = time.monotonic()
        end, resend = start + (GRACE if dropped else REPLY_TIMEOUT), start + RESEND
        while self._held_ns != ns:
            left = end - time.monotonic()
            if time.monotonic() > resend:  # a message lost before the nodes fully matched
                resend += RESEND
                self._publish(ns, pose, speeds, t)
            if left <= 0.0:
                if dropped:
                    break
                raise TimeoutError(
                    f"eeso ros sim: no command for t = {t:.6f} s on "
                    f"{self.resolve_topic_name(M.COMMANDS)} within {REPLY_TIMEOUT:g} s "
                    "(is eeso ros controller running, with use_sim_time?)"
                )
            ex.spin_once(timeout_sec=min(left, 0.1))
        return self._held

    def _first_answer(self, pose: Sequence[float], speeds: Sequence[float]) -> tuple[float, float]:
        """Publish the start (stamped now) until a command answers it; its stamp is t = 0."""
        ex = self._executor
        assert ex is not None
        end = time.monotonic() + REPLY_TIMEOUT
        while self._held_ns is None:
            if time.monotonic() > end:
                raise TimeoutError(
                    f"eeso ros sim: no command on {self.resolve_topic_name(M.COMMANDS)} within "
                    f"{REPLY_TIMEOUT:g} s of the first odometry (is eeso ros controller running?)"
                )
            self._publish(time.time_ns(), pose, speeds, 0.0)
            spin_until_time(ex, time.monotonic() + 0.02, lambda: self._held_ns is not None)
        self._offset = self._held_ns
        return self._held

    def _ts_ns(self) -> int:
        sc = self.scenario
        return round((sc.controller.sample_period or sc.simulation.dt) * 1e9)

    def summary(self) -> dict[str, Any]:
        """Counts of what was published and received."""
        return {**self.published, "commands": self.commands, "refused": self.refused,
                "overruns": self.overruns}  # fmt: skip


__all__ = ["GRACE", "REPLY_TIMEOUT", "RESEND", "SimNode", "warm_up"]
