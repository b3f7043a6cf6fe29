"""Tracking methods behind one registry; look them up by name with :func:`get_controller`.

Each method (:class:`Method`) combines an observer member (:mod:`eeso.observers`) with a
law member; both families are documented in :mod:`eeso.controllers.family`. Built in: the
paper's ``eeso``, its comparison ``eso``, the fair baseline ``eso-ff``, the lower bound
``ideal``, and ``nleso``, ``fteso``, ``smc``, ``pid``, ``kinematic``.
"""

from __future__ import annotations

from eeso.controllers import ideal, kinematic, pid, smc, tracking
from eeso.controllers.base import tracking_law
from eeso.controllers.family import (
    CONTROLLERS,
    Law,
    Method,
    get_controller,
    register_method,
)
from eeso.controllers.observed import FTESO_METHOD, NLESO_METHOD

Controller = Method

__all__ = [
    "CONTROLLERS",
    "FTESO_METHOD",
    "NLESO_METHOD",
    "Controller",
    "Law",
    "Method",
    "get_controller",
    "ideal",
    "kinematic",
    "pid",
    "register_method",
    "smc",
    "tracking",
    "tracking_law",
]
