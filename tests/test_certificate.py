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
    assert not certify(eeso.load_scenario(), "eeso").certified  # (3, 1, 0): 2 m out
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


@pytest.mark.slow
def test_certificate_is_sound_on_a_study_of_scenarios() -> None:
    """120 random scenarios: wherever certified, the run converged and the bound holds."""
    rng = np.random.default_rng(25)
    fixed = {"simulation.duration": 10.0, "simulation.steady_state_from": 5.0}
    base = eeso.load_scenario(overrides=fixed)
    certified = 0
    rows = []
    for controller, count in (("eeso", 90), ("eso-ff", 15), ("eso", 15)):
        draws = [_draw(rng) for _ in range(count)]
        vary = {k: [d[k] for d in draws] for k in draws[0]}
        df = eeso.simulate_batch(base, vary, controller=controller, keep="metrics")
        for i, d in enumerate(draws):
            cert = certify(eeso.load_scenario(overrides={**fixed, **d}), controller)
            row = df.iloc[i]
            rows.append((controller, cert.certified, cert.ultimate_bound, row["max_error"]))
            if cert.certified:
                certified += 1
                assert bool(row["converged"]), (controller, d)
                assert cert.ultimate_bound >= row["max_error"], (controller, d, cert.region)
    assert len(rows) >= 100
    assert certified >= 30  # the study is not vacuous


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
    other = CliRunner().invoke(cli, ["analyze", "--set", "controller.type=smc", "--json"])
    assert other.exit_code == 0
    assert "not a linear method" in json.loads(other.output)["certificate"]["reason"]
