"""``eeso bench``: the standard benchmark of disturbance-rejecting trajectory tracking.

- :mod:`eeso.bench.suite`: suite files (versioned cases, each a scenario) and the standard
  suite shipped with eeso (:func:`standard_suite`, :func:`load_suite`);
- :mod:`eeso.bench.policy`: a user's own controller as a plain callable (:func:`load_policy`);
- :mod:`eeso.bench.run`: every case with every method on the sweep machinery
  (:func:`run_bench`), resumable;
- :mod:`eeso.bench.score`: ratios to the ideal controller, ranks, robust aggregates
  (:func:`score`);
- :mod:`eeso.bench.leaderboard` and :mod:`eeso.bench.figures`: the leaderboard pages and
  their figures (:func:`write_leaderboard`).
"""

from eeso.bench.leaderboard import write_leaderboard
from eeso.bench.policy import Policy, PolicyError, load_policy, run_policy
from eeso.bench.run import BenchReport, resolve_methods, run_bench
from eeso.bench.score import PENALTY_FACTOR, Score, score
from eeso.bench.suite import Case, Suite, SuiteError, load_suite, standard_suite

__all__ = [
    "PENALTY_FACTOR",
    "BenchReport",
    "Case",
    "Policy",
    "PolicyError",
    "Score",
    "Suite",
    "SuiteError",
    "load_policy",
    "load_suite",
    "resolve_methods",
    "run_bench",
    "run_policy",
    "score",
    "standard_suite",
    "write_leaderboard",
]
