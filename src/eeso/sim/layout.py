"""The loop's memory layout, written once: the work array's rows and the record's rows.

Every engine keeps the whole closed loop of a batch in one work array ``W`` of shape
``(rows, N)`` (robots on the last axis): the divergence step, the state (plant, held
torques), the parameters every method shares, this sample's inputs, the values recorded for
it, from ``W_ACC`` the accumulator rows of the registered metrics (:mod:`eeso.sim.streaming`,
as many as they declare), then the method's members' rows, as many as its observer and law
declare, and last the plant member's further states and parameters, as many as it declares
(:func:`member_layout`; the first row of each block is a compile-time constant of each
compiled combination, :func:`eeso.sim.loop.compose`, :func:`eeso.sim.loop.plant_kernels`). :mod:`eeso.sim.loop` reads and writes these rows; the
engines fill the input rows and copy the record rows out.

The record (:data:`RECORD`, ``N_RECORD`` rows per sample) is what a :class:`~eeso.sim.trace.Trace`
is assembled from (:func:`eeso.sim.trace_build.finish_trace`).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

# ruff: noqa: F405 - the row names used here come from the star import of eeso._rows
from eeso import _rows
from eeso._rows import *  # noqa: F403 - the rows, re-exported here (their names stand once, in _rows)
from eeso._types import FloatArray
from eeso.sim import streaming as ST

if TYPE_CHECKING:
    from eeso.sim.plan import Plan


@dataclass(frozen=True)
class MemberLayout:
    """Where one method's members and the plant keep their rows in the work array, its row count.

    After the rows every method shares (:mod:`eeso._rows`) and the metrics' accumulators: the
    observer's state (``n_obs_z`` rows from ``obs_z``), the law's state, the observer's
    parameters, the law's parameters, then the plant member's further states and its
    parameters, each as many rows as the member declares. A method without an observer
    keeps six NaN observer rows (its law's ``z`` is NaN).

    Parameters
    ----------
    obs_z, law_s, obs_p, law_p, plant_s, plant_p : int
        The first row of each block.
    n_obs_z, n_law_s, n_obs_p, n_law_p, n_plant_s, n_plant_p : int
        Their sizes.
    estimates : tuple of int
        The rows of the six standard estimates ``z1x, z1y, z2x, z2y, z3x, z3y``.
    rows : int
        The work array's row count.
    """

    obs_z: int
    n_obs_z: int
    law_s: int
    n_law_s: int
    obs_p: int
    n_obs_p: int
    law_p: int
    n_law_p: int
    estimates: tuple[int, ...]
    rows: int
    plant_s: int = 0
    n_plant_s: int = 0
    plant_p: int = 0
    n_plant_p: int = 0

    @property
    def names(self) -> dict[str, int]:
        """The compile-time constants the kernels read (``OBS_Z`` ... ``Z0 .. Z5``, ``W_PLANT_S``, ``W_ROWS``)."""
        out = {"OBS_Z": self.obs_z, "LAW_S": self.law_s, "OBS_P": self.obs_p,
               "LAW_P": self.law_p, "W_PLANT_S": self.plant_s, "W_PLANT_P": self.plant_p,
               "W_ROWS": self.rows}  # fmt: skip
        out.update({f"Z{q}": row for q, row in enumerate(self.estimates)})
        return out

    @property
    def states(self) -> tuple[int, int]:
        """The rows of the members' states (observer, then law): ``(first, end)``."""
        return self.obs_z, self.law_s + self.n_law_s

    @property
    def params(self) -> tuple[int, int]:
        """The rows of the members' parameters (observer, then law): ``(first, end)``."""
        return self.obs_p, self.law_p + self.n_law_p


@functools.cache
def _layout(
    n_acc: int,
    n_z: int,
    est: tuple[int, ...],
    n_op: int,
    n_ls: int,
    n_lp: int,
    plant: tuple[int, int],
) -> MemberLayout:
    obs_z = W_ACC + n_acc
    law_s = obs_z + n_z
    obs_p = law_s + n_ls
    law_p = obs_p + n_op
    plant_s = law_p + n_lp
    plant_p = plant_s + plant[0]
    return MemberLayout(obs_z, n_z, law_s, n_ls, obs_p, n_op, law_p, n_lp,
                        tuple(obs_z + e for e in est), plant_p + plant[1],
                        plant_s, plant[0], plant_p, plant[1])  # fmt: skip


def member_layout(method: Any, plant: Any = None) -> MemberLayout:
    """The work array's layout for ``method`` (:class:`eeso.controllers.Method`) on ``plant``.

    From their members' sizes: the observer's and the law's, and the plant member's
    (:class:`eeso.plants.base.LoopPlant`; ``None``: the rigid plant, which has no rows).

    Examples
    --------
    >>> from eeso.controllers import get_controller
    >>> lay = member_layout(get_controller("eeso"))
    >>> lay.n_obs_z, lay.n_obs_p, lay.rows == W_ROWS
    (6, 60, True)
    """
    obs = method.observer
    sizes = (0, 0) if plant is None else (plant.n_states, plant.n_params)
    if obs is None:
        return _layout(ST.n_rows(), 6, tuple(range(6)), 0, method.law.n_states,
                       method.law.n_params, sizes)  # fmt: skip
    return _layout(ST.n_rows(), obs.n_states, tuple(obs.estimates), obs.n_params, method.law.n_states,
                   method.law.n_params, sizes)  # fmt: skip


def fill_params(
    P: FloatArray,
    robot: Any,
    model: Any,
    kp: Any,
    kd: Any,
    torque_step: Any,
    torque_limit: Any,
    speed_limit: Any,
    w_out: Any = 1.0,
    applied: Any = 1.0,
    ts: Any = np.nan,
    *,
    z1_from_output: Any = 1.0,
    z2_at_rest: Any = 0.0,
) -> None:
    """Write the parameter rows every method shares, ``P`` (``(N_PARAMS, N)``).

    Parameters
    ----------
    P : numpy.ndarray
        The parameter block of a work array, ``(N_PARAMS, N)``.
    robot, model : sequence
        The plant's and the nominal robot's ``m, j, r, R, l``.
    kp, kd : float or numpy.ndarray
        The gains, shared or one per robot.
    torque_step, torque_limit, speed_limit : float or numpy.ndarray
        The limits: torque step per sample, torque, wheel speed.
    w_out, applied : float
        The observer's output weight and input flag.
    ts : float
        The controller's sample period [s].
    z1_from_output, z2_at_rest : float
        The observer's start: 1 puts ``z1`` at the first measured output, 1 puts ``z2`` at
        what the robot at rest has (``-w_out r'``); 0 leaves them at zero.
    """
    for k in range(5):
        P[P_ROBOT + k] = robot[k]
        P[P_MODEL + k] = model[k]
    P[P_KP], P[P_KD] = kp, kd
    P[P_STEP], P[P_LIMIT], P[P_SPEED] = torque_step, torque_limit, speed_limit
    P[P_WOUT], P[P_APPLIED], P[P_TS] = w_out, applied, ts
    P[P_Z1], P[P_Z2] = z1_from_output, z2_at_rest


def fill_members(W: FloatArray, lay: MemberLayout, has_observer: bool, rows: Any) -> None:
    """The members' rows of ``W`` (``(lay.rows, N)``): state at rest, then their parameters.

    ``rows``: the observer's and the law's parameter rows (:meth:`eeso.controllers.Method.rows`),
    ``(n,)`` or ``(n, N)``. Without an observer its six rows are NaN.
    """
    lo, hi = lay.states
    W[lo:hi] = 0.0
    if not has_observer:
        W[lay.obs_z : lay.obs_z + lay.n_obs_z] = np.nan
    lo, hi = lay.params
    rows = np.asarray(rows, dtype=float)
    W[lo:hi] = rows if rows.ndim == 2 else rows[:, None]


def work_array(plan: Plan, pad: int = 0, method: Any = None) -> FloatArray:
    """The initial work array of ``plan``, ``(rows, N + pad)``, laid out for its method.

    Accumulators fresh, nobody diverged, the initial state, the observer state zero (NaN
    without an observer), zero held torque and every robot's parameters. Input and record
    rows are left NaN for the loop to fill. ``method``: lay it out for another method than
    the plan's (its members' parameters at their defaults), as the Gymnasium environment
    does for the EESO it observes with.
    """
    n = plan.n
    ctrl = plan.controller if method is None else method
    lay = member_layout(ctrl, plan.plant)
    W = np.full((lay.rows, n + pad), np.nan)
    window = (plan.steady_state_from, plan.n_steps * plan.ts)  # the verdict's steady window
    acc = ST.new_accumulators(n, *window)
    W[W_ACC : W_ACC + acc.shape[0]] = 0.0
    W[W_ACC : W_ACC + acc.shape[0], :n] = acc
    W[W_DIV] = -1.0
    W[W_S : W_S + 5, :n] = plan.initial.T
    W[W_S + S_TAU : W_S + S_TAU + 2] = 0.0
    W[lay.plant_s : lay.plant_s + lay.n_plant_s] = 0.0  # the plant member's further states
    if lay.n_plant_p:
        rows = np.asarray(plan.plant_params, dtype=float)
        W[lay.plant_p : lay.rows, :n] = rows.reshape(lay.n_plant_p, -1)
    fill_params(
        W[W_P : W_P + N_PARAMS, :n],
        [getattr(plan.robot, k) for k in ("m", "j", "r", "R", "l")],
        [getattr(plan.model, k) for k in ("m", "j", "r", "R", "l")],
        plan.kp, plan.kd, plan.torque_step, plan.torque_limit, plan.wheel_speed_limit,
        plan.controller.output_weight, plan.observer_applied, plan.ts,
        z1_from_output=float(plan.z1_from_measurement),
        z2_at_rest=float(plan.z2_from_reference),
    )  # fmt: skip
    members = plan.member_params if method is None else method.rows({}, plan.gains, plan.ts)
    fill_members(W[:, :n], lay, ctrl.observer is not None, members)
    if pad:  # padding robots copy the last real one (finite arithmetic, results unused)
        W[:, n:] = W[:, n - 1 : n]
    return W


__all__ = [
    *(name for name in dir(_rows) if name.isupper()),  # the rows
    "MemberLayout",
    "fill_members",
    "fill_params",
    "member_layout",
    "work_array",
]
