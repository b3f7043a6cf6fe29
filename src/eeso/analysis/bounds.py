"""The paper's ultimate bounds (eqs. 31, 41, 44-47) and the input bounds they need.

With ``M``, ``N`` the Lyapunov solutions of eqs. (24), (36) for weights ``P``, ``Q``
and ``0 < a, b < 1``, the paper's bounds read, as printed (all norms spectral):

    (31)/(44)  |e_o| <= sqrt(l_max(M)/l_min(M)) * 4 h_bar |M| / (l_min(P) a)
    (41)/(45)  |e_c| <= sqrt(l_max(N)/l_min(N)) * |N B_u| |e_o| / (l_min(Q) b)
    (47)       |e_r| <= |e_c|

with decay rates ``gamma1 = l_min(P) (1 - a) / l_max(M)`` and
``gamma2 = l_min(Q) (1 - b) / l_max(N)``.

Notes on the paper's algebra, kept as printed here: eq. (39) divides by
``l_min(N) b`` where (41) divides by ``l_min(Q) b``; and from (38) the threshold should
carry a factor 2 (``2 |N B_u| |e_o| / (l_min(Q) b)``). Either is immaterial next to the
bound's looseness: on the paper scenario (a = b = 0.5, P = Q = I) bound (47) is about ten
orders of magnitude above the simulated steady max error (measured with ``eeso analyze``:
10^10.7 for the EESO and ESO-ff, 10^10.0 for the ESO).

``h_bar`` (Assumption 2) is taken as ``sup_t |h(t)|_2`` of the derivative of what the
observer estimates (``D - r''`` for the EESO, ``D`` for the ESO). A Euclidean bound
also bounds each component, so it satisfies the Assumption.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from eeso._types import FloatArray
from eeso.analysis.lyapunov import LyapunovSolution


def _check_fraction(value: float, name: str, eq: str) -> float:
    v = float(value)
    if not np.isfinite(v) or not 0.0 < v < 1.0:
        raise ValueError(f"{name} must lie in (0, 1) (eq. {eq}); got {value!r}")
    return v


@dataclass(frozen=True)
class PaperBounds:
    """The paper's bounds for one set of gains, ``h_bar``, ``a``, ``b``, ``P``, ``Q``."""

    h_bar: float
    a: float
    b: float
    observer_error: float  # eq. (44), the ultimate term of (31)
    control_error: float  # eq. (45), (41) with (44) inserted
    tracking_error: float  # eq. (47)
    gamma1: float  # decay rate of (31)
    gamma2: float  # decay rate of (41)
    observer_overshoot: float  # sqrt(l_max(M)/l_min(M))
    control_overshoot: float  # sqrt(l_max(N)/l_min(N))
    norm_m: float
    norm_nbu: float
    r_ddot_term: float | None = None  # eso only: extension for the r'' input (not in the paper)

    def to_dict(self) -> dict[str, Any]:
        """The fields as a JSON-ready dict."""
        return asdict(self)


def paper_bounds(
    m: LyapunovSolution,
    n: LyapunovSolution,
    b_u: FloatArray,
    h_bar: float,
    *,
    a: float = 0.5,
    b: float = 0.5,
    b_r: FloatArray | None = None,
    r_ddot_bar: float | None = None,
) -> PaperBounds:
    """The paper's bounds (31), (41), (44)-(47) from ``M`` (eq. 24) and ``N`` (eq. 36).

    For the ``eso`` controller, whose tracking dynamics are also driven by ``r''``, pass
    ``b_r`` (the 4x2 input matrix of ``r''`` in the ``e_c`` equation) and ``r_ddot_bar``:
    the term ``|N b_r| r_ddot_bar`` is then added beside ``|N B_u| |e_o|`` in (41), the
    same Lyapunov argument extended to a second input (the paper does not treat it).

    Examples
    --------
    >>> from eeso.analysis.lyapunov import LyapunovSolution, observer_matrix, controller_matrix
    >>> from eeso.analysis.lyapunov import coupling_matrix
    >>> m = LyapunovSolution.solve(observer_matrix(90.0, 2700.0, 27000.0))
    >>> n = LyapunovSolution.solve(controller_matrix(103.0, 20.0))
    >>> pb = paper_bounds(m, n, coupling_matrix(20.0), h_bar=2.0)
    >>> pb.tracking_error > 1e3
    True
    """
    a = _check_fraction(a, "a", "29")
    b = _check_fraction(b, "b", "39")
    h = float(h_bar)
    if not np.isfinite(h) or h < 0.0:
        raise ValueError(f"h_bar must be finite and >= 0; got {h_bar!r}")
    norm_m = float(np.linalg.norm(m.matrix, 2))
    norm_nbu = float(np.linalg.norm(n.matrix @ b_u, 2))
    eo = m.condition * 4.0 * h * norm_m / (m.weight_lambda_min * a)
    drive = norm_nbu * eo
    r_term = None
    if b_r is not None and r_ddot_bar is not None:
        r_term = float(np.linalg.norm(n.matrix @ b_r, 2)) * float(r_ddot_bar)
        drive += r_term
    ec = n.condition * drive / (n.weight_lambda_min * b)
    return PaperBounds(
        h_bar=h,
        a=a,
        b=b,
        observer_error=float(eo),
        control_error=float(ec),
        tracking_error=float(ec),
        gamma1=m.weight_lambda_min * (1.0 - a) / m.lambda_max,
        gamma2=n.weight_lambda_min * (1.0 - b) / n.lambda_max,
        observer_overshoot=m.condition,
        control_overshoot=n.condition,
        norm_m=norm_m,
        norm_nbu=norm_nbu,
        r_ddot_term=r_term,
    )


def sup_derivative(t: FloatArray, signal: FloatArray, t_from: float) -> float:
    """``sup_{t >= t_from} |d signal / dt|_2`` by central differences; ``signal`` is ``(T, 2)``.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.linspace(0.0, 10.0, 10001)
    >>> s = np.stack([np.cos(2 * t), np.sin(2 * t)], axis=1)
    >>> round(sup_derivative(t, s, 5.0), 4)
    2.0
    """
    t = np.asarray(t, dtype=float)
    s = np.asarray(signal, dtype=float)
    if t.size < 3:
        raise ValueError("sup_derivative needs at least three samples")
    d = np.gradient(s, t, axis=0)
    window = t >= t_from - 1e-12
    norms = np.linalg.norm(d[window], axis=-1)
    return float(norms.max()) if norms.size else float("nan")


def sup_norm(t: FloatArray, signal: FloatArray, t_from: float) -> float:
    """``sup_{t >= t_from} |signal|_2`` for a ``(T, 2)`` signal."""
    window = np.asarray(t) >= t_from - 1e-12
    norms = np.linalg.norm(np.asarray(signal)[window], axis=-1)
    return float(norms.max()) if norms.size else float("nan")


__all__ = ["PaperBounds", "paper_bounds", "sup_derivative", "sup_norm"]
