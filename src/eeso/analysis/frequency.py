"""Frequency view: ``|disturbance -> tracking error|`` of the linear error systems (see ``l1``).

Inputs are the lumped disturbance ``D`` and the reference acceleration ``r''`` (not their
derivatives), so the magnitudes are those of ``e(jw) / D(jw)`` and ``e(jw) / r''(jw)``:

- EESO: the observer estimates ``D - r''``, so ``D`` and ``r''`` reach ``e`` through the
  same transfer ``T(s) = s G_h(s)`` (with opposite signs).
- ESO: ``D`` reaches ``e`` through the same ``T(s)``; ``r''`` through the plain
  ``-1 / (s^2 + kd s + kp)`` (no feed-forward): flat ``1 / kp`` at low frequency.
- ESO-ff: ``D`` through ``T(s)``; ``r''`` is cancelled exactly (no curve).

The EESO's advantage over the ESO is thus in how the reference acceleration is handled.
"""

from __future__ import annotations

import numpy as np

from eeso._types import FloatArray
from eeso.analysis.l1 import ErrorSystem, error_system


def transfer(system: ErrorSystem, name: str, omega: FloatArray) -> FloatArray:
    """``G(jw) = C (jw I - A)^-1 B`` of input ``name`` as ``(W, 2, 2)`` complex."""
    a, b, c = system.a, system.inputs[name], system.c
    eye = np.eye(a.shape[0])
    return np.stack(
        [c @ np.linalg.solve(1j * w * eye - a, b) for w in np.asarray(omega, dtype=float)]
    )


def _gain(g: FloatArray) -> FloatArray:
    return np.asarray(np.linalg.norm(g, ord=2, axis=(1, 2)), dtype=float)


def disturbance_response(
    controller: str,
    beta1: object,
    beta2: object,
    beta3: object,
    kp: object,
    kd: object,
    omega: FloatArray,
) -> dict[str, FloatArray]:
    """Largest singular value of ``e / D`` and ``e / r''`` at each ``omega`` [rad/s].

    Returns ``{"D": ..., "r_ddot": ...}``; ``r_ddot`` is absent for ``eso-ff`` (cancelled).

    Examples
    --------
    >>> import numpy as np
    >>> r = disturbance_response("eso", 90.0, 2700.0, 27000.0, 103.0, 20.0, np.array([1e-3]))
    >>> round(float(r["r_ddot"][0]) * 103.0, 3)
    1.0
    """
    sys = error_system(controller, beta1, beta2, beta3, kp, kd)
    omega = np.asarray(omega, dtype=float)
    s = 1j * omega[:, None, None]
    t_h = transfer(sys, "h", omega) * s  # e / (signal the observer estimates)
    out = {"D": _gain(t_h)}
    if controller == "eeso":
        out["r_ddot"] = _gain(-t_h)
    elif controller == "eso":
        out["r_ddot"] = _gain(transfer(sys, "r_ddot", omega))
    return out


__all__ = ["disturbance_response", "transfer"]
