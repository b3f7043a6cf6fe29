"""The certificate: computed without simulating, sound wherever it certifies (checked by simulation)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import eeso
from eeso.analysis.certificate import certify
from eeso.analysis.classes import initial_state

#: the paper scenario started on the reference: p(0) = r(0) = (5, 0), p'(0) = r'(0) = (0, 5)
ON_REFERENCE = {"initial.x": 5.0, "initial.y": -1.0, "initial.phi": math.pi / 2, "initial.v": 5.0}


def steady_start(radius: float, omega: float, l: float) -> dict[str, float]:
    """The body in its steady state on a circle: heading theta* = asin(l/radius) inside the tangent."""
    ts = math.asin(l * omega / (radius * abs(omega)))
    phi = math.pi / 2 - ts  # reference direction at t = 0 is pi/2 (counter-clockwise)
    return {
        "initial.x": radius - l * math.cos(phi),
        "initial.y": -l * math.sin(phi),
        "initial.phi": phi,
        "initial.v": radius * abs(omega) * math.cos(ts),
        "initial.w": omega,
    }


def test_paper_scenario_on_the_reference_is_certified() -> None:
    sc = eeso.load_scenario(overrides=ON_REFERENCE)
    x0 = initial_state(sc, "eeso")[0]
    assert np.allclose(x0[0:4], 0.0, atol=1e-12)  # p(0) = r(0), p'(0) = r'(0)
    cert = certify(sc, "eeso")
    assert cert.certified, cert.reason
    res = eeso.simulate(sc, controller="eeso")
    assert res.metrics["converged"]
    assert cert.ultimate_bound >= res.metrics["max_error"]
    assert cert.ultimate_bound < 3.0 * res.metrics["max_error"]  # and not vacuous
    d = cert.to_dict()
    assert set(d) >= {"certified", "ultimate_bound", "region", "assumptions"}
    assert d["region"]["e_max"] >= d["ultimate_bound"]


def test_far_starts_and_short_l_are_not_certified() -> None:
    # (3, 1, 0): 2 m out, nothing from the start itself (the remainders grow without bound)
    assert not certify(eeso.load_scenario(), "eeso", transient=False).certified
    short = certify(eeso.load_scenario(overrides={**ON_REFERENCE, "robot.l": 0.2}), "eeso")
    assert not short.certified and short.ultimate_bound is None
    assert "unstable" in short.reason or "region" in short.reason


def test_linearised_loop_loses_stability_as_l_shrinks() -> None:
    rho = [
        certify(eeso.load_scenario(overrides={**ON_REFERENCE, "robot.l": l}), "eeso").region.get(
            "linearised_spectral_radius", 1.0
        )
        for l in (1.0, 0.5, 0.3)
    ]
    assert rho[0] < rho[2] and rho[1] < rho[2]
    tiny = certify(eeso.load_scenario(overrides={**ON_REFERENCE, "robot.l": 0.1}), "eeso")
    assert not tiny.certified


@pytest.mark.parametrize(
    ("overrides", "word"),
    [
        ({"disturbance.v": {"type": "ou", "std": 0.5}}, "Ornstein"),
        ({"reference.type": "lemniscate"}, "reference.type"),
        ({"sensor.noise_std": [0.01, 0.01, 0.0]}, "noise"),
        ({"controller.model.m": 12.0}, "mismatch"),
        ({"disturbance.v": {"type": "step", "amplitude": 1.0, "time": 2.0}}, "step"),
    ],
)
def test_unbounded_classes_certify_nothing_and_say_why(overrides: dict, word: str) -> None:
    cert = certify(eeso.load_scenario(overrides={**ON_REFERENCE, **overrides}), "eeso")
    assert not cert.certified and cert.ultimate_bound is None
    assert word.lower() in cert.reason.lower()


@pytest.mark.parametrize("method", ["ideal", "nleso", "fteso", "smc", "pid", "kinematic"])
def test_other_methods_are_not_linear(method: str) -> None:
    cert = certify(eeso.load_scenario(overrides=ON_REFERENCE), method)
    assert not cert.certified and cert.ultimate_bound is None
    assert "not a linear method" in cert.reason


def _draw(rng: np.random.Generator) -> dict[str, float]:
    radius = float(rng.uniform(3.0, 8.0))
    omega = float(rng.uniform(0.5, 1.5))
    l = float(rng.uniform(0.4, 1.5))
    w_o = float(np.exp(rng.uniform(np.log(15.0), np.log(80.0))))
    w_c = float(rng.uniform(6.0, 18.0))
    zeta = float(rng.uniform(0.8, 1.2))
    start = steady_start(radius, omega, l)
    # perturb the start: heading, position along the normal, speed
    dphi = float(rng.uniform(-0.25, 0.25))
    dn = float(rng.uniform(-0.1, 0.1))
    start["initial.phi"] += dphi
    start["initial.x"] += dn
    start["initial.v"] *= float(rng.uniform(0.9, 1.1))
    return {
        "reference.radius": radius,
        "reference.omega": omega,
        "robot.l": l,
        "observer.bandwidth": w_o,
        "controller.kp": w_c * w_c,
        "controller.kd": 2.0 * zeta * w_c,
        "disturbance.v.amplitude": float(rng.uniform(0.0, 2.0)),
        "disturbance.w.amplitude": float(rng.uniform(-2.0, 2.0)),
        **start,
    }


#: the five starts of the paper's Fig. 5
PAPER_STARTS = (
    (-2.0, 0.0, 0.0),
    (0.0, -2.0, math.pi / 2),
    (0.0, 0.0, 0.0),
    (0.0, 2.0, -math.pi / 2),
    (3.0, 1.0, 0.0),
)
LONG = {"simulation.duration": 60.0}


def _check_sound(base: eeso.Scenario, fixed: dict, draws: list[dict], controller: str) -> list:
    """Certify each draw, simulate all for 60 s: a certified case converges within its bound."""
    vary = {k: [d[k] for d in draws] for k in draws[0]}
    df = eeso.simulate_batch(base, vary, controller=controller, keep="metrics")
    rows = []
    for i, d in enumerate(draws):
        cert = certify(eeso.load_scenario(overrides={**fixed, **d}), controller)
        row = df.iloc[i]
        rows.append((controller, cert.certified, cert.ultimate_bound, row["max_error"]))
        if cert.certified:
            assert bool(row["converged"]) and not bool(row["growing"]), (controller, d)
            assert cert.ultimate_bound >= row["max_error"], (controller, d, cert.region)
    return rows


@pytest.mark.slow
def test_the_papers_five_starts_are_certified_and_hold_for_60_s() -> None:
    # from the state the model's run reaches at the handover (1 s), every one of them
    draws = [{"initial.x": x, "initial.y": y, "initial.phi": p} for x, y, p in PAPER_STARTS]
    rows = _check_sound(eeso.load_scenario(overrides=LONG), LONG, draws, "eeso")
    assert all(r[1] for r in rows)
    assert max(r[2] / r[3] for r in rows) < 3.0  # not vacuous: 7.6 mm against 3.3 mm
    direct = certify(eeso.load_scenario(overrides=ON_REFERENCE), "eeso")
    assert direct.region["handover_time"] == 0.0  # on the reference: nothing simulated
    cert = certify(eeso.load_scenario(), "eeso")
    assert (
        cert.region["handover_time"] > 0.0 and len(cert.assumptions) == len(direct.assumptions) + 1
    )


def test_the_handover_state_of_a_steady_robot_is_the_steady_state() -> None:
    # started in its steady state on the circle, undisturbed: at 1 s the heading point is on
    # the reference, moving with it, and the body at theta* = asin(l / radius)
    from eeso.analysis.transient import handover_start

    quiet = {"disturbance.v.amplitude": 0.0, "disturbance.w.amplitude": 0.0}
    sc = eeso.load_scenario(overrides={**steady_start(5.0, 1.0, 1.0), **quiet})
    st = handover_start(sc, "eeso", 1.0)
    assert not isinstance(st, str) and st.sample == 1000
    assert np.abs(st.x0[0:4]).max() < 1e-3 and np.allclose(st.f0, 0.0)
    assert st.theta0 == pytest.approx(math.asin(1.0 / 5.0), abs=1e-3)
    assert st.psi0 == pytest.approx(math.pi / 2 + 1.0, abs=1e-9)  # r' turns at omega = 1


def _draw_off(rng: np.random.Generator) -> dict[str, float]:
    """A start off the reference: 0.3 to 4 m out, any heading, at rest or moving."""
    d = _draw(rng)
    ang = float(rng.uniform(-math.pi, math.pi))
    dist = float(rng.uniform(0.3, 4.0))
    d["initial.x"] += dist * math.cos(ang)
    d["initial.y"] += dist * math.sin(ang)
    d["initial.phi"] = float(rng.uniform(-math.pi, math.pi))
    d["initial.v"] = float(rng.uniform(0.0, 5.0)) * float(rng.integers(0, 2))
    d["initial.w"] = 0.0
    return d


#: the study: per method, starts near the reference and off it (0.3 to 4 m out)
STUDY = (("eeso", 45, 45), ("eso-ff", 10, 10), ("eso", 10, 10))
STUDY_FIXED = {"simulation.duration": 60.0, "simulation.steady_state_from": 5.0}


def _study_groups() -> list[tuple[str, str, list[dict[str, float]]]]:
    """The study's 130 scenarios in six groups (method, near/off), drawn in one seeded order."""
    rng = np.random.default_rng(25)
    groups = []
    for controller, near, off in STUDY:
        groups.append((controller, "near", [_draw(rng) for _ in range(near)]))
        groups.append((controller, "off", [_draw_off(rng) for _ in range(off)]))
    return groups


