"""Han's nonlinear extended state observer (``nleso``) on the tracking error ``e = p - r``.

Per axis, with the innovation ``eps = e - z1``, the bandwidth gains
``l = (3 w_o, 3 w_o^2, w_o^3)`` and ``Ts`` the controller period (forward Euler)::

    z1+ = z1 + Ts (z2 + l1 g1(eps))
    z2+ = z2 + Ts (z3 + l2 g2(eps) + U)
    z3+ = z3 + Ts  l3 g3(eps)

    g_i(eps) = delta^(1 - a_i) fal(eps, a_i, delta),   a = (1, 1/2, 1/4)
    fal(x, a, d) = x d^(a - 1)  if |x| <= d,  else  sign(x) |x|^a

Inside ``|eps| <= delta`` every ``g_i(eps) = eps``: the observer is the linear EESO there;
outside, the smaller powers of a large innovation soften the peaking of a high-gain
observer. Source: J. Han, "From PID to active disturbance rejection control", IEEE Trans.
Industrial Electronics 56(3), 2009.
"""

from __future__ import annotations

import numpy as np

from eeso._jit import jitable
from eeso.observers.family import (
    OBS_Z,
    ObserverKind,
    Param,
    axis_gains,
    member_param,
    observer_state,
    register_observer,
    sample_period,
)

DELTA = Param(
    "observer.delta", 0.01, "m", 0.0, 10.0, doc="linear zone half-width delta of fal"
)


@jitable
def fal_gain(x, a, d):  # type: ignore[no-untyped-def]
    """``d^(1 - a) fal(x, a, d)``: ``x`` inside ``|x| <= d``, ``d^(1-a) sign(x) |x|^a`` outside."""
    ax = np.abs(x)
    outside = d ** (1.0 - a) * np.sign(x) * np.maximum(ax, d) ** a
    return np.where(ax <= d, x, outside)


@jitable
def nleso_update(W, i, ux, uy, yx, yy):  # type: ignore[no-untyped-def]
    """One forward-Euler sample of the fal observer (see the module docstring)."""
    ts = sample_period(W, i)
    d = member_param(W, 6, i)
    z0, z1, z2 = observer_state(W, 0, i), observer_state(W, 1, i), observer_state(W, 2, i)
    z3, z4, z5 = observer_state(W, 3, i), observer_state(W, 4, i), observer_state(W, 5, i)
    ex, ey = yx - z0, yy - z1
    new = (
        z0 + ts * (z2 + member_param(W, 0, i) * fal_gain(ex, 1.0, d)),
        z1 + ts * (z3 + member_param(W, 1, i) * fal_gain(ey, 1.0, d)),
        z2 + ts * (z4 + member_param(W, 2, i) * fal_gain(ex, 0.5, d) + ux),
        z3 + ts * (z5 + member_param(W, 3, i) * fal_gain(ey, 0.5, d) + uy),
        z4 + ts * (member_param(W, 4, i) * fal_gain(ex, 0.25, d)),
        z5 + ts * (member_param(W, 5, i) * fal_gain(ey, 0.25, d)),
    )
    for q in range(6):
        W[OBS_Z + q, i] = new[q]


def nleso_rows(settings, gains, ts):  # type: ignore[no-untyped-def]
    """Rows: the per-axis gains ``l1x .. l3y`` and ``delta``."""
    g = axis_gains(gains, "nleso")
    delta = np.broadcast_to(np.asarray(settings["observer.delta"], dtype=float), g.shape[1:])
    return np.concatenate([g, delta[None]])


NLESO = register_observer(
    ObserverKind(
        "nleso", nleso_update, nleso_rows, (DELTA,), doc="Han's fal observer (nonlinear ESO)",
        n_params=7,
    )
)  # fmt: skip

__all__ = ["DELTA", "NLESO", "fal_gain", "nleso_update"]
