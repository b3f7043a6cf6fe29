"""The MuJoCo loop's compiled per-sample helpers give the bits of the Python functions they
replace (read_state, _rotation, _heading_acceleration, math.remainder)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("mujoco")
pytest.importorskip("numba")

from eeso.plants import mujoco as M  # noqa: E402
from eeso.plants.mujoco_kernels import compiled_helpers  # noqa: E402


def _cases(n: int = 3000) -> list[SimpleNamespace]:
    rng = np.random.default_rng(11)
    out = []
    for i in range(n):
        q = rng.standard_normal(4)
        q /= np.linalg.norm(q)
        qpos = np.concatenate([rng.standard_normal(3), q, rng.standard_normal(2)])
        out.append(
            SimpleNamespace(
                qpos=qpos, qvel=rng.standard_normal(8), qacc=rng.standard_normal(8),
                phi_prev=float(rng.standard_normal() * (3.0 if i % 2 else 300.0)),
            )
        )  # fmt: skip
    return out


def test_rotation_and_state_match_read_state() -> None:
    jit = compiled_helpers()
    rot, qa = np.empty((3, 3)), np.empty(2)
    for d in _cases():
        jit["rotation"](d.qpos, d.qacc, rot, qa)
        assert qa.tolist() == d.qacc[:2].tolist()
        ref_rot = M._rotation(d.qpos[3:7])
        assert np.array_equal(rot, ref_rot)
        st = np.array([0.0, 0.0, d.phi_prev, 0.0, 0.0])
        status = jit["state"](d.qpos, d.qvel, rot, rot.dot(d.qvel[3:6])[2], st)
        assert status == 0
        assert st.tolist() == list(M.read_state(d, d.phi_prev))  # bit for bit


def test_heading_acceleration_matches() -> None:
    jit = compiled_helpers()
    rot, qa, acc = np.empty((3, 3)), np.empty(2), np.empty((3, 2))
    for d in _cases(500):
        jit["rotation"](d.qpos, d.qacc, rot, qa)
        st = np.array([0.0, 0.0, d.phi_prev, 0.0, 0.7])
        jit["acceleration"](qa, rot.dot(d.qacc[3:6])[2], st, 0.15, acc, 1)
        assert tuple(acc[1]) == M._heading_acceleration(d, d.phi_prev, 0.7, 0.15)


def test_half_turn_tie_is_left_to_math_remainder() -> None:
    # a heading change of exactly pi (to the last bit): remainder rounds the tie to even
    jit = compiled_helpers()
    rot = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])  # yaw 0
    st = np.array([1.0, 2.0, math.pi, 0.5, 0.5])
    d = SimpleNamespace(qpos=np.zeros(9), qvel=np.zeros(8))
    assert jit["state"](d.qpos, d.qvel, rot, 0.0, st) == 2
    assert st.tolist() == [1.0, 2.0, math.pi, 0.5, 0.5]  # untouched
    st[:] = M.read_state(d, math.pi, rot)
    assert st[2] == math.pi + math.remainder(-math.pi, 2.0 * math.pi)
