"""The conditions behind the claims: other starts, windows, tolerances, the observer's start.

A claim's number holds under conditions; this module measures the same quantity under
the others that matter, so the report can state each one beside its conditions:

- :func:`reference_starts`: the heading point started on ``r(0)``, the robot at rest or
  moving with the reference (``p'(0) = r'(0)``);
- :func:`energy_conditions`: the paper's ESO at its matched gains against the EESO, whole
  run and steady window, from the paper's start and from both starts on the reference;
- :func:`lookahead_conditions`: where the paper's gains stop converging in ``l``, per start
  and tolerance, beside the ``l`` at which the linearised loop loses stability;
- :func:`z2_conditions`: the effect of ``observer.z2_init = "reference"``;
- :func:`operations_conditions`: operations per sample of the generated C
  (:func:`eeso.analysis.operations.operation_counts`);
- the trade-off front (:func:`eeso.analysis.tradeoff.tradeoff_front`) and the matched
  comparison repeated with a noisy sensor (:data:`NOISE_STD` on the measured pose).

:func:`run_conditions` runs them all into a :class:`Conditions`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from eeso.reproduce.measures import window_energy
from eeso.scenario import Scenario, with_overrides
from eeso.sim import simulate, simulate_batch

if TYPE_CHECKING:
    from eeso.analysis.matching import MatchResult
    from eeso.analysis.tradeoff import Tradeoff

#: looks-ahead [m] of the ``l`` scan (the paper scenario's edge lies between 0.28 and 0.3)
LOOKAHEADS = (0.25, 0.275, 0.28, 0.285, 0.29, 0.295, 0.3, 0.31, 0.325, 0.35, 0.4)
#: the noisy sensor [m, m, rad] of the trade-off front and the noisy matched comparison
NOISE_STD = (1e-3, 1e-3, 1e-3)
#: a tolerance [m] tighter than the default 0.5 m, for the ``l`` scan
TIGHT_TOLERANCE = 0.01
#: the longer horizon of the ``l`` scan [s]: a run that grows is caught there too
LONG_HORIZON = 60.0
START_NAMES = {
    "paper": "the paper's start (3, 1, 0)",
    "at_rest": "on the reference, at rest (p(0) = r(0), v = w = 0)",
    "moving": "on the reference, moving with it (p(0) = r(0), p'(0) = r'(0))",
}


def reference_starts(sc: Scenario, l: float | None = None) -> dict[str, dict[str, float]]:
    """Overrides that put the heading point on ``r(0)``: ``"at_rest"`` and ``"moving"``.

    The body points along ``r'(0)``, ``l`` (default the scenario's) behind ``r(0)``;
    ``"moving"`` adds ``v = |r'(0)|``, so ``p'(0) = r'(0)``.

    Examples
    --------
    >>> from eeso.scenario import Scenario
    >>> reference_starts(Scenario())["moving"]  # doctest: +ELLIPSIS
    {'initial.x': 5.0, 'initial.y': -1.0, 'initial.phi': 1.57..., 'initial.v': 5.0}
    """
    r = sc.reference.build().evaluate(0.0)
    look = float(sc.robot.l if l is None else l)
    phi = math.atan2(float(r.dy), float(r.dx))
    pose = {
        "initial.x": float(r.x) - look * math.cos(phi),
        "initial.y": float(r.y) - look * math.sin(phi),
        "initial.phi": phi,
    }
    speed = math.hypot(float(r.dx), float(r.dy))
    return {"at_rest": dict(pose), "moving": {**pose, "initial.v": speed}}


def _starts(sc: Scenario) -> dict[str, Scenario]:
    return {"paper": sc, **{k: with_overrides(sc, v) for k, v in reference_starts(sc).items()}}


def energy_conditions(
    sc: Scenario, matched: MatchResult, backend: str = "auto"
) -> list[dict[str, Any]]:
    """The paper's ESO at its matched gains against the EESO, from each start of :data:`START_NAMES`.

    Each row: the start, both runs' whole-run energy and steady-window energy
    (``t >= steady_state_from``), their ratios (ESO over EESO) and steady max errors.
    """
    m = next(x for x in matched.matches if (x.controller, x.knob) == ("eso", "controller"))
    gains = {"controller.kp": m.kp, "controller.kd": m.kd}
    t_ss = float(sc.simulation.steady_state_from)
    rows = []
    for key, base in _starts(sc).items():
        ee = simulate(base, controller="eeso", backend=backend)
        es = simulate(with_overrides(base, gains), controller="eso", backend=backend)
        w_ee, w_es = window_energy(ee, t_ss), window_energy(es, t_ss)
        e_ee, e_es = ee.metrics["control_energy"], es.metrics["control_energy"]
        rows.append(
            {
                "start": key,
                "kp": m.kp,
                "kd": m.kd,
                "energy_eeso": e_ee,
                "energy_eso": e_es,
                "energy_ratio": e_es / e_ee,
                "window_energy_eeso": w_ee,
                "window_energy_eso": w_es,
                "window_ratio": w_es / w_ee,
                "max_error_eeso": ee.metrics["max_error"],
                "max_error_eso": es.metrics["max_error"],
            }
        )
    return rows


def linear_lookahead_edge(sc: Scenario, controller: str = "eeso") -> float | None:
    """The ``l`` [m] below which the loop linearised about the reference is unstable.

    Bisection on the spectral radius of the sampled loop
    (:mod:`eeso.analysis.certificate`) between 0.05 m and the scenario's ``l``, to 0.1 mm;
    ``None`` when the scenario's own ``l`` is already unstable.
    """
    from eeso.analysis.certificate import _build
    from eeso.analysis.classes import NoCertificate

    def stable(l: float) -> bool:
        try:
            s = with_overrides(sc, {"robot.l": l})
            return _build(s, controller, channels=False).spectral_radius < 1.0
        except NoCertificate:
            return False

    lo, hi = 0.05, float(sc.robot.l)
    if not stable(hi):
        return None
    if stable(lo):
        return lo
    while hi - lo > 1e-4:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if stable(mid) else (mid, hi)
    return hi


def _edge(ls: np.ndarray, ok: np.ndarray) -> float | None:
    """The smallest ``l`` from which every larger ``l`` of the scan converges."""
    if not ok[-1]:
        return None
    bad = np.flatnonzero(~ok)
    return float(ls[0] if bad.size == 0 else ls[bad[-1] + 1])


def lookahead_conditions(sc: Scenario, backend: str = "auto") -> dict[str, Any]:
    """Where the paper's gains stop converging in ``l``: per start, tolerance and horizon.

    Scans :data:`LOOKAHEADS` from the paper's start and from on the reference, moving
    with it (the body placed ``l`` behind ``r(0)`` for each ``l``); a run counts when its
    verdict is converged (the ``converged`` metric: not diverged, a steady max error at
    most the tolerance, and not growing over the steady window), at the scenario's
    tolerance (0.5 m by default) and :data:`TIGHT_TOLERANCE`, over the scenario's horizon
    (``edge``, ``edge_tight``) and over :data:`LONG_HORIZON` (``edge_long``,
    ``edge_tight_long``).
    """
    ls = np.array(LOOKAHEADS)
    tol = float(sc.simulation.convergence_tolerance)
    horizon = float(sc.simulation.duration)
    out: dict[str, Any] = {
        "lookaheads": ls.tolist(),
        "tolerance": tol,
        "tight": TIGHT_TOLERANCE,
        "horizon": horizon,
        "long_horizon": LONG_HORIZON,
    }
    for key in ("paper", "moving"):
        vary: dict[str, list[float]] = {"robot.l": ls.tolist()}
        if key == "moving":
            starts = [reference_starts(sc, l)["moving"] for l in ls]
            for k in starts[0]:
                vary[k] = [s[k] for s in starts]
        row: dict[str, Any] = {}
        for suffix, duration in (("", horizon), ("_long", LONG_HORIZON)):
            for name, t in (("edge", tol), ("edge_tight", TIGHT_TOLERANCE)):
                over = {"simulation.convergence_tolerance": t, "simulation.duration": duration}
                df = simulate_batch(
                    with_overrides(sc, over), vary, controller="eeso", backend=backend
                )
                row[name + suffix] = _edge(ls, df["converged"].to_numpy(bool))
                if name == "edge" and suffix == "":
                    div = df["diverged"].to_numpy(bool)
                    err = np.where(div, np.inf, df["max_error"].to_numpy(float))
                    row["max_error"] = [None if not math.isfinite(e) else float(e) for e in err]
                    row["final_error"] = [float(v) for v in df["final_error"]]
                    row["growing"] = [bool(v) for v in df["growing"]]
        out[key] = row
    out["linear_edge"] = linear_lookahead_edge(sc)
    return out


def z2_conditions(sc: Scenario, backend: str = "auto") -> list[dict[str, Any]]:
    """The EESO with ``observer.z2_init`` "zero" and "reference", from each start of :data:`START_NAMES`."""
    rows = []
    for key, base in _starts(sc).items():
        for z2 in ("zero", "reference"):
            m = simulate(
                with_overrides(base, {"observer.z2_init": z2}), controller="eeso", backend=backend
            ).metrics
            rows.append(
                {"start": key, "z2_init": z2}
                | {k: m[k] for k in ("iae", "control_energy", "max_torque", "max_error")}
            )
    return rows


def operations_conditions(sc: Scenario) -> dict[str, dict[str, Any]]:
    """Operations per sample of the generated C for ``eeso``, ``eso`` and ``eso-ff``.

    Empty when the C generator's sympy is not installed (``pip install "eeso[export]"``):
    the computing-resources claim is then "not judged".
    """
    import importlib.util

    if importlib.util.find_spec("sympy") is None:
        return {}
    from eeso.analysis.operations import operation_counts

    return {c: operation_counts(sc, c).to_dict() for c in ("eeso", "eso", "eso-ff")}


@dataclass(frozen=True)
class Conditions:
    """What :func:`run_conditions` measured (JSON-ready mappings and lists)."""

    energy: list[dict[str, Any]]
    lookahead: Mapping[str, Any]
    z2_init: list[dict[str, Any]]
    operations: Mapping[str, Mapping[str, Any]]
    tradeoff: Tradeoff | None = None
    noisy_matched: MatchResult | None = None

    def to_dict(self) -> dict[str, Any]:
        """The measurements as one JSON-ready dict."""
        return {
            "energy": self.energy,
            "lookahead": dict(self.lookahead),
            "z2_init": self.z2_init,
            "operations": {k: dict(v) for k, v in self.operations.items()},
            "noise_std": list(NOISE_STD),
            "tradeoff": None if self.tradeoff is None else self.tradeoff.to_dict(),
            "noisy_matched": None if self.noisy_matched is None else self.noisy_matched.to_dict(),
        }


def run_conditions(
    sc: Scenario, matched: MatchResult, backend: str = "auto", *, noise: bool = True
) -> Conditions:
    """Every measurement of this module on ``sc`` (the paper scenario in the reproduction).

    ``noise`` adds the trade-off front and the matched comparison with the noisy sensor.
    """
    from eeso.analysis.matching import match_performance
    from eeso.analysis.tradeoff import tradeoff_front

    return Conditions(
        energy=energy_conditions(sc, matched, backend),
        lookahead=lookahead_conditions(sc, backend),
        z2_init=z2_conditions(sc, backend),
        operations=operations_conditions(sc),
        tradeoff=tradeoff_front(sc, noise_std=NOISE_STD, backend=backend) if noise else None,
        noisy_matched=match_performance(
            with_overrides(sc, {"sensor.noise_std": list(NOISE_STD)}), backend=backend
        )
        if noise
        else None,
    )


__all__ = [
    "LOOKAHEADS",
    "NOISE_STD",
    "START_NAMES",
    "TIGHT_TOLERANCE",
    "Conditions",
    "energy_conditions",
    "linear_lookahead_edge",
    "lookahead_conditions",
    "operations_conditions",
    "reference_starts",
    "run_conditions",
    "z2_conditions",
]
