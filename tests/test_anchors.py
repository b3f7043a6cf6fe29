"""The benchmark anchors (benchmarks/anchors) compute the numbers eeso computes.

Correctness only, on short runs; no timing is asserted. The anchors are written from
the contracts (docs/reference/contracts.md) independently of eeso's engine, so agreement here is a cross-check of two
implementations; each anchor's pieces are also checked against an independent route
(scipy ``solve_ivp`` for the RK4 step, a linear solve for ``Pi^-1``, numpy for sin/cos).

Tolerance: the anchors and eeso perform the same operations in a different order (the
observer as ``z + dt (...)`` instead of ``Ad z + Bd [U; y]``, ``U`` instead of ``Pi tau``
as its input, polynomial sin/cos in C), so they differ by rounding, about ``1e-16`` per
operation. The paper loop is contracting, so the differences stay near ``1e-14`` in
rms_error (measured); ``REL = 1e-9`` leaves room for other compilers and libms and still
fails on any modelling difference (``test_tolerance_discriminates``: a 1 % change of the
disturbance moves rms_error by 2e-4, 0.1 % of ``k_p`` by 2e-3).
"""

from __future__ import annotations

import doctest
import importlib
import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest

import eeso

BENCH = Path(__file__).resolve().parent.parent / "benchmarks"
sys.path.insert(0, str(BENCH))

from anchors import numba_loop, plain, pycontrol  # noqa: E402
from anchors.paper import PAPER, Paper  # noqa: E402

REL = 1e-9
SHORT = PAPER.with_(duration=2.0, steady_from=0.5)


def _scenario(paper: Paper, **extra: float) -> eeso.Scenario:
    return eeso.load_scenario(overrides={"simulation.duration": paper.duration,
                                         "simulation.steady_state_from": paper.steady_from, **extra})  # fmt: skip


