"""What one :meth:`eeso.Controller.step` saw and did, and the checks of what it is given."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from eeso._types import FloatArray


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
    """``values`` as ``size`` finite floats, or ``ValueError`` naming ``name``."""
    try:
        out = tuple(map(float, values))
    except (TypeError, ValueError):
        out = ()
    # sum() is the fast check; a finite sum of huge values can overflow, hence the second test
    if len(out) != size or (not math.isfinite(sum(out)) and not all(map(math.isfinite, out))):
        raise ValueError(f"{name} must be {size} finite numbers {shape}; got {values!r}")
    return out


def redo_update(last: Sample, gains: Any, dt: float, discretisation: str) -> FloatArray:
    """The linear observer's update of ``last`` redone over the real interval ``dt`` [s].

    The last step advanced ``z`` over ``Ts``; a step that comes ``dt`` later with
    ``rediscretise=True`` replaces that update by the one discretised for ``dt``.
    """
    from eeso.observers import continuous_matrices, discretise

    a, b = continuous_matrices(gains.beta1, gains.beta2, gains.beta3)
    ad, bd = discretise(a, b, dt, discretisation)  # type: ignore[arg-type]
    return np.asarray(ad @ last.z + bd @ np.concatenate([last.u_observer, last.y]))


__all__ = ["Sample", "finite", "redo_update"]
