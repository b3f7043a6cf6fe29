"""The closed loop's per-sample arithmetic as elementwise kernels, shared by every backend.

Each kernel takes floats or ``(N,)`` arrays component by component (structure of
arrays) and is ``jitable``: the NumPy engine calls it on whole batches, the compiled
engine on one robot at a time inside its loop. This file, :mod:`eeso.model` and the plant
members (:mod:`eeso.plants.rigid`, :mod:`eeso.plants.motor`) are the only places where the
equations of the plant and the limits are written (docs/reference/contracts.md).
"""

from __future__ import annotations

import numpy as np

from eeso._jit import jitable
from eeso.model import (
    apply_pi,
    lumped_disturbance,
)
from eeso.plants.rigid import rk4_step  # noqa: F401  (the rigid plant's step, for its callers)

TINY = 1e-300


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
def estimate_target(phi, v, w, tau, d, uo, rdd, w_out, robot, nl):  # type: ignore[no-untyped-def]
    """What ``z3`` estimates, then the true lumped disturbance ``D``: ``(t_x, t_y, D_x, D_y)``.

    At the true ``phi, v, w`` with the torques ``tau = (tau_r, tau_l)`` on the wheels, the
    disturbances ``d = (d_v, d_w)``, the ``U`` the observer was told ``uo = (U_x, U_y)``,
    the reference's ``rdd = r''``, the output weight ``w_out``, the true
    ``robot = (m, j, r, R)`` and the controller's ``l``. The target is the true
    acceleration of the tracked point minus ``uo``, minus ``r''`` for the EESO. Equals
    ``D`` (ESO) or ``D - r''`` (EESO) when the model matches and nothing saturates;
    otherwise it includes the mismatch.
    """
    m, j, r, R = robot
    dv, dw = d
    uox, uoy = uo
    rddx, rddy = rdd
    ax, ay = apply_pi(phi, tau[0], tau[1], m, j, r, R, nl)
    dx, dy = lumped_disturbance(phi, v, w, dv, dw, nl)
    return ax + dx - uox - w_out * rddx, ay + dy - uoy - w_out * rddy, dx, dy
