"""The paper's computing-resources claim, judged by operations per sample of the generated C.

The paper (§4) ends its comparison with "the ESO-based controller will consume more
computing resources". :func:`computing_claim` judges it by the operations of one sample
(:func:`eeso.analysis.operations.operation_counts`, measured by
:func:`eeso.reproduce.conditions.operations_conditions`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from eeso.reproduce.verdicts import Claim

if TYPE_CHECKING:
    from eeso.reproduce.conditions import Conditions


def computing_claim(conditions: Conditions) -> Claim:
    """5. §4 text: "The ESO-based controller will consume more computing resources"."""
    ops = conditions.operations
    paper = "The ESO-based controller will consume more computing resources"
    figure = "§4 text after Figs. 6-8, no figure; here: operations per sample of the generated C"
    if not ops:
        missing = (
            "the generated C was not counted: its generator needs sympy, which the core install "
            'leaves out (`pip install "eeso[export]"`).'
        )
        return Claim(
            key="computing_resources",
            paper=paper,
            figure=figure,
            conditions="the paper's ESO (`eso`) and the EESO, their generated C",
            verdict="not judged",
            detail=missing,
            broader_conditions="`eso-ff`",
            broader_verdict="not judged",
            broader=missing,
            numbers={},
        )
    ee, es, ff = ops["eeso"], ops["eso"], ops["eso-ff"]

    def pct(a: float, b: float) -> str:
        return f"{100.0 * (a - b) / b:.2g} %"

    more = es["folded"] > ee["folded"] and es["written"] > ee["written"]
    detail = (
        f"one sample of the paper's ESO takes {es['folded']} floating-point operations "
        f"against the EESO's {ee['folded']} (constants folded, common subexpressions "
        f"shared; {es['written']} against {ee['written']} as the C is written, with "
        f"{ee['trig_calls_written']} sin/cos calls each), {pct(es['folded'], ee['folded'])} "
        "more: the ESO's law forms z2 - r' on each axis where the EESO's uses z2, and its "
        "observer reads y = p where the EESO's y = p - r is the law's own error. The "
        f"observer update is the same {ee['observer_folded']} operations, the state the "
        "same six numbers, and the gains are constants, so the count is the same at "
        "matched performance. The ESO also needs r' as an input; the EESO only r."
    )
    broader = (
        f"`eso-ff`, the ESO given r'', takes {ff['folded']} ({pct(ff['folded'], ee['folded'])} "
        "more than the EESO) and needs r, r' and r''. The difference is real but small: a "
        "few operations of about 80 per sample, the same order as the compiler's own "
        "choices, and the two sin/cos of the heading cost more than all of it."
    )
    return Claim(
        key="computing_resources",
        paper=paper,
        figure=figure,
        conditions="the paper's ESO (`eso`) and the EESO, their generated C, one sample at "
        "the paper's Ts",
        verdict="holds" if more else "does not hold",
        detail=detail,
        broader_conditions="`eso-ff`; what the count means for a processor",
        broader_verdict="holds" if ff["folded"] > ee["folded"] else "does not hold",
        broader=broader,
        numbers={k: dict(v) for k, v in ops.items()},
    )


__all__ = ["computing_claim"]
