"""Extending eeso from outside the package: an observer with its own sizes, defined here.

The observer is a generalized-PI (fourth-order extended) observer per axis: besides the
heading point's position ``p``, velocity ``v`` and lumped disturbance ``d`` it estimates the
disturbance's derivative ``d'`` (the disturbance is modelled as a ramp, not as a constant),
with its innovation clipped to ``+-observer.delta``. Its 8 states are stored axis by axis,
``(p_x, v_x, d_x, d'_x, p_y, v_y, d_y, d'_y)``, so it declares which of them are the six
estimates the paper's law reads; its 9 parameter rows are the four gains of each axis (all
poles at ``-w`` with ``w = beta3^(1/3)``, ``beta`` the scenario's observer gains) and the clip.

Registered through the public API only, it runs in :func:`eeso.simulate` on both engines (bit
for bit), in :func:`eeso.simulate_batch`, in :class:`eeso.Controller` under
:func:`~eeso.sim.external.run_external` and in the Gymnasium environments, exports to C
(what `eeso export c --verify` checks: lockstep with :class:`eeso.Controller`, closed loop), is
scored by `eeso bench` (:func:`eeso.bench.run_bench`), and its torques are checked against an
independent loop written in this file from the equations.
"""

from __future__ import annotations

import numpy as np
import pytest

import eeso
from eeso.controllers.tracking import EESO
from eeso.observers.family import OBS_Z, member_param, observer_state, sample_period
from eeso.observers.nleso import DELTA

N_AXIS = 4  # p, v, d, d' per axis


@eeso.jitable
def gpi_update(W, i, ux, uy, yx, yy):  # type: ignore[no-untyped-def]
    """Forward Euler of the fourth-order observer per axis, innovation clipped to [-delta, delta]."""
    ts, d = sample_period(W, i), member_param(W, 8, i)
    for axis in range(2):
        s = N_AXIS * axis
        u, y = (ux, yx) if axis == 0 else (uy, yy)
        p, v = observer_state(W, s, i), observer_state(W, s + 1, i)
        dist, rate = observer_state(W, s + 2, i), observer_state(W, s + 3, i)
        eps = np.minimum(np.maximum(y - p, -d), d)
        W[OBS_Z + s, i] = p + ts * (v + member_param(W, s, i) * eps)
        W[OBS_Z + s + 1, i] = v + ts * (dist + u + member_param(W, s + 1, i) * eps)
        W[OBS_Z + s + 2, i] = dist + ts * (rate + member_param(W, s + 2, i) * eps)
        W[OBS_Z + s + 3, i] = rate + ts * (member_param(W, s + 3, i) * eps)


def gpi_gains(w):  # type: ignore[no-untyped-def]
    """``(s + w)^4``: the gains ``4 w, 6 w^2, 4 w^3, w^4``."""
    return 4.0 * w, 6.0 * w**2, 4.0 * w**3, w**4


def gpi_rows(settings, gains, ts):  # type: ignore[no-untyped-def]
    """Rows: ``l1x .. l4x``, ``l1y .. l4y``, ``delta``."""
    beta3 = np.asarray(gains[2], dtype=float)
    rows = []
    for axis in range(2):
        rows += gpi_gains(np.cbrt(beta3[..., axis, axis]))
    delta = np.broadcast_to(np.asarray(settings["observer.delta"], dtype=float), rows[0].shape)
    return np.stack([*np.broadcast_arrays(*rows), delta])


NAME = "gpi-test"


@pytest.fixture(scope="module", autouse=True)
def registered():  # type: ignore[no-untyped-def]
    """The observer and its method registered for this module's tests, removed after them
    (so that tests elsewhere that list every method see only the package's)."""
    from eeso.controllers import CONTROLLERS
    from eeso.observers import OBSERVERS

    kind = eeso.register_observer(
        eeso.ObserverKind(
            "gpi-test-observer", gpi_update, gpi_rows, (DELTA,), doc="4th-order GPI observer",
            n_states=8, n_params=9, estimates=(0, 4, 1, 5, 2, 6),
        )
    )  # fmt: skip
    method = eeso.register_method(
        eeso.Method(NAME, kind, 1.0, EESO.law, summary="test observer", linear=False)
    )
    yield method
    CONTROLLERS.pop(method.name)
    OBSERVERS.pop(kind.name)


OVERRIDES = {"observer.delta": 0.05, "controller.type": NAME}
SHORT = {**OVERRIDES, "simulation.duration": 2.0, "simulation.steady_state_from": 1.0}


