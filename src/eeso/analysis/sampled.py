"""Peak-to-peak bounds on the loop as simulated: sampled controller, held torque, discrete observer.

The continuous-time error system of :mod:`eeso.analysis.l1` is not the loop that runs: the
controller samples at ``Ts``, holds the torque (zero-order hold) and steps a forward-Euler or ZOH
observer. This module writes that loop exactly, per sample, in the coordinates

    X_k = (e_k, e'_k, zeta_k),   e = p - r,   zeta = z - w (r_k, r'_k, 0)

(``w = 0`` for the EESO, whose observer already measures ``e``; ``w = 1`` for the ESOs), with
``X_{k+1} = Phi X_k + sum over channels``. Every exogenous signal ``u`` enters one sample
interval through a density ``B(s)`` (``s`` in ``[0, Ts)``) and a point sample ``B0 u(t_k)``:

``disturbance`` (``u = D - r''`` for the EESO, ``D`` for the ESOs)
    the plant's ``e'' = U_k + u(t)``: ``B(s) = [(Ts - s) I; I; 0]``.
``hold``
    the held torque ``tau_k = Pi(phi_k)^-1 U_k`` gives ``Pi(phi(t)) tau_k = Rot(phi(t) -
    phi_k) U_k``, so the plant sees ``U_k + delta(t)`` with ``|delta(t_k + s)| <= s w_bar
    U_bar``: same ``B(s)``, amplitude bounded by ``s q_bar``.
``r_ddot`` (ESOs)
    ``-r''(t)`` in the plant and in the observer's view of ``(r, r')``, ``+r''_k`` fed
    forward (``eso-ff``).
``r_dot`` (ESOs with a ZOH observer)
    a ZOH observer assumes ``y`` held over the sample while ``p`` moves:
    ``(Psi - Ts I) E1 r'_k`` (zero for forward Euler).

For a signal whose level and slope are bounded, ``e_n = G(1) u(t_n) - int K(theta) u'(t_n -
theta) d theta`` exactly (summation by parts), so ``sup|e| <= |G(1)| sup|u| + ||K||_1
sup|u'|``; for one bounded in amplitude only, ``sup|e| <= ||k||_1 sup|u|``. Each channel
takes the smaller of its valid bounds; the channels add. The error between samples adds
``Ts sup|e'| + Ts^2/2 sup|e''|``, with both sups bounded the same way.

Assumptions: the transient has decayed (the bound is on the ultimate error); the
controller's model is the plant (``[controller.model]`` = ``[robot]``); no actuator limit
binds; no sensor noise, bias or delay; no wheel slip; the ideal plant. The signal bounds
(``h_bar`` and the others) are sups over the steady window.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np
from scipy.linalg import expm

from eeso._types import FloatArray
from eeso.analysis.l1 import OBSERVER_CONTROLLERS
from eeso.observers import continuous_matrices, discretise, gain_matrix

#: Gauss-Legendre nodes per sample interval for the integrals over ``s``
NODES = 12
#: the impulse response is summed until ``rho^k`` falls below ``exp(-DECADES_E)``
DECADES_E = 45.0
MAX_SAMPLES = 400_000

_I2 = np.eye(2)
_Z2 = np.zeros((2, 2))


@dataclass(frozen=True)
class Channel:
    """One exogenous signal's way into the sampled loop (see module docstring).

    ``density(s)`` is ``B(s)`` (10 x 2) for ``s`` in ``[0, Ts)`` as ``(S, 10, 2)``,
    ``integral(s)`` its integral from 0 to ``s``; ``point`` is ``B0``. ``feedthrough``
    maps ``u(t_n)`` into the acceleration output (``e''`` at ``t_n^+``).
    """

    name: str
    density_e: float  # weight of [(Ts - s) I; I] on (e, e')
    density_zeta: float  # weight of [(Ts - s) I; I] on (zeta1, zeta2)
    point: FloatArray  # (10, 2)
    feedthrough: float


@dataclass(frozen=True)
class SampledLoop:
    """The sampled loop ``X_{k+1} = Phi X_k + ...`` of one controller (module docstring)."""

    controller: str
    sample_period: float
    discretisation: str
    phi: FloatArray  # (10, 10)
    k_row: FloatArray  # (2, 10): U_k = k_row X_k (+ r''_k for eso-ff)
    channels: Mapping[str, Channel] = field(default_factory=dict)

    @property
    def spectral_radius(self) -> float:
        """Largest ``|z|`` of ``Phi``; below 1 when the sampled loop is stable."""
        return float(np.abs(np.linalg.eigvals(self.phi)).max())

    @property
    def decay_rate(self) -> float:
        """``-ln(rho) / Ts`` [1/s], the slowest decay of the sampled loop."""
        return float(-np.log(self.spectral_radius) / self.sample_period)


def sampled_loop(
    controller: str,
    beta1: object,
    beta2: object,
    beta3: object,
    kp: object,
    kd: object,
    sample_period: float,
    discretisation: str = "euler",
) -> SampledLoop:
    """The sampled closed loop of ``controller`` at period ``sample_period``.

    Examples
    --------
    >>> loop = sampled_loop("eeso", 90.0, 2700.0, 27000.0, 103.0, 20.0, 1e-3)
    >>> round(loop.decay_rate, 2)  # 1/s; the continuous-time loop's slowest is 10
    10.89
    >>> sorted(loop.channels)
    ['disturbance', 'hold']
    """
    if controller not in OBSERVER_CONTROLLERS:
        raise ValueError(
            f"controller must be one of {list(OBSERVER_CONTROLLERS)}; got {controller!r}"
        )
    if discretisation not in ("euler", "zoh"):
        raise ValueError(f"discretisation must be 'euler' or 'zoh'; got {discretisation!r}")
    ts = float(sample_period)
    if not np.isfinite(ts) or ts <= 0.0:
        raise ValueError(f"sample_period must be finite and > 0; got {sample_period!r}")
    b1, b2, b3 = (gain_matrix(b) for b in (beta1, beta2, beta3))  # type: ignore[arg-type]
    a, b = continuous_matrices(b1, b2, b3)
    ad, bd = discretise(a, b, ts, discretisation)  # type: ignore[arg-type]
    kp_m, kd_m = gain_matrix(kp), gain_matrix(kd)  # type: ignore[arg-type]
    k_row = np.hstack([-kp_m, _Z2, _Z2, -kd_m, -_I2])
    plant = np.block([[_I2, ts * _I2], [_Z2, _I2]])
    b_u = np.vstack([0.5 * ts * ts * _I2, ts * _I2, bd[:, 0:2]])  # effect of U_k on X_{k+1}
    phi = np.zeros((10, 10))
    phi[:4, :4] = plant
    phi[4:, 4:] = ad
    phi[4:, 0:2] += bd[:, 2:4]  # y_k = e_k (+ r_k, moved into the r channels)
    phi += b_u @ k_row
    zero = np.zeros((10, 2))
    channels = {
        "disturbance": Channel("disturbance", 1.0, 0.0, zero, 1.0),
        "hold": Channel("hold", 1.0, 0.0, zero, 0.0),
    }
    if controller != "eeso":
        ff = 1.0 if controller == "eso-ff" else 0.0
        channels["r_ddot"] = Channel("r_ddot", -1.0, -1.0, ff * b_u, ff - 1.0)
        if discretisation == "zoh":
            # Psi E1 with Psi = int_0^Ts e^{A s} ds: the top-right block of expm([[A, E1], [0, 0]] Ts)
            e1 = np.vstack([_I2, _Z2, _Z2])
            aug = np.zeros((8, 8))
            aug[:6, :6] = a
            aug[:6, 6:] = e1
            psi_e1 = expm(aug * ts)[:6, 6:]
            point = np.zeros((10, 2))
            point[4:] = psi_e1 - ts * e1
            channels["r_dot"] = Channel("r_dot", 0.0, 0.0, point, 0.0)
    return SampledLoop(controller, ts, discretisation, phi, k_row, MappingProxyType(channels))


def _density(ch: Channel, s: FloatArray, ts: float) -> FloatArray:
    """``B(s)`` as ``(S, 10, 2)``."""
    out = np.zeros((s.size, 10, 2))
    for rows, w in ((slice(0, 4), ch.density_e), (slice(4, 8), ch.density_zeta)):
        if w:
            out[:, rows][:, 0:2] = w * (ts - s)[:, None, None] * _I2
            out[:, rows][:, 2:4] = w * _I2
    return out


def _density_integral(ch: Channel, s: FloatArray, ts: float) -> FloatArray:
    """``int_0^s B`` as ``(S, 10, 2)``."""
    out = np.zeros((s.size, 10, 2))
    for rows, w in ((slice(0, 4), ch.density_e), (slice(4, 8), ch.density_zeta)):
        if w:
            out[:, rows][:, 0:2] = w * (ts * s - 0.5 * s * s)[:, None, None] * _I2
            out[:, rows][:, 2:4] = w * s[:, None, None] * _I2
    return out


def _spectral_2x2(m: FloatArray) -> FloatArray:
    """Largest singular value of each 2x2 matrix of ``m (..., 2, 2)`` (closed form)."""
    fro = (m * m).sum(axis=(-2, -1))
    det = m[..., 0, 0] * m[..., 1, 1] - m[..., 0, 1] * m[..., 1, 0]
    return np.sqrt(0.5 * (fro + np.sqrt(np.maximum(fro * fro - 4.0 * det * det, 0.0))))


def _powers(loop: SampledLoop, c: FloatArray) -> FloatArray:
    """``C Phi^j`` for ``j = 0..N-1`` with ``rho^N < exp(-DECADES_E)``, as ``(N, 2, 10)``."""
    rho = loop.spectral_radius
    if rho >= 1.0:
        raise ValueError(f"the sampled loop is unstable (spectral radius {rho:.6g} >= 1)")
    n = int(np.ceil(DECADES_E / -np.log(rho))) + 8
    if n > MAX_SAMPLES:
        raise ValueError(
            f"sampled loop too slow for the L1 norm: spectral radius {rho:.9g} needs {n} samples"
        )
    return block_powers(c, loop.phi, n)


def block_powers(c: FloatArray, phi: FloatArray, count: int, block: int = 256) -> FloatArray:
    """``c phi^j`` for ``j = 0..count-1``, as ``(count, *c.shape)``.

    The first ``block`` powers one product at a time, the rest ``block`` at a time (one
    product of the block before with ``phi^block``).
    """
    out = np.empty((count, *c.shape))
    out[0] = c
    for k in range(1, min(block, count)):
        out[k] = out[k - 1] @ phi
    jump = np.linalg.matrix_power(phi, block)
    for start in range(block, count, block):
        stop = min(start + block, count)
        out[start:stop] = out[start - block : stop - block] @ jump
    return out


@dataclass(frozen=True)
class ChannelGains:
    """Gains of one channel to one output.

    ``dc`` (``|G(1)|``), ``slope`` (``||K||_1``), ``amplitude`` (``||k||_1``) and ``ramp``
    (``int ||k(s)|| s ds``, for the hold term).
    """

    dc: float
    slope: float
    amplitude: float
    ramp: float


def _output(loop: SampledLoop, ch: Channel, output: str) -> tuple[FloatArray, float]:
    """``(C, D0)`` of ``output``: ``y_k = C X_k + D0 u(t_k)``."""
    if output == "e":
        return np.hstack([_I2, np.zeros((2, 8))]), 0.0
    if output == "e_dot":
        return np.hstack([_Z2, _I2, np.zeros((2, 6))]), 0.0
    if output == "e_ddot":
        return loop.k_row.copy(), ch.feedthrough  # e'' = U_k + (signal at t_k^+)
    raise ValueError(f"output must be 'e', 'e_dot' or 'e_ddot'; got {output!r}")


def channel_gains(
    loop: SampledLoop,
    name: str,
    output: str = "e",
    *,
    nodes: int = NODES,
    powers: FloatArray | None = None,
) -> ChannelGains:
    """Gains of channel ``name`` to ``output``: ``"e"``, ``"e_dot"`` or ``"e_ddot"`` (at ``t_k^+``).

    ``powers`` (``C Phi^j`` of the output, from a previous call) saves recomputing them.

    Examples
    --------
    >>> loop = sampled_loop("eso", 90.0, 2700.0, 27000.0, 103.0, 20.0, 1e-3, "zoh")
    >>> g = channel_gains(loop, "r_ddot")
    >>> round(g.dc * 103.0, 3)  # the ESO's steady error from r'': r''/kp
    1.0
    """
    if name not in loop.channels:
        raise ValueError(f"channel must be one of {sorted(loop.channels)}; got {name!r}")
    ch = loop.channels[name]
    ts = loop.sample_period
    c, d0 = _output(loop, ch, output)
    x, w = np.polynomial.legendre.leggauss(nodes)
    s = 0.5 * ts * (x + 1.0)
    w = 0.5 * ts * w
    if powers is None:
        powers = _powers(loop, c)  # (N, 2, 10)
    dens = _density(ch, s, ts)  # (S, 10, 2)
    total = _density_integral(ch, np.array([ts]), ts)[0] + ch.point
    steady = np.linalg.solve(np.eye(10) - loop.phi, total)  # (I - Phi)^-1 B_tot
    dc = _spectral_2x2(c @ steady + d0 * _I2)
    m = loop.phi @ steady + _density_integral(ch, s, ts) + ch.point  # (S, 10, 2)
    kernel = _spectral_2x2(np.einsum("nij,sjk->nsik", powers, m))  # (N, S)
    slope = float((kernel @ w).sum())
    k_dens = _spectral_2x2(np.einsum("nij,sjk->nsik", powers, dens))
    amplitude = float((k_dens @ w).sum() + _spectral_2x2(powers @ ch.point).sum() + abs(d0))
    ramp = float((k_dens @ (w * s)).sum())
    return ChannelGains(float(dc), slope, amplitude, ramp)


@dataclass(frozen=True)
class SignalBounds:
    """Sups over the steady window of the signals that drive the sampled loop.

    ``h`` and ``h_dot`` bound the disturbance channel's signal and its derivative
    (``h_bar``; ``h = inf`` when unknown); ``hold`` is ``q_bar = sup|w| sup|U|``;
    ``r_dot``, ``r_ddot``, ``r_dddot`` bound the reference's derivatives (ESOs only).
    """

    h: float
    h_dot: float
    hold: float
    r_dot: float = 0.0
    r_ddot: float = 0.0
    r_dddot: float = 0.0


@dataclass(frozen=True)
class SampledBound:
    """The bound on ``sup_t |e(t)|`` of the sampled loop, with its parts."""

    bound: float
    at_samples: float
    between_samples: float
    parts: Mapping[str, float]

    def to_dict(self) -> dict[str, object]:
        """The fields as a JSON-ready dict."""
        return {
            "bound": self.bound,
            "at_samples": self.at_samples,
            "between_samples": self.between_samples,
            "parts": dict(self.parts),
        }


def _levels(name: str, sig: SignalBounds) -> tuple[float, float]:
    """(sup|u|, sup|u'|) of channel ``name``'s signal."""
    return {
        "disturbance": (sig.h, sig.h_dot),
        "r_ddot": (sig.r_ddot, sig.r_dddot),
        "r_dot": (sig.r_dot, sig.r_ddot),
    }[name]


def _output_bound(loop: SampledLoop, sig: SignalBounds, output: str) -> dict[str, float]:
    parts = {}
    first = next(iter(loop.channels.values()))
    powers = _powers(loop, _output(loop, first, output)[0])  # C is the same for every channel
    for name in loop.channels:
        g = channel_gains(loop, name, output, powers=powers)
        if name == "hold":
            parts[name] = g.ramp * sig.hold
            continue
        level, slope = _levels(name, sig)
        # a structural zero (the observer's integral action rejects a constant disturbance
        # exactly) stays zero when the level is unknown (inf)
        dc = 0.0 if g.dc <= 1e-9 * g.amplitude else g.dc * level
        parts[name] = min(dc + g.slope * slope, g.amplitude * level)
    return parts


def sampled_bound(loop: SampledLoop, signals: SignalBounds) -> SampledBound:
    """``sup_t |e(t)|`` bound of ``loop`` for inputs bounded by ``signals``.

    At the samples each channel contributes ``min(|G(1)| sup|u| + ||K||_1 sup|u'|,
    ||k||_1 sup|u|)`` (the hold term ``int ||k(s)|| s ds q_bar``); between samples
    ``|e(t_k + s) - e_k| <= Ts sup|e'_k| + Ts^2/2 (sup|e''(t_k^+)| + Ts sup|f'|)`` adds.

    Examples
    --------
    >>> loop = sampled_loop("eeso", 90.0, 2700.0, 27000.0, 103.0, 20.0, 1e-3)
    >>> b = sampled_bound(loop, SignalBounds(h=2.1, h_dot=2.1, hold=2.1))
    >>> 0.003 < b.bound < 0.004
    True
    """
    ts = loop.sample_period
    parts = _output_bound(loop, signals, "e")
    at_samples = float(sum(parts.values()))
    e_dot = float(sum(_output_bound(loop, signals, "e_dot").values()))
    e_ddot = float(sum(_output_bound(loop, signals, "e_ddot").values()))
    drift = signals.h_dot + signals.hold + signals.r_dddot
    between = ts * e_dot + 0.5 * ts * ts * (e_ddot + ts * drift)
    parts = {**parts, "between_samples": between}
    return SampledBound(at_samples + between, at_samples, between, MappingProxyType(parts))


__all__ = [
    "Channel",
    "ChannelGains",
    "SampledBound",
    "SampledLoop",
    "SignalBounds",
    "block_powers",
    "channel_gains",
    "sampled_bound",
    "sampled_loop",
]
