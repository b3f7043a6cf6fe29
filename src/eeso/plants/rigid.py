"""The rigid plant: the paper's robot, its wheel torques exactly the torques the controller holds.

One classical RK4 step of the kinematics and dynamics (:func:`eeso.model.plant_rhs`) per
call, with the held torque times the slip factors and ``d_v, d_w`` at the stage times
``t, t + h/2, t + h``. It is ``plant.type = "ideal"``.
"""

from __future__ import annotations

from eeso._jit import jitable
from eeso._rows import P_ROBOT, S_TAU, W_D, W_P, W_S, W_SLIP
from eeso.model import plant_rhs
from eeso.plants.base import LoopPlant


@jitable
def rk4_step(state, tau, dv, dw, h, robot):  # type: ignore[no-untyped-def]
    """One classical RK4 step of the plant with torque held; ``d`` at ``t, t + h/2, t + h``.

    ``state`` is ``(x, y, phi, v, w)``, ``tau`` the wheels' torques ``(tau_r, tau_l)``,
    ``dv`` and ``dw`` the disturbances at the three stage times, ``robot`` ``(m, j, r, R)``;
    returns the state after the step.
    """
    x, y, phi, v, w = state
    tr, tl = tau
    dv0, dv1, dv2 = dv
    dw0, dw1, dw2 = dw
    hh = 0.5 * h
    a = plant_rhs(x, y, phi, v, w, tr, tl, dv0, dw0, robot)
    b = plant_rhs(
        x + hh * a[0], y + hh * a[1], phi + hh * a[2], v + hh * a[3], w + hh * a[4],
        tr, tl, dv1, dw1, robot,
    )  # fmt: skip
    c = plant_rhs(
        x + hh * b[0], y + hh * b[1], phi + hh * b[2], v + hh * b[3], w + hh * b[4],
        tr, tl, dv1, dw1, robot,
    )  # fmt: skip
    d = plant_rhs(
        x + h * c[0], y + h * c[1], phi + h * c[2], v + h * c[3], w + h * c[4],
        tr, tl, dv2, dw2, robot,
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
def rigid_step(W, i, h):  # type: ignore[no-untyped-def]
    """One RK4 step of length ``h`` of the rigid plant with the held torque."""
    p = W_P + P_ROBOT
    s = W_S
    x, y, phi, v, w = rk4_step(
        (W[s, i], W[s + 1, i], W[s + 2, i], W[s + 3, i], W[s + 4, i]),
        (W[s + S_TAU, i] * W[W_SLIP, i], W[s + S_TAU + 1, i] * W[W_SLIP + 1, i]),
        (W[W_D, i], W[W_D + 1, i], W[W_D + 2, i]), (W[W_D + 3, i], W[W_D + 4, i], W[W_D + 5, i]),
        h, (W[p, i], W[p + 1, i], W[p + 2, i], W[p + 3, i]),
    )  # fmt: skip
    W[s, i] = x
    W[s + 1, i] = y
    W[s + 2, i] = phi
    W[s + 3, i] = v
    W[s + 4, i] = w


@jitable
def rigid_torque(W, i):  # type: ignore[no-untyped-def]
    """The held torque: the rigid plant's wheels get what the controller holds."""
    return W[W_S + S_TAU, i], W[W_S + S_TAU + 1, i]


RIGID = LoopPlant(
    "ideal", rigid_step, rigid_torque, doc="the paper's model: rigid body, torques as held, RK4"
)

__all__ = ["RIGID", "rigid_step", "rigid_torque", "rk4_step"]
