"""The compiled per-sample helpers of the MuJoCo loop (:func:`eeso.plants.mujoco.simulate_mujoco`).

Everything a sample does besides calling MuJoCo, the controller sample (with the input load
and the record copy of every shell, :func:`eeso.sim.compiled.load_one`) and BLAS: the
torques, the disturbance force, the chassis rotation, the heading acceleration and the
state read. Each is the Python function it
replaces written with the same operations in the same order, so the results are the same to
the last bit (``tests/test_mujoco_shell.py``); :func:`compiled_helpers` compiles them with
Numba on first use (cached on disk).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from eeso._rows import S_TAU, W_S, W_SLIP


def _push_py(Wv, ctrl, step, xmat, xfrc, chassis, f, tw):  # type: ignore[no-untyped-def]
    """After the controller sample: the torques and the disturbance force.

    The held torques times the slip factors (both in the work array column ``Wv``) into
    ``ctrl`` and, if MuJoCo is to ``step``, the force ``f`` along the heading and the
    torque ``tw`` about the vertical onto the chassis.
    """
    ctrl[0] = Wv[W_S + S_TAU] * Wv[W_SLIP]
    ctrl[1] = Wv[W_S + S_TAU + 1] * Wv[W_SLIP + 1]
    if step:
        _force_py(xmat, xfrc, chassis, f, tw)


def _force_py(xmat, xfrc, chassis, f, tw):  # type: ignore[no-untyped-def]
    """The force ``f`` along the chassis heading and the torque ``tw`` about the vertical."""
    heading = math.atan2(xmat[chassis, 3], xmat[chassis, 0])
    xfrc[chassis, 0], xfrc[chassis, 1], xfrc[chassis, 2] = (
        f * math.cos(heading),
        f * math.sin(heading),
        0.0,
    )
    xfrc[chassis, 3], xfrc[chassis, 4], xfrc[chassis, 5] = 0.0, 0.0, tw


def _rotation_py(qpos, qacc, out, qa):  # type: ignore[no-untyped-def]
    """:func:`eeso.plants.mujoco._rotation` of the free joint's quaternion ``qpos[3:7]`` into ``out``.

    The chassis' acceleration ``qacc[0:2]`` goes into ``qa`` (for :func:`_acceleration_py`).
    """
    qa[0], qa[1] = qacc[0], qacc[1]
    w, x, y, z = qpos[3], qpos[4], qpos[5], qpos[6]
    out[0, 0] = 1 - 2 * (y * y + z * z)
    out[0, 1] = 2 * (x * y - w * z)
    out[0, 2] = 2 * (x * z + w * y)
    out[1, 0] = 2 * (x * y + w * z)
    out[1, 1] = 1 - 2 * (x * x + z * z)
    out[1, 2] = 2 * (y * z - w * x)
    out[2, 0] = 2 * (x * z - w * y)
    out[2, 1] = 2 * (y * z + w * x)
    out[2, 2] = 1 - 2 * (x * x + y * y)


def _acceleration_py(qa, alpha, st, l, acc, k):  # type: ignore[no-untyped-def]
    """:func:`eeso.plants.mujoco._heading_acceleration` into ``acc[k]``.

    ``qa`` is the chassis' acceleration in x and y, ``alpha`` its yaw acceleration, ``st``
    the state at the sample.
    """
    phi, w = st[2], st[4]
    c, s = math.cos(phi), math.sin(phi)
    acc[k, 0] = qa[0] + l * (-s * alpha - c * w * w)
    acc[k, 1] = qa[1] + l * (c * alpha - s * w * w)


def _state_py(qpos, qvel, rot, wz, st):  # type: ignore[no-untyped-def]
    """:func:`eeso.plants.mujoco.read_state` into ``st`` (unwrapped near ``st[2]``; ``wz``: the world yaw rate).

    Returns 0, 1 when a value is not finite, or 2 (``st`` untouched) when the heading change
    is half a turn to the last bit, a tie that :func:`~eeso.plants.mujoco.read_state` rounds instead.
    """
    yaw = math.atan2(rot[1, 0], rot[0, 0])
    two_pi = 2.0 * math.pi
    turn = np.fmod(yaw - st[2], two_pi)  # math.remainder from the exact fmod
    if turn > 0.5 * two_pi:
        turn -= two_pi
    elif turn < -0.5 * two_pi:
        turn += two_pi
    elif turn == 0.5 * two_pi or turn == -0.5 * two_pi:
        return 2
    yaw = st[2] + turn
    st[0], st[1], st[2] = qpos[0], qpos[1], yaw
    st[3], st[4] = qvel[0] * math.cos(yaw) + qvel[1] * math.sin(yaw), wz
    for q in range(5):
        if not np.isfinite(st[q]):
            return 1
    return 0


def _finish_py(qpos, qvel, rot, wz, qa, alpha, st, l, acc, k):  # type: ignore[no-untyped-def]
    """:func:`_acceleration_py` then :func:`_state_py`: the end of a sample, in one call."""
    _acceleration_py(qa, alpha, st, l, acc, k)
    return _state_py(qpos, qvel, rot, wz, st)


_JIT: dict[str, Any] = {}


def compiled_helpers() -> dict[str, Any]:
    """The helpers above compiled by Numba (cached on disk), by name without ``_py``.

    They are the per-sample work of :func:`eeso.plants.mujoco.simulate_mujoco` but MuJoCo's and BLAS's calls.
    """
    if not _JIT:
        import numba

        jit = numba.njit(cache=True)
        for f in (_force_py, _acceleration_py, _state_py, _push_py, _rotation_py,
                  _finish_py):  # fmt: skip
            globals()[f.__name__] = _JIT[f.__name__[1:-3]] = jit(f)  # callees first
    return _JIT


__all__ = ["compiled_helpers"]
