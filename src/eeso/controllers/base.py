"""The tracking law every observer-based method shares (paper §3.2).

Per axis ``U = ff - k_p e - k_d v_hat - d_hat`` and ``tau = Pi(phi)^-1 U``, with positive gains
(the paper's ``A_c`` is Hurwitz only with negative ``k1, k2``; its numbers 103 and 20 are
``k_p``, ``k_d``: poles of ``s^2 + 20 s + 103``). The methods differ in where ``v_hat`` and
``d_hat`` come from and whether ``r''`` is fed forward (:mod:`eeso.controllers.tracking`).
"""

from __future__ import annotations

from eeso._jit import jitable


@jitable
def tracking_law(e, v_hat, d_hat, ff, kp, kd):  # type: ignore[no-untyped-def]
    """``U = ff - k_p e - k_d v_hat - d_hat`` (elementwise, one axis or both)."""
    return ff - kp * e - kd * v_hat - d_hat


__all__ = ["tracking_law"]
