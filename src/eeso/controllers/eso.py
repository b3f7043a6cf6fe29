"""The paper's comparison: ESO on ``p``, ``U = -k_p e - k_d (z2 - r') - z3``, no ``r''``."""

from eeso.controllers.base import ObserverController
from eeso.observers.eso import ESO

ESO_CONTROLLER = ObserverController(
    name="eso", observer=ESO(), subtract_reference_velocity=True, feedforward=False
)
