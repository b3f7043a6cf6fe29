"""A certificate: an invariant region and the error bound it implies.

From the scenario alone (its reference and disturbance classes, its start, the gains) and
the loop's equations, without simulating; from a start off the reference, from the state
the model's run reaches at a handover time (:mod:`eeso.analysis.transient`). The
derivation is ``docs/certificate.md``; in
short, with ``e = p - r`` the heading point obeys ``e'' = U_k + delta(t) + u(t)``, where
``u = D - r''`` is what the observer must reject and ``delta`` the held torque's turn.
``D`` depends on the state: ``D = w J p' + D_dist`` with ``w = n.p'/l`` (``J`` the
quarter turn, ``n`` the body's normal). On a reference of constant speed ``S`` and turn
rate ``Omega`` (a circle, a line) write ``theta`` for the angle from the body to the
reference direction and ``theta* = asin(l Omega / S)`` its steady value; then

    u  = eps J r' + w J e' + D_dist,          eps = w - Omega = (S (sin theta - sin theta*) + n.e') / l
    u' = w' J p' + eps J r'' + w J e'' + D_dist',   w' = (-eps S cos theta + n.e'' - w t.e') / l
    theta' = -eps                                     (the zero dynamics of heading-point control)

so ``|u'|`` is bounded by the disturbance's own ``|D_dist'|`` plus terms in ``|e'|``,
``|e''|`` and ``|theta - theta*|`` with gains ``S^2 / l^2`` and ``S / l``: the loop of the
observer's lag through the state-dependent ``D``. The sampled linear loop
(:mod:`eeso.analysis.sampled`) maps bounds on ``u``, ``u'`` and the hold term to bounds on
``e'``, ``e''`` and ``U`` (:mod:`eeso.analysis.kernels`); a region of those sups that the
map sends into itself, from the scenario's initial state, is invariant (small gain). Its
existence is the certificate; refined over the time to ``simulation.steady_state_from`` it
bounds the steady max error. Below some ``l`` the loop gain ``~ S^2 / l^2`` passes 1 and no
region exists: the loss of convergence at small ``l``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.signal import fftconvolve

from eeso._types import FloatArray
from eeso.analysis.classes import (
    Classes,
    NoCertificate,
    _rot,
    initial_state,
    reference_class,
    scenario_classes,
)
from eeso.analysis.l1 import OBSERVER_CONTROLLERS
from eeso.analysis.rotating import Kernels, TurningLoop, kernels, reference_forcing, turning_loop
from eeso.analysis.transient import (
    HANDOVERS,
    TRANSIENT_ASSUMPTION,
    Start,
    handover_start,
    scenario_start,
)
from eeso.scenario import Scenario

#: stages of the refinement between t = 0 and simulation.steady_state_from
STAGES = 8
#: the iteration gives up past this many steps or this size of region
MAX_ITER = 400
HUGE = 1e6

ASSUMPTIONS = (
    "the plant is the model of the heading point p'' = Pi tau + D (the ideal plant, RK4 "
    "integration error neglected) and the controller's model is the plant",
    "the pose is measured exactly and on time; no actuator limit, no wheel slip",
    "the reference has constant speed S and turn rate Omega (a circle or a line): "
    "|r'| = S, |r''| = |Omega| S, |r'''| = Omega^2 S",
    "the disturbance terms are constants or sines: sup|d| = sum |amplitude|, "
    "sup|d'| = sum |amplitude omega|",
    "the body moves forward along the reference: |theta - theta*| + |theta*| < pi/2 holds "
    "in the region",
    "sampled loop: controller period Ts, torque held, the observer's discretisation, "
    "the observer's start as the scenario sets it (observer.z1_init, observer.z2_init), z3 = 0",
)


@dataclass(frozen=True)
class Certificate:
    """What :func:`certify` found: ``certified``, the bound, the region, the assumptions."""

    certified: bool
    ultimate_bound: float | None
    region: dict[str, Any] = field(default_factory=dict)
    assumptions: tuple[str, ...] = ASSUMPTIONS
    reason: str | None = None

    def to_dict(self) -> dict[str, Any]:
        """The certificate as a JSON-ready dict.

        Keys: ``certified``, ``ultimate_bound`` [m] or None, ``region``, ``assumptions`` and
        ``reason`` (why not certified, or None).
        """
        return {
            "certified": self.certified,
            "ultimate_bound": self.ultimate_bound,
            "region": self.region,
            "assumptions": list(self.assumptions),
            "reason": self.reason,
        }


# --- the small-gain map on the turning-frame loop ------------------------------------------


@dataclass(frozen=True)
class _Setup:
    """What the map reads: the linearised loop, its kernels per output, the start."""

    loop: TurningLoop
    kern: dict[str, Kernels]
    offset: dict[str, float]  # |C X_const (+ u_ff)|: the constant part of each output
    free: dict[str, FloatArray]  # |C Phi^n Y_0|
    cls: Classes
    l: float
    theta_star: float
    d0: float  # sup |(d_v, l d_w)|
    d1: float  # sup |(d_v', l d_w')|


def _remainders(st: _Setup, a: FloatArray) -> dict[str, FloatArray]:
    """Bounds of the second-order remainders over the region ``a = (|v|, |theta~|, |U|)``."""
    s, l, ts = st.cls.speed, st.l, st.loop.sample_period
    av, b, u = a[0], a[1], a[2]
    eps = (s * b + av) / l
    rem_theta = (0.5 * s * b * b + b * av) / l
    rem_v = s * rem_theta + eps * av + b * st.d0 + ts * eps * u
    return {"eps": eps, "rem_theta": rem_theta, "rem_v": rem_v}


def _conv(kernel: FloatArray, signal: FloatArray) -> FloatArray:
    """``sum_{j < n} kernel_j signal_{n-1-j}`` for every ``n`` of ``signal``'s length."""
    full = fftconvolve(signal, kernel)[: signal.size]
    out = np.zeros_like(signal)
    out[1:] = np.maximum(full[:-1], 0.0)
    return out


