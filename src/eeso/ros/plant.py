"""The simulated robot behind ``eeso_sim``: the one place of :mod:`eeso.ros` that knows the plant.

:func:`run_plant` closes the scenario's plant (its integrator, inputs, disturbance, sensor
delay and noise, metrics) with a function called once per controller period:
``exchange(t, pose, wheel_speeds) -> (tau_r, tau_l)``: the measured pose ``(x, y, phi)``
and the encoders' wheel speeds ``(omega_r, omega_l)`` at sample time ``t`` in, the torques
to hold over the period out. It is the simulator's own loop for an outside controller
(:func:`eeso.sim.external.run_external`), so a run whose exchange returns what
:class:`eeso.Controller` would gives the metrics of ``eeso run``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from eeso.scenario import Scenario
from eeso.sim.external import run_external
from eeso.sim.result import Result

#: the ``plant.type`` values the sim node runs (those :func:`run_external` steps)
Exchange = Callable[[float, Sequence[float], Sequence[float]], tuple[float, float]]


class _EncodersLaw:
    """Marks the exchange as a reader of wheel speeds: the loop hands them out every period."""

    measures_wheel_speeds = True


class _Remote:
    """What :func:`run_external` steps: each sample handed to ``exchange``."""

    law = _EncodersLaw()

    def __init__(self, exchange: Exchange) -> None:
        self.exchange = exchange

    def reset(self, t0: float, measurement: Any, reference: Any = None) -> None:
        """Nothing: the remote controller starts at its first measurement."""

    def step(self, t: float, measurement: Any, reference: Any = None, *,
             wheel_speeds: Sequence[float] = (0.0, 0.0)) -> tuple[float, float]:  # fmt: skip
        """The torques ``exchange`` returns for this sample."""
        return self.exchange(t, measurement, wheel_speeds)


def check_plant(sc: Scenario) -> None:
    """Refuse a plant outside eeso's sampled loop (MuJoCo), naming ``plant.type``."""
    from eeso.plants import loop_plant

    loop_plant(sc.plant.type)


def run_plant(sc: Scenario, exchange: Exchange) -> Result:
    """Simulate ``sc``'s plant over its horizon, the torques coming from ``exchange``.

    Parameters
    ----------
    sc : Scenario
        A validated scenario.
    exchange : callable
        ``exchange(t, pose, wheel_speeds) -> (tau_r, tau_l)``, once per sample period.

    Returns
    -------
    Result
        The run's series and metrics; the observer rows are NaN (the controller is remote),
        so ``disturbance_estimate_rms_error`` is undefined.

    Examples
    --------
    >>> import eeso
    >>> sc = eeso.load_scenario(
    ...     overrides={"simulation.duration": 1.0, "simulation.steady_state_from": 0.5}
    ... )
    >>> ctrl = eeso.Controller.from_scenario(sc)
    >>> def exchange(t, pose, speeds):
    ...     if t == 0.0:
    ...         ctrl.reset(t, pose)
    ...     return ctrl.step(t, pose)
    >>> res = run_plant(sc, exchange)
    >>> abs(res.metrics["iae"] / eeso.simulate(sc).metrics["iae"] - 1) < 1e-9
    True
    """
    check_plant(sc)
    return run_external(sc, _Remote(exchange))


__all__ = ["Exchange", "check_plant", "run_plant"]
