"""The leaderboard of a benchmark run: ``leaderboard.md``, ``leaderboard.html`` and figures.

Both pages are rendered from one list of blocks (headings, paragraphs, tables, images), so
they say the same thing. The figures (:mod:`eeso.bench.figures`) go to ``OUT/figures/``:
``heatmap.png`` (methods x cases), ``families.png`` (per-family bars), ``tradeoff.png``
(steady error against control energy, a panel per family) and ``trajectories.png`` (one
panel per family: its first case, every method). The score is :mod:`eeso.bench.criteria`.
"""

from __future__ import annotations

import html
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from eeso._io import write_atomic, write_text
from eeso.bench.criteria import CRITERIA, ORACLES, WEIGHTS, Board, board
from eeso.bench.score import PENALTY_FACTOR
from eeso.bench.suite import Suite
from eeso.bench.traces import Traces, shown_cases
from eeso.controllers import CONTROLLERS
from eeso.metrics import OUTCOMES

Block = tuple[Any, ...]
FIGURES = {
    "heatmap": "figures/heatmap.png",
    "families": "figures/families.png",
    "tradeoff": "figures/tradeoff.png",
    "trajectories": "figures/trajectories.png",
}


def suite_board(suite: Suite, results: pd.DataFrame) -> Board:
    """:func:`eeso.bench.criteria.board` of ``results`` with the suite's stress cases.

    The reference methods are the registered controllers in ``results`` (a policy never
    sets a reference), the oracles excepted.
    """
    stress = sorted({c.group for c in suite.cases if c.stress})
    refs = [m for m in dict.fromkeys(results["method"]) if m in CONTROLLERS and m not in ORACLES]
    return board(results, stress=stress, reference_methods=refs)


def _q(value: float) -> str:
    return "-" if not np.isfinite(value) else f"{value:.3g}"


def _qr(value: float, rank: float) -> str:
    """A ratio with its rank, ``q (rank)``; the rank left out where there is none (oracles)."""
    return _q(value) if not np.isfinite(rank) else f"{_q(value)} ({int(rank)})"


def score_text() -> list[str]:
    """How the score is computed, in paragraphs (the same text on every leaderboard)."""
    oracle = ", ".join(f"`{m}`" for m in ORACLES)
    return [
        "Criteria, per case and method, over the case's variants (seeds or starts, where it "
        "has them): steady = the mean steady RMS error of the heading point (rms_error, over "
        "t >= simulation.steady_state_from) [m]; transient = the mean IAE, the integral of "
        "the error over the whole run [m s]; energy = the mean control energy, the integral "
        "of tau . tau [N^2 m^2 s]; peak = the largest peak wheel torque [N m] (the cases table "
        "gives the case's torque limit beside it); spread = the standard deviation of the "
        "steady RMS error over the variants [m], for cases with variants. Values below "
        "1e-6 (1e-9 for energy) count as that floor.",
        "Each criterion is a ratio q to the case's reference value: the best value among the "
        "reference methods that converged in every variant. The reference methods are the "
        f"built-in methods other than the oracle ({oracle}, which reads the true state, "
        "disturbance and robot: it is scored as a bound, never ranked, and sets no "
        "reference); a policy of your own is measured against them and changes no passing "
        "method's numbers. So each case is measured against the best achieved under its own noise, "
        "delay, model error and limits: q = 1 is the case's best, 2 twice its error.",
        f"A method that failed the case (a variant diverged, or did not converge: steady max "
        "error above simulation.convergence_tolerance, or the error growing over the steady "
        "window) scores, in every criterion, "
        f"{PENALTY_FACTOR:g} times the worst q of the methods that passed: below every success, "
        "counted, never left out. A case that no reference method solves, and a case the "
        "suite labels stress, is shown below but kept out of the score.",
        "Ranks order q (1 is best; ties share the better rank). A family's criterion score is "
        "the geometric mean of q over its scored cases; its score the weighted geometric mean "
        "of its criterion scores, "
        + ", ".join(f"{k} x{WEIGHTS[k]:g}" for k in CRITERIA)
        + " (tracking is what the benchmark measures; each other criterion counts half as "
        "much); the overall score the geometric mean of the family scores, so each family "
        "weighs the same whatever its number of cases. A geometric mean of ratios orders the "
        "methods the same whatever the reference value, so the reference rule sets where 1 "
        "lies, not who wins.",
    ]


