"""The robot as drawn in eeso's figures and animations: outline polygons and their artists.

One outline (:func:`robot_outline`) serves the paper figures, the GIF animation and the
explorer, so the robot looks the same wherever it is drawn.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.patches import Polygon

from eeso._types import FloatArray
from eeso.model import RobotParams
from eeso.sim.result import Result

#: smallest drawn wheel length [m]: real 10 cm wheels vanish on a 12 m wide plot
MIN_WHEEL_LENGTH = 0.3


def robot_outline(x: float, y: float, phi: float, robot: RobotParams) -> dict[str, FloatArray]:
    """Polygons (``(k, 2)`` arrays, world frame) of the robot drawn at pose ``(x, y, phi)``.

    Keys: ``body`` (a square ``2R`` wide), ``wheel_right`` and ``wheel_left`` (at ``+-R``
    across the axle, ``2r`` long but at least :data:`MIN_WHEEL_LENGTH` so they stay
    visible), ``stick`` (axle centre to heading point) and ``heading`` (the point ``p``).

    Examples
    --------
    >>> o = robot_outline(0.0, 0.0, 0.0, RobotParams())
    >>> o["heading"].tolist()
    [[1.0, 0.0]]
    """
    half = float(robot.R)
    wl = max(2.0 * float(robot.r), MIN_WHEEL_LENGTH) / 2.0
    ww = 0.35 * half / 2.0
    c, s = np.cos(phi), np.sin(phi)
    rot = np.array([[c, -s], [s, c]])

    def place(local: FloatArray) -> FloatArray:
        return np.asarray(local @ rot.T + np.array([x, y]), dtype=float)

    def box(cx: float, cy: float, hx: float, hy: float) -> FloatArray:
        return np.array(
            [[cx - hx, cy - hy], [cx + hx, cy - hy], [cx + hx, cy + hy], [cx - hx, cy + hy]]
        )

    look = float(robot.l)
    return {
        "body": place(box(-0.2 * half, 0.0, 0.8 * half, 0.8 * half)),
        "wheel_right": place(box(0.0, -half, wl, ww)),
        "wheel_left": place(box(0.0, half, wl, ww)),
        "stick": place(np.array([[0.0, 0.0], [look, 0.0]])),
        "heading": place(np.array([[look, 0.0]])),
    }


def draw_robot(
    ax: Axes, x: float, y: float, phi: float, robot: RobotParams, color: str, alpha: float = 0.9
) -> list[Any]:
    """Draw the robot (body, wheels, heading point) of :func:`robot_outline` on ``ax``.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Where to draw.
    x, y, phi : float
        Pose of the axle centre [m, m, rad].
    robot : RobotParams
        Sizes: ``R`` (body), ``r`` (wheels), ``l`` (heading point).
    color : str
        Body and heading-point colour.
    alpha : float, optional
        Opacity of the wheels and outline (the body is half as opaque).

    Returns
    -------
    list
        The patches and lines added, for an animation to update or remove.
    """
    o = robot_outline(x, y, phi, robot)
    artists: list[Any] = [
        ax.add_patch(Polygon(o["body"], closed=True, fc=color, ec="k", lw=0.6, alpha=alpha * 0.5)),
        ax.add_patch(Polygon(o["wheel_right"], closed=True, fc="k", ec="k", lw=0.4, alpha=alpha)),
        ax.add_patch(Polygon(o["wheel_left"], closed=True, fc="k", ec="k", lw=0.4, alpha=alpha)),
    ]
    artists += ax.plot(*o["stick"].T, color="k", lw=0.8, alpha=alpha)
    artists += ax.plot(*o["heading"].T, "o", ms=3.5, mfc=color, mec="k", mew=0.6, alpha=alpha)
    return artists


def pose(result: Result, i: int) -> tuple[float, float, float]:
    """The pose of ``result`` at sample ``i``.

    Parameters
    ----------
    result : Result
        A run with its series.
    i : int
        Sample index (negative counts from the end).

    Returns
    -------
    tuple of float
        ``(x, y, phi)`` [m, m, rad].
    """
    x, y, phi = (float(v) for v in result.state[i, :3])
    return x, y, phi


__all__ = ["MIN_WHEEL_LENGTH", "draw_robot", "pose", "robot_outline"]
