"""Output-feedback tracking laws (paper §3.2, SPEC §3): one law, four members.

Every controller computes, per axis,

    U = w_ff r'' - k_p e - k_d v_hat - d_hat,      tau = Pi(phi)^-1 U

with ``e = p - r``. Members differ in where ``v_hat`` (velocity error) and ``d_hat``
(disturbance) come from and whether the reference acceleration is fed forward; the
arithmetic itself lives in :mod:`eeso.sim.kernels` (shared by every backend).
"""

from __future__ import annotations

from dataclasses import dataclass

from eeso._jit import jitable
from eeso.observers.base import Observer


@jitable
def tracking_law(e, v_hat, d_hat, ff, kp, kd):  # type: ignore[no-untyped-def]
    """``U = ff - k_p e - k_d v_hat - d_hat`` (elementwise, one axis or both)."""
    return ff - kp * e - kd * v_hat - d_hat


@dataclass(frozen=True)
class ObserverController:
    """A law fed by an ESO/EESO: ``v_hat = z2 - w_vel r'``, ``d_hat = z3``, ``ff = w_ff r''``."""

    name: str
    observer: Observer
    subtract_reference_velocity: bool
    feedforward: bool

    @property
    def weights(self) -> tuple[float, float, float]:
        """``(w_out, w_vel, w_ff)`` for :func:`eeso.sim.kernels.observer_control`."""
        return (
            self.observer.reference_weight,
            float(self.subtract_reference_velocity),
            float(self.feedforward),
        )


@dataclass(frozen=True)
class IdealController:
    """Exact feedback linearisation with the true ``p'`` and ``D``: a lower bound."""

    name: str = "ideal"
    observer: None = None
