"""eeso on a ROS 2 graph: the controller as a node, the simulated robot as a node, runs over DDS.

Needs ``pip install "eeso[ros]"`` (rclpy with Fast DDS, the message packages, ``rosbags``);
importing a submodule without it raises ``ModuleNotFoundError`` naming the extra.

- :mod:`eeso.ros.controller_node`: ``eeso_controller``, any embeddable method behind
  ``odom`` (+ ``joint_states``) in and ros2_control's effort interface out;
- :mod:`eeso.ros.sim_node`: ``eeso_sim``, the scenario's plant publishing odometry, joint
  states and ``/clock`` (:mod:`eeso.ros.plant` is the plant it runs);
- :mod:`eeso.ros.session`: both nodes in lockstep over DDS, with a bag of every topic
  (:mod:`eeso.ros.bag`);
- :mod:`eeso.ros.messages`, :mod:`eeso.ros.params`: the messages and the parameters.
"""

from __future__ import annotations

EXTRA_HINT = 'eeso ros needs ROS 2 for Python: pip install "eeso[ros]"'


def require() -> None:
    """Raise ``ModuleNotFoundError`` with the install hint when rclpy or rosbags is missing."""
    import importlib.util

    for module in ("rclpy", "nav_msgs", "rosbags"):
        if importlib.util.find_spec(module) is None:
            raise ModuleNotFoundError(f"{EXTRA_HINT} (no module {module!r})")


__all__ = ["EXTRA_HINT", "require"]
