"""Markdown cells and tables of the report: :func:`matched_table_md` and the cell format."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from eeso.analysis.matching import MatchResult


def fmt_cell(v: Any) -> str:
    """Table cell: 3 significant digits (no exponent from 1000 up); ``None`` -> "n/a".

    ``None`` is an undefined metric, e.g. a settling time when the error never settles.
    """
    if v is None:
        return "n/a"
    if isinstance(v, bool):
        return "yes" if v else "no"
    v = float(v)
    return f"{v:.0f}" if 1e3 <= abs(v) < 1e6 else f"{v:.3g}"


def md_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """A Markdown table: the header row, the rule, one line per row of cells.

    Examples
    --------
    >>> print(md_table(["a", "b"], [["1", "2"]]))
    | a | b |
    |---|---|
    | 1 | 2 |
    """
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def matched_table_md(matched: MatchResult) -> str:
    """Markdown table of the matched-performance comparison (reference row first)."""
    header = [
        "controller",
        "tuned",
        "k_p",
        "k_d",
        "w_o",
        "steady max error [m]",
        "control energy [N² m² s]",
        "x EESO",
        "peak torque [N m]",
        "x EESO",
    ]
    rows = []
    for r in matched.table():
        what = "paper's gains" if r["controller"] == "eeso" else f"{r['knob']} bandwidth"
        if not r["reached"]:
            what += " (target not reached)"
        rows.append(
            [
                f"`{r['controller']}`",
                what,
                fmt_cell(r["kp"]),
                fmt_cell(r["kd"]),
                fmt_cell(r["observer_bandwidth"]),
                fmt_cell(r["error"]),
                fmt_cell(r["control_energy"]),
                fmt_cell(r["energy_ratio"]),
                fmt_cell(r["max_torque"]),
                fmt_cell(r["torque_ratio"]),
            ]
        )
    return md_table(header, rows)


__all__ = ["fmt_cell", "matched_table_md", "md_table"]
