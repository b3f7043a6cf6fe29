"""Extending eeso from outside the package: two metric members defined and registered here.

- ``time_above_1cm`` [s]: how long the heading-point error stays above 1 cm (its valid
  samples with ``e > 0.01`` times the sample period);
- ``steady_torque_rate`` [N m/s]: the steady-state mean of ``(|d tau_r| + |d tau_l|) / Ts``,
  the applied torques' change from one sample to the next.

Registered through the public API after eeso was imported, they are reported by
:func:`eeso.simulate` on both engines (bit for bit), :func:`eeso.simulate_batch`, the
benchmark's results, :func:`~eeso.sim.external.run_external` with :class:`eeso.Controller`
and the Gymnasium vector env's ``info``. Each value is checked against the same quantity
computed here with NumPy from the run's recorded series (``Result.heading_error``,
``Result.tau``), not by eeso's code.
"""

from __future__ import annotations

import numpy as np
import pytest

import eeso
from eeso.metrics.family import unregister_metric

BAND = 0.01  # m
NEW = ("time_above_1cm", "steady_torque_rate")


@eeso.jitable
def above_accumulate(A, i, a, s):  # type: ignore[no-untyped-def]
    """Count the valid samples with ``e > 1 cm``."""
    hit = np.logical_and(s.valid, s.e > BAND)
    A[a, i] = A[a, i] + np.where(hit, 1.0, 0.0)


def above_finish(A, run):  # type: ignore[no-untyped-def]
    return {"time_above_1cm": A[0] * run.ts}


@eeso.jitable
def rate_accumulate(A, i, a, s):  # type: ignore[no-untyped-def]
    """Sum ``|d tau_r| + |d tau_l|`` over the steady samples after the first; keep the torque."""
    st = np.logical_and(np.logical_and(s.valid, s.steady), s.k > 0)
    step = np.abs(s.tr - A[a + 2, i]) + np.abs(s.tl - A[a + 3, i])
    A[a, i] = A[a, i] + np.where(st, step, 0.0)
    A[a + 1, i] = A[a + 1, i] + np.where(st, 1.0, 0.0)
    A[a + 2, i] = np.where(s.valid, s.tr, A[a + 2, i])
    A[a + 3, i] = np.where(s.valid, s.tl, A[a + 3, i])


def rate_finish(A, run):  # type: ignore[no-untyped-def]
    with np.errstate(invalid="ignore", divide="ignore"):
        rate = np.where(A[1] > 0, A[0] / A[1] / run.ts, np.nan)
    return {"steady_torque_rate": rate}


@pytest.fixture(scope="module", autouse=True)
def registered():  # type: ignore[no-untyped-def]
    eeso.register_metric(eeso.Metric(
        "above-test", (eeso.Output("time_above_1cm", "s", "time with e above 1 cm"),), 1,
        above_accumulate, above_finish,
    ))  # fmt: skip
    eeso.register_metric(eeso.Metric(
        "rate-test", (eeso.Output("steady_torque_rate", "N m/s", "mean |d tau| / Ts"),), 4,
        rate_accumulate, rate_finish,
    ))  # fmt: skip
    yield
    unregister_metric("above-test")
    unregister_metric("rate-test")


def expected(res: eeso.Result, steady_from: float) -> dict[str, float]:
    """Both metrics from the recorded series, with NumPy."""
    t, e, tau = res.t, res.heading_error, res.tau
    ok = np.isfinite(e)
    ts = float(t[1] - t[0])
    d = np.abs(np.diff(tau, axis=0)).sum(axis=1)
    st = (t[1:] >= steady_from - 1e-12) & ok[1:]
    return {"time_above_1cm": float(np.count_nonzero(ok & (e > BAND)) * ts),
            "steady_torque_rate": float(d[st].mean() / ts)}  # fmt: skip


def _scenario(**over: object) -> eeso.Scenario:
    keys = {"simulation.duration": 3.0, "simulation.steady_state_from": 1.0,
            "sensor.noise_std": [1e-3, 1e-3, 1e-3], **over}  # fmt: skip
    return eeso.load_scenario(overrides=keys)


def _check(metrics: dict[str, object], want: dict[str, float]) -> None:
    for name in NEW:
        assert metrics[name] == pytest.approx(want[name], rel=1e-9, abs=1e-12), name


