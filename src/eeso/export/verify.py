"""Lockstep check: the compiled C controller against :class:`eeso.Controller`.

Both controllers get the same measurements and references, those of a closed-loop run
of the scenario (``eeso.simulate``), sample by sample; the largest torque difference is
reported relative to the largest torque. Double precision must agree to
:data:`DOUBLE_TOLERANCE`. Where ``eeso.sim.run_external`` is available the check also
closes the loop with each controller and compares the steady tracking error, which is
how the single-precision code is judged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from eeso.embedded import Controller
from eeso.export.build import CController
from eeso.export.codegen import generate_c
from eeso.scenario import Scenario

#: Largest torque difference (relative to the largest torque) allowed in double precision.
DOUBLE_TOLERANCE = 1e-9


@dataclass(frozen=True)
class LockstepReport:
    """What :func:`lockstep` measured.

    Parameters
    ----------
    controller : str
        Controller name.
    precision : str
        ``"double"`` or ``"single"``.
    steps : int
        Samples compared.
    max_abs_diff : float
        Largest ``|tau_C - tau_Python|`` over both wheels [N m].
    max_torque : float
        Largest ``|tau_Python|`` [N m].
    tolerance : float or None
        Relative tolerance the check must meet (None: reported only, single precision).
    closed_loop : dict or None
        ``{"rms_error_python", "rms_error_c", "rms_error_rel_diff"}`` from closed-loop runs
        with each controller, or None where ``eeso.sim.run_external`` is not available.
    bound : float or None
        Precision ``"fixed"``: the export's a-priori bound of the torque error [N m]
        (largest over the run); the check is that every sample's difference is within
        that sample's bound (``within_bound``).
    within_bound : bool
        Every sample within its bound (True where there is no bound).
    """

    controller: str
    precision: str
    steps: int
    max_abs_diff: float
    max_torque: float
    tolerance: float | None
    closed_loop: dict[str, float] | None
    bound: float | None = None
    within_bound: bool = True

    @property
    def max_rel_diff(self) -> float:
        """``max_abs_diff / max_torque``."""
        return self.max_abs_diff / self.max_torque if self.max_torque > 0 else self.max_abs_diff

    @property
    def passed(self) -> bool:
        """Within ``tolerance`` (always True when there is none, single precision)."""
        if self.bound is not None:  # no finite bound: nothing is promised, so no pass
            return bool(self.within_bound and math.isfinite(self.bound))
        if self.tolerance is None:
            return math.isfinite(self.max_abs_diff)
        ok = self.max_rel_diff <= self.tolerance
        if self.closed_loop is not None:
            ok = ok and self.closed_loop["rms_error_rel_diff"] <= self.tolerance
        return bool(ok)

    def lines(self) -> list[str]:
        """The report as text lines."""
        tol = "reported only" if self.tolerance is None else f"tolerance {self.tolerance:.0e}"
        if self.bound is not None:
            tol = f"a-priori bound {self.bound:.3e} N m, " + (
                "every sample within its bound" if self.within_bound else "EXCEEDED"
            )
        out = [
            f"lockstep {self.controller} ({self.precision}): {self.steps} samples, largest torque "
            f"difference {self.max_abs_diff:.3e} N m = {self.max_rel_diff:.3e} of the largest "
            f"torque {self.max_torque:.4g} N m ({tol})",
        ]
        if self.closed_loop is None:
            out.append("closed loop: not run (needs eeso.sim.run_external)")
        else:
            cl = self.closed_loop
            out.append(
                f"closed loop: steady RMS error Python {cl['rms_error_python']:.6e} m, "
                f"C {cl['rms_error_c']:.6e} m (relative change {cl['rms_error_rel_diff']:.3e})"
            )
        out.append("PASS" if self.passed else "FAIL")
        return out


def lockstep(
    scenario: Scenario,
    controller: str | None = None,
    *,
    precision: str = "double",
    backend: str = "numpy",
    closed_loop: bool = True,
    c_controller: CController | None = None,
) -> LockstepReport:
    """Drive the C code and :class:`eeso.Controller` with the same samples; compare torques.

    Parameters
    ----------
    scenario : Scenario
        The scenario whose closed-loop run (``eeso.simulate``) supplies the measurements.
    controller : str, optional
        ``"eeso"``, ``"eso"`` or ``"eso-ff"``; default the scenario's.
    precision : str
        Precision of the generated code (``"fixed"``: its Q formats and bound come from
        the same run of the scenario as the measurements).
    backend : str
        Engine of the run that supplies the measurements.
    closed_loop : bool
        Also compare closed-loop metrics when ``eeso.sim.run_external`` exists.
    c_controller : CController, optional
        An already compiled controller for this scenario (default: generate and compile).

    Returns
    -------
    LockstepReport
    """
    from eeso.api import simulate

    res = simulate(scenario, controller=controller, backend=backend)
    c = c_controller or CController(
        generate_c(scenario, controller, precision=precision, run=res), scenario.reference.build()
    )
    py = Controller.from_scenario(scenario, controller)
    t, meas, ref = res.t, res.measurement, res.reference
    c.reset(t[0], meas[0], ref[0])
    py.reset(t[0], meas[0], ref[0])
    tau_c = np.empty((t.size, 2))
    tau_py = np.empty((t.size, 2))
    if py.law.measures_wheel_speeds:  # encoders: the true wheel speeds of the run
        rob = scenario.robot
        v, w = res.state[:, 3], res.state[:, 4]
        omega = np.stack([(v + rob.R * w) / rob.r, (v - rob.R * w) / rob.r], axis=1)
        for k in range(t.size):
            tau_c[k] = c.step(t[k], meas[k], ref[k], wheel_speeds=omega[k])
            tau_py[k] = py.step(t[k], meas[k], ref[k], wheel_speeds=omega[k])
    else:
        for k in range(t.size):
            tau_c[k] = c.step(t[k], meas[k], ref[k])
            tau_py[k] = py.step(t[k], meas[k], ref[k])
    diff = float(np.max(np.abs(tau_c - tau_py))) if t.size else 0.0
    fixed = c.code.fixed
    within = True
    if fixed is not None and t.size:
        per = np.max(np.abs(tau_c - tau_py), axis=1)
        bound = np.asarray(fixed.bound) if np.size(fixed.bound) == t.size else fixed.torque_bound
        # the Python reference itself rounds (double): DOUBLE_TOLERANCE of the largest torque
        within = bool(np.all(per <= bound + DOUBLE_TOLERANCE * np.max(np.abs(tau_py))))
    cl = _closed_loop(scenario, controller, c) if closed_loop else None
    return LockstepReport(
        controller=py.name,
        precision=c.code.precision,
        steps=int(t.size),
        max_abs_diff=diff,
        max_torque=float(np.max(np.abs(tau_py))) if t.size else 0.0,
        tolerance=DOUBLE_TOLERANCE if c.code.precision == "double" else None,
        closed_loop=cl,
        bound=None if fixed is None else fixed.torque_bound,
        within_bound=within,
    )


def _closed_loop(
    scenario: Scenario, controller: str | None, c: CController
) -> dict[str, float] | None:
    import eeso.sim

    run_external: Any = getattr(eeso.sim, "run_external", None)
    if run_external is None:
        return None
    ref = run_external(scenario, Controller.from_scenario(scenario, controller))
    got = run_external(scenario, c)
    a, b = ref.metrics["rms_error"], got.metrics["rms_error"]
    if a is None or b is None:
        return {
            "rms_error_python": math.nan,
            "rms_error_c": math.nan,
            "rms_error_rel_diff": math.inf,
        }
    return {
        "rms_error_python": float(a),
        "rms_error_c": float(b),
        "rms_error_rel_diff": abs(b - a) / abs(a) if a else abs(b - a),
    }


__all__ = ["DOUBLE_TOLERANCE", "LockstepReport", "lockstep"]
