"""The paper loop in plain Python floats: one EESO controller step and one closed-loop episode.

Written from docs/reference/contracts.md with ``math.sin``/``math.cos`` and floats only (no NumPy), in the
order the package runs a sample: measure the pose, heading point, ``U = -k_p e - k_d z2 -
z3`` with ``e = p - r``, ``tau = Pi(phi)^-1 U``, forward-Euler observer update on ``y = e``
with the ``U`` just computed, then RK4 of the plant over ``Ts`` with ``tau`` held and
``d`` at ``t, t + Ts/2, t + Ts``. ``z1`` starts at the first measured error.

The observer is told ``U`` itself: eeso tells it ``Pi tau`` (``observer_input =
"applied"``), the same vector when no actuator limit acts (the paper has none), so the
two differ by rounding only. The functions take the flat parameter tuple of
:meth:`anchors.paper.Paper.params` and use scalar math only, so that
:mod:`anchors.numba_loop` compiles these very functions.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

from anchors.paper import PAPER, Paper

PARAMS_DOC = "(m, j, r, R, l, kp, kd, beta1, beta2, beta3, radius, omega, d_amplitude, dt)"


def tracking_error(p, t, mx, my, mphi):  # type: ignore[no-untyped-def]
    """Heading-point error ``e = p - r(t)`` of the measured pose, and ``cos, sin`` of ``phi``.

    Examples
    --------
    >>> ex, ey, c, s = tracking_error(PAPER.params(), 0.0, 3.0, 1.0, 0.0)
    >>> (ex, ey)
    (-1.0, 1.0)
    """
    l, radius, omega = p[4], p[10], p[11]
    c = math.cos(mphi)
    s = math.sin(mphi)
    a = omega * t
    return mx + l * c - radius * math.cos(a), my + l * s - radius * math.sin(a), c, s


def control_step(p, t, mx, my, mphi, z):  # type: ignore[no-untyped-def]
    """One EESO sample: torques from the measured pose, and the observer state for ``t + Ts``.

    Parameters
    ----------
    p : tuple of float
        Parameters, :data:`PARAMS_DOC`.
    t : float
        Sample time [s].
    mx, my, mphi : float
        Measured pose.
    z : tuple of float
        Observer state ``(z1x, z1y, z2x, z2y, z3x, z3y)`` at ``t``.

    Returns
    -------
    tuple
        ``(tau_r, tau_l, e2, z_next)`` with ``e2 = |p - r|^2`` at ``t``.

    Examples
    --------
    >>> z0 = (-1.0, 1.0, 0.0, 0.0, 0.0, 0.0)
    >>> tr, tl, e2, z = control_step(PAPER.params(), 0.0, 3.0, 1.0, 0.0, z0)
    >>> round(tr, 3), round(tl, 3), e2
    (20.6, 30.9, 2.0)
    """
    m, j, r, R, l, kp, kd, b1, b2, b3, _, _, _, dt = p
    z1x, z1y, z2x, z2y, z3x, z3y = z
    ex, ey, c, s = tracking_error(p, t, mx, my, mphi)
    ux = -kp * ex - kd * z2x - z3x
    uy = -kp * ey - kd * z2y - z3y
    uf = c * ux + s * uy  # U along the heading and across it: tau = Pi^-1 U in closed form
    un = c * uy - s * ux
    common = 0.5 * m * r * uf
    diff = 0.5 * j * r * un / (l * R)
    ix = ex - z1x
    iy = ey - z1y
    z_next = (
        z1x + dt * (z2x + b1 * ix),
        z1y + dt * (z2y + b1 * iy),
        z2x + dt * (ux + z3x + b2 * ix),
        z2y + dt * (uy + z3y + b2 * iy),
        z3x + dt * (b3 * ix),
        z3y + dt * (b3 * iy),
    )
    return common + diff, common - diff, ex * ex + ey * ey, z_next


def plant_rhs(p, x, y, phi, v, w, tr, tl, dv):  # type: ignore[no-untyped-def]
    """``(x', y', phi', v', w')`` of the plant (docs/reference/contracts.md) with ``d_v = dv``, ``d_w = -dv`` (the paper's)."""
    m, j, r, R = p[0], p[1], p[2], p[3]
    return (
        v * math.cos(phi),
        v * math.sin(phi),
        w,
        (tr + tl) / (m * r) + dv,
        R * (tr - tl) / (j * r) - dv,
    )


def plant_rk4(p, t, x, y, phi, v, w, tr, tl):  # type: ignore[no-untyped-def]
    """Classical RK4 over one sample ``[t, t + Ts]`` with the torque held.

    Examples
    --------
    From rest without torque only ``d_v = 1.5 sin t`` acts: ``v(Ts) = 1.5 (1 - cos Ts)``.

    >>> round(plant_rk4(PAPER.params(), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)[3], 12)
    7.5e-07
    """
    amp, h = p[12], p[13]
    hh = 0.5 * h
    d0 = amp * math.sin(t)
    d1 = amp * math.sin(t + hh)
    d2 = amp * math.sin(t + h)
    a = plant_rhs(p, x, y, phi, v, w, tr, tl, d0)
    b = plant_rhs(
        p, x + hh * a[0], y + hh * a[1], phi + hh * a[2], v + hh * a[3], w + hh * a[4], tr, tl, d1
    )
    c = plant_rhs(
        p, x + hh * b[0], y + hh * b[1], phi + hh * b[2], v + hh * b[3], w + hh * b[4], tr, tl, d1
    )
    d = plant_rhs(
        p, x + h * c[0], y + h * c[1], phi + h * c[2], v + h * c[3], w + h * c[4], tr, tl, d2
    )
    h6 = h / 6.0
    return (
        x + h6 * (a[0] + 2.0 * (b[0] + c[0]) + d[0]),
        y + h6 * (a[1] + 2.0 * (b[1] + c[1]) + d[1]),
        phi + h6 * (a[2] + 2.0 * (b[2] + c[2]) + d[2]),
        v + h6 * (a[3] + 2.0 * (b[3] + c[3]) + d[3]),
        w + h6 * (a[4] + 2.0 * (b[4] + c[4]) + d[4]),
    )


def episode(p, n_steps, first_steady, thr2, x, y, phi, v, w):  # type: ignore[no-untyped-def]
    """One closed-loop run from rest; streams the steady-state error statistics.

    Samples ``k = 0 .. n_steps`` at ``t = k Ts``; the window holds ``k >= first_steady``.
    A sample whose squared error is not below ``thr2`` ends the run as diverged (it is
    not counted), like eeso's divergence check.

    Returns
    -------
    tuple
        ``(sum_e2, count, max_e2, diverged_step)`` over the window; ``diverged_step = -1``
        when the run did not diverge.
    """
    dt = p[13]
    ex, ey, _, _ = tracking_error(p, 0.0, x, y, phi)
    z = (ex, ey, 0.0, 0.0, 0.0, 0.0)
    sum_e2 = 0.0
    count = 0
    max_e2 = 0.0
    diverged = -1
    for k in range(n_steps + 1):
        t = k * dt
        tr, tl, e2, z_next = control_step(p, t, x, y, phi, z)
        if not e2 < thr2:
            diverged = k
            break
        if k >= first_steady:
            sum_e2 += e2
            count += 1
            max_e2 = max(max_e2, e2)
        if k == n_steps:
            break
        z = z_next
        x, y, phi, v, w = plant_rk4(p, t, x, y, phi, v, w, tr, tl)
    return sum_e2, count, max_e2, diverged


@dataclass(frozen=True)
class EpisodeResult:
    """Steady-state error of one run and the wall time it took.

    Parameters
    ----------
    rms_error, max_error : float
        Over ``t >= steady_from`` (NaN if the window is empty).
    diverged_at : float or None
        Time of divergence [s], or None.
    seconds : float
        Wall time of the loop.
    """

    rms_error: float
    max_error: float
    diverged_at: float | None
    seconds: float


def run_episode(paper: Paper = PAPER) -> EpisodeResult:
    """The pure-Python loop anchor: one paper episode in plain floats.

    Examples
    --------
    >>> res = run_episode(PAPER.with_(duration=0.5, steady_from=0.0))
    >>> round(res.rms_error, 6) > 0.0, res.diverged_at is None
    (True, True)
    """
    t0 = time.perf_counter()
    s, n, mx, dk = episode(paper.params(), paper.n_steps, paper.first_steady,
                           paper.divergence_threshold**2, paper.x0, paper.y0, paper.phi0, 0.0, 0.0)  # fmt: skip
    sec = time.perf_counter() - t0
    return EpisodeResult(
        rms_error=math.sqrt(s / n) if n else math.nan,
        max_error=math.sqrt(mx) if n else math.nan,
        diverged_at=None if dk < 0 else dk * paper.dt,
        seconds=sec,
    )


class PlainController:
    """The embedded EESO controller in plain floats: :meth:`step` once per ``Ts``.

    The counterpart of ``eeso.Controller`` for the paper scenario (its reference, no
    actuator limits): the first step initialises ``z1`` from the measurement.

    Parameters
    ----------
    paper : Paper
        The loop's numbers; the observer is discretised for ``paper.dt``.

    Examples
    --------
    >>> ctrl = PlainController()
    >>> tr, tl = ctrl.step(0.0, (3.0, 1.0, 0.0))
    >>> round(tr, 3), round(tl, 3)
    (20.6, 30.9)
    """

    __slots__ = ("p", "z")

    def __init__(self, paper: Paper = PAPER) -> None:
        self.p = paper.params()
        self.z: tuple[float, ...] | None = None

    def step(self, t: float, pose: tuple[float, float, float]) -> tuple[float, float]:
        """Torques ``(tau_r, tau_l)`` for the measured pose ``(x, y, phi)`` at time ``t``."""
        mx, my, mphi = pose
        z = self.z
        if z is None:
            ex, ey, _, _ = tracking_error(self.p, t, mx, my, mphi)
            z = (ex, ey, 0.0, 0.0, 0.0, 0.0)
        tr, tl, _, self.z = control_step(self.p, t, mx, my, mphi, z)
        return tr, tl
