"""Tracking controllers behind one interface; look them up by name with :func:`get_controller`."""

from __future__ import annotations

from eeso.controllers.base import IdealController, ObserverController, tracking_law
from eeso.observers import EESO, ESO

Controller = ObserverController | IdealController

#: The controllers of SPEC §3, by name: the paper's (eq. 32: EESO on ``p - r``,
#: ``U = -k_p e - k_d z2 - z3``), the paper's comparison (ESO on ``p``,
#: ``U = -k_p e - k_d (z2 - r') - z3``, no ``r''``), the fair baseline with full
#: feed-forward (``U = r'' - k_p e - k_d (z2 - r') - z3``) and the ideal lower bound (true
#: state and true ``D``, exact feedback linearisation).
CONTROLLERS: dict[str, Controller] = {
    c.name: c
    for c in (
        ObserverController("eeso", EESO, subtract_reference_velocity=False, feedforward=False),
        ObserverController("eso", ESO, subtract_reference_velocity=True, feedforward=False),
        ObserverController("eso-ff", ESO, subtract_reference_velocity=True, feedforward=True),
        IdealController(),
    )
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