def test_the_study_has_over_100_scenarios_half_off_the_reference() -> None:
    groups = _study_groups()
    assert sum(len(d) for _, _, d in groups) >= 100
    assert sum(len(d) for _, w, d in groups if w == "off") * 2 == sum(len(d) for _, _, d in groups)


CHUNK = 15  # scenarios per test: the groups' parts spread over the test workers


def _study_parts() -> list[tuple[str, str, int]]:
    """(method, near/off, part) of every part of :func:`_study_groups`, ``CHUNK`` scenarios each."""
    return [(c, w, p) for c, w, d in _study_groups() for p in range(0, len(d), CHUNK)]


@pytest.mark.slow
@pytest.mark.parametrize("part", _study_parts(), ids=lambda t: f"{t[0]}-{t[1]}-{t[2] // CHUNK}")
def test_certificate_is_sound_on_a_study_of_scenarios(part: tuple[str, str, int]) -> None:
    """130 random scenarios, 65 off the reference, in parts of at most 15 run apart (they
    spread over the test workers): wherever certified, 60 s stay in the bound."""
    controller, where, start = part
    group = next(d for c, w, d in _study_groups() if (c, w) == (controller, where))
    draws = group[start : start + CHUNK]
    base = eeso.load_scenario(overrides=STUDY_FIXED)
    rows = _check_sound(base, STUDY_FIXED, draws, controller)
    certified = [r for r in rows if r[1]]
    assert len(certified) >= len(rows) // 4, (controller, where)  # the group is not vacuous
    print(
        f"{controller}, {where}: certified {len(certified)} of {len(rows)}; bound / simulated "
        f"between {min(r[2] / r[3] for r in certified):.3g} and "
        f"{max(r[2] / r[3] for r in certified):.3g}"
    )


