"""The five further methods (nleso, fteso, smc, pid, kinematic) against an implementation
written here from their documented equations (docs/methods/), by their identities with the
EESO, through both engines, through eeso.Controller, and their refusals on the command line.

The reference below is plain Python over the samples: it does not call the package's
kernels, its model or its Pi (Pi is built from its entries and solved by LAPACK).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from click.testing import CliRunner

import eeso
from eeso.cli import cli
from eeso.sim.external import run_external

# the paper's robot and gains (docs/scenario.toml)
M, J, RW, RR, LL = 10.0, 0.5, 0.05, 0.25, 1.0
KP, KD, WO, TS = 103.0, 20.0, 30.0, 1e-3
NEW = ("nleso", "fteso", "smc", "pid", "kinematic")
SHORT = {"simulation.duration": 1.5, "simulation.steady_state_from": 0.5}


def _pi(phi: float) -> np.ndarray:
    """``Pi(phi)`` of ``p'' = Pi tau + D``, entry by entry from the model's equations."""
    c, s = math.cos(phi), math.sin(phi)
    return (1.0 / RW) * np.array(
        [
            [c / M - LL * RR * s / J, c / M + LL * RR * s / J],
            [s / M + LL * RR * c / J, s / M - LL * RR * c / J],
        ]
    )


def _rhs(s: np.ndarray, tau: np.ndarray, t: float) -> np.ndarray:
    """The unicycle with wheel torques and the paper's disturbance."""
    _, _, phi, v, w = s
    dv, dw = 1.5 * math.sin(t), -1.5 * math.sin(t)
    return np.array(
        [
            v * math.cos(phi),
            v * math.sin(phi),
            w,
            (tau[0] + tau[1]) / (M * RW) + dv,
            RR * (tau[0] - tau[1]) / (J * RW) + dw,
        ]
    )


def _rk4(s: np.ndarray, tau: np.ndarray, t: float, h: float) -> np.ndarray:
    a = _rhs(s, tau, t)
    b = _rhs(s + 0.5 * h * a, tau, t + 0.5 * h)
    c = _rhs(s + 0.5 * h * b, tau, t + 0.5 * h)
    d = _rhs(s + h * c, tau, t + h)
    return s + h / 6.0 * (a + 2.0 * b + 2.0 * c + d)


def _fal(x: float, a: float, d: float) -> float:
    return x * d ** (a - 1.0) if abs(x) <= d else math.copysign(abs(x) ** a, x)


def _observer_gains(method: str, p: dict[str, float]):  # type: ignore[no-untyped-def]
    """``(g1, g2, g3)``: the innovation maps of the method's observer."""
    if method == "nleso":
        d, a = p["delta"], (1.0, 0.5, 0.25)
        return [lambda x, ai=ai: d ** (1.0 - ai) * _fal(x, ai, d) for ai in a]
    if method == "fteso":
        d, al = p["delta"], p["alpha"]
        a = [i * al - (i - 1) for i in (1, 2, 3)]
        return [lambda x, ai=ai: d * math.copysign(abs(x / d) ** ai, x) for ai in a]
    return [lambda x: x] * 3  # the linear EESO (eeso, smc)


