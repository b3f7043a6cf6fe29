"""``pid``: a PID on the measured heading point with reference feed-forward (no observer).

Per axis, at each sample, in this order (``e_prev = e`` at the first sample)::

    d = (T_f d + (e - e_prev)) / (T_f + Ts)        filtered derivative of e
    U = r'' - k_p e - k_i I - k_d d,                tau = Pi(phi)^-1 U
    I = I + Ts e     unless this sample's torque was limited (anti-windup by clamping)

with ``k_p``, ``k_d`` the scenario's ``controller.kp``, ``controller.kd``. It is what most
people try first: the integral removes a constant disturbance, not a time-varying one.
"""

from __future__ import annotations

import numpy as np

from eeso._jit import jitable
from eeso._rows import P_KD, P_KP, P_TS, W_P, W_REF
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
from eeso.model import apply_pi_inverse
from eeso.observers.family import Param

PARAMS = (
    Param("controller.ki", 200.0, "1/s^3", 0.0, 1e9, False, doc="integral gain k_i"),
    Param("controller.derivative_filter", 0.01, "s", 0.0, 10.0, False, doc="filter T_f"),
)
# law state rows: filtered derivative (x, y), previous error (x, y), integral (x, y)
D, E_PREV, INTEGRAL = 0, 2, 4


@jitable
def pid_start(W, i, ex, ey):  # type: ignore[no-untyped-def]
    """``e_prev = e``, ``d = I = 0`` at the first sample."""
    s = LAW_S
    W[s + D, i] = 0.0 * ex
    W[s + D + 1, i] = 0.0 * ey
    W[s + E_PREV, i] = ex
    W[s + E_PREV + 1, i] = ey
    W[s + INTEGRAL, i] = 0.0 * ex
    W[s + INTEGRAL + 1, i] = 0.0 * ey


@jitable
def pid_control(W, i, ex, ey, mphi, z0, z1, z2, z3, z4, z5):  # type: ignore[no-untyped-def]
    """The filtered derivative, then ``U`` and ``tau`` (see the module docstring)."""
    s = LAW_S
    ts, tf = W[W_P + P_TS, i], law_param(W, 1, i)
    kp, kd, ki = W[W_P + P_KP, i], W[W_P + P_KD, i], law_param(W, 0, i)
    dx = (tf * law_state(W, D, i) + (ex - law_state(W, E_PREV, i))) / (tf + ts)
    dy = (tf * law_state(W, D + 1, i) + (ey - law_state(W, E_PREV + 1, i))) / (tf + ts)
    W[s + D, i] = dx
    W[s + D + 1, i] = dy
    ux = W[W_REF + 4, i] - kp * ex - ki * law_state(W, INTEGRAL, i) - kd * dx
    uy = W[W_REF + 5, i] - kp * ey - ki * law_state(W, INTEGRAL + 1, i) - kd * dy
    nm, nj, nr, nR, nl = nominal(W, i)
    tr, tl = apply_pi_inverse(mphi, ux, uy, nm, nj, nr, nR, nl)
    return ux, uy, tr, tl


@jitable
def pid_after(W, i, ex, ey, trc, tlc, tr, tl):  # type: ignore[no-untyped-def]
    """``e_prev = e``; the integral grows unless the torque was limited."""
    s = LAW_S
    free = 1.0 * (np.abs(trc - tr) + np.abs(tlc - tl) <= 0.0)  # neither wheel was limited
    ts = W[W_P + P_TS, i]
    W[s + E_PREV, i] = ex
    W[s + E_PREV + 1, i] = ey
    W[s + INTEGRAL, i] = law_state(W, INTEGRAL, i) + free * (ts * ex)
    W[s + INTEGRAL + 1, i] = law_state(W, INTEGRAL + 1, i) + free * (ts * ey)


def pid_rows(settings):  # type: ignore[no-untyped-def]
    """Rows: ``k_i, T_f``."""
    return param_rows(settings, PARAMS)


PID = register_method(
    Method(
        "pid", None, 1.0,
        Law("pid", pid_control, pid_start, pid_after, pid_rows, PARAMS, n_states=6),
        summary="PID on the measured heading point with r'' feed-forward, no observer",
        source="the usual first attempt", linear=False,
    )
)  # fmt: skip

__all__ = ["PARAMS", "PID", "pid_after", "pid_control", "pid_start"]
