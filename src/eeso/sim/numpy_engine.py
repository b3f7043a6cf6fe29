"""The NumPy engine: the block diagram stepped for a whole batch at once (SPEC §4).

Each sample: measure the pose (delayed, noisy), compute ``U`` and ``tau = Pi^-1 U``
(:mod:`eeso.sim.kernels`), limit and hold ``tau``, tell the observer the input really
applied, advance the observer, and integrate the plant with RK4 over the sample.
Quantities that do not feed back (true ``D``, what ``z3`` estimates) are computed
after the loop from the record.

The look-ahead ``l`` is a choice of the controller, not a property of the plant: the
tracked heading point (errors, divergence check, true ``D``) uses the controller's
``l`` (``controller.model.l``, default ``robot.l``).
"""

from __future__ import annotations

import numpy as np

from eeso._types import FloatArray
from eeso.controllers import ObserverController
from eeso.model import heading_point, lumped_disturbance
from eeso.observers import observer_step
from eeso.sim import kernels as K
from eeso.sim.inputs import InputStream
from eeso.sim.plan import Plan
from eeso.sim.trace import Trace

# rows of the per-sample record (component-major: (T, row, N))
ROWS = {
    "state": slice(0, 5),
    "measurement": slice(5, 8),
    "u": slice(8, 10),
    "u_observer": slice(10, 12),
    "tau": slice(12, 14),
    "observer": slice(14, 20),
    "slip": slice(20, 22),
    "dv": slice(22, 23),
    "dw": slice(23, 24),
}
N_ROWS = 24


def run_numpy(plan: Plan) -> Trace:
    """Simulate ``plan`` and return its :class:`Trace`."""
    n, n_t, h = plan.n, plan.n_steps + 1, plan.h
    rob, nom, ctrl = plan.robot, plan.model, plan.controller
    obs = ctrl.observer
    nominal = (nom.m, nom.j, nom.r, nom.R, nom.l)
    plant = (rob.m, rob.j, rob.r, rob.R)
    ad, bd = plan.gains.ad, plan.gains.bd
    w_out, w_vel, w_ff = ctrl.weights if isinstance(ctrl, ObserverController) else (0.0, 0.0, 0.0)
    thr2 = plan.divergence_threshold**2
    limited = plan.has_actuator_limits  # without limits actuate() is the identity: skip it

    rec = np.full((n_t, N_ROWS, n), np.nan)
    ref_rec = np.full((n_t, 6, n), np.nan)
    diverged_step = np.full(n, -1, dtype=np.int64)
    s = tuple(plan.initial.T.astype(float))  # 5 x (N,)
    z: FloatArray = np.zeros((n, 6))
    uy = np.empty((n, 4))  # observer input [U; y]
    tau_prev = (np.zeros(n), np.zeros(n))
    poses = np.repeat(np.asarray(s[:3])[None], plan.delay + 1, axis=0)  # ring buffer of true poses

    with np.errstate(all="ignore"):
        for chunk in InputStream(plan).chunks():
            ref_rec[chunk.k0 : chunk.k0 + chunk.size] = chunk.ref
            for c in range(chunk.size):
                k = chunk.k0 + c
                ref = chunk.ref[c]
                x, y, phi, v, w = s
                poses[k % (plan.delay + 1)] = (x, y, phi)
                meas = poses[(k - plan.delay) % (plan.delay + 1)] if k >= plan.delay else poses[0]
                mx, my, mphi = meas + chunk.noise[c]
                dv, dw = chunk.dv[c], chunk.dw[c]
                if obs is None:
                    ux, uy_, tr, tl = K.ideal_control(  # type: ignore[call-arg]
                        x, y, phi, v, w, dv[0], dw[0], *ref, plan.kp, plan.kd, *plant, nom.l
                    )
                else:
                    if k == 0 and plan.z1_from_measurement:
                        px, py = heading_point(mx, my, mphi, nom.l)
                        z[:, 0], z[:, 1] = px - w_out * ref[0], py - w_out * ref[1]
                    ux, uy_, tr, tl, yx, yy = K.observer_control(  # type: ignore[call-arg]
                        mx, my, mphi, *ref, *z.T[2:], plan.kp, plan.kd, w_out, w_vel, w_ff, *nominal
                    )
                if limited:
                    tr, tl = K.actuate(
                        tr, tl, *tau_prev, v, w, plan.torque_step, plan.torque_limit,
                        plan.wheel_speed_limit, rob.r, rob.R,
                    )  # fmt: skip
                tau_prev = (tr, tl)
                row = rec[k]
                row[0:5] = s
                row[5], row[6], row[7], row[8], row[9] = mx, my, mphi, ux, uy_
                row[12], row[13] = tr, tl
                row[20:22] = chunk.slip[c]
                row[22], row[23] = dv[0], dw[0]
                if obs is not None:
                    uox, uoy = K.observer_input(
                        mphi, tr, tl, ux, uy_, plan.observer_applied, *nominal
                    )
                    row[10], row[11] = uox, uoy
                    row[14:20] = z.T

                px, py = heading_point(x, y, phi, nom.l)
                ex, ey = px - ref[0], py - ref[1]
                bad = ~(ex * ex + ey * ey < thr2) & (diverged_step < 0)
                if bad.any():
                    diverged_step[bad] = k
                    rec[k, :, bad] = np.nan
                    s = tuple(np.where(bad, np.nan, a) for a in s)
                    z[bad] = np.nan
                    if np.all(diverged_step >= 0):
                        break
                if k == plan.n_steps:
                    break

                if obs is not None:
                    uy[:, 0], uy[:, 1], uy[:, 2], uy[:, 3] = uox, uoy, yx, yy
                    z = observer_step(z, uy, ad, bd)
                tr_p, tl_p = tr * chunk.slip[c, 0], tl * chunk.slip[c, 1]
                for i in range(plan.plant_steps):
                    j = 2 * i
                    s = K.rk4_step(  # type: ignore[call-arg]
                        *s,
                        tr_p,
                        tl_p,
                        dv[j],
                        dv[j + 1],
                        dv[j + 2],
                        dw[j],
                        dw[j + 1],
                        dw[j + 2],
                        h,
                        *plant,
                    )
            else:
                continue
            break

        return finish_trace(plan, rec, ref_rec, diverged_step)


