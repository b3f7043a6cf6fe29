"""``kinematic``: a look-ahead kinematic law with wheel-speed PI loops (the ROS diff-drive way).

The outer loop asks the heading point for the velocity ``r' - k e`` and inverts the
kinematics ``p' = Lambda(phi) (v, w)``, ``Lambda = [[cos, -l sin], [sin, l cos]]``::

    (v_c, w_c) = Lambda(phi_meas)^-1 (r' - k e)
    omega_c = ((v_c + R w_c) / r, (v_c - R w_c) / r)            (nominal R, r)

Each wheel's PI loop tracks its commanded speed from the measured wheel speed
``omega = ((v + R w) / r, (v - R w) / r)`` (encoders: true state, true ``R, r``)::

    err = omega_c - omega,   tau = K_p err + K_i I,   then   I = I + Ts err

No observer and no dynamics model: disturbances are fought only by the wheel loops.
Source: e.g. R. Siegwart, I. Nourbakhsh, *Introduction to Autonomous Mobile Robots*.
"""

from __future__ import annotations

import numpy as np

from eeso._jit import jitable
from eeso._rows import P_ROBOT, P_TS, W_P, W_REF, W_S
from eeso.controllers.family import (
    LAW_S,
    Law,
    Method,
    law_param,
    law_state,
    param_rows,
    register_method,
)
from eeso.controllers.tracking import nominal
from eeso.model import apply_pi
from eeso.observers.family import Param

PARAMS = (
    Param("controller.kinematic.k", 2.0, "1/s", 0.0, 1e4, doc="outer-loop gain k"),
    Param("controller.kinematic.wheel_kp", 0.5, "N m s", 0.0, 1e6, False, doc="wheel PI K_p"),
    Param("controller.kinematic.wheel_ki", 5.0, "N m", 0.0, 1e8, False, doc="wheel PI K_i"),
)
# law state rows: the wheel integrals (right, left), this sample's speed errors (right, left)
INTEGRAL, ERROR = 0, 2


@jitable
def kinematic_control(W, i, ex, ey, mphi, z0, z1, z2, z3, z4, z5):  # type: ignore[no-untyped-def]
    """Outer kinematic loop, then the wheel PI loops (see the module docstring)."""
    k = law_param(W, 0, i)
    kp, ki = law_param(W, 1, i), law_param(W, 2, i)
    nm, nj, nr, nR, nl = nominal(W, i)
    ax = W[W_REF + 2, i] - k * ex
    ay = W[W_REF + 3, i] - k * ey
    c, s = np.cos(mphi), np.sin(mphi)
    vc = c * ax + s * ay
    wc = (c * ay - s * ax) / nl
    r, R = W[W_P + P_ROBOT + 2, i], W[W_P + P_ROBOT + 3, i]
    v, w = W[W_S + 3, i], W[W_S + 4, i]
    err_r = (vc + nR * wc) / nr - (v + R * w) / r
    err_l = (vc - nR * wc) / nr - (v - R * w) / r
    st = LAW_S
    W[st + ERROR, i] = err_r
    W[st + ERROR + 1, i] = err_l
    tr = kp * err_r + ki * law_state(W, INTEGRAL, i)
    tl = kp * err_l + ki * law_state(W, INTEGRAL + 1, i)
    ux, uy = apply_pi(mphi, tr, tl, nm, nj, nr, nR, nl)  # the acceleration it asks for
    return ux, uy, tr, tl


@jitable
def kinematic_after(W, i, ex, ey, trc, tlc, tr, tl):  # type: ignore[no-untyped-def]
    """``I = I + Ts err`` per wheel."""
    st = LAW_S
    ts = W[W_P + P_TS, i]
    W[st + INTEGRAL, i] = law_state(W, INTEGRAL, i) + ts * law_state(W, ERROR, i)
    W[st + INTEGRAL + 1, i] = law_state(W, INTEGRAL + 1, i) + ts * law_state(W, ERROR + 1, i)


def kinematic_rows(settings):  # type: ignore[no-untyped-def]
    """Rows: ``k, K_p, K_i``."""
    return param_rows(settings, PARAMS)


KINEMATIC = register_method(
    Method(
        "kinematic", None, 1.0,
        Law("kinematic", kinematic_control, after=kinematic_after, rows=kinematic_rows,
            params=PARAMS, n_states=4),
        summary="look-ahead kinematic law with wheel-speed PI loops (the ROS diff-drive way)",
        source="e.g. Siegwart, Nourbakhsh, Introduction to Autonomous Mobile Robots",
        linear=False, measures_wheel_speeds=True,
    )
)  # fmt: skip

__all__ = ["KINEMATIC", "PARAMS", "kinematic_after", "kinematic_control"]
