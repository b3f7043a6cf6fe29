"""What the claims measure beyond the run metrics: overshoot, settling of phi, window energy.

Each function reads one :class:`~eeso.sim.Result` (or the scenario) and returns a number
the claims of :mod:`eeso.reproduce.claims` and the report quote.
"""

from __future__ import annotations

import numpy as np

from eeso.scenario import Scenario
from eeso.sim import Result

#: an overshoot below this fraction of the initial error counts as "no overshoot"
#: (the same 2 % band as the settling time metric)
OVERSHOOT_BAND = 0.02
#: band [rad] around its geometric steady value within which phi counts as settled
PHI_BAND = 0.02


def overshoot(result: Result) -> float:
    """How far [m] the heading point passes the reference, along the initial error direction.

    ``max(0, -min_t e(t) . e(0)/|e(0)|)`` with ``e = p - r``: zero for an error that
    shrinks to the reference from one side.

    Examples
    --------
    >>> import types
    >>> e = np.array([[-1.0, 0.0], [-0.5, 0.0], [0.1, 0.0], [0.0, 0.0]])
    >>> overshoot(types.SimpleNamespace(error=e))
    0.1
    """
    e = np.asarray(result.error)
    n0 = float(np.linalg.norm(e[0]))
    if n0 == 0.0:
        return 0.0
    s = e @ (e[0] / n0)
    return float(max(0.0, -s.min()))


def axis_overshoot(result: Result) -> tuple[tuple[float, float], tuple[float, float]]:
    """Per-axis overshoot, as the paper's Fig. 3 draws ``x`` and ``y``: ``((ox, oy), (fx, fy))``.

    ``o`` [m] is how far ``x_e`` (``y_e``) passes 0 opposite to its initial sign,
    ``max(0, max_t -sign(e(0)) e(t))``; ``f`` is ``o / |e(0)|`` on that axis (0 where
    the axis starts on the reference).

    Examples
    --------
    >>> import types
    >>> e = np.array([[-1.0, 0.5], [0.02, 0.1], [0.0, -0.01]])
    >>> axis_overshoot(types.SimpleNamespace(error=e))
    ((0.02, 0.01), (0.02, 0.02))
    """
    e = np.asarray(result.error)
    o, f = [], []
    for k in range(2):
        e0 = float(e[0, k])
        ov = 0.0 if e0 == 0.0 else float(max(0.0, (-np.sign(e0) * e[:, k]).max()))
        o.append(ov)
        f.append(0.0 if e0 == 0.0 else ov / abs(e0))
    return (o[0], o[1]), (f[0], f[1])


def phi_overshoot(result: Result, offset: float) -> float:
    """How far [rad] ``phi_e`` passes its steady value ``offset``, opposite to where it started."""
    d = np.asarray(result.orientation_error) - offset
    if d[0] == 0.0:
        return 0.0
    return float(max(0.0, (-np.sign(d[0]) * d).max()))


def phi_settling_time(result: Result, offset: float, band: float = PHI_BAND) -> float | None:
    """First time after which ``|phi_e - offset| <= band`` for good (``None`` if never)."""
    out = np.abs(np.asarray(result.orientation_error) - offset) > band
    if not out.any():
        return 0.0
    last = int(np.nonzero(out)[0].max())
    return None if last + 1 >= result.t.size else float(result.t[last + 1])


def window_energy(result: Result, start: float) -> float:
    """``integral of tau . tau`` over ``t >= start`` (held torque, as ``control_energy``)."""
    t = np.asarray(result.t)
    dt = float(t[1] - t[0])
    tau2 = (np.asarray(result.tau) ** 2).sum(axis=1)
    sel = (t >= start - 1e-12)[:-1]
    return float(dt * tau2[:-1][sel].sum())


def geometric_heading_offset(sc: Scenario) -> float | None:
    """``-asin(l / radius)`` for a circle reference (``None`` for other references)."""
    from eeso.plotting.paper import heading_offset

    radius = getattr(sc.reference, "radius", None)
    if getattr(sc.reference, "type", None) != "circle" or radius is None:
        return None
    return heading_offset(float(radius), float(sc.robot.l))


def eso_error_floor(sc: Scenario) -> float | None:
    """Steady error [m] of ``eso`` from its missing ``r''`` feed-forward, on a circle.

    With ``z3 ~ D`` the ``eso`` loop is ``e'' + kd e' + kp e = -r''``; on a circle of
    radius ``a`` at rate ``w`` that leaves ``|e| = a w^2 / |kp - w^2 + j kd w|``.
    """
    ref = sc.reference
    if getattr(ref, "type", None) != "circle":
        return None
    a, w = float(ref.radius), float(ref.omega)  # type: ignore[union-attr]
    kp, kd = float(sc.controller.kp), float(sc.controller.kd)
    return a * w * w / abs(complex(kp - w * w, kd * w))


__all__ = [
    "OVERSHOOT_BAND",
    "axis_overshoot",
    "PHI_BAND",
    "eso_error_floor",
    "geometric_heading_offset",
    "overshoot",
    "phi_overshoot",
    "phi_settling_time",
    "window_energy",
]
