"""One scenario's full analysis: eigenvalues, Lyapunov solutions, the bounds, the simulated error.

Three bounds on the steady tracking error sit side by side: the paper's (eq. 47), the L1
bound of the continuous-time error system (``l1_bound_continuous``) and the L1 bound of the
loop as simulated (``l1_bound``: sampled controller, held torque, the observer's
discretisation; :mod:`eeso.analysis.sampled`), with the assumptions it rests on and the
ways the scenario breaks them (:mod:`eeso.analysis.validity`).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from eeso._types import FloatArray
from eeso.analysis.bounds import PaperBounds, paper_bounds, sup_derivative, sup_norm
from eeso.analysis.certificate import Certificate, certify
from eeso.analysis.l1 import OBSERVER_CONTROLLERS, ErrorSystem, error_system, l1_gains
from eeso.analysis.lyapunov import (
    LyapunovSolution,
    NotHurwitzError,
    controller_matrix,
    coupling_matrix,
    eigenvalues,
    observer_matrix,
    require_hurwitz,
)
from eeso.analysis.margins import Margins, margins
from eeso.analysis.sampled import SampledBound, SignalBounds, sampled_bound, sampled_loop
from eeso.analysis.tuning import controller_bandwidth, observer_bandwidth
from eeso.analysis.validity import (
    ASSUMPTIONS,
    run_violations,
    scenario_violations,
    signal_bounds,
    transient_violation,
)
from eeso.observers import gain_matrix
from eeso.scenario import Scenario
from eeso.sim import Result

#: the first assumption of ``l1_bound``: what it is and is not
A_POSTERIORI = (
    "a posteriori: its inputs (h_bar, the hold term, the reference's sups) are sups measured "
    "on the run it is compared with, so it bounds that run and certifies nothing before "
    "simulating (the certificate does that)"
)

H_BAR_SOURCES = {
    "given": "given by the user",
    "simulation": "estimated from a simulation: sup of |h(t)|_2 over t >= {t0:g} s",
}


def h_bar_source(source: str, t0: float) -> str:
    """The text of :data:`H_BAR_SOURCES` for ``source``, its placeholder filled with ``t0``.

    Examples
    --------
    >>> h_bar_source("simulation", 5.0)
    'estimated from a simulation: sup of |h(t)|_2 over t >= 5 s'
    """
    return H_BAR_SOURCES[source].format(t0=t0)


def sampled_loop_matrix(sc: Scenario) -> FloatArray:
    """The linear closed loop as simulated: ZOH double integrator, discretised observer.

    State ``(e, e', z)`` (10); per sample ``U_k = -kp e_k - kd z2_k - z3_k`` is held,
    ``e`` follows the exact ZOH double integrator and ``z`` the observer's discretisation
    (``observer.discretisation``) with the applied ``U_k`` and ``y_k``. The homogeneous
    part is the same for the ESO and the EESO (they differ in exogenous inputs only).
    """
    ts = float(sc.sample_period)
    gains = sc.observer.build(ts)
    kp, kd = gain_matrix(sc.controller.kp), gain_matrix(sc.controller.kd)
    eye, zero = np.eye(2), np.zeros((2, 2))
    k_row = np.hstack([-kp, zero, zero, -kd, -eye])  # U = K x
    plant = np.block([[eye, ts * eye], [zero, eye]])
    plant_u = np.vstack([0.5 * ts * ts * eye, ts * eye])
    ad, bd = np.asarray(gains.ad), np.asarray(gains.bd)
    top = np.hstack([plant, np.zeros((4, 6))]) + plant_u @ k_row
    obs_y = np.hstack([bd[:, 2:4], np.zeros((6, 2))])
    bottom = np.hstack([obs_y, ad]) + bd[:, 0:2] @ k_row
    return np.vstack([top, bottom])


@dataclass(frozen=True)
class Analysis:
    """Everything ``eeso analyze`` reports for one scenario and controller."""

    controller: str
    gains: dict[str, Any]
    eig_observer: FloatArray
    eig_controller: FloatArray
    eig_combined: FloatArray
    sample_period: float
    sampled_spectral_radius: float
    m: LyapunovSolution
    n: LyapunovSolution
    h_bar: float | None
    h_bar_source: str
    r_ddot_bar: float | None
    paper: PaperBounds | None
    l1_gains: dict[str, float]
    l1_bound: float | None
    simulated: dict[str, Any] | None
    system: ErrorSystem = field(repr=False)
    l1_bound_continuous: float | None = None
    sampled: SampledBound | None = None
    signals: SignalBounds | None = None
    violations: tuple[str, ...] = ()
    discretisation: str = "euler"
    certificate: Certificate | None = None
    margins: Margins | None = None

    @property
    def bound_holds(self) -> bool:
        """Whether the scenario meets every assumption of ``l1_bound`` (:data:`ASSUMPTIONS`)."""
        return not self.violations

    @property
    def ratios(self) -> dict[str, float | None]:
        """The paper's and the L1 bounds over the simulated maximum error, and paper over L1.

        None where either side is missing (or the divisor is zero).
        """
        sim = None if self.simulated is None else self.simulated.get("max_error")
        paper = None if self.paper is None else self.paper.tracking_error

        def ratio(x: float | None, y: float | None) -> float | None:
            return None if x is None or y is None or y == 0.0 else float(x / y)

        return {
            "paper_over_simulated": ratio(paper, sim),
            "l1_over_simulated": ratio(self.l1_bound, sim),
            "l1_continuous_over_simulated": ratio(self.l1_bound_continuous, sim),
            "paper_over_l1": ratio(paper, self.l1_bound),
        }

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (complex eigenvalues as ``[re, im]`` pairs)."""

        def eig(e: FloatArray) -> list[list[float]]:
            return [[float(z.real), float(z.imag)] for z in np.asarray(e)]

        def lyap(s: LyapunovSolution) -> dict[str, Any]:
            return {
                "matrix": np.asarray(s.matrix).tolist(),
                "weight": np.asarray(s.weight).tolist(),
                "lambda_min": s.lambda_min,
                "lambda_max": s.lambda_max,
                "identity_residual": float(np.abs(_residual(s, self._a_of(s))).max()),
            }

        return {
            "controller": self.controller,
            "gains": self.gains,
            "A_o": {"eigenvalues": eig(self.eig_observer), "hurwitz": True},
            "A_c": {"eigenvalues": eig(self.eig_controller), "hurwitz": True},
            "combined": {"eigenvalues": eig(self.eig_combined), "hurwitz": True},
            "observer_discretisation": self.discretisation,
            "sampled_loop": {
                "sample_period": self.sample_period,
                "spectral_radius": self.sampled_spectral_radius,
                "stable": True,
            },
            "M": lyap(self.m),
            "N": lyap(self.n),
            "h_bar": self.h_bar,
            "h_bar_source": self.h_bar_source,
            "r_ddot_bar": self.r_ddot_bar,
            "paper_bounds": None if self.paper is None else self.paper.to_dict(),
            "l1_gains": self.l1_gains,
            "l1_bound": self.l1_bound,
            "l1_bound_continuous": self.l1_bound_continuous,
            "l1_bound_sampled": None if self.sampled is None else self.sampled.to_dict(),
            "signal_bounds": None if self.signals is None else asdict(self.signals),
            "certificate": None if self.certificate is None else self.certificate.to_dict(),
            "margins": None if self.margins is None else self.margins.to_dict(),
            "assumptions": {
                "l1_bound": [A_POSTERIORI, *ASSUMPTIONS],
                "l1_bound_continuous": [
                    "the continuous-time loop: controller and observer not sampled",
                    *ASSUMPTIONS[:1],
                    *ASSUMPTIONS[2:],
                ],
                "violations": list(self.violations),
                "holds": self.bound_holds,
            },
            "simulated": self.simulated,
            "ratios": self.ratios,
        }

    def _a_of(self, s: LyapunovSolution) -> FloatArray:
        return self.system.a[4:, 4:] if s is self.m else self.system.a[:4, :4]


def _residual(s: LyapunovSolution, a: FloatArray) -> FloatArray:
    return np.asarray(a.T @ s.matrix + s.matrix @ a + s.weight)


def _gains(sc: Scenario) -> dict[str, Any]:
    b1, b2, b3 = (np.asarray(g, dtype=float) for g in sc.observer.gains())
    out: dict[str, Any] = {
        "beta1": b1.tolist(),
        "beta2": b2.tolist(),
        "beta3": b3.tolist(),
        "kp": sc.controller.kp,
        "kd": sc.controller.kd,
    }
    try:
        wo, zo = observer_bandwidth(b1, b2, b3)
        out["observer_bandwidth"], out["observer_damping"] = wo, zo
    except ValueError:
        out["observer_bandwidth"] = out["observer_damping"] = None
    wc, zc = controller_bandwidth(sc.controller.kp, sc.controller.kd)
    out["controller_bandwidth"], out["controller_damping"] = wc, zc
    return out


def analyze(
    sc: Scenario,
    *,
    controller: str | None = None,
    h_bar: float | None = None,
    a: float = 0.5,
    b: float = 0.5,
    p: Any = 1.0,
    q: Any = 1.0,
    simulate: bool = True,
    backend: str = "auto",
    result: Result | None = None,
    certificate: bool = True,
) -> Analysis:
    """Analyse the scenario's gains for ``controller`` (``eeso``, ``eso`` or ``eso-ff``).

    Parameters
    ----------
    sc : the scenario (gains, and the loop simulated to estimate ``h_bar``).
    controller : default the scenario's ``controller.type``.
    h_bar : bound on ``|h|_2`` (Assumption 2); None estimates it from a simulation.
    a, b : the free constants of eqs. (29), (39), in ``(0, 1)``.
    p, q : the weights ``P`` (6x6) and ``Q`` (4x4) of eqs. (24), (36): a scalar
        (times the identity), a diagonal or a matrix.
    simulate : run the scenario to report the simulated steady max error (and
        estimate ``h_bar`` when it is not given).
    result : an existing run of ``sc`` with ``controller`` to use instead of simulating.
    certificate : also compute the certificate and the margins
        (:mod:`eeso.analysis.certificate`, :mod:`eeso.analysis.margins`; from a start off
        the reference the certificate runs the model's transient unless not ``simulate``).

    Raises
    ------
    NotHurwitzError
        When ``A_o``, ``A_c``, the combined error matrix or the sampled loop is unstable;
        the message names the eigenvalue.

    Examples
    --------
    >>> import eeso
    >>> from eeso.analysis import analyze
    >>> an = analyze(eeso.load_scenario(), h_bar=2.0, simulate=False)
    >>> an.l1_bound < an.paper.tracking_error
    True
    """
    name = controller or sc.controller.type
    if name not in OBSERVER_CONTROLLERS:
        raise ValueError(
            f"controller must be one of {list(OBSERVER_CONTROLLERS)} for the analysis "
            f"('ideal' has no observer); got {name!r}"
        )
    b1, b2, b3 = sc.observer.gains()
    kp, kd = sc.controller.kp, sc.controller.kd
    a_o = observer_matrix(b1, b2, b3)
    a_c = controller_matrix(kp, kd)
    eig_o = require_hurwitz(a_o, "observer matrix A_o (eq. 23)")
    eig_c = require_hurwitz(a_c, "controller matrix A_c (eq. 35)")
    system = error_system(name, b1, b2, b3, kp, kd)
    ts = float(sc.sample_period)
    eig_d = eigenvalues(sampled_loop_matrix(sc))
    rho = float(np.abs(eig_d).max())
    if rho >= 1.0:
        worst = complex(eig_d[np.argmax(np.abs(eig_d))])
        raise NotHurwitzError(
            f"sampled loop (sample period {ts:g} s, {sc.observer.discretisation} observer)",
            worst,
            "|z| >= 1",
        )
    m = LyapunovSolution.solve(a_o, p)
    n = LyapunovSolution.solve(a_c, q)
    gains = l1_gains(system)

    simulated = None
    res = None
    r_ddot_bar = None
    source = "given"
    h_value = h_bar
    if simulate:
        from eeso.api import simulate as run

        res = result if result is not None else run(sc, controller=name, backend=backend)
        met = res.metrics
        simulated = {
            "max_error": met["max_error"],
            "rms_error": met["rms_error"],
            "diverged": met["diverged"],
            "diverged_at": met["diverged_at"],
        }
        t0 = sc.simulation.steady_state_from
        if not met["diverged"]:
            if h_value is None:
                h_value = sup_derivative(res.t, res.estimate_target, t0)
                source = "simulation"
            if name == "eso":
                r_ddot_bar = sup_norm(res.t, res.reference[:, 4:6], t0)
    elif h_bar is None:
        raise ValueError("h_bar must be given when simulate is False")
    if name == "eso" and r_ddot_bar is None and h_value is not None:
        r_ddot_bar = _reference_acceleration_bound(sc)

    paper = l1 = l1_cont = None
    sampled = signals = None
    violations = scenario_violations(sc)
    if h_value is not None:
        b_r = system.inputs["r_ddot"][:4] if name == "eso" else None
        paper = paper_bounds(
            m, n, coupling_matrix(kd), h_value, a=a, b=b, b_r=b_r, r_ddot_bar=r_ddot_bar
        )
        l1_cont = gains["h"] * h_value + (
            gains["r_ddot"] * (r_ddot_bar or 0.0) if name == "eso" else 0.0
        )
        loop = sampled_loop(name, b1, b2, b3, kp, kd, ts, sc.observer.discretisation)
        if res is not None and res.metrics["diverged"]:
            res = None
        if res is not None:
            signals = signal_bounds(sc, name, res)
            if h_bar is not None:
                signals = replace(signals, h_dot=float(h_bar))
            violations += run_violations(sc, res)
        else:
            signals = _reference_signals(sc, name, float(h_value))
            violations.append(
                "no simulation: the hold term (sup|w| sup|U|) is not measured and left out"
            )
        sampled = sampled_bound(loop, signals)
        l1 = sampled.bound
        if res is not None:
            violations += transient_violation(sc, res, loop.decay_rate, l1)
    return Analysis(
        controller=name,
        gains=_gains(sc),
        eig_observer=eig_o,
        eig_controller=eig_c,
        eig_combined=system.eigenvalues,
        sample_period=ts,
        sampled_spectral_radius=rho,
        m=m,
        n=n,
        h_bar=h_value,
        h_bar_source=h_bar_source(source, sc.simulation.steady_state_from)
        if h_value is not None
        else "unavailable (the run diverged)",
        r_ddot_bar=r_ddot_bar,
        paper=paper,
        l1_gains=gains,
        l1_bound=l1,
        simulated=simulated,
        system=system,
        l1_bound_continuous=l1_cont,
        sampled=sampled,
        signals=signals,
        violations=tuple(violations),
        discretisation=sc.observer.discretisation,
        certificate=certify(sc, name, transient=simulate) if certificate else None,
        margins=margins(sc, name) if certificate else None,
    )


def _reference_signals(sc: Scenario, controller: str, h_bar: float) -> SignalBounds:
    """Signal bounds without a run: ``h_bar`` given, the reference's sups, no hold term."""
    if controller == "eeso":
        return SignalBounds(h=float("inf"), h_dot=h_bar, hold=0.0)
    ref = sc.reference.build()
    t = np.arange(sc.simulation.n_steps + 1) * sc.simulation.dt
    sample = ref.evaluate(t)
    t0 = sc.simulation.steady_state_from

    def pair(a: Any, b: Any) -> FloatArray:
        return np.stack(np.broadcast_arrays(a, b), axis=1)

    acc = pair(sample.ddx, sample.ddy)
    return SignalBounds(
        h=float("inf"),
        h_dot=h_bar,
        hold=0.0,
        r_dot=sup_norm(t, pair(sample.dx, sample.dy), t0),
        r_ddot=sup_norm(t, acc, t0),
        r_dddot=sup_derivative(t, acc, t0),
    )


def _reference_acceleration_bound(sc: Scenario) -> float:
    """``sup |r''|_2`` of the reference over the steady window, sampled at ``dt``."""
    ref = sc.reference.build()
    t = np.arange(sc.simulation.n_steps + 1) * sc.simulation.dt
    sample = ref.evaluate(t)
    acc = np.stack(np.broadcast_arrays(sample.ddx, sample.ddy), axis=1)
    return sup_norm(t, acc, sc.simulation.steady_state_from)


__all__ = [
    "A_POSTERIORI",
    "H_BAR_SOURCES",
    "Analysis",
    "NotHurwitzError",
    "analyze",
    "h_bar_source",
    "sampled_loop_matrix",
]
