"""The messages the two nodes exchange, built and read in one place; times as integer nanoseconds.

- ``odom`` (``nav_msgs/Odometry``): the measured pose of ``base_link`` in ``odom``: ``x, y``
  and the yaw of the orientation quaternion; the twist is the body's ``v, w``.
- ``joint_states`` (``sensor_msgs/JointState``): the wheel speeds ``[right, left]`` [rad/s]
  and the torques held on them [N m].
- ``effort_controller/commands`` (``std_msgs/Float64MultiArray``): ``data = [right, left]``
  [N m], ros2_control's JointGroupEffortController interface (it reads ``data`` only). The
  single dimension of the layout is labelled ``efforts@SEC.NANOSEC``: the sample time the
  command is for, which a lockstep simulator waits for.
- ``/clock`` (``rosgraph_msgs/Clock``) and ``~/status`` (``diagnostic_msgs/DiagnosticArray``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

COMMANDS = "effort_controller/commands"
ODOM = "odom"
JOINT_STATES = "joint_states"
CLOCK = "/clock"
STATUS = "~/status"
LABEL = "efforts@"
LEVELS = {"OK": DiagnosticStatus.OK, "WARN": DiagnosticStatus.WARN,
          "ERROR": DiagnosticStatus.ERROR}  # fmt: skip


def stamp(ns: int) -> Time:
    """A ``builtin_interfaces/Time`` for ``ns`` nanoseconds."""
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def nanoseconds(t: Any) -> int:
    """The nanoseconds of a ``builtin_interfaces/Time``."""
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)


def odometry(ns: int, pose: Sequence[float], v: float, w: float) -> Odometry:
    """The odometry message of pose ``(x, y, phi)`` and body speeds ``v, w`` at ``ns``."""
    msg = Odometry()
    msg.header.stamp = stamp(ns)
    msg.header.frame_id = "odom"
    msg.child_frame_id = "base_link"
    msg.pose.pose.position.x, msg.pose.pose.position.y = float(pose[0]), float(pose[1])
    half = 0.5 * float(pose[2])
    msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = math.sin(half), math.cos(half)
    msg.twist.twist.linear.x, msg.twist.twist.angular.z = float(v), float(w)
    return msg


def pose_of(msg: Odometry) -> tuple[float, float, float]:
    """``(x, y, yaw)`` of an odometry message (yaw in ``(-pi, pi]``, from the quaternion)."""
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    yaw = math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
    return float(p.x), float(p.y), yaw


def joint_state(ns: int, names: Sequence[str], speeds: Sequence[float],
                efforts: Sequence[float]) -> JointState:  # fmt: skip
    """The wheels' joint state: speeds [rad/s] and held torques [N m] at ``ns``."""
    msg = JointState()
    msg.header.stamp = stamp(ns)
    msg.name = list(names)
    msg.velocity = [float(s) for s in speeds]
    msg.effort = [float(e) for e in efforts]
    return msg


def wheel_speeds_of(msg: JointState, names: Sequence[str]) -> tuple[float, float] | None:
    """``(omega_r, omega_l)`` of the joints ``names`` in ``msg`` (None if one is missing)."""
    try:
        return tuple(float(msg.velocity[list(msg.name).index(n)]) for n in names)  # type: ignore[return-value]
    except (ValueError, IndexError):
        return None


def command(ns: int, tau: Sequence[float]) -> Float64MultiArray:
    """The effort command ``[right, left]`` for the sample at ``ns``."""
    msg = Float64MultiArray()
    sec, nsec = divmod(ns, 1_000_000_000)
    msg.layout.dim = [MultiArrayDimension(label=f"{LABEL}{sec}.{nsec:09d}", size=2, stride=2)]
    msg.data = [float(tau[0]), float(tau[1])]
    return msg


def command_of(msg: Float64MultiArray) -> tuple[int | None, tuple[float, float] | None]:
    """``(sample ns or None, (right, left) or None)`` of an effort command.

    The torques are None unless ``data`` holds two finite numbers; the time is None for a
    command without the ``efforts@`` label (another publisher's).
    """
    data = list(msg.data)
    tau = (float(data[0]), float(data[1])) if len(data) == 2 else None
    if tau is not None and not all(math.isfinite(x) for x in tau):
        tau = None
    label = msg.layout.dim[0].label if msg.layout.dim else ""
    ns = None
    if label.startswith(LABEL):
        sec, _, nsec = label[len(LABEL) :].partition(".")
        if sec.isdigit() and nsec.isdigit():
            ns = int(sec) * 1_000_000_000 + int(nsec)
    return ns, tau


def clock(ns: int) -> Clock:
    """The ``/clock`` message for ``ns``."""
    return Clock(clock=stamp(ns))


def status(ns: int, name: str, level: str, message: str,
           values: Mapping[str, Any]) -> DiagnosticArray:  # fmt: skip
    """A diagnostics array of one status ``name``: ``level`` (OK/WARN/ERROR), why, values."""
    st = DiagnosticStatus(level=LEVELS[level], name=name, message=message, hardware_id="eeso")
    st.values = [KeyValue(key=k, value=_text(v)) for k, v in values.items()]
    arr = DiagnosticArray(status=[st])
    arr.header.stamp = stamp(ns)
    return arr


def _text(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.9g}"
    return str(v)


__all__ = [
    "CLOCK",
    "Clock",
    "DiagnosticArray",
    "Float64MultiArray",
    "JointState",
    "Odometry",
    "COMMANDS",
    "JOINT_STATES",
    "ODOM",
    "STATUS",
    "clock",
    "command",
    "command_of",
    "joint_state",
    "nanoseconds",
    "odometry",
    "pose_of",
    "stamp",
    "status",
    "wheel_speeds_of",
]