def finish_trace(
    plan: Plan,
    rec: FloatArray,
    ref_rec: FloatArray,
    diverged_step: np.ndarray,
    t: FloatArray | None = None,
) -> Trace:
    """Assemble the :class:`Trace`: derive true ``D``, heading point and the estimate target.

    Shared by every backend; ``t`` (default every sample) labels the rows of ``rec``.
    """
    rob, nom, obs = plan.robot, plan.model, plan.controller.observer
    x, y, phi, v, w = (rec[:, i] for i in range(5))
    dv, dw = rec[:, 22], rec[:, 23]
    d = np.stack(lumped_disturbance(phi, v, w, dv, dw, nom.l), axis=1)
    heading = np.stack(heading_point(x, y, phi, nom.l), axis=1)
    if obs is None:
        target = d
    else:
        tr_p, tl_p = rec[:, 12] * rec[:, 20], rec[:, 13] * rec[:, 21]
        target = np.stack(
            K.estimate_target(
                phi, v, w, tr_p, tl_p, dv, dw, rec[:, 10], rec[:, 11], ref_rec[:, 4], ref_rec[:, 5],
                obs.reference_weight, rob.m, rob.j, rob.r, rob.R, nom.l,
            ),
            axis=1,
        )  # fmt: skip

    def tnc(a: FloatArray) -> FloatArray:
        return np.ascontiguousarray(a.transpose(0, 2, 1))

    return Trace(
        t=np.arange(plan.n_steps + 1) * plan.ts if t is None else t,
        state=tnc(rec[:, ROWS["state"]]),
        measurement=tnc(rec[:, ROWS["measurement"]]),
        reference=tnc(ref_rec),
        heading=tnc(heading),
        u=tnc(rec[:, ROWS["u"]]),
        u_observer=tnc(rec[:, ROWS["u_observer"]]),
        tau=tnc(rec[:, ROWS["tau"]]),
        observer=tnc(rec[:, ROWS["observer"]]),
        disturbance=tnc(d),
        estimate_target=tnc(target),
        diverged_step=diverged_step,
    )