def _bounds(st: _Setup, a: FloatArray) -> dict[str, FloatArray]:
    """Bounds of each output at every sample of the horizon, for the envelope ``a`` (3, H)."""
    rem = _remainders(st, a)
    h = a.shape[1]
    out: dict[str, FloatArray] = {}
    for name, k in st.kern.items():
        free = np.zeros(h)
        n = min(h, st.free[name].size)
        free[:n] = st.free[name][:n]
        total = free + st.offset[name] + k.dc["f"] * st.d0 + float(k.slope["f"].sum()) * st.d1
        for ch in ("rem_v", "rem_theta"):
            total = total + _conv(k.amplitude[ch], rem[ch])
        out[name] = total
    return out


def _next(st: _Setup, out: dict[str, FloatArray], a: FloatArray) -> FloatArray:
    """The region's sups between samples too, from the bounds at the samples."""
    ts, s = st.loop.sample_period, st.cls.speed
    rem = _remainders(st, a)
    v_dot = a[2] + s * rem["eps"] + st.d0 + rem["rem_v"]
    return np.array([out["v"] + ts * v_dot, out["theta"] + ts * rem["eps"], out["u"]])


def _e_bound(st: _Setup, out: dict[str, FloatArray], a: FloatArray) -> FloatArray:
    return out["e"] + st.loop.sample_period * a[0]


def _pair(a: Any, b: Any) -> FloatArray:
    return np.stack(np.broadcast_arrays(np.asarray(a, float), np.asarray(b, float)), 1)


def _build(
    sc: Scenario, controller: str, *, gain: float = 1.0, delay: int = 0, channels: bool = True
) -> TurningLoop:
    """The scenario's turning-frame loop (:func:`eeso.analysis.rotating.turning_loop`)."""
    speed, turn = reference_class(sc)
    l = float(sc.robot.l)
    if speed == 0.0:
        raise NoCertificate("the reference stands still: the heading has no loop to linearise")
    if abs(l * turn / speed) >= 1.0:
        raise NoCertificate(
            f"l |Omega| / S = {abs(l * turn / speed):.3g} >= 1: the heading point cannot run the "
            "reference with the body moving forward (the circle is smaller than l)"
        )
    ts = float(sc.sample_period)
    forcing = None
    if controller != "eeso":
        ref = sc.reference.build().evaluate(np.array([0.0, ts]))
        pair = _pair
        r, r1 = pair(ref.x, ref.y), pair(ref.dx, ref.dy)
        forcing = reference_forcing(
            sc.observer.gains(), ts, sc.observer.discretisation, turn, r[0], r1[0], r[1], r1[1]
        )
    try:
        return turning_loop(
            controller, sc.observer.gains(), sc.controller.kp, sc.controller.kd, ts,
            sc.observer.discretisation, speed, turn, l, forcing, gain=gain, delay=delay, channels=channels,
        )  # fmt: skip
    except ValueError as err:
        raise NoCertificate(str(err)) from None


