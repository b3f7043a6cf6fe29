"""Extended state observers: the conventional ESO and the enhanced ESO (EESO)."""

from eeso.observers.base import (
    EESO,
    ESO,
    MeasuredOutput,
    Observer,
    ObserverGains,
    bandwidth_gains,
    check_hurwitz,
    continuous_matrices,
    discretise,
    gain_matrix,
)

__all__ = [
    "EESO",
    "ESO",
    "MeasuredOutput",
    "Observer",
    "ObserverGains",
    "bandwidth_gains",
    "check_hurwitz",
    "continuous_matrices",
    "discretise",
    "gain_matrix",
]
