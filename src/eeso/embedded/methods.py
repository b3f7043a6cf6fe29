"""Which methods a real loop can run, and the gains their parameter rows read by default."""

from __future__ import annotations

import numpy as np

from eeso._types import FloatArray
from eeso.controllers import CONTROLLERS
from eeso.observers import ObserverGains


def gains_or_default(gains: ObserverGains | None) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The gains a member's parameter rows read (default: bandwidth 30 rad/s)."""
    if gains is not None:
        return gains.beta1, gains.beta2, gains.beta3
    from eeso.observers import bandwidth_gains

    return tuple(b * np.eye(2) for b in bandwidth_gains(30.0))  # type: ignore[return-value]


def embeddable() -> list[str]:
    """The methods a real loop can run.

    Every registered one but those that read the true state or disturbance, such as
    ``ideal``.
    """
    return sorted(name for name, m in CONTROLLERS.items() if m.embeddable)


__all__ = ["embeddable", "gains_or_default"]
