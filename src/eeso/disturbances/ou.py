"""Band-limited random disturbance: a seeded Ornstein-Uhlenbeck process.

``dx = -x / tau dt + std sqrt(2 / tau) dW``: stationary standard deviation ``std``,
correlation time ``tau`` (bandwidth ``1 / tau`` rad/s). It is sampled exactly on the
simulation's RK4 stage grid, starting from its stationary distribution.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from eeso._types import ArrayLike, FloatArray


@dataclass(frozen=True)
class OU:
    """Ornstein-Uhlenbeck disturbance with stationary ``std`` and correlation time ``tau`` [s].

    Parameters
    ----------
    std : float or ndarray, default 0.0
        Stationary standard deviation [m/s^2 on ``d_v``, rad/s^2 on ``d_w``].
    tau : float or ndarray, default 1.0
        Correlation time [s].
    seed : int or ndarray, default 0
        Seed of the sample path (:class:`OUPath`).
    """

    std: ArrayLike = 0.0
    tau: ArrayLike = 1.0
    seed: ArrayLike = 0


class OUPath:
    """The unit-variance OU sample path of one seed, generated chunk by chunk.

    Values depend only on the seed, ``tau`` and the grid spacing, never on how the
    horizon is cut into chunks.

    Parameters
    ----------
    seed : int
        Seed of the path.
    tau : float
        Correlation time [s].
    spacing : float
        Grid spacing [s].

    Examples
    --------
    Cut anywhere, the path is the same:

    >>> import numpy as np
    >>> whole = OUPath(7, 0.5, 0.01).next(100)
    >>> a = OUPath(7, 0.5, 0.01)
    >>> bool(np.allclose(np.concatenate([a.next(30), a.next(70)]), whole, rtol=0, atol=1e-15))
    True
    """

    def __init__(self, seed: int, tau: float, spacing: float) -> None:
        self._rng = np.random.default_rng([int(seed), 0x0E50])
        self._a = float(np.exp(-spacing / tau))
        self._b = float(np.sqrt(1.0 - self._a**2))
        self._last: float | None = None

    def next(self, count: int) -> FloatArray:
        """The next ``count`` grid values.

        Parameters
        ----------
        count : int
            How many values.

        Returns
        -------
        ndarray of float, shape (count,)
            Unit-variance OU values (scale by ``std``).
        """
        from scipy.signal import lfilter  # imported here: scipy.signal is slow to import

        xi = self._rng.standard_normal(count)
        if self._last is None:
            first = xi[0]
            rest, zi = xi[1:], np.array([self._a * first])
            out = np.concatenate([[first], lfilter([self._b], [1.0, -self._a], rest, zi=zi)[0]])
        else:
            zi = np.array([self._a * self._last])
            out = lfilter([self._b], [1.0, -self._a], xi, zi=zi)[0]
        self._last = float(out[-1])
        return out
