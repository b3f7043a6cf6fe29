"""Extending eeso from outside the package: an observer defined and registered here.

The observer is a linear EESO whose innovation is clipped to ``+-observer.delta`` (a
"saturated" ESO, written only in this file). Registered through the public API, it runs in
:func:`eeso.simulate` on both engines, in :func:`eeso.simulate_batch`, in
:class:`eeso.Controller` and in the generated C (lockstep check), and it is checked
against an independent loop written in this file.
"""

from __future__ import annotations

import numpy as np
import pytest

import eeso
from eeso.controllers.tracking import EESO
from eeso.observers.family import OBS_Z, axis_gains, member_param, observer_state, sample_period
from eeso.observers.nleso import DELTA


@eeso.jitable
def clipped_update(W, i, ux, uy, yx, yy):  # type: ignore[no-untyped-def]
    """Forward Euler of the EESO with the innovation clipped to [-delta, delta]."""
    ts, d = sample_period(W, i), member_param(W, 6, i)
    z0, z1, z2 = observer_state(W, 0, i), observer_state(W, 1, i), observer_state(W, 2, i)
    z3, z4, z5 = observer_state(W, 3, i), observer_state(W, 4, i), observer_state(W, 5, i)
    ex = np.minimum(np.maximum(yx - z0, -d), d)
    ey = np.minimum(np.maximum(yy - z1, -d), d)
    W[OBS_Z, i] = z0 + ts * (z2 + member_param(W, 0, i) * ex)
    W[OBS_Z + 1, i] = z1 + ts * (z3 + member_param(W, 1, i) * ey)
    W[OBS_Z + 2, i] = z2 + ts * (z4 + member_param(W, 2, i) * ex + ux)
    W[OBS_Z + 3, i] = z3 + ts * (z5 + member_param(W, 3, i) * ey + uy)
    W[OBS_Z + 4, i] = z4 + ts * (member_param(W, 4, i) * ex)
    W[OBS_Z + 5, i] = z5 + ts * (member_param(W, 5, i) * ey)


def clipped_rows(settings, gains, ts):  # type: ignore[no-untyped-def]
    g = axis_gains(gains, "clipped")
    delta = np.broadcast_to(np.asarray(settings["observer.delta"], dtype=float), g.shape[1:])
    return np.concatenate([g, delta[None]])


@pytest.fixture(scope="module", autouse=True)
def registered():  # type: ignore[no-untyped-def]
    """The observer and its method registered for this module's tests, removed after them
    (so that tests elsewhere that list every method see only the package's)."""
    from eeso.controllers import CONTROLLERS
    from eeso.observers import OBSERVERS

    kind = eeso.register_observer(
        eeso.ObserverKind("clipped-test", clipped_update, clipped_rows, (DELTA,), n_params=7)
    )
    method = eeso.register_method(
        eeso.Method("clipped-eso-test", kind, 1.0, EESO.law, summary="test observer", linear=False)
    )
    yield method
    CONTROLLERS.pop(method.name)
    OBSERVERS.pop(kind.name)


OVERRIDES = {
    "simulation.duration": 2.0,
    "simulation.steady_state_from": 1.0,
    "observer.delta": 0.05,
    "controller.type": "clipped-eso-test",
}


def _independent(sc: eeso.Scenario, n: int) -> np.ndarray:
    """The controller's torques over ``n`` samples fed the run's measurements, computed here
    from the equations (EESO law, clipped Euler observer), not by the package's kernels."""
    res = eeso.simulate(sc, backend="numpy")
    w, l = 30.0, sc.robot.l
    l1, l2, l3 = 3 * w, 3 * w * w, w**3
    ts, d, kp, kd = sc.sample_period, 0.05, sc.controller.kp, sc.controller.kd
    m, j, r, R = sc.robot.m, sc.robot.j, sc.robot.r, sc.robot.R
    z = np.zeros(6)
    out = np.empty((n, 2))
    for k in range(n):
        x, y, phi = res.measurement[k]
        ref = res.reference[k]
        e = np.array([x + l * np.cos(phi) - ref[0], y + l * np.sin(phi) - ref[1]])
        if k == 0:
            z[:2] = e
        u = -kp * e - kd * z[2:4] - z[4:6]
        pi = (1 / r) * np.array(
            [[np.cos(phi) / m - l * R * np.sin(phi) / j, np.cos(phi) / m + l * R * np.sin(phi) / j],
             [np.sin(phi) / m + l * R * np.cos(phi) / j, np.sin(phi) / m - l * R * np.cos(phi) / j]]
        )  # fmt: skip
        out[k] = np.linalg.solve(pi, u)
        eps = np.clip(e - z[:2], -d, d)
        z = z + ts * np.concatenate([z[2:4] + l1 * eps, z[4:6] + l2 * eps + u, l3 * eps])
    return out


def test_user_observer_matches_an_independent_loop() -> None:
    sc = eeso.load_scenario(overrides=OVERRIDES)
    res = eeso.simulate(sc, backend="numpy")
    n = res.t.size
    np.testing.assert_allclose(res.tau[: n - 1], _independent(sc, n - 1), rtol=1e-9, atol=1e-9)
    assert res.metrics["converged"]


@pytest.mark.slow
def test_user_observer_in_every_shell() -> None:
    sc = eeso.load_scenario(overrides=OVERRIDES)
    a = eeso.simulate(sc, backend="numpy").metrics
    b = eeso.simulate(sc, backend="numba").metrics
    assert a["rms_error"] == b["rms_error"]  # the engines agree bit for bit
    batch = eeso.simulate_batch(sc, vary={"initial.x": [3.0, 2.5]}, backend="numba")
    assert batch["rms_error"].iloc[0] == b["rms_error"]
    from eeso.sim.external import run_external

    ctrl = eeso.Controller.from_scenario(sc)
    c = run_external(sc, ctrl).metrics
    assert abs(c["rms_error"] / a["rms_error"] - 1) < 1e-9


@pytest.mark.slow
def test_user_observer_exports_to_c() -> None:
    pytest.importorskip("sympy")
    from eeso.export.build import find_compiler
    from eeso.export.verify import lockstep

    try:
        find_compiler()
    except Exception:
        pytest.skip("no C compiler")
    sc = eeso.load_scenario(overrides=OVERRIDES)
    report = lockstep(sc, closed_loop=False)
    assert report.passed, report.lines()


def test_registration_refuses_a_taken_name(registered) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ValueError, match="controller name must be new"):
        eeso.register_method(eeso.Method("eeso", registered.observer, 1.0, EESO.law))