def reference_run(method: str, duration: float, **p: float) -> tuple[np.ndarray, np.ndarray]:
    """States and held torques at every sample ``t_k = k Ts``, ``k = 0 .. duration / Ts``."""
    p = {
        "kp": KP, "kd": KD, "delta": 0.01, "alpha": 0.9, "lam": 10.0, "eta": 10.0, "k": 1.0,
        "phi": 0.05, "ki": 200.0, "tf": 0.01, "kk": 2.0, "wkp": 0.5, "wki": 5.0, **p,
    }  # fmt: skip
    l1, l2, l3 = 3 * WO, 3 * WO**2, WO**3
    g = _observer_gains(method, p)
    s = np.array([3.0, 1.0, 0.0, 0.0, 0.0])
    z = np.zeros((3, 2))  # rows z1, z2, z3; columns x, y
    d_f = np.zeros(2)
    e_prev = np.zeros(2)
    integ = np.zeros(2)
    n = round(duration / TS)
    states, taus = np.empty((n + 1, 5)), np.empty((n + 1, 2))
    for k in range(n + 1):
        t = k * TS
        r = np.array([5 * math.cos(t), 5 * math.sin(t)])
        dr = np.array([-5 * math.sin(t), 5 * math.cos(t)])
        ddr = -r
        x, y, phi, v, w = s
        e = np.array([x + LL * math.cos(phi), y + LL * math.sin(phi)]) - r
        if k == 0:
            z[0] = e
            e_prev = e.copy()
        u = None
        if method in ("eeso", "nleso", "fteso"):
            u = -p["kp"] * e - p["kd"] * z[1] - z[2]
        elif method == "smc":
            sl = z[1] + p["lam"] * e
            sat = np.clip(sl / p["phi"], -1.0, 1.0)
            u = -p["lam"] * z[1] - z[2] - p["eta"] * sl - p["k"] * sat
        elif method == "pid":
            d_f = (p["tf"] * d_f + (e - e_prev)) / (p["tf"] + TS)
            u = ddr - p["kp"] * e - p["ki"] * integ - p["kd"] * d_f
            integ = integ + TS * e  # nothing is limited here
            e_prev = e
        if u is not None:
            tau = np.linalg.solve(_pi(phi), u)
        else:  # kinematic: outer look-ahead loop, wheel-speed PI loops
            lam = np.array(
                [[math.cos(phi), -LL * math.sin(phi)], [math.sin(phi), LL * math.cos(phi)]]
            )
            vc, wc = np.linalg.solve(lam, dr - p["kk"] * e)
            err = np.array(
                [(vc + RR * wc) / RW - (v + RR * w) / RW, (vc - RR * wc) / RW - (v - RR * w) / RW]
            )
            tau = p["wkp"] * err + p["wki"] * integ
            integ = integ + TS * err
        states[k], taus[k] = s, tau
        if method in ("eeso", "nleso", "fteso", "smc"):
            eps = e - z[0]
            gi = [np.array([gf(eps[0]), gf(eps[1])]) for gf in g]
            z = np.array(
                [
                    z[0] + TS * (z[1] + l1 * gi[0]),
                    z[1] + TS * (z[2] + l2 * gi[1] + u),
                    z[2] + TS * (l3 * gi[2]),
                ]
            )
        s = _rk4(s, tau, t, TS)
    return states, taus


def reference_metrics(states: np.ndarray, taus: np.ndarray, steady_from: float) -> dict[str, float]:
    t = TS * np.arange(len(states))
    px = states[:, 0] + LL * np.cos(states[:, 2]) - 5 * np.cos(t)
    py = states[:, 1] + LL * np.sin(states[:, 2]) - 5 * np.sin(t)
    err = np.hypot(px, py)[t >= steady_from - 1e-12]
    return {
        "rms_error": float(np.sqrt(np.mean(err**2))),
        "max_error": float(err.max()),
        "max_torque": float(np.abs(taus).max()),
        "control_energy": float(TS * np.sum(taus[:-1] ** 2)),
    }


SCENARIO_KEYS = {
    "delta": "observer.delta", "alpha": "observer.alpha", "lam": "controller.smc.lambda",
    "eta": "controller.smc.eta", "k": "controller.smc.k", "phi": "controller.smc.phi",
    "ki": "controller.ki", "tf": "controller.derivative_filter", "kk": "controller.kinematic.k",
    "wkp": "controller.kinematic.wheel_kp", "wki": "controller.kinematic.wheel_ki",
    "kp": "controller.kp", "kd": "controller.kd",
}  # fmt: skip


