"""Animated GIF of a run: the robot moving along the reference (matplotlib blitting + pillow).

The animation lasts ``seconds`` at ``fps`` frames per second whatever the simulation step:
frames are samples spread evenly over the run (:func:`frame_indices`), so a 20 s run at
1 kHz becomes 120 frames played in 6 s by default.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
from matplotlib.artist import Artist
from matplotlib.figure import Figure

from eeso._io import write_atomic
from eeso._types import FloatArray
from eeso.model import RobotParams
from eeso.plotting.paper import new_figure
from eeso.plotting.robot import draw_robot, pose, robot_outline
from eeso.plotting.style import REFERENCE_COLOR, controller_color
from eeso.sim.result import Result

DEFAULT_FPS = 20
DEFAULT_SECONDS = 6.0
DEFAULT_DPI = 100
#: colours of the GIF's shared palette
PALETTE_COLORS = 128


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
    dpi: int = DEFAULT_DPI,
    progress: Callable[[int, int], None] | None = None,
) -> int:
    """Write an animated GIF of ``result`` to ``path``; return the number of frames.

    Each frame shows the reference (dashed), the trail of the heading point and of the
    body, the robot with its wheels, the heading point ``p`` and the reference point
    ``r(t)``; the title and the clock sit inside the axes, the legend below them. The
    figure is drawn once; each frame restores that background and draws only the moving
    artists (blitting), so a frame costs a fraction of a full redraw. Every frame is
    mapped onto one palette of :data:`PALETTE_COLORS` colours taken from the first and
    the last frame. The file (mode 0644) is written atomically (:func:`eeso._io.write_atomic`).

    Parameters
    ----------
    result : Result
        The run to animate.
    path : str or Path
        Output ``.gif`` file.
    robot : RobotParams
        Dimensions of the robot drawn.
    fps : int
        Frames per second of the GIF.
    seconds : float
        Length of the GIF; the frames are spread evenly over the run.
    dpi : int
        Pixels per inch of the 6.4 x 6.4 inch frame (100: 640 x 640 pixels).
    progress : callable or None
        ``progress(frames_done, frames_total)`` after each frame.

    Examples
    --------
    >>> import eeso  # doctest: +SKIP
    >>> res = eeso.simulate(eeso.load_scenario())  # doctest: +SKIP
    >>> animate(res, "paper.gif", eeso.load_scenario().robot.build())  # doctest: +SKIP
    120
    """
    from PIL import Image

    path = Path(path)
    if path.suffix.lower() != ".gif":
        raise ValueError(f"animation file must end in .gif; got {path.name!r}")
    idx = frame_indices(result.t, fps, seconds)
    fig, update, moving = _scene(result, robot, dpi)
    canvas = fig.canvas
    canvas.draw()  # the static background, laid out once
    fig.set_layout_engine("none")
    background = canvas.copy_from_bbox(fig.bbox)  # type: ignore[attr-defined]

    def render(i: int) -> Image.Image:
        canvas.restore_region(background)  # type: ignore[attr-defined]
        update(i)
        for artist in moving:
            fig.draw_artist(artist)
        rgba = np.asarray(canvas.buffer_rgba())  # type: ignore[attr-defined]
        return Image.fromarray(rgba).convert("RGB")  # a copy: the canvas buffer is reused

    # one palette for every frame, from the first and the last (which between them hold
    # every colour drawn): mapping a frame onto it is ~15x faster than a median cut per
    # frame, and a shared palette lets the GIF encoder store only what changed
    first, last = render(int(idx[0])), render(int(idx[-1]))
    both = Image.new("RGB", (first.width, 2 * first.height))
    both.paste(first, (0, 0))
    both.paste(last, (0, first.height))
    palette = both.quantize(colors=PALETTE_COLORS)
    frames = []
    for k, i in enumerate(idx):
        frames.append(render(int(i)).quantize(palette=palette, dither=Image.Dither.NONE))
        if progress is not None:
            progress(k + 1, int(idx.size))

    def write(tmp: Path) -> None:
        frames[0].save(
            tmp,
            format="GIF",
            save_all=True,
            append_images=frames[1:],
            duration=int(round(1000 / fps)),
            loop=0,
        )

    write_atomic(path, write)  # mode 0644, no partial file left behind
    return int(idx.size)


def _scene(
    result: Result, robot: RobotParams, dpi: int
) -> tuple[Figure, Callable[[int], None], list[Artist]]:
    """The figure, an ``update(sample)`` that moves the artists, and the moving artists."""
    color = controller_color(result.controller)
    fig = new_figure(6.4, 6.4)
    fig.set_dpi(dpi)
    ax = fig.add_subplot()
    ref, p, body = result.reference[:, :2], result.heading, result.state[:, :2]
    # lines drawn from at most ~2000 samples: finer than the pixels, and fast to render
    stride = max(1, result.t.size // 2000)
    thin = np.concatenate([ref[:-1:stride], ref[-1:]])
    (ref_line,) = ax.plot(*thin.T, "--", color=REFERENCE_COLOR, lw=1.6, label="reference r")
    allxy = np.concatenate([ref, p, body])
    lo, hi = allxy.min(axis=0) - 0.8, allxy.max(axis=0) + 0.8
    hi[1] += 0.12 * (hi[1] - lo[1])  # room for the title and clock inside the axes
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    (trail_p,) = ax.plot([], [], color=color, lw=2.2, label="heading point p")
    (trail_b,) = ax.plot([], [], color=color, lw=1.2, alpha=0.6, label="body (x, y)")
    (ref_pt,) = ax.plot([], [], "x", color=REFERENCE_COLOR, ms=9, mew=2, label="r(t)")
    parts = draw_robot(ax, *pose(result, 0), robot, color)
    body_patch, wheel_r, wheel_l, stick, head = parts
    ax.text(
        0.5, 0.985, f"{result.controller}: heading-point tracking", transform=ax.transAxes,
        ha="center", va="top", fontsize=12, fontweight="bold",
    )  # fmt: skip
    clock = ax.text(0.5, 0.93, "", transform=ax.transAxes, ha="center", va="top", fontsize=10)
    fig.legend(loc="outside lower center", ncol=4, fontsize=10)
    # the dashed reference is redrawn after the trails so it stays visible on top of them
    moving: list[Artist] = [trail_p, trail_b, ref_line, ref_pt, *parts, clock]
    for artist in moving:
        artist.set_animated(True)

    def update(i: int) -> None:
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
        clock.set_text(f"t = {result.t[i]:5.2f} s   |p - r| = {result.heading_error[i]:.2e} m")

    return fig, update, moving


__all__ = [
    "DEFAULT_DPI",
    "DEFAULT_FPS",
    "DEFAULT_SECONDS",
    "PALETTE_COLORS",
    "animate",
    "frame_indices",
]
