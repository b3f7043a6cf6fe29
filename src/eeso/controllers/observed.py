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

# (name, observer, summary, source): the same law on each nonlinear observer
NLESO_METHOD, FTESO_METHOD = (
    register_method(Method(name, observer, 1.0, EESO.law, summary=summary, source=source,
                           linear=False))
    for name, observer, summary, source in (
        ("nleso", NLESO, "Han's nonlinear (fal) ESO on p - r with the paper's law",
         "J. Han, IEEE TIE 56(3), 2009"),
        ("fteso", FTESO, "finite-time ESO on p - r with the paper's law",
         "Perruquetti, Floquet, Moulay, IEEE TAC 53(1), 2008"),
    )
)  # fmt: skip

__all__ = ["FTESO_METHOD", "NLESO_METHOD"]
