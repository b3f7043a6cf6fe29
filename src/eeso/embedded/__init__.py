"""An embeddable, stateful discrete-time EESO/ESO controller for a user's own loop.

:class:`Controller` is what a ROS node, a hardware loop or another simulator steps once per
sample period (:mod:`eeso.embedded.controller`); :class:`Sample` is what one step saw and did
(:mod:`eeso.embedded.sample`).
"""

from eeso.embedded.controller import EMBEDDABLE, TIME_TOLERANCE, Controller, embeddable
from eeso.embedded.sample import Sample

__all__ = ["EMBEDDABLE", "TIME_TOLERANCE", "Controller", "Sample", "embeddable"]
