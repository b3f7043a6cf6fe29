"""A finite-time extended state observer (``fteso``) on the tracking error ``e = p - r``.

Per axis, with ``eps = e - z1``, ``l = (3 w_o, 3 w_o^2, w_o^3)`` and forward Euler at ``Ts``::

    z1+ = z1 + Ts (z2 + l1 g1(eps))
    z2+ = z2 + Ts (z3 + l2 g2(eps) + U)
    z3+ = z3 + Ts  l3 g3(eps)

    g_i(eps) = delta sig(eps / delta)^(a_i),   a_i = i alpha - (i - 1),   sig(x)^a = sign(x) |x|^a

with ``alpha`` in ``(2/3, 1]`` (so that every ``a_i > 0``). ``alpha = 1`` gives ``g_i(eps) =
eps``: the linear EESO exactly. Below 1 the homogeneous powers make the continuous-time
error converge in finite time (faster near zero, slower far from it; ``delta`` scales where
the two regimes meet). Source: W. Perruquetti, T. Floquet, E. Moulay, "Finite-time observers:
application to secure communication", IEEE Trans. Automatic Control 53(1), 2008.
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
from eeso.observers.nleso import DELTA

ALPHA = Param(
    "observer.alpha", 0.9, "", 2.0 / 3.0, 1.0, doc="homogeneity degree alpha (1: linear)"
)


@jitable
def sig_gain(x, a, d):  # type: ignore[no-untyped-def]
    """``d sig(x / d)^a`` = ``d sign(x) |x / d|^a``."""
    return d * np.sign(x) * np.abs(x / d) ** a


@jitable
def fteso_update(W, i, ux, uy, yx, yy):  # type: ignore[no-untyped-def]
    """One forward-Euler sample of the finite-time observer (see the module docstring)."""
    ts = sample_period(W, i)
    d = member_param(W, 6, i)
    a1 = member_param(W, 7, i)
    a2 = 2.0 * a1 - 1.0
    a3 = 3.0 * a1 - 2.0
    z0, z1, z2 = observer_state(W, 0, i), observer_state(W, 1, i), observer_state(W, 2, i)
    z3, z4, z5 = observer_state(W, 3, i), observer_state(W, 4, i), observer_state(W, 5, i)
    ex, ey = yx - z0, yy - z1
    new = (
        z0 + ts * (z2 + member_param(W, 0, i) * sig_gain(ex, a1, d)),
        z1 + ts * (z3 + member_param(W, 1, i) * sig_gain(ey, a1, d)),
        z2 + ts * (z4 + member_param(W, 2, i) * sig_gain(ex, a2, d) + ux),
        z3 + ts * (z5 + member_param(W, 3, i) * sig_gain(ey, a2, d) + uy),
        z4 + ts * (member_param(W, 4, i) * sig_gain(ex, a3, d)),
        z5 + ts * (member_param(W, 5, i) * sig_gain(ey, a3, d)),
    )
    for q in range(6):
        W[OBS_Z + q, i] = new[q]


def fteso_rows(settings, gains, ts):  # type: ignore[no-untyped-def]
    """Rows: the per-axis gains ``l1x .. l3y``, ``delta`` and ``alpha``."""
    g = axis_gains(gains, "fteso")
    shape = g.shape[1:]
    delta = np.broadcast_to(np.asarray(settings["observer.delta"], dtype=float), shape)
    alpha = np.broadcast_to(np.asarray(settings["observer.alpha"], dtype=float), shape)
    return np.concatenate([g, delta[None], alpha[None]])


FTESO = register_observer(
    ObserverKind(
        "fteso", fteso_update, fteso_rows, (DELTA, ALPHA), doc="finite-time (homogeneous) ESO",
        n_params=8,
    )
)  # fmt: skip

__all__ = ["ALPHA", "FTESO", "fteso_update", "sig_gain"]
