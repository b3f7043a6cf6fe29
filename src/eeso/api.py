"""The public entry point :func:`simulate`: one scenario on the plant it names.

The plants sit beside the sampled loop (:mod:`eeso.sim.loop`): the built-in model is
advanced by :func:`eeso.sim.simulate`, MuJoCo by :func:`eeso.plants.mujoco.simulate_mujoco`;
this module, above both, picks one, so that ``eeso.sim`` never calls up into ``eeso.plants``.
"""

from __future__ import annotations

from eeso.plants import PLANTS, check_plant
from eeso.scenario import Scenario, with_overrides
from eeso.sim import Result, check_scenario


def simulate(
    scenario: Scenario,
    *,
    controller: str | None = None,
    backend: str = "auto",
    plant: str | None = None,
) -> Result:
    """Simulate one scenario and return its frozen :class:`~eeso.sim.result.Result`.

    Parameters
    ----------
    scenario : Scenario
        A validated scenario (see :func:`eeso.load_scenario`).
    controller : str, optional
        ``"eeso"``, ``"eso"``, ``"eso-ff"`` or ``"ideal"``; default the scenario's.
    backend : str
        ``"numpy"``, ``"numba"`` (compiled) or ``"auto"`` (the fastest available: ``"numba"``
        when installed); both run the same sampled loop, bit for bit. Applies to the ideal
        plant.
    plant : str, optional
        ``"ideal"`` (the paper's model) or ``"mujoco"`` (:mod:`eeso.plants.mujoco`, closed by
        the same controller sample); default the scenario's ``plant.type``.

    Returns
    -------
    Result
        The run's frozen time series and metrics.

    Raises
    ------
    ValueError
        For something that is not a :class:`Scenario`, or options the plant does not take.

    Examples
    --------
    >>> import eeso
    >>> sc = eeso.load_scenario(overrides={"simulation.duration": 6.0})
    >>> res = eeso.simulate(sc, controller="eeso")
    >>> res.metrics["rms_error"] < 1e-2
    True
    """
    check_scenario(scenario)
    kind = PLANTS[check_plant(plant or scenario.plant.type)]
    if scenario.plant.type != kind.name:
        scenario = with_overrides(scenario, {"plant.type": kind.name})
    return kind.simulate(scenario, controller=controller, backend=backend)


__all__ = ["simulate"]