def _checked_loop(sc: Scenario, controller: str) -> TurningLoop:
    """The linearised loop, or :class:`NoCertificate` when it is unstable."""
    loop = _build(sc, controller)
    if loop.spectral_radius >= 1.0:
        raise NoCertificate(
            f"the loop linearised about the reference is unstable (spectral radius "
            f"{loop.spectral_radius:.6g} >= 1): l = {float(sc.robot.l):g} m is too short for "
            "these gains"
        )
    return loop


def _setup(sc: Scenario, controller: str, start: Start, loop: TurningLoop) -> _Setup:
    cls = scenario_classes(sc)
    l = float(sc.robot.l)
    theta_star = math.asin(l * cls.turn_rate / cls.speed)
    x0, theta0 = start.x0, start.theta0
    turn = _rot(-start.psi0)
    y0 = np.zeros(loop.size)
    y0[0:2], y0[2:4] = turn @ x0[0:2], turn @ x0[2:4]
    y0[4] = theta0 - theta_star
    for i in range(3):
        y0[5 + 2 * i : 7 + 2 * i] = turn @ x0[4 + 2 * i : 6 + 2 * i]
    f0 = _rot(-theta_star) @ start.f0
    eye = np.eye(loop.size)
    x_const = np.linalg.solve(eye - loop.phi, loop.const)
    y0 -= x_const + np.linalg.solve(eye - loop.phi, loop.totals["f"]) @ f0
    rows = {
        "e": np.eye(2, loop.size, 0),
        "v": np.eye(2, loop.size, 2),
        "theta": np.eye(1, loop.size, 4),
        "u": loop.k_row,
    }
    try:
        kern = {name: kernels(loop, c) for name, c in rows.items()}
    except ValueError as err:
        raise NoCertificate(f"{err}: the loop decays too slowly to certify") from None
    offset = {
        name: float(np.linalg.norm(c @ x_const + (loop.u_ff if name == "u" else 0.0)))
        for name, c in rows.items()
    }
    free = {name: k.free(y0) for name, k in kern.items()}
    d0 = math.hypot(cls.dv, l * cls.dw)
    d1 = math.hypot(cls.dv_dot, l * cls.dw_dot)
    return _Setup(loop, kern, offset, free, cls, l, theta_star, d0, d1)


def _envelope(st: _Setup, horizon: int) -> FloatArray | str:
    """The least envelope ``a(n) = (|v|, |theta~|, |U|)`` the map sends into itself, or why none.

    The map is monotone and causal, so the least fixed point from zero is the envelope of
    every trajectory from the start (docs/certificate.md); past ``horizon`` it stays at its
    last value, which the check at the end covers.
    """
    a = np.zeros((3, horizon))
    for _ in range(MAX_ITER):
        new = np.maximum(_next(st, _bounds(st, a), a), a)
        new = np.maximum.accumulate(new[:, ::-1], axis=1)[:, ::-1]  # non-increasing
        if not np.all(np.isfinite(new)) or new.max() > HUGE or new[1].max() >= 0.5 * math.pi:
            return (
                "no invariant region: the small-gain iteration on the remainders grows without "
                "bound from this start (too far from the reference, or l too short)"
            )
        if np.allclose(new, a, rtol=1e-9, atol=1e-15):
            a = new
            break
        a = new
    else:
        return f"no invariant region: the small-gain iteration did not settle in {MAX_ITER} steps"
    # the fixed point, checked: each bound reads the envelope at earlier samples (the
    # induction over samples); the between-sample terms, O(Ts), close by continuity
    if np.any(_next(st, _bounds(st, a), a) > a * (1.0 + 1e-6) + 1e-12):
        return "no invariant region: the small-gain iteration did not reach a fixed point"
    return a