def _short(**p: float) -> eeso.Scenario:
    return eeso.load_scenario(overrides={**SHORT, **{SCENARIO_KEYS[k]: v for k, v in p.items()}})


CASES = [
    ("nleso", {}),
    ("nleso", {"delta": 0.05}),
    ("fteso", {}),
    # (lower alpha with a wider delta makes the sampled observer chatter about eps = 0, where
    # the power a_3 = 3 alpha - 2 < 1/3 amplifies round-off: two correct codes then part at
    # 1e-6 after a second, as the reference does against itself with its g_i scaled by 1 ulp)
    ("fteso", {"alpha": 0.85, "delta": 0.05}),
    ("smc", {}),
    ("smc", {"k": 5.0, "phi": 0.5, "lam": 5.0}),
    ("pid", {}),
    ("pid", {"ki": 50.0, "tf": 0.0}),
    ("kinematic", {}),
    ("kinematic", {"kk": 4.0, "wkp": 2.0, "wki": 20.0}),
]


@pytest.mark.parametrize(("method", "params"), CASES)
def test_method_equals_the_independent_implementation(method: str, params: dict) -> None:  # type: ignore[type-arg]
    states, taus = reference_run(method, SHORT["simulation.duration"], **params)
    res = eeso.simulate(_short(**params), controller=method, backend="numpy")
    assert res.state.shape == states.shape
    scale = np.abs(states).max(axis=0)
    np.testing.assert_allclose(res.state, states, rtol=1e-9, atol=1e-9 * scale.max())
    np.testing.assert_allclose(res.tau, taus, rtol=1e-9, atol=1e-9 * np.abs(taus).max())
    ref = reference_metrics(states, taus, SHORT["simulation.steady_state_from"])
    for name, value in ref.items():
        assert math.isclose(res.metrics[name], value, rel_tol=1e-9), name


def test_the_reference_is_the_eeso_on_the_linear_observer() -> None:
    # the reference itself, checked on the paper's method against the package
    states, taus = reference_run("eeso", SHORT["simulation.duration"])
    res = eeso.simulate(_short(), controller="eeso", backend="numpy")
    np.testing.assert_allclose(res.state, states, rtol=1e-9, atol=1e-9 * np.abs(states).max())
    np.testing.assert_allclose(res.tau, taus, rtol=1e-9, atol=1e-9 * np.abs(taus).max())


def _same_run(a: eeso.Result, b: eeso.Result, rtol: float = 1e-11) -> None:
    np.testing.assert_allclose(a.state, b.state, rtol=rtol, atol=rtol * np.abs(b.state).max())
    np.testing.assert_allclose(a.tau, b.tau, rtol=rtol, atol=rtol * np.abs(b.tau).max())
    np.testing.assert_allclose(
        a.observer, b.observer, rtol=rtol, atol=rtol * np.abs(b.observer).max()
    )
    for name in ("rms_error", "max_error", "max_torque", "control_energy"):
        assert math.isclose(a.metrics[name], b.metrics[name], rel_tol=rtol), name


def test_fteso_with_alpha_one_is_the_eeso() -> None:
    sc = eeso.load_scenario(overrides={**SHORT, "observer.alpha": 1.0, "observer.delta": 0.3})
    _same_run(
        eeso.simulate(sc, controller="fteso", backend="numpy"),
        eeso.simulate(sc, controller="eeso", backend="numpy"),
    )


def test_nleso_with_delta_above_every_innovation_is_the_eeso() -> None:
    sc = eeso.load_scenario(overrides={**SHORT, "observer.delta": 10.0})  # its upper bound
    lin = eeso.simulate(sc, controller="eeso", backend="numpy")
    eps = lin.error - lin.observer[:, :2]
    assert np.abs(eps).max() < 10.0  # delta is above every innovation of the run
    _same_run(eeso.simulate(sc, controller="nleso", backend="numpy"), lin)