def test_analyze_prints_and_writes_the_certificate_and_margins() -> None:
    import json

    from click.testing import CliRunner

    from eeso.cli import cli

    sets = [a for k, v in ON_REFERENCE.items() for a in ("--set", f"{k}={v}")]
    out = CliRunner().invoke(cli, ["analyze", "--no-sim", "--h-bar", "2.1", *sets, "--json"])
    assert out.exit_code == 0, out.output
    d = json.loads(out.output)
    assert d["certificate"]["certified"] is True
    assert d["margins"]["delay_margin_samples"] >= 1
    assert "a posteriori" in d["assumptions"]["l1_bound"][0]
    text = CliRunner().invoke(cli, ["analyze", "--no-sim", "--h-bar", "2.1", *sets])
    assert "CERTIFIED" in text.output and "margins (linearised loop)" in text.output
    far = CliRunner().invoke(cli, ["analyze", "--h-bar", "2.1"])  # from (3, 1, 0)
    assert "from the model's state at the handover, t = 1 s" in far.output
    assert "CERTIFIED" in far.output and "the transient up to the handover time" in far.output
    alone = CliRunner().invoke(cli, ["analyze", "--no-sim", "--h-bar", "2.1"])
    assert "not certified" in alone.output  # --no-sim: from the start alone
    other = CliRunner().invoke(cli, ["analyze", "--set", "controller.type=smc", "--json"])
    assert other.exit_code == 0
    assert "not a linear method" in json.loads(other.output)["certificate"]["reason"]
