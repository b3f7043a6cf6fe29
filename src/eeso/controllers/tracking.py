"""The paper's output-feedback law and its ESO comparisons: ``eeso``, ``eso``, ``eso-ff``.

Per axis ``U = w_ff r'' - k_p e - k_d (z2 - w_vel r') - z3`` and ``tau = Pi(phi)^-1 U`` with
the nominal robot (paper eqs. (32)-(33), gains positive):

- ``eeso``: the EESO on ``y = p - r`` (eq. 20), ``w_vel = w_ff = 0``: ``z2`` already
  estimates ``p' - r'`` and ``z3`` the negative disturbance ``D - r''``;
- ``eso``: the paper's comparison, the ESO on ``y = p`` (eq. 16), ``w_vel = 1``, no ``r''``;
- ``eso-ff``: the same ESO with full feed-forward, ``w_vel = w_ff = 1`` (a fair baseline).
"""

from __future__ import annotations

import numpy as np

from eeso._jit import jitable
from eeso._rows import P_KD, P_KP, P_MODEL, W_P, W_REF
from eeso.controllers.base import tracking_law
from eeso.controllers.family import Law, Method, law_param, register_method
from eeso.model import apply_pi_inverse
from eeso.observers.family import LINEAR


@jitable
def nominal(W, i):  # type: ignore[no-untyped-def]
    """The controller's nominal ``m, j, r, R, l``."""
    p = W_P + P_MODEL
    return W[p, i], W[p + 1, i], W[p + 2, i], W[p + 3, i], W[p + 4, i]


@jitable
def tracking_control(W, i, ex, ey, mphi, z0, z1, z2, z3, z4, z5):  # type: ignore[no-untyped-def]
    """``U = w_ff r'' - k_p e - k_d (z2 - w_vel r') - z3``, ``tau = Pi^-1 U``."""
    kp, kd = W[W_P + P_KP, i], W[W_P + P_KD, i]
    w_vel, w_ff = law_param(W, 0, i), law_param(W, 1, i)
    ux = tracking_law(ex, z2 - w_vel * W[W_REF + 2, i], z4, w_ff * W[W_REF + 4, i], kp, kd)
    uy = tracking_law(ey, z3 - w_vel * W[W_REF + 3, i], z5, w_ff * W[W_REF + 5, i], kp, kd)
    nm, nj, nr, nR, nl = nominal(W, i)
    tr, tl = apply_pi_inverse(mphi, ux, uy, nm, nj, nr, nR, nl)
    return ux, uy, tr, tl


def _weights(w_vel: float, w_ff: float):  # type: ignore[no-untyped-def]
    def rows(settings):  # type: ignore[no-untyped-def]
        return np.array([w_vel, w_ff])

    return rows


def _method(name: str, w_out: float, w_vel: float, w_ff: float, summary: str, source: str) -> Method:
    """One of the three: the same law kernel, its weights in parameter rows (one compiled copy)."""
    law = Law("tracking", tracking_control, rows=_weights(w_vel, w_ff), n_params=2)
    return register_method(Method(name, LINEAR, w_out, law, summary=summary, source=source))


EESO = _method(
    "eeso", 1.0, 0.0, 0.0,
    "the paper's EESO on p - r, U = -k_p e - k_d z2 - z3 (eqs. (20), (32))", "the paper",
)  # fmt: skip
ESO = _method(
    "eso", 0.0, 1.0, 0.0,
    "the paper's comparison: ESO on p, U = -k_p e - k_d (z2 - r') - z3 (eq. (16))", "the paper",
)  # fmt: skip
ESO_FF = _method(
    "eso-ff", 0.0, 1.0, 1.0,
    "ESO on p with full feed-forward, U = r'' - k_p e - k_d (z2 - r') - z3", "a fair baseline",
)  # fmt: skip

__all__ = ["EESO", "ESO", "ESO_FF", "nominal", "tracking_control"]
