"""Reference trajectories for the heading point with analytic ``r, r', r''``.

One frozen dataclass per shape (:class:`Circle`, :class:`Lemniscate`, :class:`Line`,
:class:`Spline` through samples), each with ``evaluate(t) -> RefSample``.

Examples
--------
The paper's circle ``r = (5 cos t, 5 sin t)`` at ``t = pi / 2``: at ``(0, 5)``, moving in
``-x`` at 5 m/s, accelerating towards the centre at ``radius omega^2 = 5`` m/s^2:

>>> import numpy as np
>>> s = Circle(radius=5.0, omega=1.0).evaluate(np.pi / 2)
>>> [round(float(v), 9) for v in s]
[0.0, 5.0, -5.0, 0.0, -0.0, -5.0]
>>> round(float(s.heading), 9)  # phi_r = atan2(r_y', r_x')
3.141592654
"""

from eeso.references.base import Reference, RefSample
from eeso.references.circle import Circle
from eeso.references.lemniscate import Lemniscate
from eeso.references.line import Line
from eeso.references.spline import Spline, read_csv_trajectory

__all__ = [
    "Circle",
    "Lemniscate",
    "Line",
    "RefSample",
    "Reference",
    "Spline",
    "read_csv_trajectory",
]
