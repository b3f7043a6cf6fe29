"""Shared by the ROS tests: an isolated DDS domain per test process, bag reading, metric checks."""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

#: a domain of its own for this test process (1..100), seen on this host only
DOMAIN = str(1 + os.getpid() % 100)
ISOLATED = {"ROS_DOMAIN_ID": DOMAIN, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}


def isolate() -> None:
    """Put this process (and its children) on :data:`DOMAIN`, before rclpy is initialised."""
    os.environ.update(ISOLATED)


def short(duration: float = 2.0, **overrides: Any) -> dict[str, Any]:
    """Overrides of the paper scenario for a shortened horizon."""
    return {"simulation.duration": duration, "simulation.steady_state_from": duration / 2,
            **overrides}  # fmt: skip


def assert_same_metrics(got: dict[str, Any], want: dict[str, Any], rel: float = 1e-9) -> None:
    """Every metric of ``want`` equal in ``got`` (floats to ``rel``), but the estimate error.

    ``disturbance_estimate_rms_error`` needs the observer's estimates, which stay inside the
    controller node: the simulator's result has none (null).
    """
    assert got["disturbance_estimate_rms_error"] is None
    compared = 0
    for key, value in want.items():
        if key in ("disturbance_estimate_rms_error", "provenance"):
            continue
        if isinstance(value, float) and math.isfinite(value):
            assert math.isclose(got[key], value, rel_tol=rel, abs_tol=1e-15), (key, got[key], value)
        else:
            assert got[key] == value, (key, got[key], value)
        compared += 1
    assert compared >= 12  # the metrics of eeso run --json, not a subset that happens to match


def read_bag(path: Path) -> tuple[dict[str, int], list[Any]]:
    """``({topic: message count}, [deserialized status messages])`` of an MCAP bag."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_KILTED)
    counts: dict[str, int] = {}
    statuses = []
    with Reader(path) as reader:
        for conn, stamp, raw in reader.messages():
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            if conn.topic.endswith("/status"):
                statuses.append((stamp, store.deserialize_cdr(raw, conn.msgtype)))
    return counts, statuses
