"""Where the certificate starts: the scenario's own start, or the state its transient reaches.

The invariant region of :mod:`eeso.analysis.certificate` is built about the reference: from
a start far off it (the paper's five starts are 1.4 to 6 m out, at rest, with the body up to
90 degrees off) the second-order remainders it bounds by triangle inequalities grow without
bound and nothing is certified, although the loop converges in about a second. So the
certificate may start later: the **handover**. The model's closed loop is run from the
scenario's start up to a handover time ``T1`` (the ideal plant and the sampled controller,
with the scenario's own disturbance: the trajectory over ``[0, T1]`` is computed, not
bounded), and the invariant region is built from the loop's state at ``T1``: the heading
point's error and its rate, the body's heading from the reference direction, and the
observer's state. From ``T1`` on the bound holds for every disturbance of the scenario's
class, for all time: the part a simulation of finite length cannot show.

:func:`scenario_start` is the start at ``t = 0`` (no simulation); :func:`handover_start`
the start at ``T1``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from eeso._types import FloatArray
from eeso.analysis.classes import initial_state
from eeso.scenario import Scenario, with_overrides

#: handover times tried in order [s] (each at most simulation.steady_state_from)
HANDOVERS = (1.0, 1.5, 2.0, 3.0, 4.0, 5.0)

TRANSIENT_ASSUMPTION = (
    "the transient up to the handover time (region.handover_time) is the model's own "
    "trajectory under the scenario's disturbance, computed by the simulator (RK4); the "
    "bound holds from that state on, for every disturbance of the class"
)


@dataclass(frozen=True)
class Start:
    """The loop's state where the certificate starts.

    ``x0`` (10): the heading point's error ``e``, its rate ``e'``, and the observer's state
    less what it tracks of the reference (``z`` for the EESO, ``z - (r, r', 0)`` for the
    ESOs), in the world frame; ``theta0`` the angle from the body to the reference
    direction ``psi0``; ``f0`` = ``(d_v, l d_w)`` at ``time``; ``sample`` its index.
    """

    time: float
    sample: int
    x0: FloatArray
    theta0: float
    psi0: float
    f0: FloatArray


def scenario_start(sc: Scenario, controller: str) -> Start:
    """The start at ``t = 0`` (:func:`eeso.analysis.classes.initial_state`)."""
    x0, _, theta0 = initial_state(sc, controller)
    ref = sc.reference.build().evaluate(np.array([0.0]))
    psi0 = math.atan2(float(np.asarray(ref.dy).ravel()[0]), float(np.asarray(ref.dx).ravel()[0]))
    dset = sc.disturbance.build()
    f0 = np.array([float(dset.v.evaluate(0.0)), float(sc.robot.l) * float(dset.w.evaluate(0.0))])
    return Start(0.0, 0, x0, theta0, psi0, f0)


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def handover_start(sc: Scenario, controller: str, t1: float) -> Start | str:
    """The loop's state at sample ``t1`` of the model's run from the scenario's start.

    Or why there is none (the run diverged first). The observer's state is the one the law
    used at that sample (before its update), as in the certificate's sampled loop.
    """
    from eeso.api import simulate

    ts = float(sc.sample_period)
    k1 = int(round(t1 / ts))
    run = simulate(
        with_overrides(sc, {"simulation.duration": k1 * ts, "simulation.steady_state_from": 0.0}),
        controller=controller,
        backend="auto",
    )
    if run.metrics["diverged"]:
        return f"the model's run diverged at t = {run.metrics['diverged_at']:.3g} s"
    last = run.to_pandas().iloc[-1]
    l = float(sc.robot.l)
    phi, v, w = float(last["phi"]), float(last["v"]), float(last["w"])
    t_b = np.array([math.cos(phi), math.sin(phi)])
    n_b = np.array([-math.sin(phi), math.cos(phi)])
    p = np.array([float(last["px"]), float(last["py"])])
    p_dot = v * t_b + l * w * n_b
    r = np.array([float(last["rx"]), float(last["ry"])])
    r1 = np.array([float(last["drx"]), float(last["dry"])])
    z = np.array([float(last[c]) for c in ("z1x", "z1y", "z2x", "z2y", "z3x", "z3y")])
    if controller != "eeso":
        z[0:4] -= np.concatenate([r, r1])
    x0 = np.concatenate([p - r, p_dot - r1, z])
    psi = math.atan2(r1[1], r1[0])
    dset = sc.disturbance.build()
    tk = k1 * ts
    f0 = np.array([float(dset.v.evaluate(tk)), l * float(dset.w.evaluate(tk))])
    return Start(tk, k1, x0, _wrap(psi - phi), psi, f0)


__all__ = ["HANDOVERS", "TRANSIENT_ASSUMPTION", "Start", "handover_start", "scenario_start"]
