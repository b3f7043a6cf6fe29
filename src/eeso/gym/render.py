"""Frames of the environment: the robot (as in eeso's figures) on its reference, to an array.

Drawn with Matplotlib's Agg canvas (no window), the robot by
:func:`eeso.plotting.robot.draw_robot`; the reference path over the whole horizon, the
heading point's path so far and the reference point of the loaded sample.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from eeso._types import FloatArray
from eeso.model import RobotParams
from eeso.sim.plan import Plan

SIZE_PX = 480  # frames are SIZE_PX x SIZE_PX
DPI = 96
PATH_POINTS = 600  # samples of the drawn reference path
ROBOT_COLOR = "tab:blue"
REFERENCE_COLOR = "tab:red"


class Renderer:
    """One reusable figure; :meth:`frame` redraws the robot and returns the image."""

    def __init__(self, plan: Plan, robot: RobotParams) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        self.robot = robot
        t = np.linspace(0.0, plan.n_steps * plan.ts, PATH_POINTS)[:, None]
        rx, ry = (np.asarray(v, dtype=float).reshape(-1) for v in plan.reference.evaluate(t)[:2])
        self.fig = Figure(figsize=(SIZE_PX / DPI, SIZE_PX / DPI), dpi=DPI)
        self.canvas = FigureCanvasAgg(self.fig)
        ax = self.fig.add_axes((0.13, 0.11, 0.83, 0.82))
        ax.plot(rx, ry, "--", color=REFERENCE_COLOR, lw=1.0, label="reference")
        x0, y0 = plan.initial[0, 0], plan.initial[0, 1]
        pad = 1.5 * float(robot.l) + float(robot.R)
        lo = min(rx.min(), x0) - pad, min(ry.min(), y0) - pad
        hi = max(rx.max(), x0) + pad, max(ry.max(), y0) + pad
        half = 0.5 * max(hi[0] - lo[0], hi[1] - lo[1])
        cx, cy = 0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])
        ax.set_xlim(cx - half, cx + half)
        ax.set_ylim(cy - half, cy + half)
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.grid(alpha=0.3)
        self.ax = ax
        self.title = ax.set_title("")
        (self.trail,) = ax.plot([], [], color=ROBOT_COLOR, lw=1.0, label="heading point")
        (self.target,) = ax.plot([], [], "o", color=REFERENCE_COLOR, ms=5)
        ax.legend(loc="upper right", fontsize=8)
        self._robot: list[Any] = []

    def frame(
        self,
        t: float,
        pose: tuple[float, float, float],
        trail: Sequence[tuple[float, float]],
        reference: FloatArray,
    ) -> FloatArray:
        """The image ``(SIZE_PX, SIZE_PX, 3)`` ``uint8`` of the robot at ``pose`` at ``t``."""
        from eeso.plotting.robot import draw_robot

        for artist in self._robot:
            artist.remove()
        self._robot = []
        if all(np.isfinite(pose)):
            self._robot = draw_robot(self.ax, *pose, self.robot, ROBOT_COLOR)
        path = np.asarray(trail, dtype=float).reshape(-1, 2)
        self.trail.set_data(path[:, 0], path[:, 1])
        self.target.set_data([reference[0]], [reference[1]])
        self.title.set_text(f"t = {t:.2f} s")
        self.canvas.draw()
        return np.asarray(self.canvas.buffer_rgba())[:, :, :3].copy()

    def close(self) -> None:
        """Drop the figure."""
        self.fig.clear()


__all__ = ["SIZE_PX", "Renderer"]
