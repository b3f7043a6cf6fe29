"""``eeso_controller``: any embeddable method as a ROS 2 node in front of an effort controller.

Sample ``k`` is at ``t0 + k Ts`` on the node's clock (simulated time with
``use_sim_time``), ``Ts`` = ``controller.sample_period`` and ``t0`` the stamp of the first
odometry message (the reference's time zero). Its measurement is the newest odometry (and
joint state, for methods that read wheel speeds) stamped no earlier than half a period
before the sample:

- on time: the sample is computed and its command published as soon as that measurement
  has arrived and the clock has reached half a period before the sample;
- late: still missing half a period after the sample, at the next tick of a timer of
  period ``Ts`` on the node's clock, the sample is computed without it (counted in the
  status). A late sample's measurement is the observer's own prediction (zero innovation:
  the observer runs open loop); methods without an observer (``pid``, ``kinematic``) get
  the newest measurement again;
- no odometry for ``odom_timeout`` (node clock): the efforts are zero at every tick and
  the status is ERROR with the reason; the next odometry starts the observer afresh (the
  reference keeps its time). A node that was not scheduled for longer than that restarts
  its observer too; a clock that goes back restarts the controller.

Each command is labelled with its sample time (:func:`eeso.ros.messages.command`), so a
lockstep simulator knows which sample it answers. ``~/status`` (10 Hz, node clock) says
OK / WARN / ERROR and why, with the method, the error, the estimates and the latency from
the odometry stamp to the publication of its command.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any

import numpy as np
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy

from eeso.embedded.controller import Controller
from eeso.model import heading_point
from eeso.ros import messages as M
from eeso.ros import params as P
from eeso.scenario import Scenario, ScenarioError, with_overrides

ODOM_TIMEOUT = 0.05  # s
STATUS_PERIOD = 0.1  # s
SENSOR_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)  # any publisher
LATENCIES_KEPT = 100_000


def controller_of(sc: Scenario) -> Controller:
    """The embedded controller of ``sc`` (ValueError for a method that cannot be embedded).

    One sample of a copy is computed first, so that the first sample of the node does not
    wait for the law's kernels to compile (or load from the cache).
    """
    spare = Controller.from_scenario(sc)
    pose = (sc.initial.x, sc.initial.y, sc.initial.phi)
    spare.reset(0.0, pose)
    spare.step(0.0, pose, wheel_speeds=(0.0, 0.0))
    return Controller.from_scenario(sc)


class ControllerNode(Node):
    """The controller node (see the module docstring).

    Parameters
    ----------
    scenario : Scenario
        A validated scenario: its method, gains, nominal model, limits, sample period and
        reference.
    use_sim_time : bool
        Run the timers on ``/clock``.
    odom_timeout : float
        Initial value of the ``odom_timeout`` parameter [s].
    name : str
        The node name.
    """

    def __init__(self, scenario: Scenario, *, use_sim_time: bool = False,
                 odom_timeout: float = ODOM_TIMEOUT, name: str = "eeso_controller") -> None:  # fmt: skip
        self.scenario = scenario
        self.ctrl = controller_of(scenario)
        super().__init__(name, parameter_overrides=[Parameter("use_sim_time", value=use_sim_time)])
        self._odom: tuple[int, tuple[float, float, float]] | None = None
        self._joints: tuple[int, tuple[float, float]] | None = None
        self._t0: int | None = None  # stamp of the first odometry [ns]
        self._mode = "waiting"  # running | waiting (for odometry) | timeout
        self._k = -1  # index of the last sample computed
        self.samples = self.late = self.timeouts = self.statuses = self.commands = 0
        self.latencies: deque[int] = deque(maxlen=LATENCIES_KEPT)  # [ns]
        self._window = (0, 0)  # (node time, samples) at the last status
        self.reason = f"waiting for odometry on {self.resolve_topic_name(M.ODOM)}"
        self.refused = ""
        self._declare(odom_timeout)
        self._pub = self.create_publisher(M.Float64MultiArray, M.COMMANDS, 10)
        self._status_pub = self.create_publisher(M.DiagnosticArray, M.STATUS, 10)
        self.odom_sub = self.create_subscription(M.Odometry, M.ODOM, self._on_odom, SENSOR_QOS)
        self.create_subscription(M.JointState, M.JOINT_STATES, self._on_joints, SENSOR_QOS)
        self._timer = self.create_timer(self.ctrl.sample_period, self._on_tick)
        self.create_timer(STATUS_PERIOD, self._publish_status)

    # -- parameters ----------------------------------------------------------------------

    def _declare(self, odom_timeout: float) -> None:
        self._keys = {k.name: k for k in P.keys()}
        dynamic = {"dynamic_typing": True}
        for key in self._keys.values():
            desc = ParameterDescriptor(description=key.description,
                                       additional_constraints=key.constraints, **dynamic)  # fmt: skip
            self.declare_parameter(key.name, P.value_of(self.scenario, key.name), desc)
        self.declare_parameter("odom_timeout", float(odom_timeout), ParameterDescriptor(
            description="no odometry for this long [s]: zero efforts, status ERROR",
            additional_constraints="(0, 1e+06]", **dynamic))  # fmt: skip
        for side in ("right", "left"):
            self.declare_parameter(f"{side}_wheel_joint", f"{side}_wheel_joint",
                                   ParameterDescriptor(description=f"the {side} wheel's "
                                   "joint in joint_states"))  # fmt: skip
        # values given with --ros-args -p key:=value count as if set at run time
        given = [p for p in self.get_parameters(list(self._keys))
                 if p.value != P.value_of(self.scenario, p.name)]  # fmt: skip
        if given:
            result = self._on_set(given)
            if not result.successful:
                raise ValueError(result.reason)
        self.add_on_set_parameters_callback(self._on_set)

    @property
    def odom_timeout(self) -> float:
        """The ``odom_timeout`` parameter [s]."""
        return float(self.get_parameter("odom_timeout").value)

    def _on_set(self, changes: list[Parameter]) -> SetParametersResult:
        """Validate changes as ``--set`` does; refuse with the same message, or apply them."""
        overrides: dict[str, Any] = {}
        for p in changes:
            if p.name == "odom_timeout":
                v = p.value
                if (
                    isinstance(v, bool)
                    or not isinstance(v, (int, float))
                    or not (math.isfinite(v) and 0.0 < v <= 1e6)
                ):
                    return self._refuse(
                        f"odom_timeout: must be a number in (0, 1e+06] s; got {v!r}"
                    )
            elif p.name.endswith("_wheel_joint") and not (isinstance(p.value, str) and p.value):
                return self._refuse(f"{p.name}: must be a joint name; got {p.value!r}")
            elif p.name in self._keys:
                if p.value is None:
                    return self._refuse(f"{p.name}: cannot be unset at run time")
                overrides[p.name] = P.override_of(p.name, p.value)
        if not overrides:
            return SetParametersResult(successful=True)
        try:
            sc = with_overrides(self.scenario, overrides)
            ctrl = controller_of(sc)
        except (ScenarioError, ValueError) as err:
            return self._refuse(str(err))
        period_changed = ctrl.sample_period != self.ctrl.sample_period
        self.scenario, self.ctrl = sc, ctrl
        if self._mode == "running":  # the new controller starts at the next odometry
            self._mode = "waiting"
            self.reason = "parameters changed: the observer restarts at the next odometry"
        if period_changed and hasattr(self, "_timer"):
            self.destroy_timer(self._timer)
            self._timer = self.create_timer(ctrl.sample_period, self._on_tick)
            self._t0, self._k = None, -1  # a new sample grid from the next odometry
        return SetParametersResult(successful=True)

    def _refuse(self, reason: str) -> SetParametersResult:
        self.refused = reason
        self.get_logger().warning(f"parameter refused: {reason}")
        return SetParametersResult(successful=False, reason=reason)

    # -- measurements --------------------------------------------------------------------

    @property
    def _ts_ns(self) -> int:
        return round(self.ctrl.sample_period * 1e9)

    def _sample_ns(self, k: int) -> int:
        assert self._t0 is not None
        return self._t0 + k * self._ts_ns

    def _on_joints(self, msg: M.JointState) -> None:
        names = [self.get_parameter(f"{s}_wheel_joint").value for s in ("right", "left")]
        speeds = M.wheel_speeds_of(msg, names)
        if speeds is not None:
            self._joints = (M.nanoseconds(msg.header.stamp), speeds)
            self._advance()

    def _on_odom(self, msg: M.Odometry) -> None:
        ns = M.nanoseconds(msg.header.stamp)
        self._odom = (ns, M.pose_of(msg))
        if self._mode != "running":
            self._start(ns)
        self._advance()

    def _start(self, ns: int) -> None:
        """(Re)start the observer at the sample nearest ``ns`` with the odometry there."""
        if self._t0 is None:
            self._t0 = ns
        assert self._odom is not None
        j = max(round((ns - self._t0) / self._ts_ns), self._k + 1)
        self.ctrl.reset(j * self.ctrl.sample_period, self._odom[1])
        self._mode, self._k, self.reason = "running", j - 1, ""

    def _fresh(self, k: int) -> bool:
        """Whether sample ``k``'s measurement (stamped from half a period before it) is here."""
        due = self._sample_ns(k) - self._ts_ns // 2
        if self._odom is None or self._odom[0] < due:
            return False
        return not self.ctrl.law.measures_wheel_speeds or (
            self._joints is not None and self._joints[0] >= due
        )

    def _advance(self) -> None:
        """Compute the next sample if its time has come and its measurement is here."""
        if self._mode != "running":
            return
        now = self.get_clock().now().nanoseconds
        k = self._k + 1
        if now < self._sample_ns(k) - self._ts_ns // 2 or not self._fresh(k):
            return
        assert self._odom is not None
        newest = round((self._odom[0] - self._t0) / self._ts_ns)  # type: ignore[operator]
        while self._mode == "running" and self._k + 1 < newest:  # samples it skipped
            self._compute(self._k + 1, late=True, publish=False)
        if self._mode == "running":
            self._compute(self._k + 1, late=False)

    # -- samples -------------------------------------------------------------------------

    def _on_tick(self) -> None:
        if self._t0 is None:
            return
        now = self.get_clock().now().nanoseconds
        half = self._ts_ns // 2
        assert self._odom is not None
        if (now - self._t0 + half) // self._ts_ns < self._k - 1:  # the clock went back
            self._t0, self._k, self._mode = None, -1, "waiting"
            self.reason = "the clock went back: the controller restarts at the next odometry"
            return
        age = (now - self._odom[0]) * 1e-9
        k_late = (now - self._t0 - half) // self._ts_ns  # samples past their deadline
        if self._mode == "running" and age > self.odom_timeout:
            self._mode = "timeout"
            self.timeouts += 1
            far = " (stamped far from this node's clock: use_sim_time?)" if age > 10.0 else ""
            self.reason = (f"no odometry for {age:.3f} s (odom_timeout "
                           f"{self.odom_timeout:g} s): efforts zero{far}")  # fmt: skip
            self.get_logger().error(self.reason)
        elif self._mode == "running" and (k_late - self._k) * self.ctrl.sample_period > max(
            self.odom_timeout, 2 * self.ctrl.sample_period
        ):  # this node was not scheduled for longer than the timeout: start afresh
            self._mode, self._k = "waiting", k_late
            self.reason = "this node stalled: the observer restarts at the next odometry"
            self.get_logger().warning(self.reason)
        if self._mode == "timeout":
            k_now = (now - self._t0 + half) // self._ts_ns
            self._k = max(self._k, k_now)
            self._send(k_now, (0.0, 0.0))
            return
        while self._mode == "running" and self._k < k_late:  # their measurement never came
            self._compute(self._k + 1, late=True, publish=self._k + 1 == k_late)
        self._advance()

    def _compute(self, k: int, *, late: bool, publish: bool = True) -> None:
        assert self._odom is not None
        ws = self._joints[1] if self.ctrl.law.measures_wheel_speeds and self._joints else None
        pose = self._predicted(k) if late else self._odom[1]
        try:
            tau = self.ctrl.step(k * self.ctrl.sample_period, pose, wheel_speeds=ws)
        except ValueError as err:
            tau = (0.0, 0.0)
            self._mode, self.reason = "waiting", f"controller error, efforts zero: {err}"
            self.get_logger().error(self.reason)
        self._k = k
        self.samples += 1
        self.late += int(late)
        if publish:
            self._send(k, tau)
            if not late:
                self.latencies.append(self.get_clock().now().nanoseconds - self._odom[0])

    def _predicted(self, k: int) -> tuple[float, float, float]:
        """The measurement of a late sample: what the observer predicts (zero innovation).

        The heading point is the observer's ``z1`` (plus the reference for the methods that
        observe the error), the heading the last measured one; the observer runs open loop
        until odometry returns. Methods without an observer get the last measurement held.
        """
        assert self._odom is not None
        held = self._odom[1]
        law = self.ctrl.law
        if law.observer is None or self.ctrl.last is None or self.ctrl.reference is None:
            return held
        rx, ry = (float(np.asarray(v).reshape(-1)[0]) for v in
                  self.ctrl.reference.evaluate(np.array([k * self.ctrl.sample_period]))[:2])  # fmt: skip
        z, w, l, phi = self.ctrl.z, law.output_weight, self.ctrl.model.l, held[2]
        return (z[0] + w * rx - l * math.cos(phi), z[1] + w * ry - l * math.sin(phi), phi)

    def _send(self, k: int, tau: tuple[float, float]) -> None:
        self._pub.publish(M.command(self._sample_ns(k), tau))
        self.commands += 1

    # -- status --------------------------------------------------------------------------

    def latency_ms(self) -> tuple[float, float]:
        """Median and 99th percentile of odometry stamp to command publication [ms] (NaN: none)."""
        if not self.latencies:
            return math.nan, math.nan
        med, p99 = np.percentile(np.fromiter(self.latencies, float), [50, 99]) * 1e-6
        return float(med), float(p99)

    def level(self) -> tuple[str, str]:
        """``(OK | WARN | ERROR, why)``."""
        if self._mode == "timeout" or self.reason.startswith("controller error"):
            return "ERROR", self.reason
        if self._mode == "waiting":
            return "WARN", self.reason
        if self.late:
            return "OK", f"tracking; {self.late} late samples so far (measurement held)"
        return "OK", "tracking"

    def _publish_status(self) -> None:
        now = self.get_clock().now().nanoseconds
        level, why = self.level()
        med, p99 = self.latency_ms()
        values: dict[str, Any] = {"method": self.ctrl.name, "samples": self.samples,
                                  "late_samples": self.late, "timeouts": self.timeouts,
                                  "latency_median_ms": med, "latency_p99_ms": p99}  # fmt: skip
        t_prev, n_prev = self._window
        if t_prev and now > t_prev:
            values["rate_hz"] = (self.samples - n_prev) / ((now - t_prev) * 1e-9)
        self._window = (now, self.samples)
        last = self.ctrl.last
        if last is not None:
            x, y, phi = last.measurement
            px, py = heading_point(x, y, phi, self.ctrl.model.l)
            values["error_m"] = math.hypot(px - last.reference[0], py - last.reference[1])
            values["tau_r"], values["tau_l"] = (float(x) for x in last.tau)
            z3 = self.ctrl.disturbance_estimate
            values["estimate_x"], values["estimate_y"] = float(z3[0]), float(z3[1])
        if self.refused:
            values["last_refused_parameter"] = self.refused
        self._status_pub.publish(M.status(now, self.get_name(), level, why, values))
        self.statuses += 1


__all__ = ["ODOM_TIMEOUT", "ControllerNode", "controller_of"]
