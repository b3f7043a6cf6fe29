"""Numbers the scenario schema and the engines share, below both (no imports)."""

SETTLING_BAND = 0.02  # settling time: the error stays within 2 % of the initial one
CONVERGENCE_TOLERANCE = 0.5  # [m] default of simulation.convergence_tolerance

__all__ = ["CONVERGENCE_TOLERANCE", "SETTLING_BAND"]
