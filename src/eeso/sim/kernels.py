"""The closed loop's per-sample arithmetic as elementwise kernels, shared by every backend.

Each kernel takes floats or ``(N,)`` arrays component by component (structure of
arrays) and is ``jitable``: the NumPy engine calls it on whole batches, the compiled
engine on one robot at a time inside its loop. This file and :mod:`eeso.model` are the
only places where the equations of the plant and the limits are written (docs/reference/contracts.md).
"""

from __future__ import annotations

import numpy as np

from eeso._jit import jitable
from eeso.model import (
    apply_pi,
    lumped_disturbance,
    plant_rhs,
)

TINY = 1e-300


@jitable
def rk4_step(x, y, phi, v, w, tr, tl, dv0, dv1, dv2, dw0, dw1, dw2, h, m, j, r, R):  # type: ignore[no-untyped-def]
    """One classical RK4 step of the plant with torque held; ``d`` at ``t, t + h/2, t + h``."""
    hh = 0.5 * h
    a = plant_rhs(x, y, phi, v, w, tr, tl, dv0, dw0, m, j, r, R)
    b = plant_rhs(
        x + hh * a[0], y + hh * a[1], phi + hh * a[2], v + hh * a[3], w + hh * a[4],
        tr, tl, dv1, dw1, m, j, r, R,
    )  # fmt: skip
    c = plant_rhs(
        x + hh * b[0], y + hh * b[1], phi + hh * b[2], v + hh * b[3], w + hh * b[4],
        tr, tl, dv1, dw1, m, j, r, R,
    )  # fmt: skip
    d = plant_rhs(
        x + h * c[0], y + h * c[1], phi + h * c[2], v + h * c[3], w + h * c[4],
        tr, tl, dv2, dw2, m, j, r, R,
    )  # fmt: skip
    h6 = h / 6.0
    return (
        x + h6 * (a[0] + 2.0 * (b[0] + c[0]) + d[0]),
        y + h6 * (a[1] + 2.0 * (b[1] + c[1]) + d[1]),
        phi + h6 * (a[2] + 2.0 * (b[2] + c[2]) + d[2]),
        v + h6 * (a[3] + 2.0 * (b[3] + c[3]) + d[3]),
        w + h6 * (a[4] + 2.0 * (b[4] + c[4]) + d[4]),
    )


@jitable
def actuate(tr, tl, prev_r, prev_l, v, w, max_step, limit, speed_limit, r, R):  # type: ignore[no-untyped-def]
    """Apply the wheel speed limit, the torque rate limit and the torque limit, in that order.

    A wheel at its speed limit gets no torque that would speed it up further. Rate and
    magnitude limits then scale both wheels by one factor (the change, then the torque),
    so ``U = Pi tau`` keeps its direction and only loses magnitude; clipping each wheel
    on its own would turn the commanded acceleration. Infinite limits are no-ops.
    """
    wr = (v + R * w) / r
    wl = (v - R * w) / r
    tr = tr * (1.0 - (np.abs(wr) >= speed_limit) * (tr * wr > 0.0))
    tl = tl * (1.0 - (np.abs(wl) >= speed_limit) * (tl * wl > 0.0))
    d_r = tr - prev_r
    d_l = tl - prev_l
    s = np.minimum(1.0, max_step / np.maximum(np.maximum(np.abs(d_r), np.abs(d_l)), TINY))
    limited = 1.0 * (s < 1.0)  # a blend of 0/1 keeps untouched torques bit-exact
    tr = limited * (prev_r + s * d_r) + (1.0 - limited) * tr
    tl = limited * (prev_l + s * d_l) + (1.0 - limited) * tl
    s = np.minimum(1.0, limit / np.maximum(np.maximum(np.abs(tr), np.abs(tl)), TINY))
    tr = np.minimum(np.maximum(s * tr, -limit), limit)  # exact bound despite rounding in s
    tl = np.minimum(np.maximum(s * tl, -limit), limit)
    return tr, tl


@jitable
def observer_input(mphi, tr, tl, ux, uy, applied, nm, nj, nr, nR, nl):  # type: ignore[no-untyped-def]
    """The ``U`` the observer is told: ``Pi_nominal tau_applied`` (anti-windup) or the commanded ``U``."""
    ax, ay = apply_pi(mphi, tr, tl, nm, nj, nr, nR, nl)
    return applied * ax + (1.0 - applied) * ux, applied * ay + (1.0 - applied) * uy


@jitable
def estimate_target(
    phi, v, w, tr_plant, tl_plant, dv, dw, uox, uoy, rddx, rddy, w_out, m, j, r, R, nl
):  # type: ignore[no-untyped-def]
    """What ``z3`` estimates, then the true lumped disturbance ``D``: ``(t_x, t_y, D_x, D_y)``.

    The target is the true acceleration of the tracked point minus the ``U`` the observer
    was told, minus ``r''`` for the EESO. Equals ``D`` (ESO) or ``D - r''`` (EESO) when the
    model matches and nothing saturates; otherwise it includes the mismatch.
    """
    ax, ay = apply_pi(phi, tr_plant, tl_plant, m, j, r, R, nl)
    dx, dy = lumped_disturbance(phi, v, w, dv, dw, nl)
    return ax + dx - uox - w_out * rddx, ay + dy - uoy - w_out * rddy, dx, dy
