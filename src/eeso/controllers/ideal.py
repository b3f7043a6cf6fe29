"""``ideal``: exact feedback linearisation with the true state, ``D`` and robot (a lower bound).

``U = r'' - k_p (p - r) - k_d (p' - r') - D`` with the true ``p, p'`` and lumped disturbance
``D``, ``tau = Pi(phi)^-1 U`` with the plant's own parameters. No real loop has these: it
is the floor the output-feedback methods are measured against.
"""

from __future__ import annotations

from eeso._jit import jitable
from eeso._rows import P_KD, P_KP, P_MODEL, W_D, W_P, W_REF, W_S
from eeso.controllers.base import tracking_law
from eeso.controllers.family import Law, Method, register_method
from eeso.model import apply_pi_inverse, heading_point, heading_velocity, lumped_disturbance


@jitable
def ideal_control(state, d, ref, kp, kd, robot, l):  # type: ignore[no-untyped-def]
    """Exact feedback linearisation with the true state, ``D`` and plant parameters.

    ``state = (x, y, phi, v, w)``, ``d = (d_v, d_w)``, ``ref`` the reference sample (6),
    ``robot = (m, j, r, R)``.
    """
    x, y, phi, v, w = state
    dv, dw = d
    rx, ry, rdx, rdy, rddx, rddy = ref
    m, j, r, R = robot
    px, py = heading_point(x, y, phi, l)
    dpx, dpy = heading_velocity(phi, v, w, l)
    dx, dy = lumped_disturbance(phi, v, w, dv, dw, l)
    ux = tracking_law(px - rx, dpx - rdx, dx, rddx, kp, kd)
    uy = tracking_law(py - ry, dpy - rdy, dy, rddy, kp, kd)
    tr, tl = apply_pi_inverse(phi, ux, uy, m, j, r, R, l)
    return ux, uy, tr, tl


@jitable
def ideal_law(W, i, ex, ey, mphi, z0, z1, z2, z3, z4, z5):  # type: ignore[no-untyped-def]
    """`ideal_control` on the true state and disturbance."""
    p, s, r = W_P, W_S, W_REF
    return ideal_control(
        (W[s, i], W[s + 1, i], W[s + 2, i], W[s + 3, i], W[s + 4, i]), (W[W_D, i], W[W_D + 3, i]),
        (W[r, i], W[r + 1, i], W[r + 2, i], W[r + 3, i], W[r + 4, i], W[r + 5, i]),
        W[p + P_KP, i], W[p + P_KD, i], (W[p, i], W[p + 1, i], W[p + 2, i], W[p + 3, i]),
        W[p + P_MODEL + 4, i],
    )  # fmt: skip


IDEAL = register_method(
    Method(
        "ideal", None, 0.0, Law("ideal", ideal_law),
        summary="exact feedback linearisation with the true state and D (a lower bound)",
        source="a lower bound", embeddable=False,
    )
)  # fmt: skip

__all__ = ["IDEAL", "ideal_control", "ideal_law"]
