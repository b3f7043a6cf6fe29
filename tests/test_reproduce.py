"""`eeso reproduce` and `eeso run --animate`: files, report = library metrics, the paper's
claims on the full scenario, a stored regression guard, and the animation's frames.

Independent reference values: the ESO's steady error from the missing ``r''``
feed-forward, ``a w^2 / |kp - w^2 + j kd w|`` (linear steady-state response, by hand), and
the body's geometric heading offset ``asin(l / radius)`` on the circle.
"""

from __future__ import annotations

import json
import math
import re
import types
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image, ImageSequence

import eeso
from eeso.cli import cli
from eeso.plotting.animation import frame_indices
from eeso.plotting.paper import heading_offset
from eeso.plotting.robot import robot_outline
from eeso.reproduce import (
    CONTROLLERS,
    PAPER_INITIAL_CONDITIONS,
    PAPER_START,
    TABLE_METRICS,
    Reproduction,
    check_claims,
    figure_list,
    match_paper,
    overshoot,
    paper_scenario,
    run_paper,
)

REGRESSION = Path(__file__).parent / "data" / "paper_regression.json"
QUICK_FRAMES = 20  # --quick animation: 2 s at 10 frames/s


def invoke(*args: str):  # type: ignore[no-untyped-def]
    return CliRunner().invoke(cli, list(args))


@pytest.fixture(scope="module")
def full() -> Reproduction:
    """The full paper scenario (20 s), all controllers from all five starts."""
    return run_paper()


@pytest.fixture(scope="module")
def matched():  # type: ignore[no-untyped-def]
    """Matched performance on the full paper scenario."""
    return match_paper()


