"""Output-feedback tracking laws (paper §3.2, SPEC §3): one law, four members.

Every controller computes, per axis,

    U = ff * r'' - k_p e - k_d v_hat - d_hat,      tau = Pi(phi)^-1 U

with ``e = p - r``. Members differ in where ``v_hat`` (velocity error) and ``d_hat``
(disturbance) come from and whether the reference acceleration is fed forward.
"""

from __future__ import annotations

from dataclasses import dataclass

from eeso._types import ArrayLike
from eeso.observers.base import Observer
from eeso.references.base import RefSample


def tracking_law(e, v_hat, d_hat, ff, kp, kd):  # type: ignore[no-untyped-def]
    """``U = ff - k_p e - k_d v_hat - d_hat`` (elementwise, one axis or both)."""
    return ff - kp * e - kd * v_hat - d_hat


@dataclass(frozen=True)
class ObserverController:
    """A law fed by an ESO/EESO: ``v_hat = z2 (- r')``, ``d_hat = z3``, optional ``r''``."""

    name: str
    observer: Observer
    subtract_reference_velocity: bool
    feedforward: bool

    def law(
        self,
        ex: ArrayLike,
        ey: ArrayLike,
        z: tuple[ArrayLike, ...],
        ref: RefSample,
        kp: ArrayLike,
        kd: ArrayLike,
    ) -> tuple[ArrayLike, ArrayLike]:
        """``U`` from the position error and the observer state ``z`` (six components)."""
        _, _, z2x, z2y, z3x, z3y = z
        vx = z2x - ref.dx if self.subtract_reference_velocity else z2x
        vy = z2y - ref.dy if self.subtract_reference_velocity else z2y
        fx = ref.ddx if self.feedforward else 0.0
        fy = ref.ddy if self.feedforward else 0.0
        return tracking_law(ex, vx, z3x, fx, kp, kd), tracking_law(ey, vy, z3y, fy, kp, kd)


@dataclass(frozen=True)
class IdealController:
    """Exact feedback linearisation with the true ``p'`` and ``D``: a lower bound."""

    name: str = "ideal"
    observer: None = None

    def law(
        self,
        ex: ArrayLike,
        ey: ArrayLike,
        true: tuple[ArrayLike, ...],
        ref: RefSample,
        kp: ArrayLike,
        kd: ArrayLike,
    ) -> tuple[ArrayLike, ArrayLike]:
        """``U`` from the true heading-point velocity and lumped disturbance."""
        dpx, dpy, dx, dy = true
        return (
            tracking_law(ex, dpx - ref.dx, dx, ref.ddx, kp, kd),
            tracking_law(ey, dpy - ref.dy, dy, ref.ddy, kp, kd),
        )
