"""Bandwidth parameterisation (both ways) and a cost-minimising tuner (``eeso tune``).

Observer (docs/reference/contracts.md): characteristic polynomial ``(s + w_o)(s^2 + 2 zeta w_o s + w_o^2)``,

    beta1 = (1 + 2 zeta) w_o,   beta2 = (1 + 2 zeta) w_o^2,   beta3 = w_o^3

(``zeta = 1``: all three poles at ``-w_o``, the paper's ``beta = (3 w_o, 3 w_o^2, w_o^3)``).
Controller (eq. 32, gains positive): ``s^2 + kd s + kp = s^2 + 2 zeta w_c s + w_c^2``, so ``kp = w_c^2``,
``kd = 2 zeta w_c`` (the paper's ``kp = 103, kd = 20`` is ``w_c = 10.15``, ``zeta = 0.985``).

:func:`tune` searches ``(w_o, w_c)`` at fixed dampings minimising

    cost = steady RMS error [m] + weight * control energy [N^2 m^2 s]

subject to ``max_torque <= torque_limit`` (a penalty outside), with SciPy's
differential evolution evaluating each generation as one batched simulation.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from eeso._io import json_ready
from eeso.scenario import Scenario

PENALTY = 1e3  # cost of a diverged run; torque-limit violations cost PENALTY * (1 + excess)


def tunable() -> list[str]:
    """The methods :func:`tune` applies to.

    They pair an observer whose bandwidth is ``w_o`` with the paper's law, whose ``kp``,
    ``kd`` are the controller bandwidth ``w_c`` (not ``smc``, ``pid``, ``kinematic``,
    ``ideal``: their gains are not these two bandwidths).

    Examples
    --------
    >>> tunable()
    ['eeso', 'eso', 'eso-ff', 'fteso', 'nleso']
    """
    from eeso.controllers import CONTROLLERS
    from eeso.controllers.tracking import tracking_control

    return sorted(
        name
        for name, m in CONTROLLERS.items()
        if m.observer is not None and m.law.control is tracking_control
    )


def _positive(value: float, name: str) -> float:
    v = float(value)
    if not np.isfinite(v) or v <= 0.0:
        raise ValueError(f"{name} must be finite and > 0; got {value!r}")
    return v


def observer_gains(bandwidth: float, damping: float = 1.0) -> tuple[float, float, float]:
    """``(beta1, beta2, beta3)`` placing the observer poles at ``-w_o`` and ``w_o (-zeta +- j...)``.

    Examples
    --------
    >>> observer_gains(30.0)
    (90.0, 2700.0, 27000.0)
    """
    w = _positive(bandwidth, "observer bandwidth")
    z = _positive(damping, "observer damping")
    return (1.0 + 2.0 * z) * w, (1.0 + 2.0 * z) * w * w, w**3


def observer_bandwidth(
    beta1: Any, beta2: Any, beta3: Any, rtol: float = 1e-6
) -> tuple[float, float]:
    """``(w_o, zeta)`` of observer gains in the bandwidth family (inverse of :func:`observer_gains`).

    Gains may be scalars or equal-diagonal 2x2 matrices; others raise ``ValueError``.

    Examples
    --------
    >>> observer_bandwidth(90.0, 2700.0, 27000.0)
    (30.0, 1.0)
    """
    b = [_scalar(g, f"beta{i + 1}") for i, g in enumerate((beta1, beta2, beta3))]
    if min(b) <= 0.0:
        raise ValueError(f"observer gains must be positive for the bandwidth form; got {b}")
    w = float(np.cbrt(b[2]))
    z = (b[0] / w - 1.0) / 2.0
    if z <= 0.0 or abs(b[1] - b[0] * w) > rtol * b[1]:
        raise ValueError(
            f"observer gains {b} are not of the form ((1+2z) w, (1+2z) w^2, w^3) "
            "(need beta2 = beta1 * beta3^(1/3) and beta1 > beta3^(1/3))"
        )
    return _tidy(w), _tidy(z)


def controller_gains(bandwidth: float, damping: float = 1.0) -> tuple[float, float]:
    """``(kp, kd) = (w_c^2, 2 zeta w_c)``.

    Examples
    --------
    >>> controller_gains(10.0, 1.0)
    (100.0, 20.0)
    """
    w = _positive(bandwidth, "controller bandwidth")
    z = _positive(damping, "controller damping")
    return w * w, 2.0 * z * w


def controller_bandwidth(kp: Any, kd: Any) -> tuple[float, float]:
    """``(w_c, zeta) = (sqrt(kp), kd / (2 sqrt(kp)))`` (inverse of :func:`controller_gains`).

    Examples
    --------
    >>> w, z = controller_bandwidth(103.0, 20.0)
    >>> round(w, 4), round(z, 4)
    (10.1489, 0.9853)
    """
    p = _scalar(kp, "kp")
    d = _scalar(kd, "kd")
    if p <= 0.0 or d <= 0.0:
        raise ValueError(f"kp and kd must be > 0; got {p}, {d}")
    w = float(np.sqrt(p))
    return _tidy(w), _tidy(d / (2.0 * w))


def _tidy(x: float) -> float:
    r = round(x, 9)
    return float(r) if abs(r - x) < 1e-9 * max(1.0, abs(x)) else float(x)


def _scalar(g: Any, name: str) -> float:
    a = np.asarray(g, dtype=float)
    if a.ndim == 0:
        return float(a)
    if a.shape == (2,) and a[0] == a[1]:
        return float(a[0])
    if a.shape == (2, 2) and a[0, 1] == 0.0 and a[1, 0] == 0.0 and a[0, 0] == a[1, 1]:
        return float(a[0, 0])
    raise ValueError(f"{name} must be a scalar (or a multiple of the identity); got {a.tolist()}")


@dataclass(frozen=True)
class TuneResult:
    """The tuned bandwidths and gains, their cost and the scenario's own for comparison."""

    controller: str
    weight: float
    torque_limit: float | None
    observer_bandwidth: float
    observer_damping: float
    controller_bandwidth: float
    controller_damping: float
    cost: float
    baseline_cost: float
    baseline: dict[str, float]
    metrics: dict[str, Any]
    baseline_metrics: dict[str, Any]
    evaluations: int
    bounds: dict[str, tuple[float, float]] = field(default_factory=dict)

    @property
    def observer_betas(self) -> tuple[float, float, float]:
        """The observer gains ``(beta1, beta2, beta3)`` of the tuned bandwidth and damping."""
        return observer_gains(self.observer_bandwidth, self.observer_damping)

    @property
    def kp_kd(self) -> tuple[float, float]:
        """The law's gains ``(kp, kd)`` of the tuned bandwidth and damping."""
        return controller_gains(self.controller_bandwidth, self.controller_damping)

    def fragment(self) -> str:
        """A TOML scenario fragment with the tuned gains, to paste into a scenario file."""
        kp, kd = self.kp_kd
        lines = [
            f"# eeso tune ({self.controller}): cost = steady RMS error + {self.weight:g} x control energy"
            + (f", max torque <= {self.torque_limit:g} N m" if self.torque_limit else ""),
            f"# cost {self.cost:.6g} (the scenario's gains: {self.baseline_cost:.6g}); "
            f"observer.bandwidth = {self.observer_bandwidth:.6g} rad/s, controller bandwidth "
            f"w_c = {self.controller_bandwidth:.6g} rad/s (kp = w_c^2)",
            "[observer]",
        ]
        if abs(self.observer_damping - 1.0) < 1e-12:
            lines.append(f"bandwidth = {self.observer_bandwidth:.10g}")
        else:
            b1, b2, b3 = self.observer_betas
            lines += [f"beta1 = {b1:.10g}", f"beta2 = {b2:.10g}", f"beta3 = {b3:.10g}"]
        lines += [
            "",
            "[controller]",
            f'type = "{self.controller}"',
            f"kp = {kp:.10g}",
            f"kd = {kd:.10g}",
        ]
        return "\n".join(lines) + "\n"

    def to_dict(self) -> dict[str, Any]:
        """The tuned values and gains as a JSON-ready dict."""
        kp, kd = self.kp_kd
        b1, b2, b3 = self.observer_betas
        return {
            "controller": self.controller,
            "weight": self.weight,
            "torque_limit": self.torque_limit,
            "observer_bandwidth": self.observer_bandwidth,
            "observer_damping": self.observer_damping,
            "controller_bandwidth": self.controller_bandwidth,
            "controller_damping": self.controller_damping,
            "beta": [b1, b2, b3],
            "kp": kp,
            "kd": kd,
            "cost": self.cost,
            "baseline_cost": self.baseline_cost,
            "baseline": self.baseline,
            "metrics": self.metrics,
            "baseline_metrics": self.baseline_metrics,
            "evaluations": self.evaluations,
            "bounds": {k: list(v) for k, v in self.bounds.items()},
        }


