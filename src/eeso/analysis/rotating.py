"""The sampled loop linearised about a circle or a line, in the frame that turns with it.

On a reference of constant speed ``S`` and turn rate ``Omega`` write every planar vector in
the frame of the reference's direction ``psi(t)`` (``x~ = Rot(-psi) x``) and let
``theta~ = theta - theta*`` be the body's heading error from its steady value
(``theta = psi - phi``, ``sin theta* = l Omega / S``). With ``v = Rot(-psi) e'`` the heading
point's error obeys, between samples, exactly up to the second-order remainders ``rho``
(``docs/certificate.md``),

    e~'     = v - Omega J e~
    v'      = U~_k + S j eps_lin + f~(t) + rho_v          eps_lin = (S cos theta* theta~ + n*.v) / l
    theta~' = -eps_lin - rho_theta                         n* = (sin theta*, cos theta*), j = (0, 1)

where ``U~_k`` is the held law (the body turns with the frame, so the held torque is
constant in it) and ``f~ = Rot(-theta*) (d_v, l d_w)`` the disturbance. The observer
(linear, isotropic gains) turns by ``Rot(-Omega Ts)`` per sample in this frame. The state
``X = (e~, v, theta~, z~)`` (11) then follows ``X_{k+1} = Phi X_k + c + inputs``: time
invariant. Its spectral radius is the linearised loop's stability, including the zero
dynamics and the coupling of ``D`` to the state through ``1/l``; ``gain`` (a factor on the
applied torque) and ``delay`` (whole samples of measurement delay) give the margins.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from eeso._types import FloatArray
from eeso.analysis.sampled import block_powers
from eeso.observers import continuous_matrices, discretise, gain_matrix

NODES = 6
_J = np.array([[0.0, -1.0], [1.0, 0.0]])


def _rot(a: float) -> FloatArray:
    return np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])


def scalar_gain(value: object, name: str) -> float:
    """The scalar of an isotropic 2x2 gain; ``ValueError`` when the gain is not ``g I``."""
    m = gain_matrix(value)  # type: ignore[arg-type]
    if not np.allclose(m, m[0, 0] * np.eye(2), rtol=1e-12, atol=0.0):
        raise ValueError(
            f"{name}: the turning-frame analysis needs equal axes (g I); got {m.tolist()}"
        )
    return float(m[0, 0])


@dataclass(frozen=True)
class TurningLoop:
    """``X_{k+1} = Phi X_k + const + sum_ch int B_ch(s) u_ch(t_k + s) ds`` (module docstring).

    ``densities[ch]`` is ``B_ch(s)`` at the Gauss nodes ``s`` (weights ``w``), ``(S, n, m)``;
    ``integrals[ch]`` is ``int_0^s B_ch`` at the same nodes; ``k_row`` maps ``X`` to ``U~``
    (``+ u_ff``, the constant feed-forward); ``const`` is the constant forcing per sample.
    """

    controller: str
    sample_period: float
    phi: FloatArray
    k_row: FloatArray
    u_ff: FloatArray
    const: FloatArray
    nodes: FloatArray
    weights: FloatArray
    densities: dict[str, FloatArray]
    integrals: dict[str, FloatArray]
    totals: dict[str, FloatArray]

    @property
    def spectral_radius(self) -> float:
        """The largest eigenvalue modulus of ``Phi`` (below 1: the sampled loop is stable)."""
        return float(np.abs(np.linalg.eigvals(self.phi)).max())

    @property
    def size(self) -> int:
        """The state dimension of ``Phi``."""
        return int(self.phi.shape[0])


def turning_loop(
    controller: str,
    gains: tuple[object, object, object],
    kp: object,
    kd: object,
    sample_period: float,
    discretisation: str,
    speed: float,
    turn_rate: float,
    l: float,
    reference_forcing: FloatArray | None = None,
    *,
    gain: float = 1.0,
    delay: int = 0,
    channels: bool = True,
) -> TurningLoop:
    """The linearised sampled loop in the turning frame (module docstring).

    ``reference_forcing`` (6, ESOs) is the observer's constant forcing by the reference in
    this frame (:func:`reference_forcing`); ``gain`` multiplies the torque the plant gets
    (the observer is told the commanded one); ``delay`` delays the measured pose by whole
    samples (the law and the observer read it; the applied torque turns by
    ``Omega delay Ts``, the heading it was computed with).

    Examples
    --------
    >>> loop = turning_loop("eeso", (90.0, 2700.0, 27000.0), 103.0, 20.0, 1e-3, "euler",
    ...                     5.0, 1.0, 1.0)
    >>> loop.spectral_radius < 1.0
    True
    """
    ts = float(sample_period)
    s, om = float(speed), float(turn_rate)
    sin_star = l * om / s
    cos_star = math.sqrt(max(1.0 - sin_star * sin_star, 0.0))
    b = [scalar_gain(g, f"beta{i + 1}") for i, g in enumerate(gains)]
    kp_s, kd_s = scalar_gain(kp, "kp"), scalar_gain(kd, "kd")
    # continuous part (e~, v, theta~): 5 states
    eps_row = np.array([0.0, 0.0, sin_star / l, cos_star / l, s * cos_star / l])
    a_c = np.zeros((5, 5))
    a_c[0:2, 0:2] = -om * _J
    a_c[0:2, 2:4] = np.eye(2)
    a_c[3, :] += s * eps_row  # v' += S j eps_lin
    a_c[4, :] -= eps_row
    b_u = np.zeros((5, 2))
    b_u[2:4] = np.eye(2)
    b_rem = np.zeros((5, 3))
    b_rem[2:4, 0:2] = np.eye(2)
    b_rem[4, 2] = -1.0
    e_c = expm(a_c * ts)
    aug = np.zeros((7, 7))
    aug[:5, :5] = a_c
    aug[:5, 5:] = b_u
    gamma = expm(aug * ts)[:5, 5:]
    ad, bd = discretise(*continuous_matrices(*(gain_matrix(x) for x in b)), ts, discretisation)  # type: ignore[arg-type]
    turn6 = np.kron(np.eye(3), _rot(-om * ts))
    n = 11 + 2 * delay
    # the measured e~ is X[0:2] (no delay) or the oldest of the delay line
    meas = np.zeros((2, n))
    if delay:
        meas[:, 11 + 2 * (delay - 1) : 11 + 2 * delay] = np.eye(2)
    else:
        meas[:, 0:2] = np.eye(2)
    k_row = np.zeros((2, n))
    k_row += -kp_s * meas
    k_row[:, 7:9] = -kd_s * np.eye(2)
    k_row[:, 9:11] = -np.eye(2)
    applied = gain * _rot(om * delay * ts)
    phi = np.zeros((n, n))
    phi[0:5, 0:5] = e_c
    phi[0:5] += gamma @ applied @ k_row
    phi[5:11, 5:11] = turn6 @ ad
    phi[5:11] += turn6 @ (bd[:, 0:2] @ k_row + bd[:, 2:4] @ meas)
    for i in range(delay):  # the delay line: d_0 <- e~_k (turned on), d_i <- d_{i-1}
        rows = slice(11 + 2 * i, 13 + 2 * i)
        src = slice(0, 2) if i == 0 else slice(11 + 2 * (i - 1), 11 + 2 * i)
        phi[rows, src] = _rot(-om * ts)
    ff = 1.0 if controller == "eso-ff" else 0.0
    u_ff = ff * np.array([0.0, om * s])
    const = np.zeros(n)
    const[0:5] = gamma @ applied @ u_ff
    const[5:11] = turn6 @ (bd[:, 0:2] @ u_ff)
    if controller != "eeso" and reference_forcing is not None:
        const[5:11] += reference_forcing
    x, w = np.polynomial.legendre.leggauss(NODES)
    nodes = 0.5 * ts * (x + 1.0)
    weights = 0.5 * ts * w
    dens: dict[str, FloatArray] = {}
    ints: dict[str, FloatArray] = {}
    tots: dict[str, FloatArray] = {}
    todo = (("f", b_u), ("rem_v", b_rem[:, 0:2]), ("rem_theta", b_rem[:, 2:3]))
    for name, cols in todo if channels else ():
        d = np.zeros((NODES, n, cols.shape[1]))
        it = np.zeros_like(d)
        big = np.zeros((5 + cols.shape[1],) * 2)
        big[:5, :5] = a_c
        big[:5, 5:] = cols
        for q, sq in enumerate(nodes):
            d[q, 0:5] = expm(a_c * (ts - sq)) @ cols
            it[q, 0:5] = expm(a_c * (ts - sq)) @ expm(big * sq)[:5, 5:]
        tot = np.zeros((n, cols.shape[1]))
        tot[0:5] = expm(big * ts)[:5, 5:]
        dens[name], ints[name], tots[name] = d, it, tot
    return TurningLoop(controller, ts, phi, k_row, u_ff, const, nodes, weights, dens, ints, tots)


def reference_forcing(
    gains: tuple[object, object, object],
    sample_period: float,
    discretisation: str,
    turn_rate: float,
    r0: FloatArray,
    r1_0: FloatArray,
    r_ts: FloatArray,
    r1_ts: FloatArray,
) -> FloatArray:
    """The ESO observer's constant forcing by the reference, in the turning frame at ``t_1``.

    ``zeta = z - (r, r', 0)`` obeys ``zeta_{k+1} = ... + A_d w_k + B_y r_k - w_{k+1}``
    with ``w = (r, r', 0)``; on a circle or a line that term, turned into the frame, is
    the same at every sample. ``r0, r1_0`` are ``r, r'`` at ``t = 0``, ``r_ts, r1_ts`` at
    ``Ts``; ``psi(0)`` is the direction of ``r1_0``.
    """
    ts = float(sample_period)
    ad, bd = discretise(*continuous_matrices(*(gain_matrix(x) for x in gains)), ts, discretisation)  # type: ignore[arg-type]
    w0 = np.concatenate([r0, r1_0, np.zeros(2)])
    w1 = np.concatenate([r_ts, r1_ts, np.zeros(2)])
    forcing = ad @ w0 + bd[:, 2:4] @ r0 - w1
    psi1 = math.atan2(r1_0[1], r1_0[0]) + turn_rate * ts
    return np.kron(np.eye(3), _rot(-psi1)) @ forcing


DECADES_E = 45.0
MAX_SAMPLES = 60_000


def powers(loop: TurningLoop, c: FloatArray) -> FloatArray:
    """``C Phi^j`` for ``j = 0..N-1`` with ``rho^N < exp(-45)``, as ``(N, p, n)``."""
    rho = loop.spectral_radius
    if rho >= 1.0:
        raise ValueError(f"the linearised loop is unstable (spectral radius {rho:.6g} >= 1)")
    count = int(np.ceil(DECADES_E / -np.log(rho))) + 8
    if count > MAX_SAMPLES:
        raise ValueError(f"linearised loop too slow: spectral radius {rho:.9g}")
    return block_powers(c, loop.phi, count)


@dataclass(frozen=True)
class Kernels:
    """One output's kernels.

    ``C Phi^j`` and, per channel, ``dc`` (``|C S|``), the per-sample slope kernel (the
    input's derivative in) and amplitude kernel.
    """

    powers: FloatArray
    dc: dict[str, float]
    slope: dict[str, FloatArray]
    amplitude: dict[str, FloatArray]

    def free(self, y0: FloatArray) -> FloatArray:
        """``|C Phi^n Y_0|`` per sample."""
        return np.linalg.norm(self.powers @ y0, axis=1)


def _spectral(m: FloatArray) -> FloatArray:
    """Largest singular value of each ``p x q`` matrix of ``m (..., p, q)``, ``p, q <= 2``."""
    if min(m.shape[-2:]) == 1:
        return np.sqrt((m * m).sum(axis=(-2, -1)))
    fro = (m * m).sum(axis=(-2, -1))
    det = m[..., 0, 0] * m[..., 1, 1] - m[..., 0, 1] * m[..., 1, 0]
    return np.sqrt(0.5 * (fro + np.sqrt(np.maximum(fro * fro - 4.0 * det * det, 0.0))))


def kernels(loop: TurningLoop, c: FloatArray) -> Kernels:
    """The kernels of output ``C`` (``p x n``) from every channel of ``loop``."""
    pw = powers(loop, np.atleast_2d(c))
    dc: dict[str, float] = {}
    slope: dict[str, FloatArray] = {}
    amp: dict[str, FloatArray] = {}
    eye = np.eye(loop.size)
    for name, dens in loop.densities.items():
        steady = np.linalg.solve(eye - loop.phi, loop.totals[name])
        dc[name] = float(np.linalg.norm(pw[0] @ steady, 2))
        m = loop.phi @ steady + loop.integrals[name]  # = S - int_s^Ts B, the kernel of u'
        k_m = _spectral(pw[:, None] @ m[None])
        k_b = _spectral(pw[:, None] @ dens[None])
        slope[name] = k_m @ loop.weights
        amp[name] = k_b @ loop.weights
    return Kernels(pw, dc, slope, amp)


__all__ = [
    "Kernels",
    "TurningLoop",
    "kernels",
    "powers",
    "reference_forcing",
    "scalar_gain",
    "turning_loop",
]
