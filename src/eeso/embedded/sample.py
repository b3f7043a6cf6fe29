"""What one :meth:`eeso.Controller.step` saw and did, and the checks of what it is given."""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Any

import numpy as np

from eeso._io import clip_message
from eeso._types import FloatArray
from eeso.scenario.types import MAX_MAGNITUDE


@dataclass(frozen=True)
class Sample:
    """What one :meth:`Controller.step` saw and did (all arrays read-only).

    ``z`` is the observer state the control used (the estimate at ``t``, before the
    update); ``u`` the commanded ``U``; ``u_observer`` the ``U`` the observer was told;
    ``tau`` the torque returned (after the actuator limits); ``y`` the observer's output.
    """

    t: float
    measurement: FloatArray  # (3,) x, y, phi
    reference: FloatArray  # (6,) r_x, r_y, r_x', r_y', r_x'', r_y''
    z: FloatArray  # (6,) z1x, z1y, z2x, z2y, z3x, z3y used by the control at t
    u: FloatArray  # (2,)
    u_observer: FloatArray  # (2,)
    tau: FloatArray  # (2,) tau_r, tau_l
    y: FloatArray  # (2,)


def finite(values: Any, size: int, name: str, shape: str) -> tuple[float, ...]:
    """``values`` as ``size`` real numbers of magnitude at most ``MAX_MAGNITUDE``.

    Strings and booleans are refused, not converted (``float("1.5")`` would read one), and
    so are NaN, inf and values beyond the scenario's own limit on physical values (1e6),
    whose torques would be meaningless. Otherwise ``ValueError`` naming ``name``.
    """
    try:
        out = tuple(map(_real, values))
    except (TypeError, ValueError):
        out = ()
    if len(out) != size or not all(map(MAX_MAGNITUDE.__ge__, map(abs, out))):
        shown = clip_message(repr(values)) if len(repr(values)) < 10_000 else type(values).__name__
        raise ValueError(
            f"{name} must be {size} finite numbers {shape} of magnitude at most "
            f"{MAX_MAGNITUDE:g}; got {shown}"
        )
    return out


def _real(value: Any) -> float:
    if isinstance(value, str | bytes | bool | np.bool_):
        raise TypeError(value)
    return float(value)


def sample_time(t: Any, what: str = "t") -> float:
    """``t`` as a finite real time [s], or a ValueError naming ``what``."""
    if isinstance(t, (bool, np.bool_)) or not isinstance(t, numbers.Real):
        raise ValueError(f"{what} must be a real number [s]; got {type(t).__name__} {t!r}")
    t = float(t)
    if not math.isfinite(t):
        raise ValueError(f"{what} must be finite; got {t}")
    return t


def redo_update(last: Sample, gains: Any, dt: float, discretisation: str) -> FloatArray:
    """The linear observer's update of ``last`` redone over the real interval ``dt`` [s].

    The last step advanced ``z`` over ``Ts``; a step that comes ``dt`` later with
    ``rediscretise=True`` replaces that update by the one discretised for ``dt``.
    """
    from eeso.observers import continuous_matrices, discretise

    a, b = continuous_matrices(gains.beta1, gains.beta2, gains.beta3)
    ad, bd = discretise(a, b, dt, discretisation)  # type: ignore[arg-type]
    return np.asarray(ad @ last.z + bd @ np.concatenate([last.u_observer, last.y]))


__all__ = ["Sample", "finite", "redo_update", "sample_time"]
