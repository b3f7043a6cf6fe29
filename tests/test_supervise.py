"""At divergence the loop's supervision blanks the method's observer slot, whatever its size.

:func:`eeso.sim.loop.supervise` is bound per method and plant
(:func:`eeso.sim.loop.plant_kernels`): a robot diverging at a sample gets NaN in its record,
its plant state and its observer's state rows (as many as the method's observer declares);
the checks below look at the divergence row, the observer's slot and the rows after it.
Before the members' layout the observer's six rows were among the state rows blanked, and
the Gymnasium env's observation on the step a robot diverges held NaN estimates; it does
again.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from eeso._jit import rebind
from eeso.controllers import Method, get_controller
from eeso.plants.rigid import RIGID
from eeso.sim import loop
from eeso.sim.layout import W_DIV, W_S, member_layout
from eeso.sim.numpy_engine import numpy_namespace


def _method(name: str) -> Method:
    if name != "wide":
        return get_controller(name)
    base = get_controller("eeso")  # its observer declaring 8 states: two the law never reads
    assert base.observer is not None
    wide = dataclasses.replace(base.observer, name="linear-8-test", n_states=8)
    return Method("eeso-8-test", wide, 1.0, base.law)


def _diverge(sup, rows: int, one_at_a_time: bool) -> np.ndarray:  # type: ignore[no-untyped-def]
    W = np.ones((rows, 2))
    W[W_DIV] = -1.0
    W[W_S, 1] = 1e3  # robot 1 is 1 km from its reference: it diverges at this sample
    for i in (0, 1) if one_at_a_time else (slice(None),):
        sup(W, i, 4, 0.004, False, 100.0, 1.0)
    return W


def _check(W: np.ndarray, method: Method) -> None:
    lay = member_layout(method)
    assert W[W_DIV].tolist() == [-1.0, 4.0]
    slot = slice(lay.obs_z, lay.obs_z + lay.n_obs_z)
    assert np.isnan(W[slot, 1]).all()
    assert (W[slot, 0] == 1.0).all()  # the robot that did not diverge keeps its estimates
    assert (W[lay.obs_z + lay.n_obs_z :] == 1.0).all()  # the law's rows, the members' parameters


@pytest.mark.parametrize("name", ["eeso", "pid", "nleso", "wide"])
def test_the_numpy_engine_blanks_the_methods_observer_slot(name: str) -> None:
    method = _method(name)
    sup = rebind(loop.plant_kernels(RIGID, method)[0], numpy_namespace(), {})
    _check(_diverge(sup, member_layout(method).rows, one_at_a_time=False), method)


def test_the_compiled_engine_blanks_an_eight_state_observer() -> None:
    from eeso.sim.jit import scalar

    method = _method("wide")
    assert not loop.shares_kernels(RIGID, method)  # the EESO's six rows would leave two
    sup = scalar(loop.plant_kernels(RIGID, method)[0])
    _check(_diverge(sup, member_layout(method).rows, one_at_a_time=True), method)


def test_the_vector_envs_observation_at_divergence_holds_nan_estimates() -> None:
    pytest.importorskip("gymnasium")
    from eeso.gym import TrackingVectorEnv

    keys = {"simulation.duration": 0.5, "simulation.steady_state_from": 0.1,
            "simulation.divergence_threshold": 2.3}  # fmt: skip
    vec = TrackingVectorEnv(2, keys, observe_eeso=True)
    obs, _ = vec.reset(seed=1)
    actions = np.array([[-100.0, 100.0], [1.0, 1.0]])  # robot 0 spins until it diverges
    for _ in range(100):
        before = obs
        obs, _, term, _, _ = vec.step(actions)
        if term[0]:
            break
    assert term[0] and not term[1]
    assert np.isfinite(before[0]).all()
    assert np.isnan(obs[0, 12:]).all()  # the EESO's estimates: NaN, as before the layout
    assert np.isfinite(obs[0, :12]).all()  # the measured pose, reference and error stay
    assert np.isfinite(obs[1]).all()
