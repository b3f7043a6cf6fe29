"""Extended state observers: the family protocol, the linear ESO/EESO and nonlinear members."""

from eeso.observers import fteso, nleso
from eeso.observers.base import (
    Discretisation,
    ObserverGains,
    bandwidth_gains,
    check_hurwitz,
    continuous_matrices,
    discretise,
    gain_matrix,
)
from eeso.observers.family import (
    LINEAR,
    OBSERVERS,
    ObserverKind,
    Param,
    register_observer,
)

__all__ = [
    "LINEAR",
    "OBSERVERS",
    "Discretisation",
    "ObserverGains",
    "ObserverKind",
    "Param",
    "bandwidth_gains",
    "check_hurwitz",
    "continuous_matrices",
    "discretise",
    "fteso",
    "gain_matrix",
    "nleso",
    "register_observer",
]
