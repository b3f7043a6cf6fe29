"""The plant family: what the controller sample drives, behind one registry.

A plant member (:class:`PlantKind`) names its scenario options (``[plant]`` keys), whether
the engine ``backend`` applies to it, and the function that runs one scenario on it,
``simulate(scenario, controller, backend) -> Result``, given as ``"module:function"`` and
imported on first use (MuJoCo is an optional dependency). A plant that runs inside eeso's
own sampled loop carries its :class:`~eeso.plants.base.LoopPlant` (``member``: its states,
its step, its options as parameters); it runs everywhere the loop does (both engines,
batches, maps, sweeps, benchmarks). Built in:

- ``ideal``: the paper's model, the kinematic and dynamic equations of the robot integrated
  with RK4 (:mod:`eeso.plants.rigid`; :func:`eeso.sim.simulate`, both engines);
- ``motor``: the same robot driven by DC motors: supply-voltage envelope, torque lag and
  wheel friction (:mod:`eeso.plants.motor`; a loop member too);
- ``mujoco``: a differential-drive robot in the MuJoCo physics engine
  (:func:`eeso.plants.mujoco.simulate_mujoco`; ``pip install "eeso[mujoco]"``).

The schema's ``plant.type``, the CLI's choices and :func:`eeso.simulate`'s dispatch read
:data:`PLANTS`; :func:`register_plant` adds one.
"""

from __future__ import annotations

import functools
import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from eeso._user import UserCodeError, call_user
from eeso.plants.base import LoopPlant
from eeso.plants.motor import MOTOR
from eeso.plants.rigid import RIGID


@dataclass(frozen=True)
class PlantKind:
    """A member of the plant family.

    Parameters
    ----------
    name : str
        The ``plant.type`` users write.
    runner : str
        ``"module:function"`` of ``simulate(scenario, controller=None, backend="auto")``.
    summary : str
        One line: what it is.
    options : tuple of str
        The ``[plant]`` keys it reads besides ``type``.
    backends : bool
        Whether ``backend`` (``numpy`` / ``numba``) applies to it.
    member : LoopPlant, optional
        The plant as a member of eeso's sampled loop (its ``params`` are its options).
    """

    name: str
    runner: str
    summary: str = ""
    options: tuple[str, ...] = ()
    backends: bool = False
    member: LoopPlant | None = None

    def __post_init__(self) -> None:
        if self.member is not None and not self.options:
            object.__setattr__(self, "options", self.member.keys)

    def simulate(self, scenario: Any, *, controller: str | None, backend: str) -> Any:
        """Run ``scenario`` on this plant (see :func:`eeso.simulate`)."""
        if not self.backends and backend != "auto":
            raise ValueError(
                f"backend applies to the ideal plant only; got {backend!r} with plant {self.name!r}"
            )
        module, _, attr = self.runner.partition(":")
        kwargs = {"controller": controller, **({"backend": backend} if self.backends else {})}
        if not (module == "eeso" or module.startswith("eeso.")):
            where = f"plant {self.name!r}: its runner {self.runner!r}"  # the user's code
            run = functools.partial(_runner(module, attr, where), scenario, **kwargs)
            return call_user(run, where)
        fn: Callable[..., Any] = getattr(importlib.import_module(module), attr)
        if self.backends:
            return fn(scenario, controller=controller, backend=backend)
        return fn(scenario, controller=controller)


def _runner(module: str, attr: str, where: str) -> Callable[..., Any]:
    imported = call_user(importlib.import_module, where, module)
    fn = getattr(imported, attr, None)
    if not callable(fn):
        raise UserCodeError(f"{where}: {module!r} has no function {attr!r}")
    return fn  # type: ignore[no-any-return]


PLANTS: dict[str, PlantKind] = {}


def register_plant(kind: PlantKind) -> PlantKind:
    """Add ``kind`` to the family and return it.

    Examples
    --------
    >>> sorted(PLANTS)
    ['ideal', 'motor', 'mujoco']
    """
    if not kind.name or ":" not in kind.runner:
        raise ValueError(f"plant needs a name and a 'module:function' runner; got {kind!r}")
    PLANTS[kind.name] = kind
    return kind


def check_plant(name: str) -> str:
    """``name`` if it is a known plant, else a ValueError naming ``plant`` and the choices.

    Examples
    --------
    >>> check_plant("mujoco")
    'mujoco'
    """
    if name not in PLANTS:
        raise ValueError(f"plant.type must be one of {sorted(PLANTS)}; got {name!r}")
    return name


def loop_plant(name: str) -> LoopPlant:
    """The loop member of the plant ``name``, or a ValueError if it runs outside eeso's loop.

    Examples
    --------
    >>> loop_plant("motor").states
    ('a_r', 'a_l')
    """
    member = PLANTS[check_plant(name)].member
    if member is None:
        loops = sorted(n for n, p in PLANTS.items() if p.member is not None)
        raise ValueError(
            f"plant.type {name!r} runs outside eeso's sampled loop; the loop runs {loops}"
        )
    return member


register_plant(
    PlantKind("ideal", "eeso.sim:simulate", "the paper's model, RK4", backends=True, member=RIGID)
)
register_plant(
    PlantKind(
        "motor", "eeso.sim:simulate",
        "the paper's robot driven by DC motors (voltage envelope, torque lag, friction), RK4",
        backends=True, member=MOTOR,
    )
)  # fmt: skip
register_plant(
    PlantKind(
        "mujoco", "eeso.plants.mujoco:simulate_mujoco",
        "a differential-drive robot in MuJoCo (optional dependency)",
        options=("friction", "wheel_mass", "integrator"),
    )
)  # fmt: skip

__all__ = ["PLANTS", "LoopPlant", "PlantKind", "check_plant", "loop_plant", "register_plant"]