def cost_of(metrics: Any, weight: float, torque_limit: float | None) -> Any:
    """The tuner's cost from a metrics row or DataFrame (vectorised over rows).

    ``rms_error + weight * control_energy``; diverged or non-finite runs cost
    ``PENALTY``; a peak torque above ``torque_limit`` adds ``PENALTY * (1 + excess)``.
    """
    rms = np.asarray(metrics["rms_error"], dtype=float)
    energy = np.asarray(metrics["control_energy"], dtype=float)
    torque = np.asarray(metrics["max_torque"], dtype=float)
    diverged = np.asarray(metrics["diverged"], dtype=bool)
    cost = rms + weight * energy
    if torque_limit is not None:
        excess = np.maximum(torque / torque_limit - 1.0, 0.0)
        cost = np.where(excess > 0.0, cost + PENALTY * (1.0 + excess), cost)
    bad = diverged | ~np.isfinite(cost)
    return np.where(bad, PENALTY * 10.0, cost)


def _base_without_observer_gains(sc: Scenario) -> Scenario:
    data = sc.model_dump(exclude_none=True)
    for key in ("bandwidth", "beta1", "beta2", "beta3"):
        data["observer"].pop(key, None)
    return Scenario.model_validate(data)


def evaluate_gains(
    sc: Scenario,
    observer_bw: Any,
    controller_bw: Any,
    *,
    observer_damping: float = 1.0,
    controller_damping: float = 1.0,
    controller: str | None = None,
    backend: str = "auto",
) -> Any:
    """One batched simulation of ``sc`` for each pair of bandwidths; the metrics DataFrame."""
    from eeso.sim import simulate_batch

    wo = np.atleast_1d(np.asarray(observer_bw, dtype=float))
    wc = np.atleast_1d(np.asarray(controller_bw, dtype=float))
    betas = np.array([observer_gains(w, observer_damping) for w in wo])
    gains = np.array([controller_gains(w, controller_damping) for w in wc])
    base = _base_without_observer_gains(sc)
    vary = {
        "observer.beta1": betas[:, 0].tolist(),
        "observer.beta2": betas[:, 1].tolist(),
        "observer.beta3": betas[:, 2].tolist(),
        "controller.kp": gains[:, 0].tolist(),
        "controller.kd": gains[:, 1].tolist(),
    }
    return simulate_batch(base, vary, controller=controller, backend=backend)


