"""Measurement anchors for the engine (issues 11 and 12): the paper loop written by hand.

Each anchor is the closed loop that ``eeso.simulate`` runs for the paper scenario (paper §4,
EESO, 1 kHz), written independently of eeso's engine from docs/reference/contracts.md:

- :mod:`anchors.plain` -- one controller step and one episode in plain Python floats;
- :mod:`anchors.numba_loop` -- a ``prange`` batched loop as a Numba user would write it;
- :mod:`anchors.ceiling` -- a hand-written C kernel of the batched loop (the machine's ceiling);
- :mod:`anchors.pycontrol` -- the loop as a python-control discrete-time ``NonlinearIOSystem``.

They are yardsticks: the benchmarks time eeso beside them in the same run, and
``tests/test_anchors.py`` checks that they compute eeso's numbers.
"""

from anchors.paper import PAPER, Paper

__all__ = ["PAPER", "Paper"]