def _family_table(b: Board, family: str) -> Block:
    fam = b.families[b.families["family"] == family].set_index("method")
    ks = b.criteria(family)
    head = ["rank", "method", "score", *ks]
    rows = []
    order = fam.assign(_o=fam.index.isin(ORACLES)).sort_values(["_o", "rank"], kind="stable")
    for m in order.index:
        r = fam.loc[m]
        rank = "-" if not np.isfinite(r["rank"]) else str(int(r["rank"]))
        rows.append([rank, f"`{m}`", _q(r["score"]), *[_qr(r[k], r[f"{k}_rank"]) for k in ks]])
    return ("table", head, rows, 2)


def blocks(
    suite: Suite, b: Board, *, backend: str, version: str, figures: bool, traces: bool = True
) -> list[Block]:
    """The leaderboard's content as blocks.

    Each block is ``("h1"|"h2"|"h3"|"p", text)``, ``("table", head, rows)`` or
    ``("img", path, alt)``.
    """
    methods = b.methods
    families = suite.families
    g = b.groups.set_index(["group", "method"])
    n_variant = sum(1 for c in suite.cases if c.variant)
    out: list[Block] = [("h1", f"Leaderboard: {suite.name} v{suite.version}")]
    out.append((
        "p",
        f"{len(suite.groups)} cases ({len(suite.cases)} runs per method, {n_variant} of them "
        f"variants) in {len(families)} families, {len(methods)} methods, backend {backend}, "
        f"eeso {version}. Every number is a ratio to the case's best reference method: lower "
        "is better, 1 is the best achieved in the case. Generated by `eeso bench`; every "
        "number comes from results.parquet.",
    ))  # fmt: skip
    out.append(("h2", "Overall"))
    ks = b.criteria()
    head = ["rank", "method", "score", *families, *ks, "failed cases (runs)"]
    fam = b.families.set_index(["family", "method"])
    rows = []
    for r in b.overall.itertuples(index=False):
        per = [
            _qr(fam.loc[(f, r.method), "score"], fam.loc[(f, r.method), "rank"])
            if (f, r.method) in fam.index
            else "-"
            for f in families
        ]
        rank = "-" if not np.isfinite(r.rank) else str(int(r.rank))
        crit = [_q(getattr(r, k)) for k in ks]
        failed = f"{r.failed_groups} ({r.failed_runs} of {r.runs})"
        rows.append([rank, f"`{r.method}`", _q(r.score), *per, *crit, failed])
    out.append(("table", head, rows, 2))
    out.append((
        "p",
        "Family columns: the family's score (the method's rank in the family). Criterion "
        "columns: the geometric mean over the families of the criterion's family score. "
        + ", ".join(f"`{m}`" for m in ORACLES) + " reads the true state: a bound, not ranked.",
    ))  # fmt: skip
    out.append(("h2", "Criteria per family"))
    for family in families:
        if (b.families["family"] == family).any():
            out.append(("h3", family))
            out.append(_family_table(b, family))
    out.append(("h2", "How the score is computed"))
    out.extend(("p", text) for text in score_text())
    if figures:
        out.append(("h2", "Figures"))
        out.append(("img", FIGURES["heatmap"], "methods x cases: steady error / the case's best"))
        out.append(("img", FIGURES["families"], "score per family and overall"))
        out.append(("img", FIGURES["tradeoff"], "per family: steady error against control energy"))
        if traces:
            out.append(("img", FIGURES["trajectories"], "one case per family: every method"))
    out.append(("h2", "Cases"))
    out.append((
        "p",
        "Each cell: the steady-error q (the method's rank in the case); D = diverged, N = not "
        "converged in some variant. Reference: the case's best steady RMS error and the method "
        "that set it. `eeso run cases/<id>.toml --controller METHOD` reruns a run of a built-in "
        "method (a case with variants has one file per variant, <id>.1, <id>.2, ...).",
    ))  # fmt: skip
    for family in families:
        out.append(("h3", family))
        head = ["case", "what it tests", "runs", "reference [m]", *[f"`{m}`" for m in methods]]
        rows = []
        for gid in _groups(suite, family, "scored", b):
            first = g.loc[gid].iloc[0]
            cells = [_cell(g.loc[(gid, m)]) if (gid, m) in g.index else "-" for m in methods]
            ref = f"{first['steady_ref']:.3g} (`{first['steady_by']}`)"
            rows.append([f"`{gid}`", _description(suite, gid), str(first["variants"]), ref, *cells])
        if rows:
            out.append(("table", head, rows, 2))
    out.append(("h2", "Reference values"))
    out.append(("p", "Each case's reference value per criterion and the method that set it."))
    head = ["case", *[f"{k} [{CRITERIA[k][3]}]" for k in CRITERIA], "torque limit [N m]"]
    rows = []
    for gid in _groups(suite, None, "scored", b):
        first = g.loc[gid].iloc[0]
        cells = [
            "-"
            if not np.isfinite(first[f"{k}_ref"])
            else f"{first[f'{k}_ref']:.3g} (`{first[f'{k}_by']}`)"
            for k in CRITERIA
        ]
        rows.append([f"`{gid}`", *cells, _limit(suite, gid)])
    out.append(("table", head, rows, 1))
    out.extend(_unscored(suite, b))
    out.extend(_failures(b))
    return out