@pytest.fixture(scope="module")
def quick_out(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("repro") / "out"
    r = invoke("reproduce", "--quick", "--out", str(out))
    assert r.exit_code == 0, r.output
    return out


# --- small pieces ----------------------------------------------------------------------------


def test_overshoot_and_geometry_helpers() -> None:
    e = np.array([[-1.0, 0.0], [-0.4, 0.0], [0.1, 0.05], [0.0, 0.0]])
    assert overshoot(types.SimpleNamespace(error=e)) == pytest.approx(0.1)  # type: ignore[arg-type]
    assert overshoot(types.SimpleNamespace(error=-np.abs(e))) == 0.0  # type: ignore[arg-type]
    assert heading_offset(5.0, 1.0) == pytest.approx(-math.asin(0.2))
    with pytest.raises(ValueError, match="l"):
        heading_offset(1.0, 2.0)
    o = robot_outline(1.0, 2.0, math.pi / 2, eeso.RobotParams(l=1.0, R=0.25))
    assert o["heading"][0] == pytest.approx([1.0, 3.0])
    # wheels sit R across the axle, on the robot's left (+y of the body) and right
    assert o["wheel_left"].mean(axis=0) == pytest.approx([0.75, 2.0])
    assert o["wheel_right"].mean(axis=0) == pytest.approx([1.25, 2.0])


def test_frame_count_independent_of_dt() -> None:
    for dt in (1e-3, 1e-2):
        t = np.arange(0.0, 20.0 + dt / 2, dt)
        assert frame_indices(t, fps=20, seconds=6.0).size == 120
    assert frame_indices(np.linspace(0.0, 1.0, 31)).size == 31
    with pytest.raises(ValueError, match="fps"):
        frame_indices(np.linspace(0.0, 1.0, 31), fps=0)


# --- the command -------------------------------------------------------------------------------


def test_reproduce_writes_every_file(quick_out: Path) -> None:
    names = [f.name for f in figure_list()]
    assert len(names) == 12
    for name in names:
        with Image.open(quick_out / "figures" / f"{name}.png") as im:
            assert im.format == "PNG" and min(im.size) > 300
    report = (quick_out / "report.md").read_text()
    for name in names:
        assert f"](figures/{name}.png)" in report
    assert "Quick run" in report
    doc = json.loads((quick_out / "metrics.json").read_text())
    assert doc["quick"] is True and len(doc["runs"]) == 15
    assert {c["key"] for c in doc["claims"]} == {
        "no_overshoot",
        "errors_converge",
        "eso_errors_larger",
        "eso_more_energy",
        "computing_resources",
    }
    assert "## Each statement with its conditions" in report
    cond = doc["conditions"]
    assert {r["start"] for r in cond["energy"]} == {"paper", "at_rest", "moving"}
    assert cond["operations"]["eso"]["folded"] > cond["operations"]["eeso"]["folded"]
    assert not list(quick_out.rglob(".*tmp")) and not list(quick_out.rglob(".*.gif"))
    # matched performance: table in the report, numbers in metrics.json
    assert "## Matched performance" in report and "`eeso analyze SCENARIO --match`" in report
    mp = doc["matched_performance"]
    assert {(m["controller"], m["knob"]) for m in mp["matches"]} == {
        ("eso", "controller"), ("eso", "observer"), ("eso-ff", "controller"),
        ("eso-ff", "observer"),
    }  # fmt: skip
    for m in mp["matches"]:
        if m["reached"]:
            assert m["error"] <= mp["target"]
    # every claim: quoted, its figure named, both verdicts labelled
    for c in doc["claims"]:
        assert f'**"{c["paper"]}"** ({c["figure"]})' in report
        assert f"*Paper's conditions ({c['conditions']}):* **{c['verdict']}**" in report
        assert f"*Broader ({c['broader_conditions']}):* **{c['broader_verdict']}**" in report


def _report_rows(report: str) -> dict[tuple[str, str], list[str]]:
    section = report.split("## Every run", 1)[1]
    rows = {}
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 2 + len(TABLE_METRICS) and cells[1].startswith("`"):
            rows[(cells[0].split()[0], cells[1].strip("`"))] = cells[2:]
    return rows


def test_report_table_equals_library_metrics(quick_out: Path) -> None:
    sc = paper_scenario(quick=True)
    rows = _report_rows((quick_out / "report.md").read_text())
    assert len(rows) == 15
    doc = json.loads((quick_out / "metrics.json").read_text())
    vary = {
        "initial.x": [q[1] for q in PAPER_INITIAL_CONDITIONS],
        "initial.y": [q[2] for q in PAPER_INITIAL_CONDITIONS],
        "initial.phi": [q[3] for q in PAPER_INITIAL_CONDITIONS],
    }
    for c in CONTROLLERS:
        df = eeso.simulate_batch(sc, vary, controller=c)
        for i, (label, *_) in enumerate(PAPER_INITIAL_CONDITIONS):
            lib = df.iloc[i]
            stored = next(
                r for r in doc["runs"] if r["controller"] == c and r["initial_condition"] == label
            )
            for k, m in enumerate(TABLE_METRICS):
                v, cell = lib[m], rows[(label, c)][k]
                if np.isfinite(v):  # printed to 3 significant digits
                    assert float(cell) == pytest.approx(float(v), rel=5e-3), (label, c, m)
                else:
                    assert cell == "n/a", (label, c, m)
                if np.isfinite(v):
                    assert stored[m] == pytest.approx(float(v), rel=1e-12)
                else:
                    assert stored[m] is None
    # the batched runs agree with a single eeso.simulate from the paper's start
    q = PAPER_INITIAL_CONDITIONS[PAPER_START]
    one = eeso.simulate(
        eeso.with_overrides(sc, {"initial.x": q[1], "initial.y": q[2], "initial.phi": q[3]}),
        controller="eeso",
    )
    assert float(rows[(q[0], "eeso")][0]) == pytest.approx(one.metrics["rms_error"], rel=5e-3)


def test_animation_frames_not_blank(quick_out: Path) -> None:
    with Image.open(quick_out / "figures" / "animation_eeso.gif") as im:
        assert im.format == "GIF" and im.n_frames == QUICK_FRAMES
        frames = [np.asarray(f.convert("RGB"), dtype=float) for f in ImageSequence.Iterator(im)]
    for f in frames:
        inked = (f.min(axis=2) < 200).mean()  # share of pixels that are not near-white
        assert 0.02 < inked < 0.6
    assert np.abs(frames[0] - frames[-1]).mean() > 0.5  # the robot moved


def test_run_animate_writes_gif(tmp_path: Path) -> None:
    gif = tmp_path / "run.gif"
    short = ["--set", "simulation.duration=0.1", "--set", "simulation.steady_state_from=0.05"]
    short += ["--set", "simulation.dt=0.01", "--set", "simulation.convergence_tolerance=2.0"]
    r = invoke("run", *short, "--animate", str(gif))
    assert r.exit_code == 0, r.output
    with Image.open(gif) as im:
        assert im.n_frames == 11  # fewer samples (11) than 6 s x 20 frames/s: one per sample
    bad = tmp_path / "run.png"
    r = invoke("run", *short, "--animate", str(bad))
    assert r.exit_code == 2 and "--animate" in r.stderr and not bad.exists()


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--format", "jpg"], "--format"),
        (["--report", "../x.md"], "--report"),
        (["--report", "x.txt"], "--report"),
    ],
)
def test_reproduce_bad_input(tmp_path: Path, args: list[str], needle: str) -> None:
    out = tmp_path / "out"
    r = invoke("reproduce", "--quick", "--out", str(out), *args)
    assert r.exit_code == 2 and needle in r.output
    assert not out.exists()