def tune(
    sc: Scenario,
    *,
    controller: str | None = None,
    weight: float = 1e-4,
    torque_limit: float | None = None,
    observer_range: tuple[float, float] | None = None,
    controller_range: tuple[float, float] | None = None,
    observer_damping: float | None = None,
    controller_damping: float | None = None,
    maxiter: int = 12,
    popsize: int = 8,
    seed: int = 0,
    backend: str = "auto",
    progress: Callable[[int, int], None] | None = None,
) -> TuneResult:
    """Search observer and controller bandwidths minimising the cost (see module docstring).

    Parameters
    ----------
    sc : the scenario to tune on (its reference, disturbance, horizon...).
    controller : default the scenario's ``controller.type``; one of :func:`tunable`.
    weight : weight of the control energy in the cost, >= 0.
    torque_limit : largest allowed peak wheel torque [N m]; None: no limit.
    observer_range, controller_range : search intervals for ``w_o``, ``w_c`` [rad/s];
        default a factor 4 either side of the scenario's (``w_o <= 0.4 / Ts``).
    observer_damping, controller_damping : kept fixed; default the scenario's own.
    maxiter, popsize, seed : differential-evolution settings (one batched simulation
        of ``2 * popsize`` runs per generation; ``seed`` makes the search repeatable).
    backend : the simulation engine (``"auto"``, ``"numba"``, ``"numpy"``).
    progress : called as ``progress(done, total)`` after each batched simulation:
        ``total = maxiter + 2`` (the initial population, ``maxiter`` generations, the
        final side-by-side run); a search that converges early jumps to ``total``.

    The scenario's own gains seed the population and differential evolution keeps its
    best member, so the result never costs more than the scenario's gains.

    Examples
    --------
    >>> import eeso
    >>> from eeso.analysis import tune
    >>> sc = eeso.load_scenario(overrides={"simulation.duration": 6.0})
    >>> res = tune(sc, maxiter=1, popsize=3)  # doctest: +SKIP
    >>> res.cost <= res.baseline_cost  # doctest: +SKIP
    True
    """
    from scipy.optimize import differential_evolution

    name = controller or sc.controller.type
    if name not in tunable():
        raise ValueError(
            f"controller must be one of {tunable()} (tune searches the observer bandwidth and "
            f"kp, kd; the gains of {name!r} are other ones); got {name!r}"
        )
    if not np.isfinite(weight) or weight < 0.0:
        raise ValueError(f"weight must be finite and >= 0; got {weight!r}")
    if torque_limit is not None:
        torque_limit = _positive(torque_limit, "torque_limit")
    if maxiter < 1 or popsize < 2:
        raise ValueError(f"maxiter must be >= 1 and popsize >= 2; got {maxiter}, {popsize}")
    wo0, zo0 = observer_bandwidth(*sc.observer.gains())
    wc0, zc0 = controller_bandwidth(sc.controller.kp, sc.controller.kd)
    zo = _positive(observer_damping, "observer damping") if observer_damping else zo0
    zc = _positive(controller_damping, "controller damping") if controller_damping else zc0
    ts = float(getattr(sc.controller, "sample_period", None) or sc.simulation.dt)
    lo_o, hi_o = observer_range or (wo0 / 4.0, min(4.0 * wo0, 0.4 / ts))
    lo_c, hi_c = controller_range or (wc0 / 4.0, 4.0 * wc0)
    for lo, hi, what in ((lo_o, hi_o, "observer"), (lo_c, hi_c, "controller")):
        if not (np.isfinite(lo) and np.isfinite(hi) and 0.0 < lo < hi):
            raise ValueError(f"{what} bandwidth range must satisfy 0 < low < high; got {lo}, {hi}")
    bounds = [(np.log10(lo_o), np.log10(hi_o)), (np.log10(lo_c), np.log10(hi_c))]
    x0 = None
    if zo == zo0 and zc == zc0 and lo_o <= wo0 <= hi_o and lo_c <= wc0 <= hi_c:
        x0 = np.log10([wo0, wc0])

    evaluations, batches, total = 0, 0, maxiter + 2

    def batch(wo: Any, wc: Any, last: bool = False) -> Any:
        nonlocal evaluations, batches
        evaluations += len(np.atleast_1d(wo))
        df = evaluate_gains(
            sc, wo, wc, observer_damping=zo, controller_damping=zc, controller=name, backend=backend
        )
        batches = total if last else min(batches + 1, total - 1)
        if progress is not None:
            progress(batches, total)
        return df

    def objective(x: Any) -> Any:
        x = np.asarray(x, dtype=float)
        if x.ndim == 1:
            x = x[:, None]
        df = batch(10.0 ** x[0], 10.0 ** x[1])
        return np.asarray(cost_of(df, weight, torque_limit), dtype=float)

    params = inspect.signature(differential_evolution).parameters
    rng_kw = {"rng": np.random.default_rng(seed)} if "rng" in params else {"seed": seed}
    opt = differential_evolution(
        objective,
        bounds,
        maxiter=maxiter,
        popsize=popsize,
        polish=False,
        vectorized=True,
        updating="deferred",
        init="latinhypercube",
        x0=x0,
        **rng_kw,
    )
    best = 10.0 ** np.asarray(opt.x, dtype=float)
    # Re-evaluate the best and the scenario's own gains side by side (deterministic engine).
    final = batch([best[0], wo0], [best[1], wc0], last=True)
    costs = np.asarray(cost_of(final, weight, torque_limit), dtype=float)
    rows = final.to_dict(orient="records")
    if costs[1] < costs[0] and zo == zo0 and zc == zc0:
        best, costs, rows = np.array([wo0, wc0]), costs[[1, 1]], [rows[1], rows[1]]
    return TuneResult(
        controller=name,
        weight=float(weight),
        torque_limit=torque_limit,
        observer_bandwidth=float(best[0]),
        observer_damping=float(zo),
        controller_bandwidth=float(best[1]),
        controller_damping=float(zc),
        cost=float(costs[0]),
        baseline_cost=float(costs[1]),
        baseline={
            "observer_bandwidth": wo0,
            "controller_bandwidth": wc0,
            "kp": sc.controller.kp,
            "kd": sc.controller.kd,
        },
        metrics=_clean(rows[0]),
        baseline_metrics=_clean(rows[1]),
        evaluations=evaluations,
        bounds={"observer_bandwidth": (lo_o, hi_o), "controller_bandwidth": (lo_c, hi_c)},
    )


def _clean(row: dict[str, Any]) -> dict[str, Any]:
    """The metrics of a batch row as JSON-ready values, without the varied gain columns."""
    return json_ready(
        {k: v for k, v in row.items() if not k.startswith(("observer.", "controller."))}
    )


__all__ = [
    "PENALTY",
    "TuneResult",
    "controller_bandwidth",
    "controller_gains",
    "cost_of",
    "evaluate_gains",
    "observer_bandwidth",
    "observer_gains",
    "tunable",
    "tune",
]