def certify(sc: Scenario, controller: str | None = None, *, transient: bool = True) -> Certificate:
    """The certificate of ``sc`` for ``controller`` (default ``controller.type``).

    ``certified`` is true when an invariant region exists from the scenario's start and the
    error it bounds from ``simulation.steady_state_from`` on (``ultimate_bound``) is within
    ``simulation.convergence_tolerance``; otherwise ``reason`` says why (``ultimate_bound``
    is still given when a region exists). When no region exists from the start itself
    (a start off the reference) and ``transient`` is true, the region is built from the
    state the model's run reaches at a handover time (:mod:`eeso.analysis.transient`:
    1 to 5 s, the first that certifies; ``region["handover_time"]``, 0 for the start
    itself, and one more assumption). Methods other than the linear ESO/EESO ones are not
    certified: "not a linear method".

    Examples
    --------
    >>> import eeso
    >>> on_ref = {"initial.x": 5.0, "initial.y": -1.0, "initial.phi": 1.5707963267948966,
    ...           "initial.v": 5.0}
    >>> cert = certify(eeso.load_scenario(overrides=on_ref), "eeso")
    >>> cert.certified, cert.region["handover_time"]
    (True, 0.0)
    >>> certify(eeso.load_scenario(), "eeso", transient=False).certified   # (3, 1, 0): too far
    False
    >>> cert = certify(eeso.load_scenario(), "eeso")   # from the state reached at 1 s
    >>> cert.certified, cert.region["handover_time"]
    (True, 1.0)
    """
    name = controller or sc.controller.type
    if name not in OBSERVER_CONTROLLERS:
        return Certificate(
            False, None, {}, (), f"not a linear method ({name!r}); the certificate covers "
            f"{', '.join(OBSERVER_CONTROLLERS)}",
        )  # fmt: skip
    try:
        loop = _checked_loop(sc, name)
        first = _certify_from(sc, name, scenario_start(sc, name), loop)
    except NoCertificate as why:
        return Certificate(False, None, {}, ASSUMPTIONS, str(why))
    if first.certified or not transient:
        return first
    t0 = float(sc.simulation.steady_state_from)
    times = [t for t in HANDOVERS if t <= t0 + 1e-12]
    if not times:  # the steady window starts before the first handover
        return first
    last = ""
    for t1 in times:
        start = handover_start(sc, name, t1)
        if isinstance(start, str):
            last = start
            break
        cert = _certify_from(sc, name, start, loop)
        if cert.certified:
            return cert
        last = cert.reason or ""
    tried = f"; from the model's state at {times[0]:g}-{times[-1]:g} s: {last}"
    return Certificate(
        False, first.ultimate_bound, first.region, ASSUMPTIONS, f"{first.reason}{tried}"
    )


def _certify_from(sc: Scenario, name: str, start: Start, loop: TurningLoop) -> Certificate:
    """The certificate from ``start`` (:class:`NoCertificate` for the scenario's classes)."""
    st = _setup(sc, name, start, loop)
    x0 = initial_state(sc, name)[0]
    assumptions = ASSUMPTIONS if start.time == 0.0 else (*ASSUMPTIONS, TRANSIENT_ASSUMPTION)
    base = {
        "speed": st.cls.speed,
        "turn_rate": st.cls.turn_rate,
        "theta_star": st.theta_star,
        "initial_error": float(np.linalg.norm(x0[0:2])),
        "initial_error_rate": float(np.linalg.norm(x0[2:4])),
        "initial_heading_error": abs(float(st.free["theta"][0])),
        "linearised_spectral_radius": st.loop.spectral_radius,
        "handover_time": start.time,
        "handover_error": float(np.linalg.norm(start.x0[0:2])),
    }
    t0 = float(sc.simulation.steady_state_from)
    n0 = max(int(math.floor(t0 / st.loop.sample_period + 1e-9)) - start.sample, 0)
    found = _envelope(st, max(n0, max(f.size for f in st.free.values())) + 2)
    if isinstance(found, str):
        return Certificate(False, None, base, assumptions, found)
    a = found
    e = _e_bound(st, _bounds(st, a), a)
    steady = float(e[n0:].max())
    rem = _remainders(st, a[:, :1])
    region = {
        **base,
        "e_max": float(e.max()),
        "e_dot_max": float(a[0, 0]),
        "heading_error_max": float(a[1, 0]),
        "u_max": float(a[2, 0]),
        "yaw_rate_error_max": float(rem["eps"][0]),
        "remainder_max": float(rem["rem_v"][0]),
        "steady_from": t0,
        "steady_e_dot_max": float(a[0, n0]),
        "steady_heading_error_max": float(a[1, n0]),
        "asymptotic_bound": float(e[-1]),
    }
    tol = float(sc.simulation.convergence_tolerance)
    if steady > tol:
        why = (
            f"an invariant region exists but bounds the error from t = {t0:g} s only by "
            f"{steady:.3g} m, above simulation.convergence_tolerance = {tol:g} m"
        )
        return Certificate(False, steady, region, assumptions, why)
    return Certificate(True, steady, region, assumptions, None)


__all__ = [
    "ASSUMPTIONS",
    "Certificate",
    "Classes",
    "NoCertificate",
    "certify",
    "initial_state",
    "reference_class",
    "scenario_classes",
]
