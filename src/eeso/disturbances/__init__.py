"""Disturbances on the linear (``d_v``) and angular (``d_w``) accelerations."""

from eeso.disturbances.base import Disturbance, DisturbanceSet, Sum
from eeso.disturbances.constant import Constant
from eeso.disturbances.ou import OU, OUPath
from eeso.disturbances.sine import Sine
from eeso.disturbances.slip import Slip, slip_factor
from eeso.disturbances.step import Step

__all__ = [
    "OU",
    "Constant",
    "Disturbance",
    "DisturbanceSet",
    "OUPath",
    "Sine",
    "Slip",
    "Step",
    "Sum",
    "slip_factor",
]
