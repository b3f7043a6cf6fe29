"""The wheeled mobile robot: kinematics, dynamics, heading point and ``Pi`` (SPEC §1).

All kernels are elementwise: every argument may be a float or an array with a
leading batch axis, and the same functions are compiled unchanged by the
compiled backends. State ``s = (x, y, phi, v, w)``, wheel torques
``tau = (tau_r, tau_l)``, acceleration-level disturbances ``d = (d_v, d_w)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from eeso._jit import jitable
from eeso._types import ArrayLike


@dataclass(frozen=True)
class RobotParams:
    """Physical parameters of the robot (paper §2.1).

    Parameters
    ----------
    m : mass [kg]
    j : yaw moment of inertia [kg m^2]
    r : wheel radius [m]
    R : half of the track width (the paper's tread is ``2R``) [m]
    l : look-ahead distance of the heading point [m]; ``l = 0`` makes ``Pi`` singular.

    Fields may be floats or arrays with a batch axis (one value per robot).

    Examples
    --------
    >>> RobotParams(m=10.0, j=0.5, r=0.05, R=0.25, l=1.0).l
    1.0
    """

    m: ArrayLike = 10.0
    j: ArrayLike = 0.5
    r: ArrayLike = 0.05
    R: ArrayLike = 0.25
    l: ArrayLike = 1.0

    def __post_init__(self) -> None:
        for name in ("m", "j", "r", "R", "l"):
            value = np.asarray(getattr(self, name), dtype=float)
            if not np.all(np.isfinite(value)) or np.any(value <= 0.0):
                hint = " (l = 0 makes Pi singular)" if name == "l" else ""
                raise ValueError(f"robot.{name} must be finite and > 0{hint}; got {value}")


@jitable
def plant_rhs(x, y, phi, v, w, tau_r, tau_l, d_v, d_w, m, j, r, R):  # type: ignore[no-untyped-def]
    """Right-hand side of the kinematics (eq. 1) and dynamics (eq. 4).

    Returns ``(x', y', phi', v', w')``.

    Examples
    --------
    >>> plant_rhs(0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0, 0.0, 10.0, 0.5, 0.05, 0.25)[3]
    4.0
    """
    c = np.cos(phi)
    s = np.sin(phi)
    return (
        v * c,
        v * s,
        w,
        (tau_r + tau_l) / (m * r) + d_v,
        R * (tau_r - tau_l) / (j * r) + d_w,
    )


@jitable
def heading_point(x, y, phi, l):  # type: ignore[no-untyped-def]
    """Heading point ``p = (x + l cos phi, y + l sin phi)`` (eq. 5)."""
    return x + l * np.cos(phi), y + l * np.sin(phi)


@jitable
def heading_velocity(phi, v, w, l):  # type: ignore[no-untyped-def]
    """Heading-point velocity ``p'``."""
    c = np.cos(phi)
    s = np.sin(phi)
    return v * c - l * w * s, v * s + l * w * c


@jitable
def pi_matrix(phi, m, j, r, R, l):  # type: ignore[no-untyped-def]
    """Entries ``(a11, a12, a21, a22)`` of ``Pi(phi)`` (eq. 8), ``p'' = Pi tau + D``."""
    a = np.cos(phi) / (m * r)
    b = np.sin(phi) / (m * r)
    c = l * R * np.cos(phi) / (j * r)
    d = l * R * np.sin(phi) / (j * r)
    return a - d, a + d, b + c, b - c


@jitable
def apply_pi(phi, tau_r, tau_l, m, j, r, R, l):  # type: ignore[no-untyped-def]
    """``U = Pi(phi) tau`` (eq. 9)."""
    a11, a12, a21, a22 = pi_matrix(phi, m, j, r, R, l)
    return a11 * tau_r + a12 * tau_l, a21 * tau_r + a22 * tau_l


@jitable
def apply_pi_inverse(phi, ux, uy, m, j, r, R, l):  # type: ignore[no-untyped-def]
    """Torque map ``tau = Pi(phi)^-1 U`` (eq. 33) in closed form.

    ``U`` split into its component along the heading (``u_f``) and across it
    (``u_n``): ``tau_{r,l} = m r u_f / 2 +- j r u_n / (2 l R)``.
    """
    c = np.cos(phi)
    s = np.sin(phi)
    u_f = c * ux + s * uy
    u_n = c * uy - s * ux
    common = 0.5 * m * r * u_f
    diff = 0.5 * j * r * u_n / (l * R)
    return common + diff, common - diff


@jitable
def lumped_disturbance(phi, v, w, d_v, d_w, l):  # type: ignore[no-untyped-def]
    """True lumped disturbance ``D`` of ``p'' = Pi tau + D`` (SPEC §1, paper eq. 7 corrected)."""
    c = np.cos(phi)
    s = np.sin(phi)
    return (
        -v * w * s - l * w * w * c + d_v * c - l * d_w * s,
        v * w * c - l * w * w * s + d_v * s + l * d_w * c,
    )


@jitable
def wrap_angle(a):  # type: ignore[no-untyped-def]
    """Wrap an angle to ``(-pi, pi]``."""
    return np.pi - np.mod(np.pi - a, 2.0 * np.pi)
