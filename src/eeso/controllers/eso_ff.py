"""Fair baseline: ESO on ``p`` with full feed-forward, ``U = r'' - k_p e - k_d (z2 - r') - z3``."""

from eeso.controllers.base import ObserverController
from eeso.observers.eso import ESO

ESO_FF_CONTROLLER = ObserverController(
    name="eso-ff", observer=ESO(), subtract_reference_velocity=True, feedforward=True
)
