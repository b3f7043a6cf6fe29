"""Assemble a :class:`~eeso.sim.trace.Trace` from an engine's record (rows of :data:`~eeso.sim.layout.RECORD`).

Shared by every shell of the loop (NumPy engine, compiled engine, MuJoCo plant).
"""

from __future__ import annotations

import numpy as np

from eeso._types import FloatArray
from eeso.model import heading_point, lumped_disturbance
from eeso.sim import kernels as K
from eeso.sim.layout import RECORD
from eeso.sim.plan import Plan
from eeso.sim.trace import Trace


def finish_trace(
    plan: Plan,
    rec: FloatArray,
    ref_rec: FloatArray,
    diverged_step: np.ndarray,
    t: FloatArray | None = None,
    *,
    disturbance: FloatArray | None = None,
    estimate_target: FloatArray | None = None,
) -> Trace:
    """The :class:`Trace` of the record ``rec (T, N_RECORD, N)`` and references ``(T, 6, N)``.

    Derives the heading point, the true ``D`` and what ``z3`` estimates from the recorded
    state (a plant other than the paper's model passes its own ``disturbance`` and
    ``estimate_target``, ``(T, 2, N)``). ``t`` (default every sample) labels the rows.
    """
    rob, nom, obs = plan.robot, plan.model, plan.controller.observer
    x, y, phi, v, w = (rec[:, RECORD["state"].start + q] for q in range(5))
    dv, dw = rec[:, RECORD["dv"].start], rec[:, RECORD["dw"].start]
    tau, slip, uo = rec[:, RECORD["tau"]], rec[:, RECORD["slip"]], rec[:, RECORD["u_observer"]]
    with np.errstate(all="ignore"):
        d = disturbance
        if d is None:
            d = np.stack(lumped_disturbance(phi, v, w, dv, dw, nom.l), axis=1)
        heading = np.stack(heading_point(x, y, phi, nom.l), axis=1)
        target = estimate_target
        if target is None and obs is None:
            target = d
        elif target is None:
            target = np.stack(
                K.estimate_target(
                    phi, v, w, tau[:, 0] * slip[:, 0], tau[:, 1] * slip[:, 1], dv, dw,
                    uo[:, 0], uo[:, 1], ref_rec[:, 4], ref_rec[:, 5], obs.reference_weight,
                    rob.m, rob.j, rob.r, rob.R, nom.l,
                ),
                axis=1,
            )  # fmt: skip

    def tnc(a: FloatArray) -> FloatArray:
        return np.ascontiguousarray(a.transpose(0, 2, 1))

    return Trace(
        t=np.arange(plan.n_steps + 1) * plan.ts if t is None else t,
        state=tnc(rec[:, RECORD["state"]]),
        measurement=tnc(rec[:, RECORD["measurement"]]),
        reference=tnc(ref_rec),
        heading=tnc(heading),
        u=tnc(rec[:, RECORD["u"]]),
        u_observer=tnc(rec[:, RECORD["u_observer"]]),
        tau=tnc(tau),
        observer=tnc(rec[:, RECORD["observer"]]),
        disturbance=tnc(d),
        estimate_target=tnc(target),
        diverged_step=diverged_step,
    )


__all__ = ["finish_trace"]
