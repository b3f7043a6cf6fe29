"""The paper's claims about its simulation (§4), judged as the paper words them.

Each :class:`Claim` quotes the paper, names the figure the sentence is about, and gives
its verdict and numbers first under the paper's own conditions (the figure's start, the
paper's controllers and gains) and then, labelled, under broader ones (every start of
Fig. 5, the fair ``eso-ff`` baseline). :func:`check_claims` checks the four claims
against a :class:`~eeso.reproduce.runs.Reproduction` and, for the energy claim, a
matched-performance comparison (:func:`eeso.analysis.match_performance`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from eeso.reproduce.computing import computing_claim
from eeso.reproduce.measures import (
    OVERSHOOT_BAND,
    PHI_BAND,
    axis_overshoot,
    geometric_heading_offset,
    overshoot,
    phi_overshoot,
    phi_settling_time,
    window_energy,
)
from eeso.reproduce.runs import PAPER_INITIAL_CONDITIONS, PAPER_START, Reproduction
from eeso.reproduce.verdicts import VERDICTS, Claim
from eeso.sim import Result

if TYPE_CHECKING:
    from eeso.analysis.matching import MatchResult
    from eeso.reproduce.conditions import Conditions


def _mm(v: float) -> str:
    return f"{1e3 * v:.3g} mm"


def _span(values: Sequence[float], digits: int = 3) -> str:
    """``"a to b"`` (or ``"a"`` when they agree to ``digits`` significant digits)."""
    lo, hi = f"{min(values):.{digits}g}", f"{max(values):.{digits}g}"
    return lo if lo == hi else f"{lo} to {hi}"


def _matched(matched: MatchResult | None, controller: str, knob: str) -> Any:
    if matched is None:
        return None
    for m in matched.matches:
        if m.controller == controller and m.knob == knob:
            return m
    return None


def check_claims(
    rep: Reproduction, matched: MatchResult | None = None, conditions: Conditions | None = None
) -> list[Claim]:
    """The paper's claims about its simulation (§4), judged against ``rep``.

    ``matched`` (from :func:`eeso.analysis.match_performance` on the paper scenario) is
    what the energy claim is about ("to achieve the same control performance"); without
    it that claim is "not judged". ``conditions``
    (:func:`eeso.reproduce.conditions.run_conditions`) adds the energy at matched error
    in the steady window and from starts on the reference, and a fifth claim, on
    computing resources (operations per sample of the generated C).
    """
    labels = [ic[0] for ic in PAPER_INITIAL_CONDITIONS]

    def by_start(values: Sequence[Any]) -> dict[str, Any]:
        return dict(zip(labels, values, strict=True))

    n_ic = len(labels)
    ee = [rep.result("eeso", i) for i in range(n_ic)]
    es = [rep.result("eso", i) for i in range(n_ic)]
    ff = [rep.result("eso-ff", i) for i in range(n_ic)]
    offset = geometric_heading_offset(rep.scenario) or 0.0
    start = labels[PAPER_START]
    at_start = f"EESO from {start} = (3, 1, 0), the start of Figs. 2-4"
    five = "all five starts q1-q5 of Fig. 5"
    claims = []

    # 1. Fig. 3: "the WMR can track the given trajectory fast without any overshoot"
    ov = [overshoot(r) for r in ee]
    ov_rel = [o / float(np.linalg.norm(r.error[0])) for o, r in zip(ov, ee, strict=True)]
    ph = phi_overshoot(ee[PAPER_START], offset)
    (ox, oy), (fx, fy) = axis_overshoot(ee[PAPER_START])
    worst = int(np.argmax(ov_rel))
    n_ok = sum(o <= OVERSHOOT_BAND for o in ov_rel)
    claims.append(
        Claim(
            key="no_overshoot",
            paper="The x, y, and phi tracking results in Fig. 3 show that the WMR can track the "
            "given trajectory fast without any overshoot",
            figure="Fig. 3",
            conditions=at_start,
            verdict="holds" if ov_rel[PAPER_START] <= OVERSHOOT_BAND else "does not hold",
            detail=(
                f"the heading point passes the reference by {_mm(ov[PAPER_START])} "
                f"({100 * ov_rel[PAPER_START]:.2g} % of the initial error, inside the "
                f"{100 * OVERSHOOT_BAND:g} % band) and phi passes its steady value by "
                f"{ph:.2g} rad; it enters the 2 % band in "
                f"{ee[PAPER_START].metrics['settling_time']:.2g} s. Per axis, as Fig. 3 draws "
                f"x and y, x_e passes 0 by {_mm(ox)} ({100 * fx:.2g} % of its initial error) "
                f"and y_e by {_mm(oy)} ({100 * fy:.2g} %): a small overshoot on each axis, "
                "inside the same band, larger than the projection on e(0) shows."
            ),
            broader_conditions=f"{five}, which the paper does not claim it for",
            broader_verdict="holds" if n_ok == n_ic else "partly holds",
            broader=(
                f"{n_ok} of {n_ic} starts stay inside {100 * OVERSHOOT_BAND:g} %; the largest "
                f"overshoot is {_mm(ov[worst])} ({100 * ov_rel[worst]:.2g} % of the initial "
                f"error, from {labels[worst]})."
            ),
            numbers={
                "overshoot_m": by_start(ov),
                "overshoot_fraction": by_start(ov_rel),
                "phi_overshoot_rad_at_start": ph,
                "axis_overshoot_m_at_start": {"x": ox, "y": oy},
                "axis_overshoot_fraction_at_start": {"x": fx, "y": fy},
                "band": OVERSHOOT_BAND,
            },
        )
    )

    # 2. Fig. 4: "all the error signals converge to 0 in a short time"
    ts = [r.metrics["settling_time"] for r in ee]
    tphi = [phi_settling_time(r, offset) for r in ee]
    rms = ee[PAPER_START].metrics["rms_error"]
    ts_max = max((v for v in ts if v is not None), default=float("nan"))
    tphi_max = max((v for v in tphi if v is not None), default=float("nan"))
    settled = all(v is not None for v in ts)
    claims.append(
        Claim(
            key="errors_converge",
            paper="The tracking errors x_e, y_e, and phi_e are plotted in Fig. 4, and all the "
            "error signals converge to 0 in a short time",
            figure="Fig. 4",
            conditions=at_start,
            verdict="partly holds" if ts[PAPER_START] is not None else "does not hold",
            detail=(
                f"x_e and y_e enter the 2 % band of their initial size in "
                f"{_sec(ts[PAPER_START])} but settle on a residual of {_mm(rms)} RMS, not 0 "
                "(ultimately bounded, as eq. (47) states; z3 lags the time-varying D - r''); "
                f"phi_e settles in {_sec(tphi[PAPER_START])} on {offset:.3f} rad = "
                "-asin(l/radius), the geometry of heading-point control, not on 0."
            ),
            broader_conditions=five,
            broader_verdict="partly holds" if settled else "does not hold",
            broader=(
                f"x_e and y_e settle within {ts_max:.2g} s and phi_e within {tphi_max:.2g} s "
                f"(band {PHI_BAND} rad) from every start, on the same residual and offset."
            ),
            numbers={
                "settling_time_s": by_start(ts),
                "steady_rms_error_m": rms,
                "phi_settling_time_s": by_start(tphi),
                "phi_steady_offset_rad": offset,
            },
        )
    )

    # 3. Figs. 6-8: "the controlled errors of x and y of the ESO based controller are greater"
    def ratios(a: list[Result], b: list[Result], key: str) -> list[float]:
        return [y.metrics[key] / x.metrics[key] for x, y in zip(a, b, strict=True)]

    rms_ratio, iae_ratio = ratios(ee, es, "rms_error"), ratios(ee, es, "iae")
    ff_ratio = ratios(ee, ff, "rms_error")
    bigger_all = all(r > 1 for r in rms_ratio + iae_ratio)
    claims.append(
        Claim(
            key="eso_errors_larger",
            paper="The controlled errors of x and y of the ESO based controller are greater "
            "than the proposed method",
            figure="Figs. 6-8 against Figs. 2-4",
            conditions=f"the paper's ESO (`eso`, no r'' feed-forward) and the EESO from {start}, "
            "same gains",
            verdict="holds" if rms_ratio[PAPER_START] > 1 else "does not hold",
            detail=(
                f"the ESO's steady RMS error is {rms_ratio[PAPER_START]:.3g} times the EESO's "
                f"({_mm(es[PAPER_START].metrics['rms_error'])} against {_mm(rms)}), its IAE "
                f"{iae_ratio[PAPER_START]:.2g} times."
            ),
            broader_conditions=f"{five}; and `eso-ff`, an ESO given r''",
            broader_verdict="holds" if bigger_all and min(ff_ratio) > 1 else "partly holds",
            broader=(
                f"steady RMS error {_span(rms_ratio)} times and IAE {_span(iae_ratio, 2)} times "
                f"the EESO's on every start. Most of the gap is the missing r'' feed-forward, "
                f"yet `eso-ff` still has {_span(ff_ratio, 2)} times the EESO's steady error."
            ),
            numbers={
                "rms_ratio_eso_over_eeso": by_start(rms_ratio),
                "iae_ratio_eso_over_eeso": by_start(iae_ratio),
                "rms_ratio_esoff_over_eeso": by_start(ff_ratio),
            },
        )
    )
    claims.append(_energy_claim(rep, ee, es, matched, conditions))
    if conditions is not None:
        claims.append(computing_claim(conditions))
    return claims


def _energy_claim(
    rep: Reproduction,
    ee: list[Result],
    es: list[Result],
    matched: MatchResult | None,
    conditions: Conditions | None = None,
) -> Claim:
    """4. §4 text: "To achieve the same control performance, the ESO needs more energy"."""
    start = PAPER_INITIAL_CONDITIONS[PAPER_START][0]
    e_ee, e_es = (
        ee[PAPER_START].metrics["control_energy"],
        es[PAPER_START].metrics["control_energy"],
    )
    t_ss = float(rep.scenario.simulation.steady_state_from)
    err_ratio = es[PAPER_START].metrics["rms_error"] / ee[PAPER_START].metrics["rms_error"]
    equal_gains = (
        f"With equal gains (not equal performance) the ESO uses {e_es / e_ee:.3g} times the "
        f"EESO's energy ({e_es:.3g} against {e_ee:.3g} N² m² s; from t = {t_ss:g} s on "
        f"{window_energy(es[PAPER_START], t_ss):.4g} against "
        f"{window_energy(ee[PAPER_START], t_ss):.4g}) at {err_ratio:.3g} times its steady "
        "RMS error."
    )
    numbers: dict[str, Any] = {
        "equal_gains_energy_eeso": e_ee,
        "equal_gains_energy_eso": e_es,
    }
    paper_eso = _matched(matched, "eso", "controller")
    fair = _matched(matched, "eso-ff", "observer")
    fair_c = _matched(matched, "eso-ff", "controller")
    if matched is None or paper_eso is None:
        return Claim(
            key="eso_more_energy",
            paper="To achieve the same control performance, the ESO needs more energy than the EESO",
            figure="§4 text after Figs. 6-8, no figure; here: the matched_performance figure",
            conditions=f"the paper's ESO tuned to the EESO's steady error, from {start}",
            verdict="not judged",
            detail="no matched-performance comparison was run. " + equal_gains,
            broader_conditions="`eso-ff` tuned to the same error",
            broader_verdict="not judged",
            broader="no matched-performance comparison was run.",
            numbers=numbers,
        )
    ref = matched.reference
    numbers["matched"] = matched.to_dict()
    r_paper = paper_eso.control_energy / ref.control_energy
    verdict = "holds" if paper_eso.reached and r_paper > 1.0 else "does not hold"
    detail = (
        f"to reach the EESO's steady max error of {_mm(matched.target)} the paper's ESO needs "
        f"kp = {paper_eso.kp:.4g}, kd = {paper_eso.kd:.3g} (controller bandwidth at the "
        f"paper's damping) and then {paper_eso.control_energy:.4g} N² m² s, {r_paper:.3g} "
        f"times the EESO's {ref.control_energy:.3g}, with a peak torque of "
        f"{paper_eso.max_torque:.4g} N m against {ref.max_torque:.3g}. Raising its observer "
        "bandwidth instead cannot reach the target: the missing r'' feed-forward sets the "
        f"floor. {_energy_conditions(conditions)}{equal_gains}"
    )
    if conditions is not None:
        numbers["at_matched_error"] = conditions.energy
    parts = []
    broader_verdict = "holds"
    for m, what in ((fair, "observer bandwidth"), (fair_c, "controller bandwidth")):
        if m is None:
            continue
        r = m.control_energy / ref.control_energy
        if not m.reached:
            parts.append(f"`eso-ff` does not reach the target by its {what}")
            continue
        if r <= 1.0:
            broader_verdict = "does not hold"
        parts.append(
            f"`eso-ff` reaches it with {what} "
            + (f"w_o = {m.observer_bandwidth:.3g}" if what.startswith("observer") else
               f"kp = {m.kp:.4g}, kd = {m.kd:.3g}")
            + f" for {r:.3g} times the EESO's energy (peak torque {m.max_torque:.3g} N m)"
        )  # fmt: skip
    if broader_verdict == "does not hold" and any(
        m is not None and m.reached and m.control_energy > ref.control_energy
        for m in (fair, fair_c)
    ):
        broader_verdict = "partly holds"
    return Claim(
        key="eso_more_energy",
        paper="To achieve the same control performance, the ESO needs more energy than the EESO",
        figure="§4 text after Figs. 6-8, no figure; here: the matched_performance figure",
        conditions=f"the paper's ESO (`eso`) tuned to the EESO's steady max error, from {start}",
        verdict=verdict,
        detail=detail,
        broader_conditions="an ESO with full feed-forward (`eso-ff`) tuned to the same error",
        broader_verdict=broader_verdict,
        broader="; ".join(parts) + ".",
        numbers=numbers,
    )


def _energy_conditions(conditions: Conditions | None) -> str:
    """The matched comparison's other conditions: the steady window, the starts on r."""
    if conditions is None:
        return ""
    by = {r["start"]: r for r in conditions.energy}
    p, rest, mov = by["paper"], by["at_rest"], by["moving"]
    return (
        f"That {p['energy_ratio']:.3g}x is all transient: in the steady window (t >= 5 s) "
        f"the matched ESO uses {p['window_ratio']:.3g} times the EESO's energy, from every "
        f"start. Started on the reference at rest (p(0) = r(0)) it uses "
        f"{rest['energy_ratio']:.3g} times the EESO's energy over the whole run; started "
        f"moving with the reference (p'(0) = r'(0) too, which the EESO's z2 = 0 matches "
        f"exactly and the ESO's z2 = 0, its estimate of p', does not) {mov['energy_ratio']:.3g} "
        "times. "
    )


def _sec(v: float | None) -> str:
    return "never" if v is None else f"{v:.2g} s"


__all__ = ["VERDICTS", "Claim", "check_claims"]
