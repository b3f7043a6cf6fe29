"""The report's section "Each statement with its conditions", from a :class:`Conditions`.

Tables of what :func:`eeso.reproduce.conditions.run_conditions` measured: the energy at
matched error per start and window, the ``l`` edge per start and tolerance, the EESO's
``z2`` start, and the operations per sample of the generated C.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from eeso.reproduce.tables import fmt_cell, matched_table_md, md_table

if TYPE_CHECKING:
    from eeso.reproduce.conditions import Conditions


def conditions_markdown(c: Conditions) -> str:
    """The report's section on the conditions of each statement (energy, ``l``, ``z2``, operations)."""
    from eeso.reproduce.conditions import START_NAMES

    out = ["## Each statement with its conditions\n"]
    e = c.energy
    out.append(
        "**Energy at matched error.** The paper's ESO at its matched gains "
        f"(k_p = {e[0]['kp']:.4g}, k_d = {e[0]['kd']:.3g}) against the EESO at the paper's "
        "gains, both at the same steady max error, from three starts: the whole run, and the "
        "steady window (t >= 5 s) alone.\n"
    )
    out.append(
        md_table(
            [
                "start",
                "EESO energy",
                "ESO energy",
                "x EESO",
                "window: EESO",
                "window: ESO",
                "x EESO",
            ],
            [
                [
                    START_NAMES[r["start"]],
                    fmt_cell(r["energy_eeso"]),
                    fmt_cell(r["energy_eso"]),
                    fmt_cell(r["energy_ratio"]),
                    fmt_cell(r["window_energy_eeso"]),
                    fmt_cell(r["window_energy_eso"]),
                    fmt_cell(r["window_ratio"]),
                ]
                for r in e
            ],  # fmt: skip
        )
        + "\n"
    )
    lk = c.lookahead
    lin = lk["linear_edge"]
    hz, long = lk.get("horizon", 20.0), lk.get("long_horizon", 60.0)
    out.append(
        "**Where the paper's gains stop converging in l.** The EESO with the paper's gains, "
        f"scanned over l from {lk['lookaheads'][0]:g} to {lk['lookaheads'][-1]:g} m; converged: "
        "the run's verdict (not diverged, a steady max error within the tolerance, and not "
        "growing: the steady window's second half against its first), over a horizon of "
        f"{hz:g} s and of {long:g} s. The edge is the smallest l from which every larger l of "
        "the scan converges. The loop linearised about the "
        + (f"reference loses stability below l = {lin:.3g} m." if lin else "reference is unstable.")
        + "\n"
    )
    rows = []
    for key in ("paper", "moving"):
        d = lk[key]
        at = lk["lookaheads"].index(0.3) if 0.3 in lk["lookaheads"] else None
        rows.append(
            [START_NAMES[key], fmt_cell(d["edge"]), fmt_cell(d.get("edge_long")), fmt_cell(d["edge_tight"]),
             fmt_cell(d.get("edge_tight_long")),
             "diverges" if at is None or d["max_error"][at] is None else fmt_cell(d["max_error"][at]),
             fmt_cell(d["final_error"][at]) if at is not None else "n/a"]
        )  # fmt: skip
    tol, tight = lk["tolerance"], lk["tight"]
    out.append(
        md_table(
            [
                "start",
                f"edge, {tol:g} m, {hz:g} s [m]",
                f"edge, {tol:g} m, {long:g} s [m]",
                f"edge, {tight:g} m, {hz:g} s [m]",
                f"edge, {tight:g} m, {long:g} s [m]",
                f"steady max error at l = 0.3 m, {hz:g} s [m]",
                f"final error at l = 0.3 m, {hz:g} s [m]",
            ],
            rows,
        )  # fmt: skip
        + "\n"
    )
    out.append(
        "**The EESO's z2 start.** `observer.z2_init = \"reference\"` starts z2 at -r'(0), "
        "the error's rate for a robot at rest; the default 0 is the rate for a robot moving "
        "with the reference. Metrics of the EESO, paper's gains:\n"
    )
    out.append(
        md_table(
            [
                "start",
                "z2_init",
                "IAE [m s]",
                "control energy [N² m² s]",
                "peak torque [N m]",
                "steady max error [m]",
            ],
            [
                [
                    START_NAMES[r["start"]],
                    f"`{r['z2_init']}`",
                    fmt_cell(r["iae"]),
                    fmt_cell(r["control_energy"]),
                    fmt_cell(r["max_torque"]),
                    fmt_cell(r["max_error"]),
                ]
                for r in c.z2_init
            ],
        )  # fmt: skip
        + "\n"
    )
    if not c.operations:
        out.append(
            "**Operations per sample** of the generated C: not counted (the C generator needs "
            'sympy: `pip install "eeso[export]"`).\n'
        )
    else:
        out.append(
            "**Operations per sample** of the generated C (`eeso export c`), one ordinary sample "
            "(the law and one observer update): as written (every + - * /, negation and sin/cos "
            "call of the source) and folded (constants folded, 1.0 * x dropped, common "
            "subexpressions shared, no reassociation).\n"
        )
        out.append(
            md_table(
                [
                    "controller",
                    "law, as written",
                    "observer, as written",
                    "sin/cos calls written",
                    "law, folded",
                    "observer, folded",
                    "total, folded",
                    "reference read",
                ],
                [
                    [
                        f"`{k}`",
                        str(v["law_written"]),
                        str(v["observer_written"]),
                        str(v["trig_calls_written"]),
                        str(v["law_folded"]),
                        str(v["observer_folded"]),
                        str(v["folded"]),
                        ", ".join(v["reference_parts"]),
                    ]
                    for k, v in c.operations.items()
                ],
            )  # fmt: skip
            + "\n"
        )
    if c.tradeoff is not None:
        from eeso.analysis.tradeoff import tradeoff_markdown

        out.append(
            "**Trade-off front.** Each method over its observer bandwidth (at the paper's "
            "controller gains) and its controller bandwidth (at the paper's observer), x0.5 to "
            "x4: the steady RMS error with the paper's noise-free sensor, with noise of std "
            f"{c.tradeoff.noise_std[0]:g} on each of x [m], y [m], phi [rad], the noise gain "
            "(steady RMS of the torque's change by the noise, over the noise std) and the "
            "steady torque RMS with noise. The noise gain depends on the bandwidths, not on the "
            "method: at equal noise gain the EESO has the lowest steady error. The figure: "
            "`eeso analyze --tradeoff --out DIR` (DIR/tradeoff.png).\n"
        )
        out.append(tradeoff_markdown(c.tradeoff) + "\n")
    if c.noisy_matched is not None:
        nm = c.noisy_matched
        out.append(
            "**Matched performance with a noisy sensor.** The matched comparison repeated with "
            f"noise of std {c.tradeoff.noise_std[0] if c.tradeoff else 1e-3:g} on the measured "
            f"pose (the target: the EESO's steady max error with that noise, {1e3 * nm.target:.3g} mm); "
            "the noise-free table is the section above.\n"
        )
        out.append(matched_table_md(nm) + "\n")
    return "\n".join(out)


__all__ = ["conditions_markdown"]
