"""Invariants of the shared kernels, checked with hypothesis."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from eeso.model import apply_pi, apply_pi_inverse
from eeso.sim.kernels import actuate, observer_input

finite = st.floats(-1e3, 1e3, allow_nan=False)
positive = st.floats(0.05, 5.0)


@settings(max_examples=300, deadline=None)
@given(finite, finite, st.floats(-np.pi, np.pi), positive, positive, positive, positive, positive)
def test_pi_inverse_round_trip(ux, uy, phi, m, j, r, big_r, l) -> None:  # type: ignore[no-untyped-def]
    tr, tl = apply_pi_inverse(phi, ux, uy, m, j, r, big_r, l)
    back = apply_pi(phi, tr, tl, m, j, r, big_r, l)
    np.testing.assert_allclose(back, (ux, uy), rtol=1e-9, atol=1e-9 * (1 + abs(ux) + abs(uy)))


@settings(max_examples=300, deadline=None)
@given(finite, finite, finite, finite, st.floats(0.1, 100.0), st.floats(0.01, 50.0))
def test_actuate_bounds_and_keeps_direction(tr, tl, pr, pl, limit, step) -> None:  # type: ignore[no-untyped-def]
    inf = np.inf
    a_r, a_l = actuate(tr, tl, 0.0, 0.0, 0.0, 0.0, inf, limit, inf, 0.05, 0.25)
    assert max(abs(a_r), abs(a_l)) <= limit
    assert abs(a_r * tl - a_l * tr) <= 1e-9 * (1 + abs(tr) + abs(tl)) ** 2  # same direction
    assert a_r * tr >= 0 and a_l * tl >= 0
    b_r, b_l = actuate(tr, tl, pr, pl, 0.0, 0.0, step, inf, inf, 0.05, 0.25)
    assert max(abs(b_r - pr), abs(b_l - pl)) <= step * (1 + 1e-12)
    c_r, c_l = actuate(tr, tl, pr, pl, 0.0, 0.0, inf, inf, inf, 0.05, 0.25)
    assert (c_r, c_l) == (tr, tl)  # no limits: untouched


def test_observer_input_switch() -> None:
    args = (0.3, 2.0, -1.0, 5.0, 6.0)
    nominal = (10.0, 0.5, 0.05, 0.25, 1.0)
    applied = observer_input(*args, 1.0, *nominal)
    np.testing.assert_allclose(applied, apply_pi(0.3, 2.0, -1.0, *nominal))
    assert observer_input(*args, 0.0, *nominal) == (5.0, 6.0)
