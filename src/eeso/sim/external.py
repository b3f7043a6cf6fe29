"""The closed loop with a controller that lives outside the simulator (compiled C, a user's own).

:func:`run_external` steps the built-in plant (RK4, the scenario's inputs, sensor delay and
noise) with any object that has ``reset(t0, pose, ref)`` and
``step(t, pose, ref) -> (tau_r, tau_l)``, such as :class:`eeso.Controller` or
:class:`eeso.export.CController`. The loop is the simulator's own (:mod:`eeso.sim.loop`):
``supervise`` and ``advance`` run as in every engine; only ``sample`` is replaced by the
external controller's step, whose torque is held over the sample.
"""

from __future__ import annotations

from typing import Any, Protocol, cast

import numpy as np

from eeso.metrics import metrics_row
from eeso.scenario import Scenario
from eeso.sim import layout as L
from eeso.sim import streaming as ST
from eeso.sim.inputs import InputStream
from eeso.sim.loop import clock, finished
from eeso.sim.plan import build_plan
from eeso.sim.result import Result
from eeso.sim.trace_build import finish_trace


class StepController(Protocol):
    """What :func:`run_external` drives (:class:`eeso.Controller` is one).

    Members implement :meth:`reset` and :meth:`step` and inherit their documentation.
    """

    def reset(self, t0: float, measurement: Any, reference: Any = None) -> None:
        """Start over at time ``t0`` from the first measurement.

        Parameters
        ----------
        t0 : float
            Time of the first sample [s].
        measurement : sequence of float
            Measured pose ``(x, y, phi)`` at ``t0``.
        reference : sequence of float, optional
            ``(r_x, r_y, r_x', r_y', r_x'', r_y'')`` at ``t0``.
        """
        ...

    def step(self, t: float, measurement: Any, reference: Any = None) -> tuple[float, float]:
        """One sample: the torques to hold until the next step.

        Parameters
        ----------
        t : float
            Sample time [s]: ``t0`` for the first step, then one sample period later each.
        measurement : sequence of float
            Measured pose ``(x, y, phi)``.
        reference : sequence of float, optional
            ``(r_x, r_y, r_x', r_y', r_x'', r_y'')`` for the heading point at ``t``.

        Returns
        -------
        tuple of float
            ``(tau_r, tau_l)`` [N m].
        """
        ...


# a controller whose ``law.measures_wheel_speeds`` is true is also given
# ``wheel_speeds=(omega_r, omega_l)`` at every step (:func:`wheel_speeds`)


def wheel_speeds(W: Any) -> tuple[float, float]:
    """The wheel speeds ``(omega_r, omega_l)`` [rad/s] encoders measure on robot 0 of ``W``.

    They follow from the true ``v, w`` and the plant's true ``r, R``.
    """
    v, w = float(W[L.W_S + 3, 0]), float(W[L.W_S + 4, 0])
    r, R = float(W[L.W_P + L.P_ROBOT + 2, 0]), float(W[L.W_P + L.P_ROBOT + 3, 0])
    return (v + R * w) / r, (v - R * w) / r


def run_external(
    scenario: Scenario, controller: StepController, *, name: str | None = None
) -> Result:
    """Simulate ``scenario`` with ``controller`` computing the torques at every sample.

    Parameters
    ----------
    scenario : Scenario
        The scenario (its plant, inputs, sample period and metrics settings).
    controller : StepController
        Reset at ``t = 0`` with the first measured pose and reference, then stepped once per
        ``controller.sample_period`` with the measured pose and the reference sample.
    name : str, optional
        The controller name the result carries (default ``scenario.controller.type``);
        also selects which observer output the estimate-error metric compares against.

    Returns
    -------
    Result
        The observer rows and ``U`` are NaN (the external controller does not report them);
        ``disturbance_estimate_rms_error`` is therefore undefined.

    Examples
    --------
    >>> import eeso
    >>> from eeso.sim.external import run_external
    >>> sc = eeso.load_scenario(overrides={"simulation.duration": 6.0})
    >>> res = run_external(sc, eeso.Controller.from_scenario(sc))
    >>> abs(res.metrics["rms_error"] / eeso.simulate(sc).metrics["rms_error"] - 1) < 1e-9
    True
    """
    from eeso.sim.compiled import load_one, plant_shells

    plan = build_plan([scenario], name)
    external_sample, plant_advance = plant_shells(plan.plant, plan.controller)
    encoders = bool(getattr(getattr(controller, "law", None), "measures_wheel_speeds", False))
    n_t, h, steps, delay = plan.n_steps + 1, plan.h, plan.plant_steps, plan.delay
    W = L.work_array(plan)
    rec = np.full((n_t, L.N_RECORD, 1), np.nan)
    ref_rec = np.full((n_t, 6, 1), np.nan)
    ring = np.repeat(plan.initial.T[None, :3], delay + 1, axis=0)
    thr2 = plan.divergence_threshold**2
    no_state = np.empty(0)
    done = False
    for chunk in InputStream(plan).chunks():
        ref_rec[chunk.k0 : chunk.k0 + chunk.size] = chunk.ref
        table = chunk.table
        for c in range(chunk.size):
            k = chunk.k0 + c
            tk, steady = clock(k, plan.ts, plan.steady_state_from)
            load_one(W, no_state, table, c, ring, k, delay)
            pose = W[L.W_M : L.W_M + 3, 0].tolist()
            ref = W[L.W_REF : L.W_REF + 6, 0].tolist()
            if k == 0:
                controller.reset(tk, pose, ref)
            if encoders:
                # (not part of StepController: only laws that read the encoders take it)
                tr, tl = cast(Any, controller).step(tk, pose, ref, wheel_speeds=wheel_speeds(W))
            else:
                tr, tl = controller.step(tk, pose, ref)
            external_sample(W, k, tk, steady, thr2, float(tr), float(tl), rec)
            if finished(W, 0, k, plan.n_steps):
                done = True
                break
            plant_advance(W, h, table, c, steps)
        if done:
            break
    div = W[L.W_DIV].astype(np.int64)
    metrics = ST.finalize(ST.metric_block(W), div, plan.ts, plan.convergence_tolerance)
    trace = finish_trace(plan, rec, ref_rec, div)
    return Result.from_trace(trace, 0, metrics_row(metrics, 0), plan.controller.name, copy=False)


__all__ = ["StepController", "run_external", "wheel_speeds"]