def test_smc_without_switching_is_the_eeso_with_kp_100_kd_20() -> None:
    # s = z2 + lambda e, U = -lambda z2 - z3 - eta s = -lambda eta e - (lambda + eta) z2 - z3
    sc = eeso.load_scenario(
        overrides={
            **SHORT, "controller.smc.k": 0.0, "controller.smc.lambda": 10.0,
            "controller.smc.eta": 10.0, "controller.kp": 100.0, "controller.kd": 20.0,
        }
    )  # fmt: skip
    _same_run(
        eeso.simulate(sc, controller="smc", backend="numpy"),
        eeso.simulate(sc, controller="eeso", backend="numpy"),
    )


def test_nonlinear_observers_are_not_the_eeso_at_their_defaults() -> None:
    # the identities above are not vacuous: at the defaults the observers do differ
    sc = _short()
    lin = eeso.simulate(sc, controller="eeso", backend="numpy").metrics["rms_error"]
    for method in ("nleso", "fteso"):
        rms = eeso.simulate(sc, controller=method, backend="numpy").metrics["rms_error"]
        assert abs(rms / lin - 1.0) > 1e-3, method


# Both engines on the paper scenario, series and metrics, for every method (these included):
# tests/test_numba.py::test_paper_scenario_matches_numpy.


@pytest.mark.slow
@pytest.mark.parametrize("method", [m for m in NEW if m in eeso.embedded.embeddable()])
def test_controller_in_the_loop_equals_simulate(method: str) -> None:
    sc = eeso.load_scenario(
        overrides={"simulation.duration": 2.0, "simulation.steady_state_from": 1.0}
    )
    ext = run_external(sc, eeso.Controller.from_scenario(sc, method), name=method)
    ref = eeso.simulate(sc, controller=method, backend="numpy")
    assert math.isclose(ext.metrics["rms_error"], ref.metrics["rms_error"], rel_tol=1e-9)
    np.testing.assert_allclose(ext.tau, ref.tau, rtol=1e-9, atol=1e-9 * np.abs(ref.tau).max())


def test_every_new_method_is_embeddable() -> None:
    assert set(NEW) <= set(eeso.embedded.embeddable())
    assert "ideal" not in eeso.embedded.embeddable()


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--controller", "fteso", "--set", "observer.alpha=0.5"], ["observer.alpha", "1]"]),
        (["--controller", "fteso", "--set", "observer.alpha=1.2"], ["observer.alpha", "1]"]),
        (["--controller", "nleso", "--set", "observer.delta=0"], ["observer.delta", "(0, 10]"]),
        (
            ["--set", "observer.discretisation=zoh", "--controller", "nleso"],
            ["observer.discretisation", "euler"],
        ),
        (["--controller", "smc", "--set", "controller.smc.phi=0"], ["controller.smc.phi", "(0"]),
        (["--controller", "smc", "--set", "controller.smc.k=-1"], ["controller.smc.k", "[0"]),
        (["--controller", "pid", "--set", "controller.ki=-1"], ["controller.ki", "[0"]),
        (
            ["--controller", "kinematic", "--set", "controller.kinematic.k=0"],
            ["controller.kinematic.k", "(0"],
        ),
        (["--controller", "nope"], ["--controller", "nleso", "kinematic"]),
    ],
)
def test_bad_parameters_exit_2_naming_the_key_and_range(tmp_path, args, words) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "out"
    r = CliRunner().invoke(cli, ["run", *args, "--no-progress", "--json", "--out", str(out)])
    assert r.exit_code == 2, r.output
    for word in words:
        assert word in r.output, (word, r.output)
    assert not out.exists()  # nothing written


