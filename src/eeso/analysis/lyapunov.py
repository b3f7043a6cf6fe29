"""Hurwitz checks and the Lyapunov equations of the paper's proofs (eqs. 23-24, 35-36).

Sign conventions of docs/reference/contracts.md (gains positive):

    A_o = [[-b1, I, 0], [-b2, 0, I], [-b3, 0, 0]]          (6 x 6, eq. 23)
    A_c = [[0, I], [-kp, -kd]]                              (4 x 4, eq. 35)
    B_u = [[0, 0, 0], [0, -kd, -I]]                         (4 x 6, eq. 35)

The paper's ``A_c = [[0, I], [k1, k2]]`` is the same matrix with ``k1 = -kp``,
``k2 = -kd``. With the observer error ``e_o = z - x`` the controller
``U = -kp e - kd z2 - z3`` gives ``e_c' = A_c e_c + B_u e_o`` for ``e_c = (e, e')``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_continuous_lyapunov

from eeso._types import FloatArray
from eeso.observers import continuous_matrices, gain_matrix

_I2 = np.eye(2)
_Z2 = np.zeros((2, 2))


def observer_matrix(beta1: object, beta2: object, beta3: object) -> FloatArray:
    """``A_o`` of eq. (23) for gains given as scalars, diagonals or 2x2 matrices.

    Examples
    --------
    >>> float(observer_matrix(90.0, 2700.0, 27000.0)[4, 0])
    -27000.0
    """
    a, _ = continuous_matrices(gain_matrix(beta1), gain_matrix(beta2), gain_matrix(beta3))  # type: ignore[arg-type]
    return np.asarray(a, dtype=float)


def controller_matrix(kp: object, kd: object) -> FloatArray:
    """``A_c = [[0, I], [-kp, -kd]]`` of eq. (35) (the paper's ``k1 = -kp``, ``k2 = -kd``).

    Examples
    --------
    >>> float(controller_matrix(103.0, 20.0)[2, 0])
    -103.0
    """
    kp_m, kd_m = gain_matrix(kp), gain_matrix(kd)  # type: ignore[arg-type]
    return np.block([[_Z2, _I2], [-kp_m, -kd_m]])


def coupling_matrix(kd: object) -> FloatArray:
    """``B_u = [[0, 0, 0], [0, -kd, -I]]`` of eq. (35) (4 x 6)."""
    kd_m = gain_matrix(kd)  # type: ignore[arg-type]
    return np.block([[_Z2, _Z2, _Z2], [_Z2, -kd_m, -_I2]])


def eigenvalues(a: FloatArray) -> FloatArray:
    """Eigenvalues of ``a`` sorted by real part, then imaginary part."""
    eig = np.linalg.eigvals(np.asarray(a, dtype=float)).astype(complex)
    return eig[np.lexsort((eig.imag, eig.real))]


def is_hurwitz(a: FloatArray) -> bool:
    """True when every eigenvalue of ``a`` has a negative real part."""
    return bool(np.all(eigenvalues(a).real < 0.0))


def first_unstable(a: FloatArray) -> complex | None:
    """The eigenvalue of ``a`` with the largest real part if that part is ``>= 0``, else None."""
    eig = eigenvalues(a)
    worst = eig[np.argmax(eig.real)]
    return complex(worst) if worst.real >= 0.0 else None


class NotHurwitzError(ValueError):
    """A matrix that must be Hurwitz (or Schur, for a sampled loop) is not; names the eigenvalue."""

    def __init__(self, name: str, eigenvalue: complex, condition: str = "real part >= 0"):
        self.name = name
        self.eigenvalue = eigenvalue
        super().__init__(f"{name} is not stable: eigenvalue {eigenvalue:.6g} has {condition}")


def require_hurwitz(a: FloatArray, name: str) -> FloatArray:
    """Eigenvalues of ``a``; raise :class:`NotHurwitzError` naming the first unstable one."""
    bad = first_unstable(a)
    if bad is not None:
        raise NotHurwitzError(name, bad)
    return eigenvalues(a)


def lyapunov(a: FloatArray, p: FloatArray | float = 1.0) -> FloatArray:
    """``M = M^T > 0`` solving ``A^T M + M A = -P`` (eqs. 24 and 36) for Hurwitz ``A``.

    ``p`` is a symmetric positive definite matrix or a scalar (a multiple of the identity).

    Examples
    --------
    >>> import numpy as np
    >>> m = lyapunov(np.array([[-1.0]]), 2.0)
    >>> float(m[0, 0])
    1.0
    """
    a = np.asarray(a, dtype=float)
    p_m = as_weight(p, a.shape[0], "P")
    require_hurwitz(a, "A")
    m = solve_continuous_lyapunov(a.T, -p_m)
    m = 0.5 * (m + m.T)
    # One step of iterative refinement: the gains span five decades (90 .. 27000), and
    # solving for the correction from the residual brings it to rounding level.
    residual = a.T @ m + m @ a + p_m
    dm = solve_continuous_lyapunov(a.T, -residual)
    m = m + 0.5 * (dm + dm.T)
    return np.asarray(m, dtype=float)


def as_weight(p: FloatArray | float | list[object], n: int, name: str) -> FloatArray:
    """A symmetric positive definite ``n x n`` matrix from a scalar, a diagonal or a matrix."""
    arr = np.asarray(p, dtype=float)
    if arr.ndim == 0:
        arr = float(arr) * np.eye(n)
    elif arr.shape == (n,):
        arr = np.diag(arr)
    if arr.shape != (n, n):
        raise ValueError(
            f"{name} must be a scalar, {n} values or an {n}x{n} matrix; got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)) or not np.allclose(arr, arr.T):
        raise ValueError(f"{name} must be finite and symmetric")
    if np.linalg.eigvalsh(arr).min() <= 0.0:
        raise ValueError(f"{name} must be positive definite (smallest eigenvalue > 0)")
    return arr


@dataclass(frozen=True)
class LyapunovSolution:
    """``M`` (or ``N``) with the eigenvalue data the paper's bounds use."""

    matrix: FloatArray
    weight: FloatArray
    lambda_min: float
    lambda_max: float

    @classmethod
    def solve(cls, a: FloatArray, weight: FloatArray | float = 1.0) -> LyapunovSolution:
        """The solution ``M`` of ``A^T M + M A = -weight`` and its extreme eigenvalues.

        Parameters
        ----------
        a : ndarray
            A Hurwitz matrix (n x n).
        weight : float or ndarray, default 1.0
            The weight: a scalar, ``n`` values (diagonal) or an ``n x n`` positive definite matrix.

        Returns
        -------
        LyapunovSolution
            ``M`` with ``weight``, ``lambda_min`` and ``lambda_max``.
        """
        w = as_weight(weight, np.asarray(a).shape[0], "weight")
        m = lyapunov(a, w)
        lam = np.linalg.eigvalsh(m)
        return cls(m, w, float(lam[0]), float(lam[-1]))

    @property
    def condition(self) -> float:
        """``sqrt(lambda_max / lambda_min)``, the overshoot factor of eqs. (31), (41)."""
        return float(np.sqrt(self.lambda_max / self.lambda_min))

    @property
    def weight_lambda_min(self) -> float:
        """The smallest eigenvalue of the weight."""
        return float(np.linalg.eigvalsh(self.weight)[0])


__all__ = [
    "LyapunovSolution",
    "NotHurwitzError",
    "as_weight",
    "controller_matrix",
    "coupling_matrix",
    "eigenvalues",
    "first_unstable",
    "is_hurwitz",
    "lyapunov",
    "observer_matrix",
    "require_hurwitz",
]