def test_they_are_registered_outputs() -> None:
    assert eeso.METRIC_NAMES[-2:] == NEW
    assert "rms_error" in eeso.METRIC_NAMES and "time_above_1cm" in eeso.METRIC_NAMES


def test_both_engines_report_them_bit_for_bit() -> None:
    sc = _scenario()
    a, b = eeso.simulate(sc, backend="numpy"), eeso.simulate(sc, backend="numba")
    assert a.metrics == b.metrics
    want = expected(a, 1.0)
    assert want["time_above_1cm"] > 0.1 and want["steady_torque_rate"] > 0.0  # not trivial
    _check(a.metrics, want)
    # a run of another plant member, and a stored trace folded again, give them too
    motor = eeso.simulate(_scenario(**{"plant.type": "motor"}), backend="numba")
    _check(motor.metrics, expected(motor, 1.0))
    from eeso.metrics import metric_arrays
    from eeso.sim.numpy_engine import run_numpy
    from eeso.sim.plan import build_plan

    arrays = metric_arrays(run_numpy(build_plan([sc], "eeso")), 1.0)
    assert float(arrays["time_above_1cm"][0]) == a.metrics["time_above_1cm"]


def test_a_batch_reports_them_per_robot() -> None:
    sc = _scenario()
    batch = eeso.simulate_batch(sc, vary={"initial.x": [3.0, 2.0]}, keep="metrics")
    for name in NEW:
        assert name in batch.columns
    for j, x in enumerate((3.0, 2.0)):
        one = eeso.simulate(_scenario(**{"initial.x": x}), backend="numba")
        for name in NEW:
            assert batch[name].iloc[j] == one.metrics[name]
        _check(one.metrics, expected(one, 1.0))


def test_an_outside_controller_reports_them() -> None:
    from eeso.sim.external import run_external

    sc = _scenario()
    ext = run_external(sc, eeso.Controller.from_scenario(sc))
    _check(ext.metrics, expected(ext, 1.0))


