"""Animated GIF of a run: the robot moving along the reference (matplotlib.animation + pillow).

The animation lasts ``seconds`` at ``fps`` frames per second whatever the simulation step:
frames are samples spread evenly over the run (:func:`frame_indices`), so a 20 s run at
1 kHz becomes 120 frames played in 6 s by default.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np
from matplotlib.animation import FuncAnimation, PillowWriter
from matplotlib.artist import Artist

from eeso._types import FloatArray
from eeso.model import RobotParams
from eeso.plotting.paper import draw_robot, new_figure, pose, robot_outline
from eeso.plotting.style import REFERENCE_COLOR, controller_color
from eeso.sim.result import Result

DEFAULT_FPS = 20
DEFAULT_SECONDS = 6.0


def frame_indices(
    t: FloatArray, fps: int = DEFAULT_FPS, seconds: float = DEFAULT_SECONDS
) -> np.ndarray:
    """Sample indices of the frames: ``round(fps * seconds)`` evenly spread (at most ``len(t)``).

    Examples
    --------
    >>> frame_indices(np.linspace(0.0, 20.0, 20001), fps=20, seconds=6.0).size
    120
    >>> frame_indices(np.linspace(0.0, 1.0, 11), fps=20, seconds=6.0).size
    11
    """
    if not (isinstance(fps, int) and 1 <= fps <= 100):
        raise ValueError(f"fps: an integer in [1, 100]; got {fps!r}")
    if not (np.isfinite(seconds) and 0.1 <= seconds <= 120.0):
        raise ValueError(f"seconds: in [0.1, 120]; got {seconds!r}")
    n = int(min(max(2, round(fps * seconds)), t.size))
    return np.unique(np.linspace(0, t.size - 1, n).round().astype(int))


def animate(
    result: Result,
    path: str | Path,
    robot: RobotParams,
    *,
    fps: int = DEFAULT_FPS,
    seconds: float = DEFAULT_SECONDS,
    dpi: int = 80,
) -> int:
    """Write an animated GIF of ``result`` to ``path``; return the number of frames.

    Each frame shows the reference (dashed), the trail of the heading point and of the
    body, the robot with its wheels, the heading point ``p`` and the reference point
    ``r(t)``. The file is written through a temporary file and renamed into place.

    Examples
    --------
    >>> import eeso  # doctest: +SKIP
    >>> res = eeso.simulate(eeso.load_scenario())  # doctest: +SKIP
    >>> animate(res, "paper.gif", eeso.load_scenario().robot.build())  # doctest: +SKIP
    120
    """
    path = Path(path)
    if path.suffix.lower() != ".gif":
        raise ValueError(f"animation file must end in .gif; got {path.name!r}")
    idx = frame_indices(result.t, fps, seconds)
    color = controller_color(result.controller)
    fig = new_figure(5.0, 5.0)
    ax = fig.add_subplot()
    ref, p, body = result.reference[:, :2], result.heading, result.state[:, :2]
    ax.plot(*ref.T, "--", color=REFERENCE_COLOR, lw=1.0, label="reference r")
    allxy = np.concatenate([ref, p, body])
    lo, hi = allxy.min(axis=0) - 0.8, allxy.max(axis=0) + 0.8
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    (trail_p,) = ax.plot([], [], color=color, lw=1.4, label="heading point p")
    (trail_b,) = ax.plot([], [], color=color, lw=0.7, alpha=0.5, label="body (x, y)")
    (ref_pt,) = ax.plot([], [], "x", color=REFERENCE_COLOR, ms=8, mew=2, label="r(t)")
    parts = draw_robot(ax, *pose(result, 0), robot, color)
    body_patch, wheel_r, wheel_l, stick, head = parts
    label = ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top", fontsize=9)
    ax.set_title(f"{result.controller}")
    fig.legend(loc="outside lower center", ncol=4, fontsize=7)

    # trails drawn from at most ~2000 samples: finer than the pixels, and fast to render
    stride = max(1, result.t.size // 2000)

    def update(k: int) -> list[Artist]:
        i = int(idx[k])
        trail_p.set_data(np.append(p[:i:stride, 0], p[i, 0]), np.append(p[:i:stride, 1], p[i, 1]))
        trail_b.set_data(
            np.append(body[:i:stride, 0], body[i, 0]), np.append(body[:i:stride, 1], body[i, 1])
        )
        ref_pt.set_data([ref[i, 0]], [ref[i, 1]])
        o = robot_outline(*pose(result, i), robot)
        body_patch.set_xy(o["body"])
        wheel_r.set_xy(o["wheel_right"])
        wheel_l.set_xy(o["wheel_left"])
        stick.set_data(*o["stick"].T)
        head.set_data(*o["heading"].T)
        label.set_text(f"t = {result.t[i]:5.2f} s   |p - r| = {result.heading_error[i]:.2e} m")
        return [trail_p, trail_b, ref_pt, body_patch, wheel_r, wheel_l, stick, head, label]

    # lay the figure out once; re-running the constrained layout on every frame triples the cost
    fig.canvas.draw()
    fig.set_layout_engine("none")
    anim = FuncAnimation(fig, update, frames=idx.size, blit=False, repeat=False)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=".gif")
    os.close(fd)
    try:
        anim.save(tmp, writer=PillowWriter(fps=fps), dpi=dpi)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return int(idx.size)


__all__ = ["DEFAULT_FPS", "DEFAULT_SECONDS", "animate", "frame_indices"]
