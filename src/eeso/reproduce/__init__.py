"""Reproduction of the paper's §4 simulation: runs, metrics table, claims check, report.

:func:`run_paper` simulates the paper scenario for ``eeso``, ``eso`` and ``eso-ff`` from
the five initial conditions of Fig. 5 (one batched call per controller) and ``ideal`` from
the paper's start ``(3, 1, 0)``; :func:`match_paper` tunes the ESOs to the EESO's steady
error (matched performance). :func:`check_claims` judges the paper's four claims with
numbers; :func:`reproduce` writes the figures, ``report.md`` (or another name) and
``metrics.json``, and an animation.

The package's modules point down: ``runs`` (the runs and :class:`Reproduction`) <-
``measures`` <- ``conditions`` <- ``verdicts`` (:class:`Claim`) <- ``computing`` <- ``claims``
<- ``tables`` <- ``statements`` <- ``report`` <- ``render`` <- ``files``; this face only
re-exports them.

Examples
--------
>>> from eeso.reproduce import run_paper, check_claims   # doctest: +SKIP
>>> rep = run_paper()                                    # doctest: +SKIP
>>> [c.verdict for c in check_claims(rep, match_paper())]  # doctest: +SKIP
['holds', 'partly holds', 'holds', 'holds']

With :func:`run_conditions` a fifth claim (computing resources) and the conditions of
each statement join them.
"""

from eeso.reproduce.claims import Claim, check_claims
from eeso.reproduce.computing import computing_claim
from eeso.reproduce.conditions import Conditions, reference_starts, run_conditions
from eeso.reproduce.files import Written, reproduce, work_units, write_figures
from eeso.reproduce.measures import (
    OVERSHOOT_BAND,
    PHI_BAND,
    axis_overshoot,
    eso_error_floor,
    geometric_heading_offset,
    overshoot,
    phi_overshoot,
    phi_settling_time,
    window_energy,
)
from eeso.reproduce.render import FORMATS, figure_jobs
from eeso.reproduce.report import (
    METRIC_HEADERS,
    TABLE_METRICS,
    Figure,
    comparison_table,
    figure_list,
    matched_table_md,
    metrics_document,
    metrics_table_md,
    pose_label,
    report_markdown,
)
from eeso.reproduce.runs import (
    CONTROLLERS,
    PAPER_INITIAL_CONDITIONS,
    PAPER_START,
    QUICK_DURATION,
    Reproduction,
    match_paper,
    paper_scenario,
    run_paper,
)
from eeso.reproduce.statements import conditions_markdown

__all__ = [
    "CONTROLLERS",
    "FORMATS",
    "METRIC_HEADERS",
    "OVERSHOOT_BAND",
    "PAPER_INITIAL_CONDITIONS",
    "PAPER_START",
    "PHI_BAND",
    "QUICK_DURATION",
    "TABLE_METRICS",
    "Claim",
    "Conditions",
    "Figure",
    "Reproduction",
    "Written",
    "axis_overshoot",
    "check_claims",
    "comparison_table",
    "computing_claim",
    "conditions_markdown",
    "eso_error_floor",
    "figure_jobs",
    "figure_list",
    "geometric_heading_offset",
    "match_paper",
    "matched_table_md",
    "metrics_document",
    "metrics_table_md",
    "overshoot",
    "paper_scenario",
    "phi_overshoot",
    "phi_settling_time",
    "pose_label",
    "reference_starts",
    "report_markdown",
    "reproduce",
    "run_conditions",
    "run_paper",
    "window_energy",
    "work_units",
    "write_figures",
]
