"""Extended state observers: the conventional ESO and the enhanced ESO (EESO)."""

from eeso.observers.base import (
    Observer,
    ObserverGains,
    bandwidth_gains,
    check_hurwitz,
    continuous_matrices,
    discretise,
    gain_matrix,
    observer_step,
)
from eeso.observers.eeso import EESO
from eeso.observers.eso import ESO

__all__ = [
    "EESO",
    "ESO",
    "Observer",
    "ObserverGains",
    "bandwidth_gains",
    "check_hurwitz",
    "continuous_matrices",
    "discretise",
    "gain_matrix",
    "observer_step",
]
