"""A user's own controller in the benchmark: a plain callable from measurements to torques.

The per-sample inputs are the ones the Gymnasium environment (``eeso.gym``) hands out in
``info`` and the C API takes::

    policy(t, measured_pose, reference) -> (tau_r, tau_l)

- ``t``: the sample time [s] (float), first ``0.0``, then every controller period;
- ``measured_pose``: ``array([x, y, phi])``, the pose as the sensor reports it (noise, bias
  and delay of the scenario included) [m, m, rad];
- ``reference``: ``array([r_x, r_y, r_x', r_y', r_x'', r_y''])``, the reference heading
  point and its first two time derivatives at ``t`` [m, m/s, m/s^2];
- returns the right and left wheel torques [N m], held until the next sample.

If the object has a ``reset(t0, measured_pose, reference)`` method it is called once at the
start of every case, before the first call. A class is instantiated (without arguments)
afresh for every case. Everything the user's code does runs inside one guard
(:func:`eeso._user.call_user`): the import, the instantiation, ``reset`` and every call.
Whatever it raises, ``SystemExit`` included, is a :class:`PolicyError` naming the policy,
the case and the time; what it prints goes to stderr; a call may be given a time limit
(:attr:`Policy.timeout`). The torques must be two real numbers: a string, a complex
number or a non-finite value is refused, not coerced. The loop around it is the simulator's own
(:func:`eeso.sim.external.run_external`): same plant, inputs, limits and metrics as the
built-in methods, the scenario's actuator limits included (applied to the torques the
policy returns, as to the built-in methods' commands).
"""

from __future__ import annotations

import importlib
import importlib.util
import math
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from eeso._io import clip_message
from eeso._types import override
from eeso._user import (
    DEFAULT_TIMEOUT,
    IMPORT_TIMEOUT,
    UserCodeError,
    call_user,
    time_limits,
)
from eeso.scenario import Scenario
from eeso.sim.external import run_external
from eeso.sim.kernels import actuate
from eeso.sim.result import Result


class PolicyError(UserCodeError):
    """A policy that cannot be loaded, or that raised or returned something other than two torques."""


@dataclass(frozen=True)
class Policy:
    """A user's controller: its ``module:callable`` name and the object it names."""

    name: str
    target: Any
    timeout: float | None = DEFAULT_TIMEOUT
    """Seconds one call (instantiation, ``reset``, a step) may take; None: no limit."""

    def fresh(self, where: str = "") -> Any:
        """The object to run one case with: a new instance for a class, else the object."""
        if not isinstance(self.target, type):
            return self.target
        what = f"policy: {where or self.name}: creating {self.target.__name__}()"
        return call_user(self.target, what, timeout=self.timeout, error=PolicyError)


def load_policy(spec: str, timeout: float | None = DEFAULT_TIMEOUT) -> Policy:
    """Import ``module:callable`` (or ``path/to/file.py:callable``) as a :class:`Policy`.

    The current folder is searched first, so a module next to the command's working folder
    is found without installing it.

    Raises
    ------
    PolicyError
        Naming ``policy``: a spec without ``:``, a module that cannot be imported, a missing
        attribute or one that is not callable.

    Examples
    --------
    >>> load_policy("math:hypot").name
    'math:hypot'
    >>> load_policy("math")
    Traceback (most recent call last):
    ...
    eeso.bench.policy.PolicyError: policy: expected MODULE:CALLABLE (such as mypkg.ctrl:policy); got 'math'
    """
    module_name, sep, attr = spec.rpartition(":") if isinstance(spec, str) else ("", "", "")
    if not sep or not module_name.strip() or not attr.strip():
        raise PolicyError(
            f"policy: expected MODULE:CALLABLE (such as mypkg.ctrl:policy); got {spec!r}"
        )
    if timeout is not None and not (isinstance(timeout, int | float) and timeout >= 0):
        raise PolicyError(f"policy_timeout: expected seconds >= 0 or None; got {timeout!r}")
    # the import runs the module: the user's code, guarded (SystemExit too); a module may
    # import heavy libraries, so it gets IMPORT_TIMEOUT, not the limit of one call
    where = f"policy: importing {module_name!r}"
    limit = IMPORT_TIMEOUT if timeout else None
    module = call_user(_import, where, module_name.strip(), timeout=limit, error=PolicyError)
    target: Any = module
    for part in attr.strip().split("."):
        try:
            target = getattr(target, part)
        except AttributeError:
            raise PolicyError(f"policy: {module_name!r} has no attribute {attr!r}") from None
    if not callable(target):
        raise PolicyError(f"policy: {spec!r} is a {type(target).__name__}, not a callable")
    return Policy(name=spec, target=target, timeout=timeout or None)


def _import(name: str) -> Any:
    if name.endswith(".py") or "/" in name or "\\" in name:
        path = Path(name)
        if not path.is_file():
            raise FileNotFoundError(f"no file {path}")
        spec = importlib.util.spec_from_file_location(path.stem, path)
        if spec is None or spec.loader is None:
            raise ImportError(f"{path} is not a Python module")
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module
    here = str(Path.cwd())
    added = here not in sys.path
    if added:
        sys.path.insert(0, here)
    try:
        return importlib.import_module(name)
    finally:
        if added and here in sys.path:
            sys.path.remove(here)


