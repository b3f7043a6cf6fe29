"""A reference read on a sample grid, evaluated a block of samples at a time."""

from __future__ import annotations

import numpy as np

from eeso.references.base import Reference

BLOCK = 1024  # samples evaluated at once


class GridReference:
    """``reference`` at ``t = origin + k period``, looked up by sample index ``k``.

    Blocks of :data:`BLOCK` samples are evaluated at once (as the simulator's inputs are),
    which costs a list lookup per sample instead of a NumPy evaluation.

    Parameters
    ----------
    reference : Reference
        Any reference (analytic or spline).
    origin, period : float
        The grid: sample ``k`` is at ``origin + k * period`` [s].

    Examples
    --------
    >>> from eeso.references import Circle
    >>> g = GridReference(Circle(), 0.0, 1e-3)
    >>> g.at(0)[:2]
    (5.0, 0.0)
    """

    def __init__(self, reference: Reference, origin: float, period: float) -> None:
        self.reference, self.origin, self.period = reference, float(origin), float(period)
        self._k0 = 0
        self._block: list[list[float]] = []

    def at(self, k: int) -> tuple[float, ...]:
        """``(r_x, r_y, r_x', r_y', r_x'', r_y'')`` at sample ``k`` (``k >= 0``)."""
        if not 0 <= k - self._k0 < len(self._block):
            self._k0 = k
            times = self.origin + (k + np.arange(BLOCK)) * self.period
            sample = self.reference.evaluate(times)
            self._block = np.stack(np.broadcast_arrays(*sample), axis=1).tolist()
        return tuple(self._block[k - self._k0])


__all__ = ["BLOCK", "GridReference"]