def test_reproduce_out_is_a_file(tmp_path: Path) -> None:
    f = tmp_path / "file"
    f.write_text("x")
    r = invoke("reproduce", "--quick", "--out", str(f))
    assert r.exit_code == 2 and "--out" in r.stderr


# --- the paper's claims, on the full scenario ----------------------------------------------------


@pytest.mark.slow
def test_eeso_steady_error_below_eso_on_all_five_starts(full: Reproduction) -> None:
    for i in range(len(PAPER_INITIAL_CONDITIONS)):
        ee, es = full.result("eeso", i).metrics, full.result("eso", i).metrics
        assert not ee["diverged"] and not es["diverged"]
        assert ee["rms_error"] < es["rms_error"] / 10
        assert ee["rms_error"] < full.result("eso-ff", i).metrics["rms_error"]


@pytest.mark.slow
def test_independent_reference_values(full: Reproduction) -> None:
    sc = full.scenario
    a, w, kp, kd = sc.reference.radius, sc.reference.omega, sc.controller.kp, sc.controller.kd  # type: ignore[union-attr]
    floor = a * w**2 / abs(complex(kp - w**2, kd * w))  # 48.1 mm
    assert full.result("eso").metrics["rms_error"] == pytest.approx(floor, rel=0.05)
    for c in CONTROLLERS:
        orient = full.result(c).metrics["orientation_rms_error"]
        assert orient == pytest.approx(math.asin(sc.robot.l / a), rel=0.01)


