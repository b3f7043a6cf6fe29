"""Disturbances on the linear (``d_v``) and angular (``d_w``) accelerations."""

from eeso.disturbances.base import Disturbance, Sum
from eeso.disturbances.constant import Constant
from eeso.disturbances.sine import Sine
from eeso.disturbances.step import Step

__all__ = ["Constant", "Disturbance", "Sine", "Step", "Sum"]
