"""The conditions behind the claims: starts on the reference, matched energy, l edge, z2 start."""

from __future__ import annotations

import math

import numpy as np
import pytest

import eeso
from eeso.reproduce.conditions import (
    energy_conditions,
    lookahead_conditions,
    reference_starts,
    z2_conditions,
)
from eeso.reproduce.measures import axis_overshoot


def test_reference_starts_put_the_heading_point_on_r() -> None:
    sc = eeso.load_scenario()
    for l in (1.0, 0.3):
        for key, start in reference_starts(sc, l).items():
            x, y, phi = start["initial.x"], start["initial.y"], start["initial.phi"]
            # p = (x, y) + l (cos phi, sin phi); r(0) = (5, 0), r'(0) = (0, 5) on the paper circle
            assert (x + l * math.cos(phi), y + l * math.sin(phi)) == pytest.approx((5.0, 0.0))
            v = start.get("initial.v", 0.0)
            assert (v * math.cos(phi), v * math.sin(phi)) == pytest.approx(
                (0.0, 5.0) if key == "moving" else (0.0, 0.0), abs=1e-12
            )


def test_axis_overshoot_against_the_series() -> None:
    res = eeso.simulate(eeso.load_scenario(overrides={"simulation.duration": 6.0}))
    ts = res.to_pandas()
    ex, ey = (ts["px"] - ts["rx"]).to_numpy(), (ts["py"] - ts["ry"]).to_numpy()
    (ox, oy), (fx, fy) = axis_overshoot(res)
    # from (3, 1, 0): e(0) = (-1, 1), so x_e overshoots above 0 and y_e below it
    assert (ex[0], ey[0]) == pytest.approx((-1.0, 1.0))
    assert ox == pytest.approx(max(0.0, ex.max())) and oy == pytest.approx(max(0.0, -ey.min()))
    assert (fx, fy) == pytest.approx((ox, oy))


@pytest.mark.slow
def test_matched_energy_is_transient() -> None:
    from eeso.reproduce import match_paper

    sc = eeso.load_scenario()
    rows = {r["start"]: r for r in energy_conditions(sc, match_paper(sc))}
    # the same periodic orbit from every start: the window energies agree across starts
    win = [r["window_energy_eso"] for r in rows.values()]
    assert np.ptp(win) < 1e-6 * win[0]
    assert 0.9 < rows["paper"]["window_ratio"] < 1.1
    # the whole-run ratios differ by start: it is the transient that costs
    assert rows["paper"]["energy_ratio"] > 10 * rows["at_rest"]["energy_ratio"] > 10
    for r in rows.values():  # matched: the same steady max error to 1 %
        assert r["max_error_eso"] == pytest.approx(r["max_error_eeso"], rel=0.01)


@pytest.mark.slow
def test_lookahead_edge_depends_on_start_and_tolerance() -> None:
    from eeso.analysis.certificate import _build

    sc = eeso.load_scenario()
    lk = lookahead_conditions(sc)
    assert lk["paper"]["edge"] == 0.3 and lk["moving"]["edge"] < lk["paper"]["edge"]
    assert lk["paper"]["edge_tight"] > lk["paper"]["edge"]
    edge = lk["linear_edge"]
    # the verdict, not the 20 s label: l = 0.29 m grows (and diverges at 53 s), so no edge
    # of the scan is below the linearised loop's, and 60 s runs give the same edges
    i = lk["lookaheads"].index(0.29)
    assert lk["moving"]["growing"][i] and lk["moving"]["edge"] > edge
    for key in ("paper", "moving"):
        assert lk[key]["edge_long"] == lk[key]["edge"]
        assert lk[key]["edge_tight_long"] == lk[key]["edge_tight"]

    def rho(l: float) -> float:
        return _build(
            eeso.load_scenario(overrides={"robot.l": l}), "eeso", channels=False
        ).spectral_radius

    assert rho(edge + 1e-3) < 1.0 < rho(edge - 1e-3)


@pytest.mark.slow
def test_z2_reference_start_helps_at_rest_and_hurts_moving() -> None:
    rows = {(r["start"], r["z2_init"]): r for r in z2_conditions(eeso.load_scenario())}
    for start, better in (("paper", True), ("at_rest", True), ("moving", False)):
        ref, zero = rows[(start, "reference")]["iae"], rows[(start, "zero")]["iae"]
        assert (ref < zero) == better, start
