"""The plant model against an independent symbolic derivation (the errata of eqs. 6-7, docs/reference/contracts.md)."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from eeso.model import (
    RobotParams,
    apply_pi,
    apply_pi_inverse,
    heading_velocity,
    lumped_disturbance,
    pi_matrix,
    plant_rhs,
    wrap_angle,
)


def _symbolic_heading_acceleration():  # type: ignore[no-untyped-def]
    """p'' derived by sympy from the kinematics (1) and dynamics (4) alone."""
    x, y, phi, v, w = sp.symbols("x y phi v w")
    tr, tl, dv, dw, m, j, r, big_r, l = sp.symbols("tau_r tau_l d_v d_w m j r R l")
    s = sp.Matrix([x, y, phi, v, w])
    f = sp.Matrix(
        [
            v * sp.cos(phi),
            v * sp.sin(phi),
            w,
            (tr + tl) / (m * r) + dv,
            big_r * (tr - tl) / (j * r) + dw,
        ]
    )
    p = sp.Matrix([x + l * sp.cos(phi), y + l * sp.sin(phi)])
    pdot = p.jacobian(s) * f
    pddot = sp.simplify(pdot.jacobian(s) * f)
    args = (x, y, phi, v, w, tr, tl, dv, dw, m, j, r, big_r, l)
    return sp.lambdify(args, pddot, "numpy"), sp.lambdify(args, pdot, "numpy")


def test_heading_acceleration_is_pi_tau_plus_d() -> None:
    pddot, pdot = _symbolic_heading_acceleration()
    rng = np.random.default_rng(1)
    for _ in range(200):
        x, y, phi, v, w = rng.uniform(-3, 3, 5)
        tr, tl, dv, dw = rng.uniform(-5, 5, 4)
        m, j, r, big_r, l = rng.uniform(0.1, 3.0, 5)
        ref = np.asarray(pddot(x, y, phi, v, w, tr, tl, dv, dw, m, j, r, big_r, l), float).ravel()
        u = np.array(apply_pi(phi, tr, tl, m, j, r, big_r, l))
        d = np.array(lumped_disturbance(phi, v, w, dv, dw, l))
        np.testing.assert_allclose(u + d, ref, rtol=1e-11, atol=1e-11)
        vel = np.asarray(pdot(x, y, phi, v, w, tr, tl, dv, dw, m, j, r, big_r, l), float).ravel()
        np.testing.assert_allclose(heading_velocity(phi, v, w, l), vel, rtol=1e-12, atol=1e-12)


def test_pi_determinant_and_inverse() -> None:
    rng = np.random.default_rng(2)
    for _ in range(100):
        phi = rng.uniform(-np.pi, np.pi)
        m, j, r, big_r, l = rng.uniform(0.1, 3.0, 5)
        a11, a12, a21, a22 = pi_matrix(phi, m, j, r, big_r, l)
        pi = np.array([[a11, a12], [a21, a22]])
        assert np.linalg.det(pi) == pytest.approx(-2 * l * big_r / (m * j * r**2), rel=1e-10)
        u = rng.normal(size=2)
        tau = np.array(apply_pi_inverse(phi, u[0], u[1], m, j, r, big_r, l))
        np.testing.assert_allclose(tau, np.linalg.solve(pi, u), rtol=1e-10, atol=1e-12)


def test_plant_rhs_batch_equals_scalar() -> None:
    rng = np.random.default_rng(3)
    args = rng.uniform(0.1, 2.0, (13, 7))
    batch = np.array(plant_rhs(*args[:9], tuple(args[9:])))
    for i in range(7):
        scalar = plant_rhs(*args[:9, i], tuple(args[9:, i]))
        np.testing.assert_array_equal(batch[:, i], np.array(scalar))


@pytest.mark.parametrize("field", ["l", "m", "r"])
def test_robot_params_refuse_zero(field: str) -> None:
    with pytest.raises(ValueError, match=f"robot.{field}"):
        RobotParams(**{field: 0.0})


def test_wrap_angle_range() -> None:
    a = np.linspace(-20, 20, 1001)
    w = wrap_angle(a)
    assert np.all(w > -np.pi) and np.all(w <= np.pi)
    np.testing.assert_allclose(np.cos(w), np.cos(a), atol=1e-12)
    assert wrap_angle(-np.pi) == pytest.approx(np.pi)
