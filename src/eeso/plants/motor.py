"""The motor-driven plant: the rigid robot whose wheel torques come from DC drives.

State ``(x, y, phi, v, w, a_r, a_l)``, ``a`` the torques the drives produce (zero at the
start). Per wheel, with the command ``c`` the controller holds (after its actuator limits)
and the wheel speed ``omega`` (``(v + R w) / r`` right, ``(v - R w) / r`` left):

- the drive can produce at most ``hi = k (V - k omega) / R_a`` and at least
  ``lo = k (-V - k omega) / R_a`` (supply voltage ``V`` against the back-EMF ``k omega``);
- it follows the command clipped to that envelope with the lag ``T_a``:
  ``a' = (min(max(c, lo), hi) - a) / T_a`` (``T_a = 0``: ``a`` is the clipped command);
- the wheel gets ``tau = a - b omega - tau_c tanh(omega / omega_s)`` (viscous and smoothed
  Coulomb friction), times the slip factor, in the rigid robot's ``v'`` and ``w'``.

Integrated with classical RK4 over the plant step, the command held, ``d_v, d_w`` at the
same stage times as the rigid plant. The controller is not told: its model stays the
rigid robot's. With ``lag``, ``viscous`` and ``coulomb`` at 0 and a supply voltage the
torques never reach, every step is the rigid plant's to the last bit.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from eeso._jit import jitable
from eeso._rows import P_ROBOT, S_TAU, W_D, W_P, W_PLANT_P, W_PLANT_S, W_S, W_SLIP
from eeso._types import FloatArray
from eeso.model import plant_rhs
from eeso.observers.family import Param
from eeso.plants.base import LoopPlant, stack_rows

PARAMS = (
    Param("plant.torque_constant", 0.25, "N m/A", 0.0, 100.0,
          doc="drive torque constant k (also its back-EMF constant, V s/rad)"),
    Param("plant.resistance", 0.4, "ohm", 0.0, 1e3, doc="armature resistance R_a"),
    Param("plant.voltage", 48.0, "V", 0.0, 1e6, doc="supply voltage V"),
    Param("plant.lag", 0.005, "s", 0.0, 10.0, low_open=False,
          doc="drive torque lag T_a (0: no lag)"),
    Param("plant.viscous", 0.02, "N m s/rad", 0.0, 1e3, low_open=False,
          doc="viscous wheel friction b"),
    Param("plant.coulomb", 0.1, "N m", 0.0, 1e3, low_open=False,
          doc="Coulomb wheel friction tau_c"),
    Param("plant.coulomb_speed", 0.1, "rad/s", 0.0, 1e3,
          doc="wheel speed omega_s over which Coulomb friction turns (tanh)"),
)  # fmt: skip

# exp(x) for x in [-80, 0]: fdlibm's reduction by ln 2 and its polynomial
_LN2_HI, _LN2_LO, _INV_LN2 = (
    6.93147180369123816490e-01,
    1.90821492927058770002e-10,
    1.4426950408889634,
)
_P1, _P2, _P3 = 1.66666666666666019037e-01, -2.77777777770155933842e-03, 6.61375632143793436117e-05
_P4, _P5 = -1.65339022054652515390e-06, 4.13813679705723846039e-08
_HALVINGS = tuple((float(b), 2.0**-b) for b in (64, 32, 16, 8, 4, 2, 1))


@jitable
def _exp_neg(a):  # type: ignore[no-untyped-def]
    """``exp(-a)`` for ``0 <= a <= 80`` without library calls (branch-free)."""
    y = -a
    n = np.floor(y * _INV_LN2 + 0.5)  # y = n ln2 + r, |r| <= ln2 / 2
    hi = y - n * _LN2_HI
    lo = n * _LN2_LO
    r = hi - lo
    t = r * r
    c = r - t * (_P1 + t * (_P2 + t * (_P3 + t * (_P4 + t * _P5))))
    e = 1.0 - ((lo - (r * c) / (2.0 - c)) - hi)
    m = -n  # 0 .. 116: e times 2^-m, exactly, one power of two at a time
    for bit, scale in _HALVINGS:
        on = m >= bit
        e = e * np.where(on, scale, 1.0)
        m = m - np.where(on, bit, 0.0)
    return e


@jitable
def smooth_tanh(x):  # type: ignore[no-untyped-def]
    """``tanh x`` without library calls, within 3e-16 of ``np.tanh`` (absolute).

    Examples
    --------
    >>> abs(float(smooth_tanh(0.7)) - float(np.tanh(0.7))) < 3e-16
    True
    """
    e = _exp_neg(np.minimum(2.0 * np.abs(x), 80.0))
    t = (1.0 - e) / (1.0 + e)
    return np.where(x < 0.0, -t, t)


@jitable
def drives(W, i, v, w, a_r, a_l):  # type: ignore[no-untyped-def]
    """The wheel torques (before slip) and the drives' ``a'`` at ``v, w, a``: ``(tau_r, tau_l, a_r', a_l')``."""
    q = W_P + P_ROBOT
    p = W_PLANT_P
    r, R = W[q + 2, i], W[q + 3, i]
    k, ra, volt, inv_lag, no_lag = W[p, i], W[p + 1, i], W[p + 2, i], W[p + 3, i], W[p + 4, i]
    b, tc, inv_os = W[p + 5, i], W[p + 6, i], W[p + 7, i]
    om_r = (v + R * w) / r
    om_l = (v - R * w) / r
    c_r = np.minimum(
        np.maximum(W[W_S + S_TAU, i], k * (-volt - k * om_r) / ra), k * (volt - k * om_r) / ra
    )
    c_l = np.minimum(
        np.maximum(W[W_S + S_TAU + 1, i], k * (-volt - k * om_l) / ra), k * (volt - k * om_l) / ra
    )
    lagless = no_lag > 0.5
    e_r = np.where(lagless, c_r, a_r)
    e_l = np.where(lagless, c_l, a_l)
    tau_r = e_r - b * om_r - tc * smooth_tanh(om_r * inv_os)
    tau_l = e_l - b * om_l - tc * smooth_tanh(om_l * inv_os)
    return tau_r, tau_l, (c_r - a_r) * inv_lag, (c_l - a_l) * inv_lag


@jitable
def motor_rhs(W, i, s, dv, dw):  # type: ignore[no-untyped-def]
    """The derivative of the state ``s = (x, y, phi, v, w, a_r, a_l)`` with ``d_v, d_w``."""
    q = W_P + P_ROBOT
    tr, tl, da_r, da_l = drives(W, i, s[3], s[4], s[5], s[6])
    d = plant_rhs(
        s[0], s[1], s[2], s[3], s[4], tr * W[W_SLIP, i], tl * W[W_SLIP + 1, i], dv, dw,
        (W[q, i], W[q + 1, i], W[q + 2, i], W[q + 3, i]),
    )  # fmt: skip
    return d[0], d[1], d[2], d[3], d[4], da_r, da_l


@jitable
def _along(s, h, d):  # type: ignore[no-untyped-def]
    """``s + h d`` for the 7 states."""
    return (
        s[0] + h * d[0], s[1] + h * d[1], s[2] + h * d[2], s[3] + h * d[3], s[4] + h * d[4],
        s[5] + h * d[5], s[6] + h * d[6],
    )  # fmt: skip


@jitable
def motor_step(W, i, h):  # type: ignore[no-untyped-def]
    """One RK4 step of length ``h`` of the motor-driven plant with the held command."""
    s, e = W_S, W_PLANT_S
    x = (W[s, i], W[s + 1, i], W[s + 2, i], W[s + 3, i], W[s + 4, i], W[e, i], W[e + 1, i])
    hh = 0.5 * h
    a = motor_rhs(W, i, x, W[W_D, i], W[W_D + 3, i])
    b = motor_rhs(W, i, _along(x, hh, a), W[W_D + 1, i], W[W_D + 4, i])
    c = motor_rhs(W, i, _along(x, hh, b), W[W_D + 1, i], W[W_D + 4, i])
    d = motor_rhs(W, i, _along(x, h, c), W[W_D + 2, i], W[W_D + 5, i])
    h6 = h / 6.0
    W[s, i] = x[0] + h6 * (a[0] + 2.0 * (b[0] + c[0]) + d[0])
    W[s + 1, i] = x[1] + h6 * (a[1] + 2.0 * (b[1] + c[1]) + d[1])
    W[s + 2, i] = x[2] + h6 * (a[2] + 2.0 * (b[2] + c[2]) + d[2])
    W[s + 3, i] = x[3] + h6 * (a[3] + 2.0 * (b[3] + c[3]) + d[3])
    W[s + 4, i] = x[4] + h6 * (a[4] + 2.0 * (b[4] + c[4]) + d[4])
    W[e, i] = x[5] + h6 * (a[5] + 2.0 * (b[5] + c[5]) + d[5])
    W[e + 1, i] = x[6] + h6 * (a[6] + 2.0 * (b[6] + c[6]) + d[6])


@jitable
def motor_torque(W, i):  # type: ignore[no-untyped-def]
    """The torques the drives deliver to the wheels now (before slip)."""
    e = W_PLANT_S
    tr, tl, _, _ = drives(W, i, W[W_S + 3, i], W[W_S + 4, i], W[e, i], W[e + 1, i])
    return tr, tl


def motor_rows(settings: Mapping[str, Any]) -> FloatArray:
    """``k, R_a, V, 1/T_a (0 without lag), no-lag flag, b, tau_c, 1/omega_s`` as rows."""
    v = {p.key.split(".")[-1]: np.asarray(settings[p.key], dtype=float) for p in PARAMS}
    lag = v["lag"]
    inv_lag = np.where(lag > 0.0, 1.0 / np.where(lag > 0.0, lag, 1.0), 0.0)
    values = (
        v["torque_constant"], v["resistance"], v["voltage"], inv_lag, 1.0 * (lag <= 0.0),
        v["viscous"], v["coulomb"], 1.0 / v["coulomb_speed"],
    )  # fmt: skip
    return stack_rows(list(values))


MOTOR = LoopPlant(
    "motor", motor_step, motor_torque, states=("a_r", "a_l"), params=PARAMS, rows=motor_rows,
    doc="the rigid robot driven by DC motors: voltage envelope, torque lag, wheel friction",
    n_rows=8,  # k, R_a, V, 1/T_a, the no-lag flag, b, tau_c, 1/omega_s
)  # fmt: skip

__all__ = ["MOTOR", "PARAMS", "drives", "motor_rhs", "motor_step", "motor_torque", "smooth_tanh"]