def _groups(suite: Suite, family: str | None, status: str, b: Board) -> list[str]:
    have = set(b.groups.loc[b.groups["status"] == status, "group"])
    return [gid for gid in suite.groups if gid in have
            and (family is None or suite.group_case(gid).family == family)]  # fmt: skip


def _description(suite: Suite, gid: str) -> str:
    return suite.group_case(gid).description


def _limit(suite: Suite, gid: str) -> str:
    limit = suite.group_case(gid).scenario.actuator.torque_limit
    return "-" if limit is None or not np.isfinite(limit) else f"{limit:g}"


def _cell(row: pd.Series) -> str:
    mark = {OUTCOMES[0]: "D ", OUTCOMES[1]: "N "}.get(row["outcome"], "")
    return f"{mark}{_qr(row['steady_q'], row['steady_rank'])}"


def _unscored(suite: Suite, b: Board) -> list[Block]:
    """The stress and unsolved cases: each method's steady RMS error and outcome."""
    out: list[Block] = [("h2", "Stress and unsolved cases (not scored)")]
    gids = _groups(suite, None, "stress", b) + _groups(suite, None, "unsolved", b)
    if not gids:
        return [*out, ("p", "None: every case is scored.")]
    g = b.groups.set_index(["group", "method"])
    out.append(("p", "Each cell: the mean steady RMS error [m]; D = diverged, N = not converged."))
    head = ["case", "status", "what it tests", *[f"`{m}`" for m in b.methods]]
    rows = []
    for gid in gids:
        cells = []
        for m in b.methods:
            if (gid, m) not in g.index:
                cells.append("-")
                continue
            r = g.loc[(gid, m)]
            mark = {OUTCOMES[0]: "D ", OUTCOMES[1]: "N "}.get(r["outcome"], "")
            cells.append(f"{mark}{_q(r['steady'])}")
        status = g.loc[gid].iloc[0]["status"]
        rows.append([f"`{gid}`", status, _description(suite, gid), *cells])
    out.append(("table", head, rows, 3))
    return out


def _failures(b: Board) -> list[Block]:
    failed = b.groups[(b.groups["failed"] > 0) & (b.groups["status"] == "scored")]
    out: list[Block] = [("h2", "Failures")]
    if failed.empty:
        return [*out, ("p", "No method failed a scored case.")]
    rows = [
        [f"`{r.method}`", f"`{r.group}`", str(r.outcome), f"{r.failed} of {r.variants}"]
        for r in failed.sort_values(["method", "group"], kind="stable").itertuples(index=False)
    ]
    return [*out, ("table", ["method", "case", "worst outcome", "runs failed"], rows, 3)]


def to_markdown(content: Sequence[Block]) -> str:
    """The blocks as Markdown."""
    lines: list[str] = []
    for b in content:
        kind = b[0]
        if kind in ("h1", "h2", "h3"):
            lines += ["#" * int(kind[1]) + " " + b[1], ""]
        elif kind == "p":
            lines += [b[1], ""]
        elif kind == "img":
            lines += [f"![{b[2]}]({b[1]})", ""]
        elif kind == "table":
            head, rows = b[1], b[2]
            lines.append("| " + " | ".join(head) + " |")
            text = b[3] if len(b) > 3 else 1  # leading text columns; the rest are numbers
            lines.append(
                "|" + "|".join("---" if k < text else "---:" for k in range(len(head))) + "|"
            )
            lines += ["| " + " | ".join(c.replace("|", "\\|") for c in r) + " |" for r in rows]
            lines.append("")
    return "\n".join(lines)


