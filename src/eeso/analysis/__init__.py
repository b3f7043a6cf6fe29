"""Analysis of the closed loop (paper §3, eqs. 23-47): stability, bounds, tuning, maps.

- ``lyapunov``: ``A_o``, ``A_c``, ``B_u``; Hurwitz checks; ``M``, ``N`` of eqs. (24), (36).
- ``bounds``: the paper's ultimate bounds (31), (41), (44)-(47); ``h_bar`` estimates.
- ``l1``: each controller's linear tracking-error system and its peak-to-peak (L1) gain,
  a tight bound beside the paper's.
- ``tuning``: bandwidth parameterisation both ways; :func:`tune` (``eeso tune``).
- ``maps``: stability maps over any two scenario keys in one batched simulation.
- ``frequency``: ``|D -> e|`` and ``|r'' -> e|`` for the EESO and the ESO.
- ``sampled``: the loop as simulated (sampled controller, held torque, discretised
  observer) and its peak-to-peak bound, ``l1_bound`` of ``eeso analyze``.
- ``validity``: the assumptions of that bound and the ways a scenario breaks them.
- ``study``: the bound against the simulation on random scenarios (``docs/bounds.md``).
- ``matching``: matched performance, the gains with which ``eso``/``eso-ff`` reach the
  EESO's steady error, and their energy (``eeso analyze --match``).
- ``report``: :func:`analyze`, everything ``eeso analyze`` prints.
"""

from eeso.analysis.bounds import PaperBounds, paper_bounds, sup_derivative, sup_norm
from eeso.analysis.frequency import disturbance_response, transfer
from eeso.analysis.l1 import ErrorSystem, error_system, l1_bound, l1_gains, l1_norm
from eeso.analysis.lyapunov import (
    LyapunovSolution,
    NotHurwitzError,
    controller_matrix,
    coupling_matrix,
    eigenvalues,
    is_hurwitz,
    lyapunov,
    observer_matrix,
    require_hurwitz,
)
from eeso.analysis.maps import Axis, boundary, grid_arrays, stability_map
from eeso.analysis.matching import Match, MatchResult, match_performance
from eeso.analysis.report import Analysis, analyze, sampled_loop_matrix
from eeso.analysis.sampled import (
    SampledBound,
    SampledLoop,
    SignalBounds,
    sampled_bound,
    sampled_loop,
)
from eeso.analysis.tuning import (
    TuneResult,
    controller_bandwidth,
    controller_gains,
    cost_of,
    evaluate_gains,
    observer_bandwidth,
    observer_gains,
    tune,
)

__all__ = [
    "Analysis",
    "Axis",
    "ErrorSystem",
    "LyapunovSolution",
    "Match",
    "MatchResult",
    "NotHurwitzError",
    "PaperBounds",
    "SampledBound",
    "SampledLoop",
    "SignalBounds",
    "TuneResult",
    "analyze",
    "boundary",
    "controller_bandwidth",
    "controller_gains",
    "controller_matrix",
    "cost_of",
    "coupling_matrix",
    "disturbance_response",
    "eigenvalues",
    "error_system",
    "evaluate_gains",
    "grid_arrays",
    "is_hurwitz",
    "l1_bound",
    "l1_gains",
    "l1_norm",
    "lyapunov",
    "match_performance",
    "observer_bandwidth",
    "observer_gains",
    "observer_matrix",
    "paper_bounds",
    "require_hurwitz",
    "sampled_bound",
    "sampled_loop",
    "sampled_loop_matrix",
    "stability_map",
    "sup_derivative",
    "sup_norm",
    "transfer",
    "tune",
]
