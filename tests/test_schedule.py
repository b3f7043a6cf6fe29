"""The shells' shared schedule: the input table and its shared sines, the lone-trace result."""

from __future__ import annotations

import numpy as np
import pytest

import eeso
from eeso.disturbances import Constant, Sine, Sum
from eeso.sim.inputs import InputStream, _evaluate_pair
from eeso.sim.plan import build_plan


def test_shared_sines_give_what_each_sum_evaluates() -> None:
    t = (np.arange(3000) * 1e-3)[:, None, None] + np.array([0.0, 5e-4, 1e-3])[None, :, None]
    v = Sum((Sine(1.5, 1.0, 0.0), Constant(0.3), Sine(0.2, 3.0, -0.0)))
    w = Sum((Sine(-1.5, 1.0, 0.0), Sine(0.7, 3.0, 0.0), Sine(np.array([0.1, 0.2]), 2.0)))
    dv, dw = _evaluate_pair(v, w, t)
    np.testing.assert_array_equal(dv, v.evaluate(t))
    np.testing.assert_array_equal(dw, w.evaluate(t))
    assert np.array_equal(np.signbit(dv), np.signbit(v.evaluate(t)))


def test_the_input_table_holds_the_scenario_inputs() -> None:
    sc = eeso.load_scenario(
        overrides={"simulation.duration": 0.5, "simulation.steady_state_from": 0.1}
    )
    plan = build_plan([sc], None)
    chunk = next(InputStream(plan).chunks())
    t = (np.arange(chunk.size) * plan.ts)[:, None]
    ref = np.stack(np.broadcast_arrays(*plan.reference.evaluate(t)), axis=1)
    np.testing.assert_array_equal(chunk.ref, ref)
    np.testing.assert_array_equal(chunk.phir, np.arctan2(ref[:, 3], ref[:, 2]))
    stages = t[:, :, None] + np.array([0.0, plan.h / 2, plan.h])[None, :, None]
    np.testing.assert_array_equal(chunk.dv, plan.disturbance.v.evaluate(stages))
    np.testing.assert_array_equal(chunk.dw, plan.disturbance.w.evaluate(stages))
    np.testing.assert_array_equal(chunk.slip, np.ones_like(chunk.slip))


def test_a_single_run_holds_read_only_series() -> None:
    sc = eeso.load_scenario(
        overrides={"simulation.duration": 0.2, "simulation.steady_state_from": 0.1}
    )
    res = eeso.simulate(sc, backend="numpy")
    for name in ("t", "state", "tau", "observer", "error", "heading_error"):
        assert not getattr(res, name).flags.writeable, name


def _expected_load(W, inp, c, ring, k, delay):  # type: ignore[no-untyped-def]
    """The input load's contract, written out for a 3-D table: what every shell must write."""
    from eeso.sim.layout import W_D, W_M, W_S
    from eeso.sim.schedule import I_DV, I_NOISE, I_REF

    W, ring = W.copy(), ring.copy()
    pose = W[W_S : W_S + 3].copy()
    if delay > 0:  # the pose enters slot k mod (delay + 1); the measured one is delay back
        ring[k % (delay + 1)] = pose
        pose = ring[(k - delay) % (delay + 1) if k >= delay else 0]
    W[W_M : W_M + 3] = inp[c, I_NOISE : I_NOISE + 3] + pose
    W[W_M + I_REF : W_M + I_DV] = inp[c, I_REF:I_DV]
    g = (inp.shape[1] - I_DV) // 2
    W[W_D : W_D + 3] = inp[c, I_DV : I_DV + 3]
    W[W_D + 3 : W_D + 6] = inp[c, I_DV + g : I_DV + g + 3]
    return W, ring


@pytest.mark.parametrize("delay", [0, 2])
@pytest.mark.parametrize("shared", [False, True])
def test_every_column_kind_loads_the_same_inputs(delay: int, shared: bool) -> None:
    numba = pytest.importorskip("numba")
    from eeso.sim.compiled import BLOCK
    from eeso.sim.jit import scalar
    from eeso.sim.layout import W_ROWS
    from eeso.sim.schedule import I_DV, load

    rng = np.random.default_rng(5)
    n, c, k = BLOCK + 5, 3, 7
    W0 = rng.normal(size=(W_ROWS, n))
    inp = rng.normal(size=(6, I_DV + 2 * 5, 1 if shared else n))
    full = np.repeat(inp, n, axis=2) if shared else inp
    ring0 = rng.normal(size=(delay + 1, 3, n))
    want_W, want_ring = _expected_load(W0, full, c, ring0, k, delay)
    comp = scalar(load)

    @numba.njit
    def blocks(W, inp, c, ring, k, delay):  # type: ignore[no-untyped-def]
        n = W.shape[1]  # a shared table is 2-D here, as the batch shell gets it
        for i0 in range(0, n, BLOCK):  # the batch shell's block: its own work array
            nb = min(n, i0 + BLOCK) - i0
            Wb = W[:, i0 : i0 + nb].copy()
            blk = (nb, i0)
            comp(Wb, blk, inp, c, blk, ring, blk, k, delay)
            W[:, i0 : i0 + nb] = Wb

    @numba.njit
    def robots(W, inp, c, ring, k, delay):  # type: ignore[no-untyped-def]
        for i in range(W.shape[1]):
            comp(W, i, inp, c, 0 if inp.shape[2] == 1 else i, ring, i, k, delay)

    def numpy_engine(W, inp, c, ring, k, delay):  # type: ignore[no-untyped-def]
        every = slice(0, W.shape[1])
        load(W, every, inp, c, every, ring, every, k, delay)

    for route in (numpy_engine, robots, blocks):
        W, ring = W0.copy(), ring0.copy()
        table = inp[:, :, 0].copy() if shared and route is blocks else inp  # the shell's 2-D
        route(W, table, c, ring, k, delay)
        np.testing.assert_array_equal(W, want_W, err_msg=route.__name__)
        np.testing.assert_array_equal(ring, want_ring, err_msg=route.__name__)