def _bench(name: str):  # type: ignore[no-untyped-def]
    spec = importlib.util.spec_from_file_location(name, BENCH / f"{name}.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def short_eeso() -> dict[str, eeso.Result]:
    sc = _scenario(SHORT)
    return {b: eeso.simulate(sc, backend=b) for b in ("numpy", "numba")}


def test_paper_numbers_are_the_scenario_defaults() -> None:
    sc = eeso.load_scenario()
    rob, ini, sim, ctl = sc.robot, sc.initial, sc.simulation, sc.controller
    assert (rob.m, rob.j, rob.r, rob.R, rob.l) == (PAPER.m, PAPER.j, PAPER.r, PAPER.R, PAPER.l)
    assert (ini.x, ini.y, ini.phi, ini.v, ini.w) == (PAPER.x0, PAPER.y0, PAPER.phi0, 0.0, 0.0)
    assert (ctl.type, ctl.kp, ctl.kd) == ("eeso", PAPER.kp, PAPER.kd)
    assert (sc.reference.radius, sc.reference.omega) == (PAPER.radius, PAPER.omega)
    assert (sim.dt, sim.duration, sim.steady_state_from, sim.divergence_threshold) == (
        PAPER.dt, PAPER.duration, PAPER.steady_from, PAPER.divergence_threshold)  # fmt: skip
    dv, dw = sc.disturbance.v[0], sc.disturbance.w[0]
    assert (dv.amplitude, dw.amplitude, dv.omega, dw.omega) == (
        PAPER.d_amplitude,
        -PAPER.d_amplitude,
        1.0,
        1.0,
    )
    assert PAPER.gains() == (90.0, 2700.0, 27000.0)


def test_paper_rejects_bad_values() -> None:
    with pytest.raises(ValueError, match="dt must be finite and > 0"):
        Paper(dt=0.0)
    with pytest.raises(ValueError, match="steady_from must be in"):
        PAPER.with_(duration=1.0, steady_from=2.0)


def test_torque_map_inverts_pi() -> None:
    """``tau`` of the anchor solves ``Pi(phi) tau = U`` with ``Pi`` as the contracts print it."""
    p, (m, j, r, R, l) = PAPER.params(), (PAPER.m, PAPER.j, PAPER.r, PAPER.R, PAPER.l)
    z = (0.3, -0.2, 0.5, 0.1, -1.0, 2.0)
    for phi in (0.0, 0.7, -2.9, 11.0):
        tr, tl, e2, _ = plain.control_step(p, 0.4, 1.0, -2.0, phi, z)
        ex, ey, _, _ = plain.tracking_error(p, 0.4, 1.0, -2.0, phi)
        u = np.array(
            [-PAPER.kp * ex - PAPER.kd * z[2] - z[4], -PAPER.kp * ey - PAPER.kd * z[3] - z[5]]
        )
        c, s = math.cos(phi), math.sin(phi)
        pi = np.array([[c / m - l * R * s / j, c / m + l * R * s / j],
                       [s / m + l * R * c / j, s / m - l * R * c / j]]) / r  # fmt: skip
        assert np.linalg.solve(pi, u) == pytest.approx([tr, tl], rel=1e-12)
        assert e2 == pytest.approx(ex * ex + ey * ey, rel=1e-15)


def test_rk4_step_matches_solve_ivp() -> None:
    """One plant step with the torque held against DOP853: local error of order 5."""
    from scipy.integrate import solve_ivp

    p = PAPER.params()
    s0, tau, t0 = (0.5, -1.0, 0.3, 1.2, -0.7), (4.0, -2.5), 2.0

    def f(t: float, q: np.ndarray) -> list[float]:
        return list(plain.plant_rhs(p, *q, *tau, PAPER.d_amplitude * math.sin(t)))

    def error(h: float) -> float:
        ref = solve_ivp(f, (t0, t0 + h), s0, method="DOP853", rtol=1e-13, atol=1e-15).y[:, -1]
        return float(np.max(np.abs(np.array(plain.plant_rk4(p[:13] + (h,), t0, *s0, *tau)) - ref)))

    e1, e2 = error(0.02), error(0.01)
    assert 32.0 / 1.5 < e1 / e2 < 32.0 * 1.5  # halving h divides a 5th-order local error by 32
    assert error(PAPER.dt) < 1e-12


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_python_loop_matches_simulate(short_eeso: dict[str, eeso.Result], backend: str) -> None:
    res = plain.run_episode(SHORT)
    m = short_eeso[backend].metrics
    assert res.rms_error == pytest.approx(m["rms_error"], rel=REL)
    assert res.max_error == pytest.approx(m["max_error"], rel=REL)
    assert res.diverged_at is None and not m["diverged"]


def test_tolerance_discriminates(short_eeso: dict[str, eeso.Result]) -> None:
    """A 1 % change of the disturbance or 0.1 % of ``k_p`` is far outside ``REL``."""
    ref = short_eeso["numba"].metrics["rms_error"]
    for changed in (
        SHORT.with_(d_amplitude=1.01 * PAPER.d_amplitude),
        SHORT.with_(kp=1.001 * PAPER.kp),
    ):
        assert abs(plain.run_episode(changed).rms_error / ref - 1.0) > 1e4 * REL


def test_controller_step_anchor_is_the_same_step() -> None:
    bench = _bench("bench_controller_step")
    torque, observer, drift = bench.agreement(400)
    assert torque <= bench.TOLERANCE and observer <= bench.TOLERANCE
    assert drift < 1e-9  # free-running: rounding drift only


def test_controller_step_bench_quick(tmp_path: Path) -> None:
    bench = _bench("bench_controller_step")
    out = bench.main(["--steps", "200", "--repeats", "1", "--json", str(tmp_path / "s.json")])
    assert [r["case"] for r in out["rows"]][0].startswith("plain-Python")
    assert out["rows"][0]["ratio"] == 1.0 and all(r["us_per_call"] > 0 for r in out["rows"])
    assert (tmp_path / "s.json").stat().st_size > 0


def _initial(n: int) -> tuple[np.ndarray, ...]:
    return numba_loop.initial_conditions(n, seed=3)


@pytest.fixture(scope="module")
def short_batch() -> dict[str, np.ndarray]:
    x0, y0, phi0 = _initial(13)
    df = eeso.simulate_batch(_scenario(SHORT), vary={"initial.x": x0, "initial.y": y0, "initial.phi": phi0},
                             backend="numba")  # fmt: skip
    return {"rms": df["rms_error"].to_numpy(), "max": df["max_error"].to_numpy()}


def test_numba_anchor_matches_simulate_batch(short_batch: dict[str, np.ndarray]) -> None:
    res = numba_loop.run_batch(*_initial(13), SHORT)
    assert np.all(res.diverged_step == -1)
    np.testing.assert_allclose(res.rms_error, short_batch["rms"], rtol=REL)
    np.testing.assert_allclose(res.max_error, short_batch["max"], rtol=REL)
    assert res.robot_steps_per_s > 0


def test_divergence_matches_eeso() -> None:
    """With a 1.2 m threshold the robots that start farther diverge at sample 0, as in eeso."""
    paper = SHORT.with_(divergence_threshold=1.2)
    x0, y0, phi0 = _initial(13)
    df = eeso.simulate_batch(_scenario(paper, **{"simulation.divergence_threshold": 1.2}),
                             vary={"initial.x": x0, "initial.y": y0, "initial.phi": phi0}, backend="numba")  # fmt: skip
    res = numba_loop.run_batch(x0, y0, phi0, paper)
    diverged = df["diverged"].to_numpy()
    assert 0 < diverged.sum() < 13
    assert np.array_equal(res.diverged_step >= 0, diverged)
    assert np.all(
        res.diverged_step[diverged] == np.round(df["diverged_at"].to_numpy()[diverged] / paper.dt)
    )
    ok = ~diverged
    np.testing.assert_allclose(res.rms_error[ok], df["rms_error"].to_numpy()[ok], rtol=REL)


@pytest.fixture(scope="module")
def kernel():  # type: ignore[no-untyped-def]
    from anchors import ceiling

    try:
        return ceiling.build()
    except ceiling.CompilerNotFound as err:
        pytest.skip(str(err))


def test_ceiling_sincos_is_accurate(kernel) -> None:  # type: ignore[no-untyped-def]
    x = np.concatenate([np.linspace(-1e3, 1e3, 200_001), np.arange(-40, 41) * (np.pi / 4)])
    s, c = kernel.sincos(x)
    assert np.max(np.abs(s - np.sin(x))) <= 3e-16 and np.max(np.abs(c - np.cos(x))) <= 3e-16


def test_ceiling_matches_simulate_batch(kernel, short_batch: dict[str, np.ndarray]) -> None:  # type: ignore[no-untyped-def]
    res = kernel.run(*_initial(13), SHORT)  # 13 robots: a padded last block
    assert np.all(res.diverged_step == -1)
    np.testing.assert_allclose(res.rms_error, short_batch["rms"], rtol=REL)
    np.testing.assert_allclose(res.max_error, short_batch["max"], rtol=REL)


def test_ceiling_libm_build_matches(short_batch: dict[str, np.ndarray]) -> None:
    from anchors import ceiling

    try:
        libm = ceiling.build(("-DEESO_LIBM_TRIG",))
    except ceiling.CompilerNotFound as err:
        pytest.skip(str(err))
    x = np.linspace(-30.0, 30.0, 1001)
    assert np.array_equal(libm.sincos(x)[0], [math.sin(v) for v in x])  # the C library's sin
    res = libm.run(*_initial(13), SHORT)
    np.testing.assert_allclose(res.rms_error, short_batch["rms"], rtol=REL)


def test_ceiling_result_independent_of_batch_and_threads(kernel) -> None:  # type: ignore[no-untyped-def]
    """Every robot takes the same vector path: its result does not depend on its place."""
    x0, y0, phi0 = _initial(13)
    paper = SHORT.with_(duration=0.3, steady_from=0.0)
    full = kernel.run(x0, y0, phi0, paper, threads=1)
    alone = kernel.run(x0[12:], y0[12:], phi0[12:], paper, threads=2)
    assert full.rms_error[12] == alone.rms_error[0] and full.max_error[12] == alone.max_error[0]


def test_ceiling_divergence_matches_numba_anchor(kernel) -> None:  # type: ignore[no-untyped-def]
    paper = SHORT.with_(divergence_threshold=1.2)
    x0, y0, phi0 = _initial(13)
    c, nb = kernel.run(x0, y0, phi0, paper), numba_loop.run_batch(x0, y0, phi0, paper)
    assert np.array_equal(c.diverged_step, nb.diverged_step) and np.any(c.diverged_step == 0)


def test_python_control_sampled_loop_matches() -> None:
    paper = SHORT.with_(duration=0.4, steady_from=0.1)
    res = pycontrol.run_episode(paper)
    ref = plain.run_episode(paper)
    assert res.rms_error == pytest.approx(ref.rms_error, rel=REL)
    assert res.max_error == pytest.approx(ref.max_error, rel=REL)
    assert res.response.outputs.shape == (2, paper.n_steps + 1)


def test_python_control_continuous_loop_is_close() -> None:
    """The continuous loop differs by the sampling effect only: under 1 % at 1 kHz."""
    paper = SHORT.with_(duration=1.0, steady_from=0.25)
    cont = pycontrol.run_episode(paper, mode="continuous")
    assert cont.rms_error == pytest.approx(plain.run_episode(paper).rms_error, rel=1e-2)
    with pytest.raises(ValueError, match="mode must be"):
        pycontrol.run_episode(paper, mode="zoh")


def test_ceiling_bench_quick(tmp_path: Path) -> None:
    bench = _bench("bench_ceiling")
    out = bench.main(["--quick", "--skip", "numpy,control,continuous", "--n", "40",
                      "--batch-duration", "0.2", "--json", str(tmp_path / "c.json")])  # fmt: skip
    cases = [r["case"] for r in out["batches"]]
    assert cases[:2] == ["eeso simulate_batch (compiled)", "plain Numba prange loop (anchor)"]
    assert all(r["max_relative_rms_difference"] <= REL for r in out["batches"])
    assert out["episodes"][0]["ratio"] == 1.0
    one = {r["case"]: r for r in out["episodes"]}.get(bench.C_ONE_ROBOT)
    if one is not None:  # a C compiler is here: the one-robot C episode agrees with eeso
        assert one["relative_to_eeso"] <= REL
        assert out["targets"]["c_one_robot_vs_batched"] > 0.0
    assert (tmp_path / "c.json").stat().st_size > 0


@pytest.mark.parametrize(
    "name", ["anchors.paper", "anchors.plain", "anchors.numba_loop", "anchors.pycontrol"]
)
def test_anchor_docstring_examples(name: str) -> None:
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert result.failed == 0 and result.attempted > 0
