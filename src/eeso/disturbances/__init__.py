"""Disturbances on the linear (``d_v``) and angular (``d_w``) accelerations.

One frozen dataclass per kind (:class:`Constant`, :class:`Sine`, :class:`Step`, :class:`OU`,
:class:`Slip`), each with ``evaluate(t)`` (or ``factor(t)`` for slip); terms on one channel
add up in a :class:`Sum`.

Examples
--------
The paper's ``d_v = 1.5 sin t`` plus a constant push of 0.3 m/s^2:

>>> import numpy as np
>>> d_v = Sum((Sine(1.5, 1.0), Constant(0.3)))
>>> np.round(d_v.evaluate(np.array([0.0, np.pi / 2])), 12)
array([0.3, 1.8])
"""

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
