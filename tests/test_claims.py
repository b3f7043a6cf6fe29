"""Every number README.md and docs/claims.md quote, checked against what the code produces now.

The claims with their numbers live in docs/claims.md (the README links there and quotes none
but the exit codes and the paper's start). Each quote is found in the two pages by a pattern whose groups are the numbers; a test
recomputes them (simulations of the paper scenario, the analysis, the matched-performance
search, a small stability map, the bound study) and checks that the printed digits are
the rounded value. :func:`test_every_number_in_the_readme_is_checked` fails on any digit
of the README's prose or tables that no pattern covers, so a number added later needs a
check too. Code blocks are inputs, not quotes, and are left out (the "five lines" of the
Python example are counted).
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

import eeso

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
CLAIMS = (ROOT / "docs" / "claims.md").read_text(encoding="utf-8")
CONTROLLERS = ("ideal", "eeso", "eso-ff", "eso")
#: the further methods' rows, after the paper's, each at its documented defaults
METHODS = ("fteso", "kinematic", "smc", "nleso", "pid")
TABLE_ROW = re.compile(r"^\| `([a-z-]+)` \| ([^|]+) \| ([^|]+) \| ([^|]+) \| ([^|]+) \|$", re.M)
TABLE_COLUMNS = ("rms_error", "max_error", "max_torque", "control_energy")

#: quote patterns: each group is a number the named test checks
QUOTES = {
    "headline": r"steady heading-point error \((\S+) mm\) is (\S+)x below the paper's ESO "
    r"comparison and (\S+)x below an ESO with full feed-forward",
    "l1": r"within (\d+)-(\d+) % of the simulated error on the paper scenario and (\S+)-(\S+) times "
    r"it in a (\d+)-scenario study, where the continuous-time bound fails in (\d+) ",
    "certificate": r"started on the reference by (\S+) mm \((\S+) mm simulated\), and from each "
    r"of the paper's five starts, from the model's state at (\d) s, by "
    r"(\S+) mm; the loop linearised about the reference has a delay "
    r"margin of (\d+) samples and a torque gain margin of (\S+)-(\S+), and loses stability "
    r"below l = (\S+) m ",
    "edge": r"drops below about (\S+) m from \((\d), (\d), (\d)\) with a (\S+) m tolerance "
    r"\(`eeso map`\); started on the reference, moving with it, they converge down to "
    r"l = (\S+) m \(over (\d+) s and (\d+) s; at l = (\S+) m the error grows and "
    r"diverges at (\d+) s\), and l = (\S+) m tracks to (\S+) mm over (\d+) s\.",
    "bench": r"the standard benchmark \((\d+) versioned cases in (\d+) families\)",
    "overshoot": r"\"Tracks without overshoot \(Fig\. 3\)\" holds from Fig\. 3's start by the "
    r"error's projection on its initial direction \((\S+) mm; (\d+) of (\d+) starts of Fig\. 5\), "
    r"while per axis, as Fig\. 3 draws them, x_e overshoots by (\S+) mm and y_e by (\S+) mm "
    r"\((\S+) % and (\S+) % of their initial errors\)",
    "energy": r"holds for the paper's ESO \((\S+)x at matched error from \((\d), (\d), (\d)\), "
    r"all of it transient: (\S+)x in the steady window, (\S+)x started at rest on the "
    r"reference\) but not for an ESO with feed-forward and a faster observer \((\S+)x;",
    "computing": r"computing resources\" holds by (\d+) operations per sample \((\d+) against "
    r"(\d+) in the generated C\)",
    "z2": r"Starting the EESO's z2 at -r'\(0\) \(`observer\.z2_init = \"reference\"`\) lowers "
    r"its IAE from \((\d), (\d), (\d)\) from (\S+) to (\S+) m s and raises it from "
    r"(\S+) to (\S+) for a start moving with the reference",
    "start": r"joins the reference circle from \((\S+), (\S+), (\S+)\)\]",
    "window": r"on the defaults \(steady state from (\d+) s\)",
    "defaults": r"the circle of radius (\d+) m, start \((\d), (\d), (\d)\), (\d+) s, steady window "
    r"from (\d+) s\)",
    "exit": r"Exit status: `(\d)` success \(`eeso run`: the run converged\), `(\d)` bad input "
    r".{0,100}?, `(\d)` the run did not converge.{0,200}?`(\d)` `eeso export c --verify` failed, "
    r"`(\d+)`/`(\d+)` interrupted",
    # names, not quantities: checked to be what the code uses
    "names": r"(L1) bound|dependency-free (C99)|on (127\.0\.0\.1)|result file's (sha256)|"
    r"eqs\. \((6)\)-\((7)\)|ROS (2)\b",
}


def _prose(text: str) -> str:
    """The README without code blocks, link targets and the numbers table, one line."""
    text = re.sub(r"^```.*?^```", "", text, flags=re.M | re.S)
    text = re.sub(r"\]\([^)]*\)", "]", text)
    text = TABLE_ROW.sub("", text)
    return " ".join(text.split())


PROSE = _prose(README + "\n" + CLAIMS)


def quote(name: str) -> tuple[str, ...]:
    """The numbers of quote ``name`` as printed in the README (fails if it is gone)."""
    m = re.search(QUOTES[name], PROSE)
    assert m, (
        f"README.md / docs/claims.md no longer say {QUOTES[name]!r}: update tests/test_claims.py"
    )
    return tuple(g for g in m.groups() if g is not None)


def printed(text: str, value: float) -> bool:
    """Whether ``value`` rounds to ``text`` (``7.3e-6``, ``24.7``, ``15``) at its last digit.

    Examples
    --------
    >>> printed("7.3e-6", 7.259e-6), printed("2.6", 2.59), printed("15", 14.2)
    (True, True, False)
    """
    mantissa, _, exp = text.lower().partition("e")
    decimals = len(mantissa.partition(".")[2])
    half = 0.5 * 10.0 ** (-decimals) * 10.0 ** int(exp or 0)
    return abs(value - float(text)) <= half * (1 + 1e-9)


@pytest.fixture(scope="module")
def paper_metrics(paper_results) -> dict[str, dict]:  # type: ignore[no-untyped-def, type-arg]
    """Metrics of the paper scenario (from (3, 1, 0)) for every controller, as simulated now."""
    return {c: dict(paper_results[c].metrics) for c in CONTROLLERS + METHODS}


def test_every_number_in_the_readme_is_checked() -> None:
    rest = PROSE
    for name, pattern in QUOTES.items():
        assert re.search(pattern, rest), f"quote {name!r} not in the README"
        rest = re.sub(pattern, "", rest)
    left = [rest[max(0, m.start() - 30) : m.end() + 30] for m in re.finditer(r"\d+", rest)]
    assert left == [], (
        "numbers in README.md or docs/claims.md without a check in tests/test_claims.py"
    )
    rows = TABLE_ROW.findall(CLAIMS)
    assert [r[0] for r in rows] == list(CONTROLLERS + METHODS)


def test_numbers_table_is_what_eeso_run_gives(paper_metrics: dict[str, dict]) -> None:  # type: ignore[type-arg]
    for name, *cells in TABLE_ROW.findall(CLAIMS):
        for column, cell in zip(TABLE_COLUMNS, cells, strict=True):
            got = paper_metrics[name][column]
            assert printed(cell.strip(), got), (
                f"{name} {column}: README {cell.strip()}, now {got:.4g}"
            )


def test_the_further_methods_converge_as_the_readme_says(paper_metrics: dict[str, dict]) -> None:  # type: ignore[type-arg]
    assert "all converge here" in PROSE
    assert set(METHODS) | set(CONTROLLERS) == set(eeso.CONTROLLERS)  # a row for every method
    for name in METHODS:
        assert paper_metrics[name]["converged"] and not paper_metrics[name]["diverged"], name


def test_benchmark_size_is_the_shipped_suite() -> None:
    from eeso.bench.suite import standard_suite

    cases, families = quote("bench")
    suite = standard_suite()
    assert int(cases) == len(suite.groups)  # a case with variants (seeds, starts) is one
    assert int(families) == len({c.family for c in suite.cases})


def test_headline_error_and_ratios(paper_metrics: dict[str, dict]) -> None:  # type: ignore[type-arg]
    mm, eso_ratio, ff_ratio = quote("headline")
    rms = {c: paper_metrics[c]["rms_error"] for c in CONTROLLERS}
    assert printed(mm, 1e3 * rms["eeso"])
    assert printed(eso_ratio, rms["eso"] / rms["eeso"])
    assert printed(ff_ratio, rms["eso-ff"] / rms["eeso"])
    # independent reference for the ESO's floor (missing r'' feed-forward, linear response)
    sc = eeso.load_scenario()
    a, w = sc.reference.radius, sc.reference.omega  # type: ignore[union-attr]
    floor = a * w**2 / abs(complex(sc.controller.kp - w**2, sc.controller.kd * w))
    assert rms["eso"] == pytest.approx(floor, rel=0.05)


def test_l1_bound_margin_and_paper_bound_orders() -> None:
    from eeso.analysis.report import analyze

    low, high, _, _, _, _ = quote("l1")
    sc = eeso.load_scenario()
    over = {}
    for c in ("eeso", "eso", "eso-ff"):
        an = analyze(sc, controller=c)
        over[c] = an.ratios["l1_over_simulated"]
        # "ten orders of magnitude above the observed error"
        assert math.floor(math.log10(an.ratios["paper_over_simulated"])) == 10, c
    margins = [100.0 * (r - 1.0) for r in over.values()]
    assert min(margins) > 0.0  # never below the simulated error here either
    assert printed(low, min(margins)) and printed(high, max(margins))


def test_bound_study_counts_match_docs() -> None:
    """The study's size and count as the README and docs/bounds.md state them (fast);
    tests/test_bounds_study.py::test_bound_study_full recomputes them (slow)."""
    _, _, lo, hi, n, below = quote("l1")
    bounds = (ROOT / "docs" / "bounds.md").read_text(encoding="utf-8")
    # the study's ratio range as docs/bounds.md states it (bound_study's measured numbers)
    measured = re.search(r"between \*\*(\S+) and (\S+),", bounds)
    assert (
        measured and printed(lo, float(measured.group(1))) and printed(hi, float(measured.group(2)))
    )
    assert f"`bound_study({n}, seed=0)`" in bounds
    assert f"below the observed error in {below} of {n}" in " ".join(bounds.split())
    from eeso.analysis.study import study_groups

    assert int(n) % len(study_groups()) == 0  # the same number of scenarios in every group


def test_certificate_and_margins_quoted() -> None:
    from eeso.analysis.certificate import _build, certify
    from eeso.analysis.margins import margins
    from eeso.reproduce import PAPER_INITIAL_CONDITIONS

    bound, sim, handover, bound5, delay, g_lo, g_hi, l_edge = quote("certificate")
    on_ref = {"initial.x": 5.0, "initial.y": -1.0, "initial.phi": math.pi / 2, "initial.v": 5.0}
    sc = eeso.load_scenario(overrides=on_ref)
    cert = certify(sc, "eeso")
    assert cert.certified and printed(bound, 1e3 * cert.ultimate_bound)
    assert printed(sim, 1e3 * eeso.simulate(sc, controller="eeso").metrics["max_error"])
    paper = eeso.load_scenario()
    assert len(PAPER_INITIAL_CONDITIONS) == 5
    for _, x, y, phi in PAPER_INITIAL_CONDITIONS:
        five = certify(
            eeso.load_scenario(overrides={"initial.x": x, "initial.y": y, "initial.phi": phi}),
            "eeso",
        )
        assert five.certified and five.region["handover_time"] == float(handover)
        assert printed(bound5, 1e3 * five.ultimate_bound)
    m = margins(paper, "eeso")
    assert m.delay_margin_samples == int(delay)
    assert printed(g_lo, m.gain_margin[0]) and printed(g_hi, m.gain_margin[1])

    def rho(l: float) -> float:
        return _build(
            eeso.load_scenario(overrides={"robot.l": l}), "eeso", channels=False
        ).spectral_radius

    half = 0.5 * 10.0 ** -len(l_edge.partition(".")[2])  # the printed edge to its last digit
    assert rho(float(l_edge) + half) < 1.0 < rho(float(l_edge) - half)


def test_stability_edge_in_l() -> None:
    from eeso._constants import CONVERGENCE_TOLERANCE

    edge, x, y, phi, tol, moving_edge, horizon, long, grows, grows_at, at, at_mm, at_h = quote(
        "edge"
    )
    sc = eeso.load_scenario()
    assert (sc.initial.x, sc.initial.y, sc.initial.phi) == (float(x), float(y), float(phi))
    assert sc.simulation.convergence_tolerance == float(tol) == CONVERGENCE_TOLERANCE
    ls = np.round(np.arange(0.15, 0.5001, 0.025), 3)
    df = eeso.simulate_batch(sc, {"robot.l": ls.tolist()})
    ok = df["converged"].to_numpy(dtype=bool)
    assert ok[-1] and not ok[0]
    first = int(np.flatnonzero(~ok)[-1]) + 1  # every larger l converges
    assert printed(edge, float(ls[first])), f"converges from l = {ls[first]}"
    # on the reference, moving with it: the body l behind r(0) = (5, 0), heading pi/2, v = 5
    assert sc.simulation.duration == float(horizon) == float(at_h)
    near = [float(grows), float(moving_edge), float(at)]
    assert near[0] < near[1] < near[2]
    vary = {"robot.l": near, "initial.x": [5.0] * 3, "initial.y": [-l for l in near],
            "initial.phi": [math.pi / 2] * 3, "initial.v": [5.0] * 3}  # fmt: skip
    on = eeso.simulate_batch(sc, vary)
    assert on["converged"].tolist() == [False, True, True] and bool(on["growing"].iloc[0])
    assert printed(at_mm, 1e3 * float(on["max_error"].iloc[2]))
    longer = eeso.simulate_batch(
        eeso.with_overrides(sc, {"simulation.duration": float(long)}), vary
    )
    assert longer["converged"].tolist() == [False, True, True]
    assert bool(longer["diverged"].iloc[0]) and printed(
        grows_at, float(longer["diverged_at"].iloc[0])
    )


def _overshoot(res: eeso.Result) -> float:
    """Relative overshoot from the series: how far p passes r against the initial error."""
    ts = res.to_pandas()
    e = np.stack([ts["px"] - ts["rx"], ts["py"] - ts["ry"]], axis=1)
    e0 = np.linalg.norm(e[0])
    return max(0.0, -float((e @ (e[0] / e0)).min())) / e0


def test_overshoot_from_four_of_five_starts() -> None:
    from eeso.reproduce import PAPER_INITIAL_CONDITIONS, PAPER_START

    proj, ok, n, ox, oy, fx, fy = quote("overshoot")
    starts = [q[1:] for q in PAPER_INITIAL_CONDITIONS]
    assert len(starts) == int(n)
    sc = eeso.load_scenario()
    rel = []
    for x, y, phi in starts:
        over = {"initial.x": x, "initial.y": y, "initial.phi": phi}
        rel.append(_overshoot(eeso.simulate(eeso.with_overrides(sc, over))))
    band = 0.02  # the claim's band: 2 % of the initial error
    assert rel[PAPER_START] <= band  # Fig. 3's start
    assert sum(r <= band for r in rel) == int(ok)
    ts = eeso.simulate(sc).to_pandas()  # from (3, 1, 0): e(0) = (-1, 1)
    ex, ey = (ts["px"] - ts["rx"]).to_numpy(), (ts["py"] - ts["ry"]).to_numpy()
    e0 = math.hypot(ex[0], ey[0])
    assert printed(proj, 1e3 * rel[PAPER_START] * e0)
    over_x, over_y = max(0.0, ex.max()), max(0.0, -ey.min())  # past 0, against the start's sign
    assert printed(ox, 1e3 * over_x) and printed(oy, 1e3 * over_y)
    assert printed(fx, 100 * over_x / abs(ex[0])) and printed(fy, 100 * over_y / abs(ey[0]))


def test_matched_energy_ratios() -> None:
    from eeso.reproduce import match_paper

    eso, x, y, phi, window, at_rest, ff = quote("energy")
    m = match_paper()
    ref = m.reference.control_energy
    by = {(x.controller, x.knob): x for x in m.matches}
    paper_eso, fair = by[("eso", "controller")], by[("eso-ff", "observer")]
    assert paper_eso.reached and fair.reached
    assert printed(eso, paper_eso.control_energy / ref)
    assert printed(ff, fair.control_energy / ref)
    # they are matched: the same steady max error as the EESO to 1 %
    assert paper_eso.error == pytest.approx(m.target, rel=0.01)
    assert fair.error == pytest.approx(m.target, rel=0.01)
    sc = eeso.load_scenario()
    assert (sc.initial.x, sc.initial.y, sc.initial.phi) == (float(x), float(y), float(phi))
    gains = {"controller.kp": paper_eso.kp, "controller.kd": paper_eso.kd}

    def energies(start: dict[str, float]) -> tuple[float, float, float, float]:
        base = eeso.load_scenario(overrides=start)
        out = []
        for c, over in (("eeso", {}), ("eso", gains)):
            res = eeso.simulate(eeso.with_overrides(base, over), controller=c)
            tau2 = (np.asarray(res.tau)[:-1] ** 2).sum(axis=1)  # held over each step
            dt = float(res.t[1] - res.t[0])
            steady = res.t[:-1] >= sc.simulation.steady_state_from - 1e-9
            out += [dt * tau2.sum(), dt * tau2[steady].sum()]
        return out[0], out[1], out[2], out[3]

    whole_ee, win_ee, whole_es, win_es = energies({})
    assert printed(eso, whole_es / whole_ee)
    assert printed(window, win_es / win_ee)
    # at rest with the heading point on r(0) = (5, 0): body 1 m behind it, heading pi/2
    rest_ee, _, rest_es, _ = energies(
        {"initial.x": 5.0, "initial.y": -1.0, "initial.phi": math.pi / 2}
    )
    assert printed(at_rest, rest_es / rest_ee)


def test_computing_resources_quoted() -> None:
    from eeso.analysis.operations import operation_counts

    more, es, ee = map(int, quote("computing"))
    sc = eeso.load_scenario()
    got = {c: operation_counts(sc, c).folded for c in ("eeso", "eso")}
    assert (got["eso"], got["eeso"]) == (es, ee) and es - ee == more


def test_z2_init_effect_quoted() -> None:
    x, y, phi, iae0, iae1, mov0, mov1 = quote("z2")
    sc = eeso.load_scenario()
    assert (sc.initial.x, sc.initial.y, sc.initial.phi) == (float(x), float(y), float(phi))
    moving = {"initial.x": 5.0, "initial.y": -1.0, "initial.phi": math.pi / 2, "initial.v": 5.0}
    for start, before, after in (({}, iae0, iae1), (moving, mov0, mov1)):
        base = eeso.load_scenario(overrides=start)
        iae = [
            eeso.simulate(eeso.with_overrides(base, {"observer.z2_init": z2})).metrics["iae"]
            for z2 in ("zero", "reference")
        ]
        assert printed(before, iae[0]) and printed(after, iae[1])


def test_scenario_defaults_quoted() -> None:
    sc = eeso.load_scenario()
    x, y, phi = quote("start")
    assert (sc.initial.x, sc.initial.y, sc.initial.phi) == (float(x), float(y), float(phi))
    (window,) = quote("window")
    assert sc.simulation.steady_state_from == float(window)
    radius, x, y, phi, duration, window = quote("defaults")
    assert sc.reference.radius == float(radius)  # type: ignore[union-attr]
    assert (sc.initial.x, sc.initial.y, sc.initial.phi) == (float(x), float(y), float(phi))
    assert sc.simulation.duration == float(duration)
    assert sc.simulation.steady_state_from == float(window)


def test_exit_codes_and_names_quoted() -> None:
    from eeso.cli.common import EXIT_BAD_INPUT, EXIT_DIVERGED, EXIT_OK, EXIT_SIGINT, EXIT_SIGTERM
    from eeso.cli.export import EXIT_VERIFY_FAILED
    from eeso.explore.server import DEFAULT_ADDRESS

    codes = (EXIT_OK, EXIT_BAD_INPUT, EXIT_DIVERGED, EXIT_VERIFY_FAILED, EXIT_SIGINT, EXIT_SIGTERM)
    assert tuple(map(int, quote("exit"))) == codes
    names = {g for m in re.finditer(QUOTES["names"], PROSE) for g in m.groups() if g}
    assert names == {"L1", "C99", "127.0.0.1", "sha256", "6", "7", "2"}
    assert DEFAULT_ADDRESS == "127.0.0.1"
    assert "C99" in (ROOT / "src" / "eeso" / "export" / "codegen.py").read_text()
    assert "sha256" in (ROOT / "src" / "eeso" / "sweep" / "spec.py").read_text()


def test_python_in_five_lines() -> None:
    block = re.search(r"## Python in five lines\s+```python\n(.*?)```", README, re.S)
    assert block
    lines = [ln for ln in block.group(1).splitlines() if ln.strip()]
    assert len(lines) == 5
    namespace: dict = {}  # type: ignore[type-arg]
    exec(compile(block.group(1), "README.md", "exec"), namespace)  # the example runs
    assert len(namespace["df"]) == 3 and not namespace["res"].metrics["diverged"]