def _independent(sc: eeso.Scenario, n: int) -> np.ndarray:
    """The controller's torques over ``n`` samples fed the run's measurements, computed here
    from the equations (EESO law on the estimates, the clipped fourth-order observer), not by
    the package's kernels."""
    res = eeso.simulate(sc, backend="numpy")
    l = sc.robot.l
    g = np.array(gpi_gains(30.0))  # the scenario's default bandwidth
    ts, d, kp, kd = sc.sample_period, 0.05, sc.controller.kp, sc.controller.kd
    m, j, r, R = sc.robot.m, sc.robot.j, sc.robot.r, sc.robot.R
    z = np.zeros((2, 4))  # per axis: p, v, d, d'
    out = np.empty((n, 2))
    for k in range(n):
        x, y, phi = res.measurement[k]
        ref = res.reference[k]
        e = np.array([x + l * np.cos(phi) - ref[0], y + l * np.sin(phi) - ref[1]])
        if k == 0:
            z[:, 0] = e
        u = -kp * e - kd * z[:, 1] - z[:, 2]
        pi = (1 / r) * np.array(
            [[np.cos(phi) / m - l * R * np.sin(phi) / j, np.cos(phi) / m + l * R * np.sin(phi) / j],
             [np.sin(phi) / m + l * R * np.cos(phi) / j, np.sin(phi) / m - l * R * np.cos(phi) / j]]
        )  # fmt: skip
        out[k] = np.linalg.solve(pi, u)
        eps = np.clip(e - z[:, 0], -d, d)
        z = z + ts * np.stack([z[:, 1] + g[0] * eps, z[:, 2] + u + g[1] * eps,
                               z[:, 3] + g[2] * eps, g[3] * eps], axis=1)  # fmt: skip
    return out


def test_it_matches_an_independent_loop_and_tracks() -> None:
    sc = eeso.load_scenario(overrides=SHORT)
    res = eeso.simulate(sc, backend="numpy")
    n = res.t.size
    np.testing.assert_allclose(res.tau[: n - 1], _independent(sc, n - 1), rtol=1e-9, atol=1e-9)
    full = eeso.simulate(eeso.load_scenario(overrides=OVERRIDES), backend="numpy").metrics
    eesos = eeso.simulate(eeso.load_scenario(), backend="numpy").metrics
    assert full["converged"]
    # the disturbance's derivative helps: it tracks the paper scenario closer than the EESO
    # (0.38 mm against 3.28 mm steady RMS)
    assert full["rms_error"] < eesos["rms_error"]


def test_the_record_holds_its_six_estimates() -> None:
    sc = eeso.load_scenario(overrides=SHORT)
    res = eeso.simulate(sc, backend="numpy")
    ctrl = eeso.Controller.from_scenario(sc)
    ctrl.reset(res.t[0], res.measurement[0], res.reference[0])
    for k in range(5):
        np.testing.assert_array_equal(ctrl.z, res.observer[k])  # the estimates the law used
        ctrl.step(res.t[k], res.measurement[k], res.reference[k])
    assert ctrl.observer_state.shape == (8,)
    np.testing.assert_array_equal(ctrl.observer_state[[0, 4, 1, 5, 2, 6]], ctrl.z)


@pytest.mark.slow
def test_every_shell_runs_it() -> None:
    sc = eeso.load_scenario(overrides={**SHORT, "sensor.noise_std": [1e-3, 1e-3, 1e-3]})
    a, b = eeso.simulate(sc, backend="numpy"), eeso.simulate(sc, backend="numba")
    for name in ("state", "tau", "observer", "u", "u_observer"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))  # bit for bit
    assert a.metrics == b.metrics
    batch = eeso.simulate_batch(sc, vary={"initial.x": [3.0, 2.5]}, backend="numba")
    assert batch["rms_error"].iloc[0] == b.metrics["rms_error"]
    assert batch["rms_error"].iloc[1] != b.metrics["rms_error"]
    from eeso.sim.external import run_external

    ext = run_external(sc, eeso.Controller.from_scenario(sc)).metrics
    assert ext["rms_error"] == pytest.approx(a.metrics["rms_error"], rel=1e-9)


