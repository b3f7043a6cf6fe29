"""The paper loop as a python-control discrete-time ``NonlinearIOSystem``.

The sampled closed loop is one discrete-time system (``dt = Ts``) whose state is the
plant's and the observer's, ``(x, y, phi, v, w, z1x, z1y, z2x, z2y, z3x, z3y)``; its update
is one sample of :mod:`anchors.plain` (control law and observer, then RK4 of the plant
with the torque held) and its output the heading-point error ``p - r``.
``control.input_output_response`` steps it over the episode: the same numbers as eeso,
at python-control's cost per step. (python-control interconnects systems of one time
base only, so a continuous plant under a sampled controller is written this way.)

:func:`continuous_loop` is the other way a python-control user would write it: the
continuous-time closed loop (continuous observer, torque recomputed continuously)
integrated by ``solve_ivp`` (RK45, ``rtol = 1e-6``, ``atol = 1e-8``). It is not the
sampled loop eeso simulates (its errors differ by the sampling effect) and costs far more.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from anchors import plain
from anchors.paper import PAPER, Paper


@dataclass(frozen=True)
class ControlResult:
    """Steady-state errors of one python-control episode and its wall time.

    Parameters
    ----------
    rms_error, max_error : float
        Over ``t >= steady_from``.
    seconds : float
        Wall time of ``input_output_response`` (building the system excluded).
    response : object
        python-control's ``TimeResponseData``.
    """

    rms_error: float
    max_error: float
    seconds: float
    response: Any


def closed_loop(paper: Paper = PAPER) -> Any:
    """The sampled closed loop as a discrete-time ``control.NonlinearIOSystem``.

    Examples
    --------
    >>> sys = closed_loop()
    >>> sys.nstates, sys.noutputs, sys.dt
    (11, 2, 0.001)
    """
    import control as ct

    p = paper.params()

    def update(t, q, u, params):  # type: ignore[no-untyped-def]
        x, y, phi, v, w = q[0], q[1], q[2], q[3], q[4]
        z = (q[5], q[6], q[7], q[8], q[9], q[10])
        tr, tl, _, z_next = plain.control_step(p, t, x, y, phi, z)
        return [*plain.plant_rk4(p, t, x, y, phi, v, w, tr, tl), *z_next]

    def output(t, q, u, params):  # type: ignore[no-untyped-def]
        ex, ey, _, _ = plain.tracking_error(p, t, q[0], q[1], q[2])
        return [ex, ey]

    return ct.nlsys(update, output, inputs=0, outputs=["ex", "ey"], states=11, dt=paper.dt,
                    name="eeso_paper_loop")  # fmt: skip


def continuous_loop(paper: Paper = PAPER) -> Any:
    """The continuous-time closed loop (plant and continuous EESO) as one ``NonlinearIOSystem``.

    Examples
    --------
    >>> continuous_loop().nstates
    11
    """
    import control as ct

    p = paper.params()
    m, j, r, R, l, kp, kd, b1, b2, b3 = p[:10]
    amp = p[12]

    def rhs(t, q, u, params):  # type: ignore[no-untyped-def]
        x, y, phi, v, w = q[0], q[1], q[2], q[3], q[4]
        ex, ey, c, s = plain.tracking_error(p, t, x, y, phi)
        ux = -kp * ex - kd * q[7] - q[9]
        uy = -kp * ey - kd * q[8] - q[10]
        uf, un = c * ux + s * uy, c * uy - s * ux
        common, diff = 0.5 * m * r * uf, 0.5 * j * r * un / (l * R)
        ix, iy = ex - q[5], ey - q[6]
        return [*plain.plant_rhs(p, x, y, phi, v, w, common + diff, common - diff, amp * math.sin(t)),
                q[7] + b1 * ix, q[8] + b1 * iy, ux + q[9] + b2 * ix, uy + q[10] + b2 * iy,
                b3 * ix, b3 * iy]  # fmt: skip

    def output(t, q, u, params):  # type: ignore[no-untyped-def]
        ex, ey, _, _ = plain.tracking_error(p, t, q[0], q[1], q[2])
        return [ex, ey]

    return ct.nlsys(rhs, output, inputs=0, outputs=["ex", "ey"], states=11,
                    name="eeso_paper_loop_continuous")  # fmt: skip


def run_episode(paper: Paper = PAPER, mode: str = "sampled") -> ControlResult:
    """One paper episode with ``control.input_output_response``.

    Parameters
    ----------
    paper : Paper
        The loop's numbers (``duration`` sets the cost).
    mode : {"sampled", "continuous"}
        :func:`closed_loop` (the loop eeso simulates) or :func:`continuous_loop`.

    Examples
    --------
    >>> res = run_episode(PAPER.with_(duration=0.05, steady_from=0.0))
    >>> res.response.outputs.shape
    (2, 51)
    """
    if mode not in ("sampled", "continuous"):
        raise ValueError(f"mode must be 'sampled' or 'continuous'; got {mode!r}")
    sys = closed_loop(paper) if mode == "sampled" else continuous_loop(paper)
    ex, ey, _, _ = plain.tracking_error(paper.params(), 0.0, paper.x0, paper.y0, paper.phi0)
    q0 = [paper.x0, paper.y0, paper.phi0, 0.0, 0.0, ex, ey, 0.0, 0.0, 0.0, 0.0]
    t = np.arange(paper.n_steps + 1) * paper.dt
    t0 = time.perf_counter()
    import control as ct

    kwargs = {} if mode == "sampled" else {"solve_ivp_kwargs": {"rtol": 1e-6, "atol": 1e-8}}
    resp = ct.input_output_response(sys, t, 0.0, q0, **kwargs)
    sec = time.perf_counter() - t0
    e2 = resp.outputs[0] ** 2 + resp.outputs[1] ** 2
    window = e2[paper.first_steady :]
    return ControlResult(math.sqrt(float(window.mean())), math.sqrt(float(window.max())), sec, resp)
