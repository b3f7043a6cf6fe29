"""``eeso bench``: the standard benchmark of disturbance-rejecting trajectory tracking.

- :mod:`eeso.bench.suite`: suite files (versioned cases, each a scenario) and the standard
  suite shipped with eeso (:func:`standard_suite`, :func:`load_suite`);
- :mod:`eeso.bench.policy`: a user's own controller as a plain callable (:func:`load_policy`);
- :mod:`eeso.bench.run`: every case with every method on the sweep machinery
  (:func:`run_bench`), resumable;
- :mod:`eeso.bench.criteria`: the score, five criteria per case against the case's best
  realisable method, ranked per family and overall (:func:`board`);
- :mod:`eeso.bench.score`: the first benchmark's score (steady error against the ideal
  controller, :func:`score`), kept for its results;
- :mod:`eeso.bench.leaderboard` and :mod:`eeso.bench.figures`: the leaderboard pages and
  their figures (:func:`write_leaderboard`);
- :mod:`eeso.bench.dataset`: ``manifest.json``, cell-by-cell comparison (:func:`compare`)
  and the suite of a folder to rerun; :mod:`eeso.bench.reference`: the shipped reference
  results of the standard suite (:func:`reference_results`).
"""

from eeso.bench.criteria import Board, board, twins
from eeso.bench.dataset import compare
from eeso.bench.leaderboard import write_leaderboard
from eeso.bench.policy import Policy, PolicyError, load_policy, run_policy
from eeso.bench.reference import reference_results
from eeso.bench.run import BenchReport, resolve_methods, run_bench
from eeso.bench.score import PENALTY_FACTOR, Score, score
from eeso.bench.suite import Case, Suite, SuiteError, load_suite, standard_suite

__all__ = [
    "PENALTY_FACTOR",
    "BenchReport",
    "Board",
    "Case",
    "Policy",
    "PolicyError",
    "Score",
    "Suite",
    "SuiteError",
    "board",
    "compare",
    "load_policy",
    "load_suite",
    "reference_results",
    "resolve_methods",
    "run_bench",
    "run_policy",
    "score",
    "standard_suite",
    "twins",
    "write_leaderboard",
]
