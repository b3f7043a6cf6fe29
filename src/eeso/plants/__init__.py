"""Plants the controller can drive besides the built-in model of SPEC §1.

``ideal`` is the paper's plant (:mod:`eeso.sim`, RK4 on eqs. (1), (4)); ``mujoco`` a
differential-drive robot in the MuJoCo physics engine (:mod:`eeso.plants.mujoco`, needs
the optional ``mujoco`` package: ``pip install eeso[mujoco]``).
"""

from __future__ import annotations

PLANTS = ("ideal", "mujoco")


def check_plant(name: str) -> str:
    """``name`` if it is a known plant, else a ValueError naming ``plant`` and the choices.

    Examples
    --------
    >>> check_plant("mujoco")
    'mujoco'
    """
    if name not in PLANTS:
        raise ValueError(f"plant must be one of {list(PLANTS)}; got {name!r}")
    return name


__all__ = ["PLANTS", "check_plant"]
