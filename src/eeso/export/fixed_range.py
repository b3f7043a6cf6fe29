"""The run behind ``precision="fixed"``: ranges, the state map, and what the export keeps.

:func:`record` steps :class:`eeso.Controller` over a run of the scenario and keeps its
inputs, its state before each sample and its torques (the ranges of the Q formats), and the
Jacobian of its state map at a few samples (:func:`constant_map`: the error bound is tight
where that map is the same at every sample). :class:`FixedFormat` is what the export keeps
of it: the formats of the interface and the torque error bound.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from eeso._rows import S_TAU, W_S

#: The state the error bound follows: z (6), tau_prev (2), law (8).
SLOTS = [f"z_{q}" for q in range(6)] + ["tau_prev_0", "tau_prev_1"] + [f"law_{q}" for q in range(8)]


def state_rows(ctrl: Any) -> list[int | None]:
    """The work-array row of each of :data:`SLOTS` for ``ctrl`` (None: a law slot it lacks)."""
    lay = ctrl._layout
    if lay.n_obs_z != 6 or lay.n_law_s > 8:
        raise ValueError(
            f"precision 'fixed' exports observers of 6 states and laws of at most 8; "
            f"{ctrl.name!r} has {lay.n_obs_z} and {lay.n_law_s} (export it in 'double' or 'single')"
        )
    rows: list[int | None] = [lay.obs_z + q for q in range(6)]
    rows += [W_S + S_TAU + q for q in range(2)]
    return rows + [lay.law_s + q if q < lay.n_law_s else None for q in range(8)]


def _state(W: Any, rows: list[int | None]) -> Any:
    return np.array([0.0 if r is None else W[r, 0] for r in rows])


POSE = ("mx", "my", "mphi")
REF = ("rx", "ry", "rdx", "rdy", "rddx", "rddy")
#: Samples at which the state map's Jacobian is taken (it must be the same at all of them
#: for the tight bound), and the step of its differences.
JACOBIAN_SAMPLES = 16
DELTA = 1e-3


@dataclass(frozen=True)
class FixedFormat:
    """The Q formats of the fixed-point interface and state, and the torque error bound.

    ``value = integer / 2^F``. ``bound[k]`` bounds ``|tau_C - tau_exact|`` [N m] at sample
    ``k`` of the run the formats were chosen from (``inf`` where no bound could be shown).
    """

    pose: tuple[int, ...]
    ref: tuple[int, ...]
    tau: int
    omega: int
    z: tuple[int, ...]
    law: tuple[int, ...]
    obs: tuple[int, ...]
    groups: dict[str, tuple[int, float]]
    bound: Any
    time_unit: float = 1e-9

    @property
    def torque_bound(self) -> float:
        """The largest bound over the run [N m]."""
        return float(np.max(self.bound)) if np.size(self.bound) else 0.0

    def line(self) -> str:
        """One line: the bound, for the export to print."""
        if not math.isfinite(self.torque_bound):
            return (
                "fixed point: no a-priori torque error bound could be shown (the error "
                "recursion grows without limit, or passes the caps of its products)"
            )
        return (
            f"fixed point: a-priori torque error bound {self.torque_bound:.3e} N m over the "
            f"{np.size(self.bound)} samples of the scenario's run (Q formats from that run)"
        )


def record(scenario: Any, controller: str | None, run: Any) -> tuple[dict[str, Any], Any, Any]:
    """Inputs, state before each step and torques of :class:`eeso.Controller` over ``run``."""
    from eeso.embedded import Controller

    ctrl = Controller.from_scenario(scenario, controller)
    rows = state_rows(ctrl)
    t, meas, ref = run.t, run.measurement, run.reference
    data = {n: meas[:, i] for i, n in enumerate(POSE)} | {n: ref[:, i] for i, n in enumerate(REF)}
    ctrl.reset(t[0], meas[0], ref[0])
    states = np.empty((t.size, len(SLOTS)))
    taus = np.empty((t.size, 2))
    probe = set(np.linspace(1, t.size - 1, JACOBIAN_SAMPLES).astype(int).tolist())
    jac = []
    for k in range(t.size):
        states[k] = _state(ctrl._W, rows)
        if k in probe:
            jac.append(_jacobian(ctrl, rows, meas[k], ref[k]))
        taus[k] = ctrl.step(t[k], meas[k], ref[k])
    data["jacobians"] = np.array(jac)
    return data, states, taus


def _jacobian(ctrl: Any, rows: list[int | None], pose: Any, ref: Any) -> Any:
    """d(state after the sample) / d(state before it) of the double controller, by differences."""

    def after(W: Any) -> Any:
        W = W.copy()
        ctrl._sample(W, (*pose,), (*ref,), (0.0, 0.0), False)
        return _state(W, rows)

    base = after(ctrl._W)
    out = np.zeros((len(SLOTS), len(SLOTS)))
    for i, row in enumerate(rows):
        if row is None:  # a law slot the law lacks: nothing reads it, it carries itself
            out[i, i] = 1.0
            continue
        W = ctrl._W.copy()
        W[row, 0] += DELTA
        out[:, i] = (after(W) - base) / DELTA
    return np.nan_to_num(out)


def constant_map(J: Any) -> Any:
    """The state map's Jacobian if it is the same at every probed sample, else None.

    Only the state the next sample reads counts (the rows of the rest, such as the held
    torque without a rate limit, are zeroed: nothing reads them back).
    """
    if not J.size:
        return None
    read = np.any(np.abs(J) > 0, axis=(0, 1))
    sub = J[:, read][:, :, read]
    if not np.allclose(sub, sub[0], rtol=1e-6, atol=1e-7):
        return None
    M = J[0].copy()
    M[~read, :] = 0.0
    return M


__all__ = ["DELTA", "JACOBIAN_SAMPLES", "POSE", "REF", "SLOTS", "FixedFormat",
           "constant_map", "record", "state_rows"]  # fmt: skip