@pytest.mark.slow
def test_claims_on_full_scenario(full: Reproduction, matched) -> None:  # type: ignore[no-untyped-def]
    claims = {c.key: c for c in check_claims(full, matched)}
    q5 = PAPER_INITIAL_CONDITIONS[PAPER_START][0]
    over = claims["no_overshoot"]
    assert over.figure == "Fig. 3" and "q5" in over.conditions
    assert over.numbers["overshoot_fraction"][q5] < 0.02  # Fig. 3's start: no overshoot
    assert over.verdict == "holds"
    assert over.broader_verdict == "partly holds"  # q4 passes by 3.5 % of its initial error
    assert max(over.numbers["overshoot_fraction"].values()) > 0.02
    conv = claims["errors_converge"]
    assert conv.verdict == "partly holds"  # x_e, y_e settle fast but not to 0; phi_e not to 0
    assert max(conv.numbers["settling_time_s"].values()) < 1.0
    assert conv.numbers["steady_rms_error_m"] == pytest.approx(3.28e-3, rel=0.02)
    assert conv.numbers["phi_steady_offset_rad"] == pytest.approx(-math.asin(0.2))
    larger = claims["eso_errors_larger"]
    assert larger.holds and min(larger.numbers["rms_ratio_eso_over_eeso"].values()) > 10
    energy = claims["eso_more_energy"]
    e_ee, e_es = energy.numbers["equal_gains_energy_eeso"], energy.numbers["equal_gains_energy_eso"]
    assert e_es < e_ee  # 34.9 < 36.3 with equal gains: not the claim's condition
    # at equal performance the paper's ESO needs far more energy: the claim holds as worded
    assert energy.verdict == "holds"
    eso = next(m for m in matched.matches if (m.controller, m.knob) == ("eso", "controller"))
    assert eso.reached and eso.control_energy > 10 * matched.reference.control_energy
    # independent reference: with z3 ~ D the ESO's error floor is a w^2 / |kp - w^2 + j kd w|;
    # the kp that puts the floor at the target is a lower bound on the matched kp (the
    # observer's lag adds error on top)
    zeta = 20.0 / (2.0 * math.sqrt(103.0))
    w_c = next(
        w for w in np.linspace(10.0, 80.0, 70001)
        if 5.0 / abs(complex(w * w - 1.0, 2.0 * zeta * w)) <= matched.target
    )  # fmt: skip
    assert w_c**2 <= eso.kp <= 1.5 * w_c**2
    observer = next(m for m in matched.matches if (m.controller, m.knob) == ("eso", "observer"))
    assert not observer.reached  # the floor of the missing r'' feed-forward
    # a fair ESO (eso-ff) reaches it by a faster observer for less energy than the EESO
    fair = next(m for m in matched.matches if (m.controller, m.knob) == ("eso-ff", "observer"))
    assert fair.reached and fair.control_energy < matched.reference.control_energy
    assert energy.broader_verdict == "partly holds"


@pytest.mark.slow
def test_regression_against_stored_values(full: Reproduction) -> None:
    """Regression guard, not a correctness test: the values in
    ``tests/data/paper_regression.json`` were produced once by this code (NumPy engine) and
    stored; a later change of any metric beyond ``rtol`` (1e-6 relative) or of a settling
    time by more than one sample fails. Regenerate the file deliberately when a change of
    the numerics is intended, and say so in the commit."""
    ref = json.loads(REGRESSION.read_text())
    rtol, dt = ref["tolerance"]["rtol"], ref["tolerance"]["settling_time_atol"]
    assert len(ref["runs"]) == 15
    for row in ref["runs"]:
        i = [q[0] for q in PAPER_INITIAL_CONDITIONS].index(row["initial_condition"])
        got = full.result(row["controller"], i).metrics
        for m, want in row["metrics"].items():
            if want is None:
                assert got[m] is None, (row["controller"], row["initial_condition"], m)
            elif m == "settling_time":
                assert got[m] == pytest.approx(want, abs=dt)
            else:
                assert got[m] == pytest.approx(want, rel=rtol, abs=1e-12), (
                    row["controller"],
                    row["initial_condition"],
                    m,
                )
    ideal = ref["ideal"]
    for m, want in ideal.items():
        if want is not None and m != "settling_time":
            # the ideal loop's errors are ~1e-5 m: compare with an absolute floor
            assert full.ideal.metrics[m] == pytest.approx(want, rel=rtol, abs=1e-9), m


def test_report_numbers_in_readme_style_table(full: Reproduction) -> None:
    """The comparison table names every controller and ideal, with the library's numbers."""
    from eeso.reproduce import comparison_table

    table = comparison_table(full)
    for c in (*CONTROLLERS, "ideal"):
        m = full.result(c).metrics
        row = next(line for line in table.splitlines() if line.startswith(f"| `{c}` |"))
        cells = [x.strip() for x in row.strip("|").split("|")]
        assert float(cells[1]) == pytest.approx(m["rms_error"], rel=5e-3)
        assert float(cells[6]) == pytest.approx(m["control_energy"], rel=5e-3)
    assert re.search(r"\| `eeso` \| 0\.00328 \|", table)