class _Encoders:
    """Marks :class:`PolicyStep` as wanting the wheel speeds from the loop (encoders).

    The wheel speed limit needs them.
    """

    measures_wheel_speeds = True


class PolicyStep:
    """The adapter :func:`~eeso.sim.external.run_external` drives: ``reset`` and ``step``.

    The scenario's ``[actuator]`` limits belong to the robot, not to the controller, so
    they bind the policy's torques as they bind the built-in methods': the loop's own
    :func:`eeso.sim.kernels.actuate` (speed, rate, then magnitude limit; one factor for
    both wheels) is applied to every torque the policy returns.
    """

    law = _Encoders()

    def __init__(
        self,
        policy: Callable[..., Any],
        where: str,
        scenario: Scenario,
        timeout: float | None = None,
    ) -> None:
        self.policy = policy
        self.where = where
        self.timeout = timeout
        act, robot = scenario.actuator, scenario.robot
        self.limit = _limit(act.torque_limit)
        self.max_step = _limit(act.torque_rate_limit) * scenario.sample_period
        self.speed_limit = _limit(act.wheel_speed_limit)
        self.r, self.R = float(robot.r), float(robot.R)
        self.prev = (0.0, 0.0)

    @override
    def reset(self, t0: float, measurement: Any, reference: Any = None) -> None:
        """Start over: zero previous torque; the policy's own ``reset`` if it has one."""
        self.prev = (0.0, 0.0)
        where = f"policy: {self.where}: looking up its reset"  # a property is user code too
        hook = call_user(getattr, where, self.policy, "reset", None, error=PolicyError)
        if callable(hook) and not isinstance(self.policy, type):
            self._call(hook, "reset", t0, measurement, reference)

    @override
    def step(
        self,
        t: float,
        measurement: Any,
        reference: Any = None,
        wheel_speeds: tuple[float, float] | None = None,
    ) -> tuple[float, float]:
        """The policy's torques at ``t``, bound by the scenario's actuator limits."""
        out = self._call(self.policy, "call", t, measurement, reference)
        tau = _torques(out)
        if tau is None:
            shown = clip_message(repr(out)) if len(repr(out)) < 10_000 else type(out).__name__
            raise PolicyError(
                f"policy: {self.where}: at t = {t:g} s it returned {shown}; expected two finite "
                "real wheel torques (tau_r, tau_l) [N m]"
            )
        v = w = 0.0
        speed_limit = math.inf
        if wheel_speeds is not None:  # back from wheel to body speeds for the shared kernel
            wr, wl = wheel_speeds
            v, w = 0.5 * self.r * (wr + wl), 0.5 * self.r * (wr - wl) / self.R
            speed_limit = self.speed_limit
        tr, tl = actuate(float(tau[0]), float(tau[1]), *self.prev, v, w, self.max_step,
                         self.limit, speed_limit, self.r, self.R)  # fmt: skip
        self.prev = (float(tr), float(tl))
        return self.prev

    def _call(self, fn: Callable[..., Any], what: str, t: float, pose: Any, ref: Any) -> Any:
        where = f"policy: {self.where}: its {what} at t = {t:g} s"
        args = (float(t), np.array(pose, dtype=float), np.array(ref, dtype=float))
        return call_user(fn, where, *args, timeout=self.timeout, error=PolicyError)


_NOT_REAL = (str, bytes, bool, np.bool_)


def _torques(out: Any) -> Any:
    """``out`` as two finite float torques, or None.

    Strings, complex and object values are refused rather than coerced
    (``np.asarray("1.5", dtype=float)`` would read a string).
    """
    if isinstance(out, list | tuple) and any(isinstance(v, _NOT_REAL) for v in out):
        return None  # NumPy would read (0.0, False) or (1, "2") as numbers
    try:
        tau = np.asarray(out)
    except Exception:  # an object NumPy cannot read  # noqa: BLE001
        return None
    if tau.dtype.kind not in "iuf" or tau.size != 2:
        return None
    tau = tau.astype(float).reshape(-1)
    return tau if np.all(np.isfinite(tau)) else None


def run_policy(scenario: Scenario, policy: Policy, case_id: str = "") -> Result:
    """Simulate ``scenario`` with the user's ``policy`` closing the loop (one case).

    Returns
    -------
    Result
        As :func:`~eeso.sim.external.run_external`: ``disturbance_estimate_rms_error`` is
        undefined (the policy reports no estimate).

    Examples
    --------
    >>> from eeso.scenario import load_scenario
    >>> sc = load_scenario(overrides={"simulation.duration": 1.0, "simulation.steady_state_from": 0.5})
    >>> res = run_policy(sc, Policy("zero", lambda t, pose, ref: (0.0, 0.0)))
    >>> res.metrics["max_torque"]
    0.0
    """
    where = f'{policy.name} on case "{case_id}"' if case_id else policy.name
    with time_limits(policy.timeout):
        step = PolicyStep(policy.fresh(where), where, scenario, policy.timeout)
        return run_external(scenario, step)


def _limit(value: float | None) -> float:
    return math.inf if value is None else float(value)


__all__ = ["DEFAULT_TIMEOUT", "Policy", "PolicyError", "PolicyStep", "load_policy", "run_policy"]