def test_the_benchmark_results_carry_them(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from dataclasses import replace

    from eeso.bench import run_bench, standard_suite

    suite = standard_suite()
    suite = replace(suite, cases=suite.cases[:1])
    rep = run_bench(suite, tmp_path / "out", methods=["eeso"], backend="numba", workers=1,
                    processes=False, traces=False)  # fmt: skip
    row = rep.results[rep.results["method"] == "eeso"].iloc[0]
    case = suite.cases[0]
    res = eeso.simulate(case.scenario, controller="eeso", backend="numba")
    _check({n: row[n] for n in NEW}, expected(res, case.scenario.simulation.steady_state_from))


def test_process_workers_report_them(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """A sweep and the benchmark on worker processes, which never imported this module: the
    members registered here travel with the tasks, and the compiled engine composes its
    kernels for them there. Their columns hold what this process computes."""
    pytest.importorskip("distributed")
    from dataclasses import replace

    from eeso.bench import run_bench, standard_suite
    from eeso.sweep import build_sweep, load_results, run_sweep

    sc = _scenario()
    xs = [3.0, 2.0, 2.5]
    sweep = build_sweep(sc, grid={"initial.x": xs}, controllers=("eeso",))
    run_sweep(sweep, tmp_path / "sweep", workers=1, chunk_size=2, backend="numba",
              processes=True)  # fmt: skip
    got = load_results(tmp_path / "sweep").sort_values("run_id")
    here = eeso.simulate_batch(sc, vary={"initial.x": xs}, backend="numba", keep="metrics")
    for name in NEW:
        assert got[name].tolist() == here[name].tolist(), name
    one = eeso.simulate(_scenario(**{"initial.x": 2.0}), backend="numba")
    _check({n: got[n].iloc[1] for n in NEW}, expected(one, 1.0))

    suite = standard_suite()
    suite = replace(suite, cases=suite.cases[:1])
    rep = run_bench(suite, tmp_path / "bench", methods=["eeso"], backend="numba", workers=1,
                    processes=True, traces=False)  # fmt: skip
    row = rep.results[rep.results["method"] == "eeso"].iloc[0]
    res = eeso.simulate(suite.cases[0].scenario, controller="eeso", backend="numba")
    assert {n: row[n] for n in NEW} == {n: res.metrics[n] for n in NEW}


def test_a_member_that_cannot_travel_is_named() -> None:
    """A member pickle cannot carry fails in the worker that needs it, naming the member;
    in this process (thread workers) it is not needed and nothing fails."""
    pytest.importorskip("cloudpickle")
    import threading
    from dataclasses import replace

    from eeso.sim.carry import CarryError, capture, install

    lock = threading.Lock()

    def finish(A, run):  # type: ignore[no-untyped-def]
        with lock:
            return {"x_locked": A[0]}

    eeso.register_metric(eeso.Metric("locked-test", (eeso.Output("x_locked"),), 1,
                                     above_accumulate, finish))  # fmt: skip
    try:
        carried = capture()
        assert carried is not None
        install(carried)  # the process it came from: nothing to do
        with pytest.raises(CarryError, match=r"cannot pickle the registered .*metric locked-test"):
            install(replace(carried, origin="another process"))
    finally:
        unregister_metric("locked-test")


def test_the_gymnasium_vector_env_reports_them() -> None:
    pytest.importorskip("gymnasium")
    from eeso.gym import TrackingVectorEnv
    from eeso.sim.external import run_external

    keys = {"simulation.duration": 0.5, "simulation.steady_state_from": 0.2}
    vec = TrackingVectorEnv(2, keys)
    vec.reset(seed=1)
    infos: dict[str, object] = {}
    for _ in range(1000):
        _, _, term, trunc, infos = vec.step(np.zeros((2, 2)))
        if np.any(term | trunc):
            break
    metrics = infos["metrics"]
    assert isinstance(metrics, dict)
    ended = np.flatnonzero(metrics["_time_above_1cm"])
    assert ended.size
    i = int(ended[0])
    zero = run_external(vec.episode_scenario(i), Zero())
    _check({n: float(metrics[n][i]) for n in NEW}, expected(zero, 0.2))


def test_the_gymnasium_env_observes_the_eeso_with_them() -> None:
    """Registered metrics move the observer's rows: the observed estimates stay the EESO's
    (those of an :class:`eeso.Controller` told the same measurements)."""
    pytest.importorskip("gymnasium")
    from eeso.gym import TrackingEnv

    keys = {"simulation.duration": 0.3, "simulation.steady_state_from": 0.1,
            "sensor.noise_std": [0.01, 0.01, 0.005], "sensor.delay_samples": 1}  # fmt: skip
    env = TrackingEnv(keys, observe_eeso=True)
    obs, info = env.reset(seed=5)
    ctrl = eeso.Controller.from_scenario(env.episode_scenario)
    ctrl.reset(info["t"], info["measured_pose"], info["reference"])
    gap, steps = 0.0, 0
    while True:
        gap = max(gap, float(np.max(np.abs(obs[12:] - ctrl.z))))
        tau = ctrl.step(info["t"], info["measured_pose"], info["reference"])
        obs, _, terminated, truncated, info = env.step(np.array(tau))
        steps += 1
        if terminated or truncated:
            break
    assert steps > 100 and gap < 1e-12
    assert set(NEW) <= set(info["metrics"])


class Zero:
    """A controller that holds zero torque (what the vector env's actions were)."""

    def reset(self, t0: float, measurement: object, reference: object = None) -> None:
        pass

    def step(self, t: float, measurement: object, reference: object = None) -> tuple[float, float]:
        return 0.0, 0.0


def test_bad_members_are_refused_with_one_line() -> None:
    def plain(A, i, a, s):  # type: ignore[no-untyped-def]  # not marked jitable
        A[a, i] = 0.0

    out = (eeso.Output("x_test"),)
    with pytest.raises(ValueError, match="marked with eeso.jitable"):
        eeso.Metric("bad-test", out, 1, plain, above_finish)
    with pytest.raises(ValueError, match="rows must be an integer >= 0"):
        eeso.Metric("bad-test", out, -1, above_accumulate, above_finish)
    with pytest.raises(ValueError, match="output kind must be 'float' or 'bool'"):
        eeso.Metric("bad-test", (eeso.Output("x_test", kind="int"),), 1, above_accumulate,
                    above_finish)  # fmt: skip
    clash = eeso.Metric("clash-test", (eeso.Output("rms_error"),), 1, above_accumulate,
                        above_finish)  # fmt: skip
    with pytest.raises(ValueError, match=r"outputs \['rms_error'\] are already reported"):
        eeso.register_metric(clash)
    with pytest.raises(ValueError, match="'tracking' is built in"):
        eeso.register_metric(eeso.Metric("tracking", out, 1, above_accumulate, above_finish))
    assert "clash-test" not in eeso.METRICS and "x_test" not in eeso.METRIC_NAMES