@pytest.mark.slow
def test_run_json_for_each_new_method_on_a_short_horizon() -> None:
    # the CLI's --controller takes each name and prints the metrics simulate computes
    for method in NEW:
        r = CliRunner().invoke(
            cli,
            [
                "run", "--controller", method, "--set", "simulation.duration=1.5",
                "--set", "simulation.steady_state_from=0.5", "--set",
                "simulation.convergence_tolerance=10", "--json", "--no-progress",
                "--backend", "numpy",
            ],
        )  # fmt: skip
        assert r.exit_code == 0, (method, r.output)
        got = json.loads(r.stdout)
        ref = eeso.simulate(_short(), controller=method, backend="numpy").metrics
        assert math.isclose(got["rms_error"], ref["rms_error"], rel_tol=1e-12), method


@pytest.mark.parametrize("method", ["smc", "pid", "kinematic", "ideal"])
def test_tune_refuses_methods_whose_gains_are_not_bandwidths(tmp_path, method: str) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "out"
    r = CliRunner().invoke(cli, ["tune", "--controller", method, "--out", str(out)])
    assert r.exit_code == 2, r.output
    assert method in r.output and "nleso" in r.output and not out.exists()
    r = CliRunner().invoke(cli, ["tune", "--set", f"controller.type={method}"])
    assert r.exit_code == 2 and "controller.type" in r.output, r.output


@pytest.mark.slow
def test_tune_searches_the_bandwidths_of_a_nonlinear_observer() -> None:
    from eeso.analysis.tuning import tunable, tune

    assert set(tunable()) == {"eeso", "eso", "eso-ff", "nleso", "fteso"}
    sc = eeso.load_scenario(overrides={**SHORT, "observer.alpha": 0.95})
    res = tune(sc, controller="fteso", maxiter=1, popsize=2, seed=1, backend="numpy")
    assert res.cost <= res.baseline_cost and 'type = "fteso"' in res.fragment()
    tuned = eeso.load_scenario(
        overrides={
            **SHORT, "observer.alpha": 0.95, "observer.bandwidth": res.observer_bandwidth,
            "controller.kp": res.kp_kd[0], "controller.kd": res.kp_kd[1],
        }
    )  # fmt: skip
    rms = eeso.simulate(tuned, controller="fteso", backend="numpy").metrics["rms_error"]
    assert math.isclose(res.metrics["rms_error"], rms, rel_tol=1e-9)


@pytest.mark.parametrize("method", NEW)
def test_analyze_says_a_nonlinear_method_is_not_linear(method: str) -> None:
    r = CliRunner().invoke(cli, ["analyze", "--controller", method, "--json"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert doc["certificate"]["certified"] is False
    assert doc["certificate"]["ultimate_bound"] is None
    assert "not a linear method" in doc["certificate"]["reason"]
    assert doc["margins"]["delay_margin_samples"] is None and doc["margins"]["gain_margin"] is None
    assert "l1_bound" not in doc  # no number that does not hold


def _interval(text: str) -> tuple[bool, float, float, bool]:
    """``(low_open, low, high, high_open)`` of an interval as the docs write it (``(2/3, 1]``)."""
    from fractions import Fraction

    lo, hi = text.strip("`")[1:-1].split(",")
    return (
        text.strip("`")[0] == "(",
        float(Fraction(lo)),
        float(Fraction(hi)),
        text.strip("`")[-1] == ")",
    )


@pytest.mark.parametrize("method", NEW)
def test_each_method_page_states_its_keys_defaults_units_and_ranges(method: str) -> None:
    from pathlib import Path

    page = (Path(__file__).resolve().parents[1] / "docs" / "methods" / f"{method}.md").read_text()
    rows = {}
    for line in page.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if line.startswith("| `") and len(cells) == 5:
            rows[cells[0]] = cells[1:]
    for p in eeso.CONTROLLERS[method].params:
        default, unit, interval, _ = rows[f"`{p.key}`"]
        assert float(default.strip("`")) == p.default, p.key
        assert unit.replace("²", "^2").replace("³", "^3") == (p.unit or "-"), p.key
        assert _interval(interval) == (p.low_open, p.low, p.high, p.high_open), p.key
    assert "## Source" in page and "## What the analysis commands say" in page
