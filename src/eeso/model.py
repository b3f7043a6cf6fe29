"""The wheeled mobile robot: kinematics, dynamics, heading point and ``Pi`` (paper §2.1; docs/reference/contracts.md).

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

    Every field may be a float or an array with a batch axis (one value per robot).

    Parameters
    ----------
    m : float or ndarray, default 10.0
        Mass [kg].
    j : float or ndarray, default 0.5
        Yaw moment of inertia [kg m^2].
    r : float or ndarray, default 0.05
        Wheel radius [m].
    R : float or ndarray, default 0.25
        Half of the track width (the paper's tread is ``2R``) [m].
    l : float or ndarray, default 1.0
        Look-ahead distance of the heading point [m]; ``l = 0`` makes ``Pi`` singular.

    Raises
    ------
    ValueError
        If a field is not finite and positive (the message names it).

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
def plant_rhs(x, y, phi, v, w, tau_r, tau_l, d_v, d_w, robot):  # type: ignore[no-untyped-def]
    """Right-hand side of the kinematics (eq. 1) and dynamics (eq. 4).

    Parameters
    ----------
    x, y, phi, v, w : float or ndarray
        State: position [m], heading [rad], forward speed [m/s], yaw rate [rad/s].
    tau_r, tau_l : float or ndarray
        Right and left wheel torques [N m].
    d_v, d_w : float or ndarray
        Acceleration-level disturbances on ``v`` [m/s^2] and ``w`` [rad/s^2].
    robot : tuple of float or ndarray
        Robot parameters ``(m, j, r, R)`` (see :class:`RobotParams`).

    Returns
    -------
    tuple of float or ndarray
        ``(x', y', phi', v', w')``.

    Examples
    --------
    >>> plant_rhs(0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0, 0.0, (10.0, 0.5, 0.05, 0.25))[3]
    4.0
    """
    m, j, r, R = robot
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
    """Heading point ``p = (x + l cos phi, y + l sin phi)`` (eq. 5).

    Parameters
    ----------
    x, y : float or ndarray
        Body position [m].
    phi : float or ndarray
        Heading [rad].
    l : float or ndarray
        Look-ahead distance [m].

    Returns
    -------
    tuple of float or ndarray
        ``(p_x, p_y)`` [m].

    Examples
    --------
    >>> heading_point(1.0, 2.0, 0.0, 0.5)
    (np.float64(1.5), np.float64(2.0))
    """
    return x + l * np.cos(phi), y + l * np.sin(phi)


@jitable
def heading_velocity(phi, v, w, l):  # type: ignore[no-untyped-def]
    """Heading-point velocity ``p' = (v cos phi - l w sin phi, v sin phi + l w cos phi)``.

    Parameters
    ----------
    phi : float or ndarray
        Heading [rad].
    v, w : float or ndarray
        Forward speed [m/s] and yaw rate [rad/s].
    l : float or ndarray
        Look-ahead distance [m].

    Returns
    -------
    tuple of float or ndarray
        ``(p_x', p_y')`` [m/s].

    Examples
    --------
    Turning on the spot, the heading point moves sideways at ``l w``:

    >>> heading_velocity(0.0, 0.0, 2.0, 0.5)
    (np.float64(0.0), np.float64(1.0))
    """
    c = np.cos(phi)
    s = np.sin(phi)
    return v * c - l * w * s, v * s + l * w * c


@jitable
def pi_matrix(phi, m, j, r, R, l):  # type: ignore[no-untyped-def]
    """Entries ``(a11, a12, a21, a22)`` of ``Pi(phi)`` (eq. 8), ``p'' = Pi tau + D``.

    Parameters
    ----------
    phi : float or ndarray
        Heading [rad].
    m, j, r, R, l : float or ndarray
        Robot parameters (see :class:`RobotParams`).

    Returns
    -------
    tuple of float or ndarray
        ``(a11, a12, a21, a22)``, row by row; ``det Pi = -2 l R / (m j r^2)``.

    Examples
    --------
    >>> a11, a12, a21, a22 = pi_matrix(0.0, 10.0, 0.5, 0.05, 0.25, 1.0)
    >>> round(float(a11 * a22 - a12 * a21), 9), round(-2 * 1.0 * 0.25 / (10.0 * 0.5 * 0.05**2), 9)
    (-40.0, -40.0)
    """
    a = np.cos(phi) / (m * r)
    b = np.sin(phi) / (m * r)
    c = l * R * np.cos(phi) / (j * r)
    d = l * R * np.sin(phi) / (j * r)
    return a - d, a + d, b + c, b - c


@jitable
def apply_pi(phi, tau_r, tau_l, m, j, r, R, l):  # type: ignore[no-untyped-def]
    """``U = Pi(phi) tau`` (eq. 9): the heading-point acceleration the torques give.

    Parameters
    ----------
    phi : float or ndarray
        Heading [rad].
    tau_r, tau_l : float or ndarray
        Wheel torques [N m].
    m, j, r, R, l : float or ndarray
        Robot parameters (see :class:`RobotParams`).

    Returns
    -------
    tuple of float or ndarray
        ``(U_x, U_y)`` [m/s^2].
    """
    a11, a12, a21, a22 = pi_matrix(phi, m, j, r, R, l)
    return a11 * tau_r + a12 * tau_l, a21 * tau_r + a22 * tau_l


@jitable
def apply_pi_inverse(phi, ux, uy, m, j, r, R, l):  # type: ignore[no-untyped-def]
    """Torque map ``tau = Pi(phi)^-1 U`` (eq. 33) in closed form.

    ``U`` split into its component along the heading (``u_f``) and across it
    (``u_n``): ``tau_{r,l} = m r u_f / 2 +- j r u_n / (2 l R)``.

    Parameters
    ----------
    phi : float or ndarray
        Heading [rad].
    ux, uy : float or ndarray
        Desired heading-point acceleration ``U`` [m/s^2].
    m, j, r, R, l : float or ndarray
        Robot parameters (see :class:`RobotParams`).

    Returns
    -------
    tuple of float or ndarray
        ``(tau_r, tau_l)`` [N m].

    Examples
    --------
    Straight ahead, both wheels push equally: ``tau = m r U_x / 2``.

    >>> apply_pi_inverse(0.0, 2.0, 0.0, 10.0, 0.5, 0.05, 0.25, 1.0)
    (np.float64(0.5), np.float64(0.5))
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
    """True lumped disturbance ``D`` of ``p'' = Pi tau + D`` (paper eq. 7, corrected: docs/reference/contracts.md).

    Parameters
    ----------
    phi : float or ndarray
        Heading [rad].
    v, w : float or ndarray
        Forward speed [m/s] and yaw rate [rad/s].
    d_v, d_w : float or ndarray
        Acceleration-level disturbances [m/s^2], [rad/s^2].
    l : float or ndarray
        Look-ahead distance [m].

    Returns
    -------
    tuple of float or ndarray
        ``(D_x, D_y)`` [m/s^2].

    Examples
    --------
    At rest, facing x, ``D = (d_v, l d_w)``:

    >>> lumped_disturbance(0.0, 0.0, 0.0, 1.5, -1.5, 1.0)
    (np.float64(1.5), np.float64(-1.5))
    """
    c = np.cos(phi)
    s = np.sin(phi)
    return (
        -v * w * s - l * w * w * c + d_v * c - l * d_w * s,
        v * w * c - l * w * w * s + d_v * s + l * d_w * c,
    )


@jitable
def wrap_angle(a):  # type: ignore[no-untyped-def]
    """Wrap an angle to ``(-pi, pi]``.

    Parameters
    ----------
    a : float or ndarray
        Angle [rad].

    Returns
    -------
    float or ndarray
        ``a + 2 pi k`` in ``(-pi, pi]``.

    Examples
    --------
    >>> float(wrap_angle(3 * np.pi / 2)), float(wrap_angle(np.pi))
    (-1.5707963267948966, 3.141592653589793)
    """
    return np.pi - np.mod(np.pi - a, 2.0 * np.pi)
