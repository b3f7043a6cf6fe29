"""Raw closed-loop time series of a batch, as every backend returns them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from eeso._types import BoolArray, FloatArray

#: the series of a run by group, and their column names (:meth:`eeso.Result.to_pandas`)
COLUMNS = {
    "state": ("x", "y", "phi", "v", "w"),
    "measurement": ("mx", "my", "mphi"),
    "heading": ("px", "py"),
    "reference": ("rx", "ry", "drx", "dry", "ddrx", "ddry"),
    "error": ("ex", "ey"),
    "u": ("ux", "uy"),
    "u_observer": ("uox", "uoy"),
    "tau": ("tau_r", "tau_l"),
    "observer": ("z1x", "z1y", "z2x", "z2y", "z3x", "z3y"),
    "disturbance": ("dx", "dy"),
    "estimate_target": ("target_x", "target_y"),
}


@dataclass(frozen=True)
class Trace:
    """Samples at ``t_k = k Ts``, ``k = 0..K``; arrays are ``(T, N, C)``.

    Samples of a robot after its divergence step are NaN.
    """

    t: FloatArray  # (T,)
    state: FloatArray  # (T, N, 5): x, y, phi, v, w
    measurement: FloatArray  # (T, N, 3): measured pose (delayed, noisy)
    reference: FloatArray  # (T, N, 6): r_x, r_y, r_x', r_y', r_x'', r_y''
    heading: FloatArray  # (T, N, 2): true heading point p (plant's l)
    u: FloatArray  # (T, N, 2): U commanded by the law
    u_observer: FloatArray  # (T, N, 2): U the observer was told (applied or commanded)
    tau: FloatArray  # (T, N, 2): applied tau_r, tau_l, held over [t_k, t_k+1)
    observer: FloatArray  # (T, N, 6): z1x, z1y, z2x, z2y, z3x, z3y (NaN for 'ideal')
    disturbance: FloatArray  # (T, N, 2): true lumped D at t_k
    estimate_target: FloatArray  # (T, N, 2): what z3 estimates (D, or D - r'' for the EESO)
    diverged_step: np.ndarray  # (N,) int, -1 when the run did not diverge

    @property
    def diverged(self) -> BoolArray:
        """``(N,)``: whether each robot diverged."""
        return self.diverged_step >= 0

    @property
    def valid(self) -> BoolArray:
        """``(T, N)`` mask of samples before divergence."""
        k = np.arange(self.t.size)[:, None]
        stop = np.where(self.diverged_step >= 0, self.diverged_step, self.t.size)
        return k < stop[None, :]
