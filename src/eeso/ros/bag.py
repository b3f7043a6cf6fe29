"""A recorder node writing every topic of a run into one rosbag2 MCAP file (with :mod:`rosbags`).

The messages are kept as they arrive (serialized CDR, as ``ros2 bag record`` keeps them),
timestamped with the recorder's clock (the run's simulated time). The bag is written into a
folder and its ``.mcap`` file moved to the path asked for: ``rosbags`` and the ROS tools open
a lone MCAP file.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from eeso.ros import messages as M

#: (topic as given to the nodes, message class, rosbag2 type name)
TOPICS = (
    (M.ODOM, M.Odometry, "nav_msgs/msg/Odometry"),
    (M.JOINT_STATES, M.JointState, "sensor_msgs/msg/JointState"),
    (M.COMMANDS, M.Float64MultiArray, "std_msgs/msg/Float64MultiArray"),
    (M.CLOCK, M.Clock, "rosgraph_msgs/msg/Clock"),
    ("/eeso_controller/status", M.DiagnosticArray, "diagnostic_msgs/msg/DiagnosticArray"),
)
QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


class BagRecorder(Node):
    """Records :data:`TOPICS` into ``path`` (an ``.mcap`` file) until :meth:`close`.

    Parameters
    ----------
    path : Path
        The MCAP file to write (must not exist).
    use_sim_time : bool
        Timestamp with ``/clock`` (True) or the system clock.
    """

    def __init__(self, path: Path, *, use_sim_time: bool = True) -> None:
        super().__init__("eeso_recorder",
                         parameter_overrides=[Parameter("use_sim_time", value=use_sim_time)])  # fmt: skip
        self.path = Path(path)
        self._folder = self.path.with_suffix("")
        self._writer = Writer(self._folder, version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        store = get_typestore(Stores.ROS2_KILTED)
        self.counts: dict[str, int] = {}
        for topic, cls, type_name in TOPICS:
            name = self.resolve_topic_name(topic)
            conn = self._writer.add_connection(name, type_name, typestore=store)
            self.counts[name] = 0
            self.create_subscription(cls, name, self._writer_of(conn, name), QOS, raw=True)

    def _writer_of(self, conn: Any, name: str) -> Any:
        def write(data: bytes) -> None:
            self._writer.write(conn, self.get_clock().now().nanoseconds, data)
            self.counts[name] += 1

        return write

    def matched(self) -> bool:
        """Whether every topic has a publisher matched."""
        return all(self.count_publishers(name) > 0 for name in self.counts)

    def close(self) -> Path:
        """Finish the bag and move its MCAP file to :attr:`path`."""
        self._writer.close()
        (mcap,) = self._folder.glob("*.mcap")
        mcap.replace(self.path)
        shutil.rmtree(self._folder)
        return self.path


__all__ = ["TOPICS", "BagRecorder"]
