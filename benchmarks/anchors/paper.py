"""The paper scenario (paper §4) as plain numbers, shared by every anchor.

The values are written out here rather than read from ``eeso.load_scenario()`` so that
the anchors do not depend on the code they measure; ``tests/test_anchors.py`` checks
that they equal the scenario defaults.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Paper:
    """The paper loop: robot, gains, reference, disturbance, sampling (docs/reference/contracts.md).

    Parameters
    ----------
    m, j, r, R, l : float
        Robot mass, yaw inertia, wheel radius, half track, look-ahead (the eeso defaults).
    kp, kd : float
        Tracking gains (poles of ``s^2 + kd s + kp``).
    bandwidth : float
        Observer bandwidth ``w_o``; gains ``(3 w_o, 3 w_o^2, w_o^3)``.
    radius, omega : float
        Reference circle ``r = radius (cos omega t, sin omega t)``.
    d_amplitude : float
        ``d_v = d_amplitude sin t``, ``d_w = -d_amplitude sin t``.
    dt : float
        Sample period ``Ts`` = plant step (torque held over it).
    duration, steady_from : float
        Episode length and start of the steady-state window of ``rms_error``/``max_error``.
    x0, y0, phi0 : float
        Initial pose (the robot starts at rest).
    divergence_threshold : float
        A run whose heading-point error reaches this [m] stops as diverged.

    Examples
    --------
    >>> PAPER.gains()
    (90.0, 2700.0, 27000.0)
    """

    m: float = 10.0
    j: float = 0.5
    r: float = 0.05
    R: float = 0.25
    l: float = 1.0
    kp: float = 103.0
    kd: float = 20.0
    bandwidth: float = 30.0
    radius: float = 5.0
    omega: float = 1.0
    d_amplitude: float = 1.5
    dt: float = 1e-3
    duration: float = 20.0
    steady_from: float = 5.0
    x0: float = 3.0
    y0: float = 1.0
    phi0: float = 0.0
    divergence_threshold: float = 1000.0

    def gains(self) -> tuple[float, float, float]:
        """Observer gains ``(beta1, beta2, beta3)`` of the bandwidth parameterisation."""
        w = self.bandwidth
        return 3.0 * w, 3.0 * w * w, w**3

    @property
    def n_steps(self) -> int:
        """Samples after the first: the run records ``n_steps + 1`` samples."""
        return int(round(self.duration / self.dt))

    @property
    def first_steady(self) -> int:
        """Index of the first sample in the steady-state window ``t >= steady_from``."""
        return int(math.ceil(self.steady_from / self.dt - 1e-9))

    def params(self) -> tuple[float, ...]:
        """The flat tuple the loop functions take (see :data:`anchors.plain.PARAMS_DOC`)."""
        b1, b2, b3 = self.gains()
        return (self.m, self.j, self.r, self.R, self.l, self.kp, self.kd, b1, b2, b3,
                self.radius, self.omega, self.d_amplitude, self.dt)  # fmt: skip

    def with_(self, **changes: float) -> Paper:
        """A copy with some fields changed (validated like the defaults)."""
        import dataclasses

        return dataclasses.replace(self, **changes)

    def __post_init__(self) -> None:
        for name in ("m", "j", "r", "R", "l", "kp", "kd", "bandwidth", "dt", "duration"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be finite and > 0; got {value}")
        if not 0.0 <= self.steady_from <= self.duration:
            raise ValueError(
                f"steady_from must be in [0, duration={self.duration}]; got {self.steady_from}"
            )


PAPER = Paper()
