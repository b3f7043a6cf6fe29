"""Linear tracking-error systems of the observer-based controllers and their L1 (peak-to-peak) gains.

With ``e = p - r``, ``e_c = (e, e')`` and the observer error ``e_o = z - x`` (``x`` the
states the observer estimates), every controller of docs/reference/contracts.md gives one block-triangular
system ``xi = (e_c, e_o)``, ``xi' = A xi + sum_i B_i w_i``, ``e = C xi`` with

    A = [[A_c, B_u], [0, A_o]]                  (eqs. 23 and 35 combined)

and its own exogenous inputs ``w_i``:

``eeso``
    observer on ``y = e``, ``x3 = D - r''``: one input ``h = d/dt (D - r'') = H_a - H_r``
    entering ``e_o3' = -b3 e_o1 - h``.
``eso-ff``
    observer on ``y = p``, ``x3 = D``: one input ``h = D' = H_a``; the ``r''`` feed-forward
    cancels the reference acceleration exactly.
``eso``
    as ``eso-ff`` plus the reference acceleration itself: ``e'' = ... - r''`` because the
    law has no ``r''`` feed-forward (docs/reference/contracts.md). ``r''`` enters the tracking dynamics
    directly, not through the observer, so neither ``r'''`` nor a second observer input is
    needed: the inputs are ``h = D'`` and ``r''``.

The peak-to-peak gain ``||G||_1 = int_0^inf ||C e^{A t} B||_2 dt`` (spectral norm) bounds
``sup_t |e(t)|_2 <= ||G||_1 sup_t |w(t)|_2`` for any input, and is attained to within a
small factor by slowly varying ones, which is why it is tight where the paper's
Lyapunov bound (eq. 47) is not.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np
from scipy.integrate import simpson
from scipy.linalg import expm

from eeso._types import FloatArray
from eeso.analysis.lyapunov import (
    controller_matrix,
    coupling_matrix,
    eigenvalues,
    observer_matrix,
    require_hurwitz,
)

OBSERVER_CONTROLLERS = ("eeso", "eso", "eso-ff")

INPUT_DESCRIPTIONS = {
    "h": "derivative of what the observer estimates: (D - r'')' for eeso, D' for eso/eso-ff",
    "r_ddot": "reference acceleration r'' (enters the eso loop directly: no feed-forward)",
}


@dataclass(frozen=True)
class ErrorSystem:
    """``xi' = A xi + sum_i B_i w_i``, ``e = C xi`` for one controller (see module docstring)."""

    controller: str
    a: FloatArray  # (10, 10)
    inputs: Mapping[str, FloatArray] = field(default_factory=dict)  # name -> (10, 2)
    c: FloatArray = field(default_factory=lambda: np.hstack([np.eye(2), np.zeros((2, 8))]))

    @property
    def eigenvalues(self) -> FloatArray:
        """The eigenvalues of ``A`` (all real parts negative for a stable loop)."""
        return eigenvalues(self.a)


def error_system(
    controller: str, beta1: object, beta2: object, beta3: object, kp: object, kd: object
) -> ErrorSystem:
    """The linear tracking-error system of ``controller`` (``eeso``, ``eso`` or ``eso-ff``).

    Raises :class:`~eeso.analysis.lyapunov.NotHurwitzError` naming the eigenvalue when
    ``A_o``, ``A_c`` or the combined matrix is not Hurwitz.

    Examples
    --------
    >>> sys = error_system("eso", 90.0, 2700.0, 27000.0, 103.0, 20.0)
    >>> sorted(sys.inputs)
    ['h', 'r_ddot']
    """
    if controller not in OBSERVER_CONTROLLERS:
        raise ValueError(
            f"controller must be one of {list(OBSERVER_CONTROLLERS)} (the error analysis needs an "
            f"observer); got {controller!r}"
        )
    a_o = observer_matrix(beta1, beta2, beta3)
    a_c = controller_matrix(kp, kd)
    require_hurwitz(a_o, "observer matrix A_o (eq. 23)")
    require_hurwitz(a_c, "controller matrix A_c (eq. 35)")
    a = np.block([[a_c, coupling_matrix(kd)], [np.zeros((6, 4)), a_o]])
    require_hurwitz(a, "combined error matrix [[A_c, B_u], [0, A_o]]")
    b_h = np.zeros((10, 2))
    b_h[8:10] = -np.eye(2)
    inputs = {"h": b_h}
    if controller == "eso":
        b_r = np.zeros((10, 2))
        b_r[2:4] = -np.eye(2)
        inputs["r_ddot"] = b_r
    return ErrorSystem(controller, a, MappingProxyType(inputs))


