"""Reference trajectories with analytic ``r, r', r''``."""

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
