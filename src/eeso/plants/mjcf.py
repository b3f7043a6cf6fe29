"""The MJCF model of the differential-drive robot, generated from a scenario's ``[robot]``.

A box chassis whose frame origin is the axle midpoint (the point ``(x, y)`` of the paper's model),
two driven wheels (radius ``r``, ``R`` either side of it) on hinge joints with torque
motors, and two frictionless ball casters fore and aft, on a ground plane with Coulomb
friction. Masses and inertias are chosen so that the whole robot (chassis, wheels) has
mass ``m`` and yaw inertia ``j`` about the vertical axis through the axle midpoint, with
its centre of mass there. Each tyre touches the ground in one point (a sphere of radius
``r`` collides; the cylinder is drawn only): a cylinder's line contact would scrub and
resist every turn, which rubber tyres barely do. :mod:`eeso.plants.mujoco` closes the
loop on it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

from eeso.model import RobotParams
from eeso.scenario import Scenario

INTEGRATORS = ("Euler", "implicit", "implicitfast", "RK4")
#: standard gravity [m/s^2] of the MJCF world (and of the tyre-force hint of eeso run)
GRAVITY = 9.81


@dataclass(frozen=True)
class MujocoOptions:
    """Properties of the MuJoCo robot that the paper's model does not have.

    Parameters
    ----------
    friction : wheel-ground Coulomb friction coefficient (> 0). The default 1.5 (grippy
        rubber) lets the paper scenario's transient, whose lateral acceleration ``v w``
        reaches about 11 m/s^2, hold the road; with 1.0 the robot skids off the circle.
    wheel_mass : mass of each driven wheel [kg], part of ``robot.m`` (``0 < 2 wheel_mass < m``).
    wheel_width : width of each wheel [m].
    integrator : MuJoCo integrator, one of ``Euler``, ``implicit``, ``implicitfast``, ``RK4``.

    The plant timestep is the scenario's RK4 step (``simulation.dt / simulation.substeps``).

    Examples
    --------
    >>> MujocoOptions.from_mapping({"friction": 0.8}).friction
    0.8
    """

    friction: float = 1.5
    wheel_mass: float = 0.25
    wheel_width: float = 0.04
    integrator: str = "implicitfast"

    def __post_init__(self) -> None:
        for name in ("friction", "wheel_mass", "wheel_width"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"plant.{name} must be a number; got {value!r}")
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"plant.{name} must be finite and > 0; got {value!r}")
        if self.integrator not in INTEGRATORS:
            raise ValueError(
                f"plant.integrator must be one of {list(INTEGRATORS)}; got {self.integrator!r}"
            )

    @classmethod
    def from_mapping(cls, options: Mapping[str, Any] | MujocoOptions | None) -> MujocoOptions:
        """Options from a mapping (keys as the fields), refusing unknown keys by name."""
        if options is None:
            return cls()
        if isinstance(options, MujocoOptions):
            return options
        allowed = [f.name for f in fields(cls)]
        for key in options:
            if key not in allowed:
                raise ValueError(f"plant.{key}: unknown MuJoCo option; allowed: {allowed}")
        return cls(**dict(options))


@dataclass(frozen=True)
class MassProperties:
    """How ``m`` and ``j`` are split between the bodies of the MJCF model."""

    chassis_mass: float
    chassis_inertia: tuple[float, float, float]  # about the axle midpoint, chassis axes
    wheel_mass: float
    wheel_inertia: tuple[float, float, float]  # (I_x, I_spin, I_z) about the wheel centre


def mass_properties(robot: RobotParams, options: MujocoOptions) -> MassProperties:
    """Split ``robot.m`` and ``robot.j`` so the assembled robot has exactly those values.

    ``m = m_c + 2 m_w`` and ``j = I_c,zz + 2 (I_w,zz + m_w R^2)``; refused (naming the
    option) when the wheels alone would exceed ``m`` or ``j``.
    """
    m, j, r, R = (float(getattr(robot, k)) for k in ("m", "j", "r", "R"))
    mw, width = options.wheel_mass, options.wheel_width
    if 2.0 * mw >= m:
        raise ValueError(
            f"plant.wheel_mass ({mw}) must be below robot.m / 2 ({m / 2}): the wheels are part of m"
        )
    i_side = mw * (3.0 * r * r + width * width) / 12.0
    i_spin = 0.5 * mw * r * r
    izz = j - 2.0 * (i_side + mw * R * R)
    if izz <= 0.0:
        raise ValueError(
            f"plant.wheel_mass ({mw}): two wheels at robot.R = {R} already have a yaw inertia "
            f"of {j - izz:.4g} >= robot.j = {j}; choose lighter wheels"
        )
    # a flat chassis: roll and pitch inertia about half the yaw inertia each
    return MassProperties(
        chassis_mass=m - 2.0 * mw,
        chassis_inertia=(0.55 * izz, 0.55 * izz, izz),
        wheel_mass=mw,
        wheel_inertia=(i_side, i_spin, i_side),
    )


def robot_mjcf(
    robot: RobotParams, options: MujocoOptions | None = None, timestep: float = 1e-3
) -> str:
    """The MJCF (XML) text of the robot for ``robot``'s ``m, j, r, R``.

    Bodies: ``chassis`` (free joint ``root``; frame origin at the axle midpoint, ``x``
    forward, ``y`` to the left), ``right_wheel`` and ``left_wheel`` (hinges about ``y``;
    positive torque drives forward) with motors ``right`` and ``left``.
    """
    opts = options or MujocoOptions()
    mp = mass_properties(robot, opts)
    r, R = float(robot.r), float(robot.R)
    mu = opts.friction
    half_w = 0.5 * opts.wheel_width
    a, b, c = 1.2 * R, max(R - half_w - 0.01, 0.5 * R), 0.3 * r  # chassis box half sizes
    rc = 0.5 * r  # caster ball radius, touching the ground
    xc = 0.8 * a
    ci, wi = mp.chassis_inertia, mp.wheel_inertia

    def wheel(name: str, side: float) -> str:
        return f"""
      <body name="{name}_wheel" pos="0 {side * R!r} 0">
        <joint name="{name}_wheel" type="hinge" axis="0 1 0" damping="0"/>
        <inertial pos="0 0 0" mass="{mp.wheel_mass!r}" diaginertia="{wi[0]!r} {wi[1]!r} {wi[2]!r}"/>
        <geom name="{name}_tyre" type="sphere" size="{r!r}" friction="{mu!r} 0.005 0.0001"
              rgba="0 0 0 0"/>
        <geom name="{name}_rim" type="cylinder" size="{r!r} {half_w!r}" zaxis="0 1 0"
              contype="0" conaffinity="0" rgba="0.15 0.15 0.15 1"/>
      </body>"""

    return f"""<mujoco model="eeso_diff_drive">
  <compiler angle="radian" inertiafromgeom="auto"/>
  <option timestep="{timestep!r}" integrator="{opts.integrator}" cone="elliptic" gravity="0 0 {-GRAVITY!r}"/>
  <worldbody>
    <geom name="ground" type="plane" size="0 0 1" friction="{mu!r} 0.005 0.0001"
          rgba="0.8 0.8 0.8 1"/>
    <body name="chassis" pos="0 0 {r!r}">
      <freejoint name="root"/>
      <inertial pos="0 0 0" mass="{mp.chassis_mass!r}" diaginertia="{ci[0]!r} {ci[1]!r} {ci[2]!r}"/>
      <geom name="body" type="box" size="{a!r} {b!r} {c!r}" rgba="0.2 0.4 0.8 1"/>
      <geom name="caster_front" type="sphere" size="{rc!r}" pos="{xc!r} 0 {-(r - rc)!r}"
            condim="1" priority="1" friction="0 0 0"/>
      <geom name="caster_back" type="sphere" size="{rc!r}" pos="{-xc!r} 0 {-(r - rc)!r}"
            condim="1" priority="1" friction="0 0 0"/>{wheel("right", -1.0)}{wheel("left", 1.0)}
    </body>
  </worldbody>
  <actuator>
    <motor name="right" joint="right_wheel" gear="1"/>
    <motor name="left" joint="left_wheel" gear="1"/>
  </actuator>
</mujoco>
"""


def import_mujoco() -> Any:
    """The ``mujoco`` module, or an error that says how to install it."""
    try:
        import mujoco
    except ImportError:  # pragma: no cover - depends on the environment
        raise ModuleNotFoundError(
            "the MuJoCo plant needs the 'mujoco' package: pip install 'eeso[mujoco]'"
        ) from None
    return mujoco


def build_model(sc: Scenario, options: Mapping[str, Any] | MujocoOptions | None = None) -> Any:
    """The compiled ``mujoco.MjModel`` of scenario ``sc``'s robot (timestep ``dt / substeps``)."""
    mj = import_mujoco()
    opts = MujocoOptions.from_mapping(
        options if isinstance(options, MujocoOptions) else {**sc.plant.options(), **(options or {})}
    )
    h = sc.simulation.dt / sc.simulation.substeps
    return mj.MjModel.from_xml_string(robot_mjcf(sc.robot.build(), opts, timestep=h))


__all__ = [
    "GRAVITY",
    "INTEGRATORS",
    "MassProperties",
    "MujocoOptions",
    "build_model",
    "import_mujoco",
    "mass_properties",
    "robot_mjcf",
]
