"""Numbers the scenario schema and the engines share, below both (no imports)."""

SETTLING_BAND = 0.02  # settling time: the error stays within 2 % of the initial one
CONVERGENCE_TOLERANCE = 0.5  # [m] default of simulation.convergence_tolerance
# the verdict: the steady window's second half against its first; growing when both its
# max and its RMS error exceed the first half's by more than this fraction ...
GROWTH_MARGIN = 0.2
ERROR_FLOOR = 1e-9  # [m] ... and its max error is above this (below it: round-off)

__all__ = ["CONVERGENCE_TOLERANCE", "ERROR_FLOOR", "GROWTH_MARGIN", "SETTLING_BAND"]
