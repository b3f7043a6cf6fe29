"""The paper's law on the nonlinear observers: ``nleso`` (fal) and ``fteso`` (finite time).

Both observe the tracking error ``y = p - r`` as the EESO does and feed the same law,
``U = -k_p e - k_d z2 - z3`` (:func:`eeso.controllers.tracking.tracking_control` with
``w_vel = w_ff = 0``); only the observer's update differs (:mod:`eeso.observers.nleso`,
:mod:`eeso.observers.fteso`).
"""

from __future__ import annotations

from eeso.controllers.family import Method, register_method
from eeso.controllers.tracking import EESO
from eeso.observers.fteso import FTESO
from eeso.observers.nleso import NLESO

NLESO_METHOD = register_method(
    Method(
        "nleso", NLESO, 1.0, EESO.law,
        summary="Han's nonlinear (fal) ESO on p - r with the paper's law",
        source="J. Han, IEEE TIE 56(3), 2009", linear=False,
    )
)  # fmt: skip
FTESO_METHOD = register_method(
    Method(
        "fteso", FTESO, 1.0, EESO.law,
        summary="finite-time ESO on p - r with the paper's law",
        source="Perruquetti, Floquet, Moulay, IEEE TAC 53(1), 2008", linear=False,
    )
)  # fmt: skip

__all__ = ["FTESO_METHOD", "NLESO_METHOD"]
