"""The paper's controller (eq. 32): EESO on ``p - r``, ``U = -k_p e - k_d z2 - z3``."""

from eeso.controllers.base import ObserverController
from eeso.observers.eeso import EESO

EESO_CONTROLLER = ObserverController(
    name="eeso", observer=EESO(), subtract_reference_velocity=False, feedforward=False
)
