"""Linear extended state observers (paper §3.1): gains, Hurwitz check, discretisation.

The observer state is ``z = (z1x, z1y, z2x, z2y, z3x, z3y)`` and obeys

    z1' = z2 + beta1 (y - z1),   z2' = U + z3 + beta2 (y - z1),   z3' = beta3 (y - z1)

i.e. ``z' = A z + B [U; y]`` with ``A = [[-b1, I, 0], [-b2, 0, I], [-b3, 0, 0]]`` (the
paper's ``A_o`` of eq. 23 with positive gains). ESO and EESO share these matrices and
differ only in the measured output ``y`` and in what ``z3`` estimates.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy.linalg import expm

from eeso._types import FloatArray

Discretisation = Literal["euler", "zoh"]


def bandwidth_gains(bandwidth: float) -> tuple[float, float, float]:
    """Bandwidth parameterisation ``beta = (3 w_o, 3 w_o^2, w_o^3)``: all poles at ``-w_o``.

    Examples
    --------
    >>> bandwidth_gains(30.0)
    (90.0, 2700.0, 27000.0)
    """
    w = float(bandwidth)
    return 3.0 * w, 3.0 * w * w, w**3


def gain_matrix(beta: float | list[float] | list[list[float]] | FloatArray) -> FloatArray:
    """A 2x2 gain matrix from a scalar, a diagonal (2 values) or a full 2x2 matrix."""
    b = np.asarray(beta, dtype=float)
    if b.ndim == 0:
        return float(b) * np.eye(2)
    if b.shape == (2,):
        return np.diag(b)
    if b.shape == (2, 2):
        return b
    raise ValueError(
        f"observer gain must be a scalar, 2 values or a 2x2 matrix; got shape {b.shape}"
    )


def continuous_matrices(
    beta1: FloatArray, beta2: FloatArray, beta3: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """``(A, B)`` of ``z' = A z + B [U; y]`` for 2x2 gain matrices."""
    eye = np.eye(2)
    zero = np.zeros((2, 2))
    a = np.block([[-beta1, eye, zero], [-beta2, zero, eye], [-beta3, zero, zero]])
    b = np.block([[zero, beta1], [eye, beta2], [zero, beta3]])
    return a, b


def check_hurwitz(a: FloatArray, name: str) -> FloatArray:
    """Return the eigenvalues of ``a``; raise ``ValueError`` naming any with real part >= 0."""
    eig: FloatArray = np.linalg.eigvals(a).astype(complex)  # type: ignore[assignment]
    bad = eig[eig.real >= 0.0]
    if bad.size:
        raise ValueError(
            f"{name} is not Hurwitz: eigenvalue {bad[0]:.6g} has real part >= 0 "
            f"(all eigenvalues: {np.array2string(eig, precision=4)})"
        )
    return eig


def discretise(
    a: FloatArray, b: FloatArray, dt: float, method: Discretisation
) -> tuple[FloatArray, FloatArray]:
    """Discrete ``z+ = Ad z + Bd [U; y]``: forward Euler or exact zero-order hold."""
    if method == "euler":
        return np.eye(a.shape[0]) + dt * a, dt * b
    n, m = b.shape
    aug = np.zeros((n + m, n + m))
    aug[:n, :n] = a
    aug[:n, n:] = b
    e = expm(aug * dt)
    return e[:n, :n], e[:n, n:]


@dataclass(frozen=True)
class ObserverGains:
    """Observer gains (2x2 each) and the discretised matrices for one sample period."""

    beta1: FloatArray
    beta2: FloatArray
    beta3: FloatArray
    ad: FloatArray
    bd: FloatArray

    def __iter__(self):  # type: ignore[no-untyped-def]
        """``beta1, beta2, beta3``: what an observer member's ``rows`` unpacks as its gains."""
        return iter((self.beta1, self.beta2, self.beta3))

    def __getitem__(self, q: int) -> FloatArray:
        """``(beta1, beta2, beta3)[q]``."""
        return (self.beta1, self.beta2, self.beta3)[q]

    @classmethod
    def build(
        cls,
        beta1: FloatArray,
        beta2: FloatArray,
        beta3: FloatArray,
        dt: float,
        method: Discretisation = "euler",
    ) -> ObserverGains:
        """The gains and their discrete matrices ``Ad``, ``Bd`` for the sample period ``dt``.

        Parameters
        ----------
        beta1, beta2, beta3 : ndarray
            The 2x2 gain matrices (:func:`gain_matrix`).
        dt : float
            The sample period [s].
        method : {"euler", "zoh"}, default "euler"
            Forward Euler or exact zero-order hold (:func:`discretise`).

        Returns
        -------
        ObserverGains
            The gains with ``ad`` (6x6) and ``bd`` (6x4) of ``z+ = Ad z + Bd [U; y]``.

        Raises
        ------
        ValueError
            If the continuous observer matrix ``A_o`` (eq. 23) is not Hurwitz.

        Examples
        --------
        >>> b = [gain_matrix(g) for g in bandwidth_gains(30.0)]
        >>> ObserverGains.build(*b, 1e-3).ad.shape
        (6, 6)
        """
        a, b = continuous_matrices(beta1, beta2, beta3)
        check_hurwitz(a, "observer matrix A_o (eq. 23)")
        ad, bd = discretise(a, b, dt, method)
        return cls(beta1, beta2, beta3, ad, bd)