def impulse_norms(
    a: FloatArray, b: FloatArray, c: FloatArray, *, points_per_fastest: int = 60
) -> tuple[FloatArray, FloatArray]:
    """Times ``t`` and spectral norms ``||C e^{A t} B||_2`` out to where the response is spent.

    The step resolves the fastest mode (``1 / (points_per_fastest max|lambda|)``); the
    horizon is ``45 / min|Re lambda|`` (``e^-45 ~ 3e-20``, margin for repeated poles).
    """
    lam = eigenvalues(a)
    sigma = float(-lam.real.max())
    if sigma <= 0.0:
        raise ValueError("the impulse response of a non-Hurwitz system has no L1 norm")
    rho = float(np.abs(lam).max())
    step = 1.0 / (points_per_fastest * rho)
    horizon = 45.0 / sigma
    block = 512
    n_blocks = int(np.ceil(horizon / step / block))
    if n_blocks * block > 4_000_000:
        raise ValueError(
            f"error system too stiff for the L1 norm: fastest mode {rho:.3g} rad/s, "
            f"slowest decay {sigma:.3g} 1/s"
        )
    phi = expm(a * step)
    x = np.empty((block, *b.shape))
    x[0] = b
    for k in range(1, block):
        x[k] = phi @ x[k - 1]
    jump = np.linalg.matrix_power(phi, block)
    norms = np.empty(n_blocks * block + 1)
    for j in range(n_blocks):
        g = np.einsum("ij,kjm->kim", c, x)
        norms[j * block : (j + 1) * block] = np.linalg.norm(g, ord=2, axis=(1, 2))
        x = np.einsum("ij,kjm->kim", jump, x)
    norms[-1] = np.linalg.norm(c @ x[0], ord=2)
    t = np.arange(norms.size) * step
    return t, norms


def l1_norm(a: FloatArray, b: FloatArray, c: FloatArray) -> float:
    """Peak-to-peak gain ``int_0^inf ||C e^{A t} B||_2 dt`` of ``(A, B, C)`` (Euclidean norms).

    Examples
    --------
    >>> import numpy as np
    >>> round(l1_norm(np.array([[-2.0]]), np.array([[1.0]]), np.array([[1.0]])), 6)
    0.5
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    c = np.asarray(c, dtype=float)
    t, norms = impulse_norms(a, b, c)
    return float(simpson(norms, x=t))


def l1_gains(system: ErrorSystem) -> dict[str, float]:
    """The L1 gain from each input of ``system`` to the tracking error ``e``."""
    return {name: l1_norm(system.a, b, system.c) for name, b in system.inputs.items()}


def l1_bound(system: ErrorSystem, input_bounds: Mapping[str, float]) -> float:
    """``sum_i ||G_i||_1 sup|w_i|``: a bound on the steady tracking error ``sup |e|``."""
    gains = l1_gains(system)
    missing = sorted(set(gains) - set(input_bounds))
    if missing:
        raise ValueError(f"l1_bound: no bound given for input(s) {missing}")
    return float(sum(gains[k] * float(input_bounds[k]) for k in gains))


__all__ = [
    "INPUT_DESCRIPTIONS",
    "OBSERVER_CONTROLLERS",
    "ErrorSystem",
    "error_system",
    "impulse_norms",
    "l1_bound",
    "l1_gains",
    "l1_norm",
]
