"""The NumPy engine: the block diagram stepped for a whole batch at once (SPEC §4).

Each sample: measure the pose, form the heading point and the observer output,
compute ``U`` from the observer state, map it to torques ``tau = Pi^-1 U``, hold
``tau`` (zero-order hold), advance the observer with the input really applied and
integrate the plant with RK4 over the sample (``substeps`` RK4 steps). Quantities
that do not feed back (the true ``D`` for the record) are computed after the loop.
"""

from __future__ import annotations

import numpy as np

from eeso._types import FloatArray
from eeso.model import (
    apply_pi_inverse,
    heading_point,
    heading_velocity,
    lumped_disturbance,
    plant_rhs,
)
from eeso.references import RefSample
from eeso.sim.plan import Plan
from eeso.sim.trace import Trace

CHUNK = 1000  # samples whose reference and disturbance are evaluated in one vector call

# rows of the per-sample record buffer (component-major: (T, row, N))
_S, _P, _U, _TAU, _Z = slice(0, 5), slice(5, 7), slice(7, 9), slice(9, 11), slice(11, 17)
_ROWS = 17


def _chunk_inputs(plan: Plan, tc: FloatArray, stage: FloatArray) -> tuple[FloatArray, ...]:
    n = plan.n
    ref = np.empty((tc.size, 6, n))
    for i, a in enumerate(plan.reference.evaluate(tc[:, None])):
        ref[:, i] = a
    times = (tc[:, None] + stage[None, :])[:, :, None]
    dv = np.broadcast_to(plan.dist_v.evaluate(times), (tc.size, stage.size, n))
    dw = np.broadcast_to(plan.dist_w.evaluate(times), (tc.size, stage.size, n))
    return ref, dv, dw


def run_numpy(plan: Plan) -> Trace:
    """Simulate ``plan`` and return its :class:`Trace`."""
    n, steps, dt, sub = plan.n, plan.n_steps, plan.dt, plan.substeps
    h = dt / sub
    rob, mod, ctrl = plan.robot, plan.model, plan.controller
    obs = ctrl.observer
    ad, bd = plan.gains.ad, plan.gains.bd
    shared_gains = ad.ndim == 2
    adt, bdt = (ad.T.copy(), bd.T.copy()) if shared_gains else (ad, bd)
    thr2 = plan.divergence_threshold**2
    n_t = steps + 1
    t = np.arange(n_t) * dt

    rec = np.full((n_t, _ROWS, n), np.nan)
    rec_ref = np.empty((n_t, 6, n))
    rec_dv = np.empty((n_t, n))
    rec_dw = np.empty((n_t, n))
    diverged_step = np.full(n, -1, dtype=np.int64)

    s = plan.initial.T.astype(float)  # (5, N)
    z = np.zeros((n, 6))
    uy = np.empty((n, 4))  # observer input [U; y]
    stage = np.arange(2 * sub + 1) * (h / 2)  # RK4 stage offsets within one sample

    with np.errstate(all="ignore"):
        for k in range(n_t):
            c = k % CHUNK
            if c == 0:
                ref_c, dv_c, dw_c = _chunk_inputs(plan, t[k : k + CHUNK], stage)
                rec_ref[k : k + CHUNK] = ref_c
                rec_dv[k : k + CHUNK] = dv_c[:, 0]
                rec_dw[k : k + CHUNK] = dw_c[:, 0]
            ref = RefSample(*ref_c[c])
            x, y, phi, v, w = s
            px, py = heading_point(x, y, phi, mod.l)
            ex, ey = px - ref.x, py - ref.y
            if obs is None:
                dpx, dpy = heading_velocity(phi, v, w, rob.l)
                dx, dy = lumped_disturbance(phi, v, w, dv_c[c, 0], dw_c[c, 0], rob.l)
                ux, uy_ = ctrl.law(ex, ey, (dpx, dpy, dx, dy), ref, plan.kp, plan.kd)
            else:
                uy[:, 2], uy[:, 3] = obs.output(px, py, ref)
                if k == 0 and plan.z1_from_measurement:
                    z[:, 0:2] = uy[:, 2:4]
                ux, uy_ = ctrl.law(ex, ey, tuple(z.T), ref, plan.kp, plan.kd)
                rec[k, _Z] = z.T
            tau_r, tau_l = apply_pi_inverse(phi, ux, uy_, mod.m, mod.j, mod.r, mod.R, mod.l)

            row = rec[k]
            row[_S] = s
            row[5], row[6], row[7], row[8], row[9], row[10] = px, py, ux, uy_, tau_r, tau_l

            bad = ~(ex * ex + ey * ey < thr2) & (diverged_step < 0)
            if bad.any():
                diverged_step[bad] = k
                s[:, bad] = np.nan
                z[bad] = np.nan
                if np.all(diverged_step >= 0):
                    break
            if k == steps:
                break

            if obs is not None:
                uy[:, 0], uy[:, 1] = ux, uy_
                if shared_gains:
                    z = z @ adt + uy @ bdt
                else:
                    z = np.einsum("nij,nj->ni", adt, z) + np.einsum("nij,nj->ni", bdt, uy)
            for i in range(sub):
                s = rk4_step(
                    s, tau_r, tau_l, dv_c[c, 2 * i : 2 * i + 3], dw_c[c, 2 * i : 2 * i + 3], h, rob
                )

        state = rec[:, _S]
        d = np.stack(
            lumped_disturbance(state[:, 2], state[:, 3], state[:, 4], rec_dv, rec_dw, rob.l), axis=1
        )
    target = (
        d
        if obs is None
        else np.stack(obs.target(d[:, 0], d[:, 1], RefSample(*rec_ref.transpose(1, 0, 2))), axis=1)
    )

    def tnc(a: FloatArray) -> FloatArray:
        return np.ascontiguousarray(a.transpose(0, 2, 1))

    return Trace(
        t=t,
        state=tnc(state),
        reference=tnc(rec_ref),
        heading=tnc(rec[:, _P]),
        u=tnc(rec[:, _U]),
        tau=tnc(rec[:, _TAU]),
        observer=tnc(rec[:, _Z]),
        disturbance=tnc(d),
        estimate_target=tnc(target),
        diverged_step=diverged_step,
    )


def rk4_step(s, tau_r, tau_l, dv, dw, h, rob):  # type: ignore[no-untyped-def]
    """One classical RK4 step with torque held; ``dv, dw`` at ``t, t + h/2, t + h``."""
    m, j, r, big_r = rob.m, rob.j, rob.r, rob.R

    def f(state, i):  # type: ignore[no-untyped-def]
        return np.array(plant_rhs(*state, tau_r, tau_l, dv[i], dw[i], m, j, r, big_r))

    k1 = f(s, 0)
    k2 = f(s + (0.5 * h) * k1, 1)
    k3 = f(s + (0.5 * h) * k2, 1)
    k4 = f(s + h * k3, 2)
    return s + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