def _inline(text: str) -> str:
    """Escape for HTML, with Markdown's `code` spans as <code>."""
    parts = html.escape(text).split("`")
    return "".join(f"<code>{p}</code>" if k % 2 else p for k, p in enumerate(parts))


def to_html(content: Sequence[Block], title: str) -> str:
    """The blocks as one self-standing HTML page (figures linked by relative path)."""
    body: list[str] = []
    for b in content:
        kind = b[0]
        if kind in ("h1", "h2", "h3", "p"):
            body.append(f"<{kind}>{_inline(b[1])}</{kind}>")
        elif kind == "img":
            body.append(f'<figure><img src="{html.escape(b[1])}" alt="{html.escape(b[2])}">'
                        f"<figcaption>{html.escape(b[2])}</figcaption></figure>")  # fmt: skip
        elif kind == "table":
            head = "".join(f"<th>{_inline(h)}</th>" for h in b[1])
            rows = "".join(
                "<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in r) + "</tr>" for r in b[2]
            )
            body.append(f"<table><thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table>")
    style = (
        "body{font-family:system-ui,sans-serif;max-width:1200px;margin:2em auto;padding:0 1em}"
        "table{border-collapse:collapse;font-size:0.85em;margin:1em 0}"
        "th,td{border:1px solid #ccc;padding:2px 6px;text-align:left}"
        "img{max-width:100%}code{font-size:0.95em}"
    )
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f"<title>{html.escape(title)}</title><style>{style}</style></head><body>\n"
        + "\n".join(body)
        + "\n</body></html>\n"
    )


def write_leaderboard(
    out: str | Path,
    suite: Suite,
    results: pd.DataFrame,
    *,
    traces: Traces | None = None,
    backend: str = "auto",
    figures: bool = True,
    version: str = "",
    progress: Callable[[str], None] | None = None,
) -> Board:
    """Score ``results`` and write ``leaderboard.md``, ``leaderboard.html`` and the figures.

    Parameters
    ----------
    out : the benchmark folder.
    suite, results : the suite run and its results table (``results.parquet``).
    traces : the series of the trajectory panels (:attr:`eeso.bench.BenchReport.traces`);
        without them that figure is left out.
    backend : the engine the runs used, named on the pages.
    figures : False writes the pages without figures.
    version : the eeso version named on the pages.
    progress : called with a short label before each figure.

    Returns
    -------
    Board
    """
    folder = Path(out)
    sc = suite_board(suite, results)
    content = blocks(
        suite, sc, backend=_engine(backend), version=version, figures=figures, traces=bool(traces)
    )
    if figures:
        from eeso.bench.figures import family_bars, heatmap, tradeoff, trajectories

        def save(name: str, fig: Any) -> None:
            write_atomic(folder / FIGURES[name], lambda p: fig.savefig(p, format="png"))

        if progress:
            progress("heat map")
        scored = set(sc.cases["case"])
        save("heatmap", heatmap(sc, [gid for gid in suite.groups if gid in scored]))
        save("families", family_bars(sc, suite.families))
        save("tradeoff", tradeoff(sc, suite.families))
        if traces:
            if progress:
                progress("trajectories")
            titles = {family: c.id for family, c in shown_cases(suite).items()}
            save("trajectories", trajectories(traces, titles, sc.methods))
    write_text(folder / "leaderboard.md", to_markdown(content))
    title = f"Leaderboard: {suite.name} v{suite.version}"
    write_text(folder / "leaderboard.html", to_html(content, title))
    return sc


def _engine(backend: str) -> str:
    """The engine ``backend`` stands for (``auto`` resolved), as the pages name it."""
    from eeso.sim.backends import resolve

    try:
        return str(resolve(backend))
    except ValueError:
        return backend


def leaderboard_markdown(suite: Suite, results: pd.DataFrame, **options: Any) -> str:
    """The Markdown leaderboard of ``results`` (nothing is written); options as :func:`blocks`."""
    return to_markdown(blocks(suite, suite_board(suite, results), **options))


__all__ = [
    "FIGURES",
    "blocks",
    "leaderboard_markdown",
    "score_text",
    "suite_board",
    "to_html",
    "to_markdown",
    "write_leaderboard",
]
