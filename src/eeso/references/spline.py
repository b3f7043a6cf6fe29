"""Spline references: timed waypoints and trajectories loaded from CSV files.

A cubic spline (SciPy's ``CubicSpline``, natural end conditions) through ``(t, x, y)``
gives ``r`` and its derivatives ``r', r''``. Before the first time the reference rests
at the first point, after the last at the last point (zero velocity and acceleration).
"""

from __future__ import annotations

import io
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from eeso._io import MAX_CSV_BYTES, InputError, read_input
from eeso._types import ArrayLike, FloatArray, override
from eeso.references.base import RefSample

MIN_POINTS = 2


def check_samples(t: FloatArray, x: FloatArray, y: FloatArray, what: str) -> None:
    """Refuse too few points, NaN/inf and times that are not strictly increasing.

    Parameters
    ----------
    t, x, y : ndarray of float
        Sample times [s] and positions [m].
    what : str
        What the samples are, for the message (a scenario key).

    Raises
    ------
    ValueError
        Naming ``what``, the column and the row at fault.
    """
    if t.size < MIN_POINTS:
        raise ValueError(f"{what}: needs at least {MIN_POINTS} points; got {t.size}")
    for name, a in (("t", t), ("x", x), ("y", y)):
        if not np.all(np.isfinite(a)):
            bad = int(np.flatnonzero(~np.isfinite(a))[0])
            raise ValueError(f"{what}: column {name} is not finite at row {bad}")
    steps = np.diff(t)
    if np.any(steps <= 0):
        bad = int(np.flatnonzero(steps <= 0)[0]) + 1
        raise ValueError(
            f"{what}: times must be strictly increasing; t[{bad}] = {t[bad]} follows {t[bad - 1]}"
        )


def read_csv_trajectory(path: str | Path) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Read columns ``t, x, y`` (header row required, other columns ignored) from ``path``.

    Parameters
    ----------
    path : str or pathlib.Path
        The CSV file.

    Returns
    -------
    tuple of ndarray
        ``(t, x, y)``.

    Raises
    ------
    ValueError
        If the file is missing or unreadable, lacks a column, or fails :func:`check_samples`.
    """
    import pandas as pd

    p = Path(path)
    what = f"reference.path ({p})"
    try:  # a regular file of at most MAX_CSV_BYTES: never a device or a pipe
        raw = read_input(p, "file", MAX_CSV_BYTES)
    except InputError as err:
        raise ValueError(f"{what}: {str(err).removeprefix('file ')}") from None
    try:
        df = pd.read_csv(io.BytesIO(raw))
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as err:
        raise ValueError(f"{what}: not a readable CSV file ({err})") from None
    missing = [c for c in ("t", "x", "y") if c not in df.columns]
    if missing:
        raise ValueError(
            f"{what}: missing column(s) {missing}; needs t, x, y (has {list(df.columns)})"
        )
    cols = []
    for c in ("t", "x", "y"):
        values = pd.to_numeric(df[c], errors="coerce").to_numpy(dtype=float)
        cols.append(values)
    t, x, y = cols
    check_samples(t, x, y, what)
    return t, x, y


@dataclass(frozen=True)
class Spline:
    """Cubic-spline reference through samples ``(t, x, y)``.

    A natural cubic spline (zero ``r''`` at the ends); outside ``[t[0], t[-1]]`` the
    reference holds its end point with zero velocity and acceleration.

    Parameters
    ----------
    t : ndarray of float
        Sample times [s], strictly increasing, at least two.
    x, y : ndarray of float
        Positions [m] at those times.

    Raises
    ------
    ValueError
        If the samples fail :func:`check_samples`.

    Examples
    --------
    >>> import numpy as np
    >>> ref = Spline(np.array([0.0, 1.0, 2.0]), np.array([0.0, 1.0, 2.0]), np.zeros(3))
    >>> float(ref.evaluate(0.5).dx)
    1.0
    """

    t: FloatArray
    x: FloatArray
    y: FloatArray
    _splines: Any = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        check_samples(self.t, self.x, self.y, "reference")
        from scipy.interpolate import CubicSpline  # imported here: slow to import

        xy = np.stack([self.x, self.y], axis=-1)
        object.__setattr__(self, "_splines", CubicSpline(self.t, xy, bc_type="natural"))

    @override
    def evaluate(self, t: ArrayLike) -> RefSample:
        """``r``, ``r'``, ``r''`` at time(s) ``t`` [s] (:meth:`~eeso.references.base.Reference.evaluate`)."""
        tt = np.asarray(t, dtype=float)
        inside = ((tt >= self.t[0]) & (tt <= self.t[-1])).astype(float)
        tc = np.clip(tt, self.t[0], self.t[-1])
        s = self._splines
        p, d1, d2 = s(tc), s(tc, 1), s(tc, 2)
        return RefSample(
            p[..., 0],
            p[..., 1],
            d1[..., 0] * inside,
            d1[..., 1] * inside,
            d2[..., 0] * inside,
            d2[..., 1] * inside,
        )
