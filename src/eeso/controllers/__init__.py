"""Tracking controllers behind one interface; look them up by name with :func:`get_controller`."""

from __future__ import annotations

from eeso.controllers.base import IdealController, ObserverController, tracking_law
from eeso.controllers.eeso import EESO_CONTROLLER
from eeso.controllers.eso import ESO_CONTROLLER
from eeso.controllers.eso_ff import ESO_FF_CONTROLLER
from eeso.controllers.ideal import IDEAL_CONTROLLER

Controller = ObserverController | IdealController

CONTROLLERS: dict[str, Controller] = {
    c.name: c for c in (EESO_CONTROLLER, ESO_CONTROLLER, ESO_FF_CONTROLLER, IDEAL_CONTROLLER)
}


def get_controller(name: str) -> Controller:
    """The controller called ``name`` (one of ``eeso``, ``eso``, ``eso-ff``, ``ideal``).

    Examples
    --------
    >>> get_controller("eeso").observer.name
    'eeso'
    """
    try:
        return CONTROLLERS[name]
    except KeyError:
        raise ValueError(
            f"controller.type must be one of {sorted(CONTROLLERS)}; got {name!r}"
        ) from None


__all__ = [
    "CONTROLLERS",
    "Controller",
    "IdealController",
    "ObserverController",
    "get_controller",
    "tracking_law",
]