@pytest.mark.slow
def test_the_gymnasium_envs_run_it() -> None:
    pytest.importorskip("gymnasium")
    from eeso.gym import TrackingEnv, TrackingVectorEnv
    from eeso.sim.external import run_external

    keys = {**OVERRIDES, "simulation.duration": 0.5, "simulation.steady_state_from": 0.2}
    env = TrackingEnv(keys)
    _, info = env.reset(seed=1)
    sc = env.episode_scenario
    ctrl = eeso.Controller.from_scenario(sc)
    ctrl.reset(info["t"], info["measured_pose"], info["reference"])
    while True:
        tau = ctrl.step(info["t"], info["measured_pose"], info["reference"])
        _, _, terminated, truncated, info = env.step(np.array(tau))
        if terminated or truncated:
            break
    assert info["metrics"] == run_external(sc, eeso.Controller.from_scenario(sc)).metrics
    vec = TrackingVectorEnv(40, keys)  # two blocks of robots, each driven by its controller
    _, infos = vec.reset(seed=1)
    ctrls = [eeso.Controller.from_scenario(sc) for _ in range(40)]
    for q, c in enumerate(ctrls):
        c.reset(infos["t"][q], infos["measured_pose"][q], infos["reference"][q])
    act = np.array([c.step(infos["t"][q], infos["measured_pose"][q], infos["reference"][q])
                    for q, c in enumerate(ctrls)])  # fmt: skip
    obs, *_ = vec.step(act)
    assert np.isfinite(obs).all()


@pytest.mark.slow
def test_export_c_verify_passes(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """What ``eeso export c --verify`` runs: the generated C in lockstep with
    :class:`eeso.Controller`, then in closed loop."""
    pytest.importorskip("sympy")
    from eeso.export import CController, find_compiler, lockstep
    from eeso.export.codegen import generate_c

    try:
        find_compiler()
    except Exception:
        pytest.skip("no C compiler")
    sc = eeso.load_scenario(overrides=SHORT)
    code = generate_c(sc)
    assert "eeso_real z[8];" in code.header  # the struct holds its 8 states
    report = lockstep(sc, c_controller=CController(code, sc.reference.build(), folder=tmp_path))
    assert report.passed, report.lines()
    assert any(line.startswith("closed loop") for line in report.lines())


@pytest.mark.slow
def test_eeso_bench_scores_it(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from eeso.bench import load_suite, run_bench

    suite = tmp_path / "suite.toml"
    suite.write_text(
        '[suite]\nname = "gpi"\nversion = "0.1"\n\n[[case]]\nid = "circle"\nfamily = "plain"\n'
        'description = "the paper circle, 2 s"\noverrides = { "simulation.duration" = 2.0, '
        '"simulation.steady_state_from" = 1.0, "observer.delta" = 0.05 }\n'
    )
    report = run_bench(load_suite(suite), tmp_path / "out", methods=[NAME], processes=False,
                       workers=1, traces=False)  # fmt: skip
    row = report.results.set_index("method").loc[NAME]
    expected = eeso.simulate(eeso.load_scenario(overrides=SHORT)).metrics
    assert row["rms_error"] == expected["rms_error"]


def test_process_workers_run_it(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """`eeso bench` and a sweep on worker processes, which never imported this module: the
    observer and its method travel with the tasks and give what this process computes."""
    pytest.importorskip("distributed")
    from eeso.bench import load_suite, run_bench
    from eeso.sweep import build_sweep, load_results, run_sweep

    suite = tmp_path / "suite.toml"
    suite.write_text(
        '[suite]\nname = "gpi"\nversion = "0.1"\n\n[[case]]\nid = "circle"\nfamily = "plain"\n'
        'description = "the paper circle, 2 s"\noverrides = { "simulation.duration" = 2.0, '
        '"simulation.steady_state_from" = 1.0, "observer.delta" = 0.05 }\n'
    )
    report = run_bench(load_suite(suite), tmp_path / "out", methods=[NAME], workers=1,
                       backend="numba", traces=False)  # fmt: skip
    expected = eeso.simulate(eeso.load_scenario(overrides=SHORT), backend="numba").metrics
    assert report.results.set_index("method").loc[NAME, "rms_error"] == expected["rms_error"]
    sc = eeso.load_scenario(overrides=SHORT)
    sweep = build_sweep(sc, grid={"initial.x": [3.0, 2.0]}, controllers=(NAME,))
    run_sweep(sweep, tmp_path / "sweep", workers=1, backend="numpy", processes=True)
    got = load_results(tmp_path / "sweep").sort_values("run_id")["rms_error"].tolist()
    here = eeso.simulate_batch(sc, vary={"initial.x": [3.0, 2.0]}, backend="numpy")
    assert got == here["rms_error"].tolist()
