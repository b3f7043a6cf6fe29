"""The MuJoCo plant: model built from [robot], open-loop physics, closed loop, refusals."""

from __future__ import annotations

import json
import math

import mujoco
import numpy as np
import pytest
from click.testing import CliRunner

import eeso
from eeso.cli import cli
from eeso.plants import check_plant
from eeso.plants.mujoco import (
    MujocoOptions,
    build_model,
    read_state,
    set_state,
    simulate_mujoco,
)

# the paper scenario with a wheel torque limit the tyres can transmit (docs/mujoco.md)
PAPER = {"simulation.duration": 8.0, "actuator.torque_limit": 3.0}


def _yaw_inertia_by_hand(model: mujoco.MjModel, data: mujoco.MjData) -> float:
    """Sum over bodies of their own I_zz (rotated to the world) + m d^2 about the chassis origin."""
    total = 0.0
    origin = data.xpos[1]
    for b in range(1, model.nbody):
        rot = data.ximat[b].reshape(3, 3)
        inertia = rot @ np.diag(model.body_inertia[b]) @ rot.T
        d = data.xipos[b] - origin
        total += inertia[2, 2] + model.body_mass[b] * (d[0] ** 2 + d[1] ** 2)
    return float(total)


@pytest.mark.parametrize(
    "robot",
    [
        {},  # the paper scenario's m = 10, j = 0.5, r = 0.05, R = 0.25
        {"robot.m": 20.0, "robot.j": 1.2, "robot.r": 0.1, "robot.R": 0.3},
    ],
)
def test_mass_and_yaw_inertia_match_the_scenario(robot: dict[str, float]) -> None:
    sc = eeso.load_scenario(overrides=robot)
    model = build_model(sc)
    data = mujoco.MjData(model)
    set_state(model, data, 0.0, 0.0, 0.3, 0.0, 0.0)
    chassis = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "chassis")
    # tolerance: 1e-9 relative (the split is exact; MuJoCo stores the values as given)
    assert mujoco.mj_getTotalmass(model) == pytest.approx(sc.robot.m, rel=1e-9)
    assert model.body_subtreemass[chassis] == pytest.approx(sc.robot.m, rel=1e-9)
    np.testing.assert_allclose(data.subtree_com[chassis][:2], 0.0, atol=1e-12)  # CoM on the axle
    assert _yaw_inertia_by_hand(model, data) == pytest.approx(sc.robot.j, rel=1e-9)
    # MuJoCo's composite rigid-body inertia of the chassis subtree, about its CoM
    assert data.crb[chassis][2] == pytest.approx(sc.robot.j, rel=1e-9)
    assert data.crb[chassis][9] == pytest.approx(sc.robot.m, rel=1e-9)
    # wheel radius and half track from [robot]
    right = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "right_tyre")
    left = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "left_wheel")
    assert model.geom_size[right][0] == sc.robot.r
    assert model.body_pos[left][1] == sc.robot.R


def test_equal_torques_drive_straight_ahead() -> None:
    sc = eeso.load_scenario()
    model = build_model(sc)
    data = mujoco.MjData(model)
    phi0 = 0.7
    set_state(model, data, 1.0, 2.0, phi0, 0.0, 0.0)
    tau, t_end = 0.2, 1.0
    data.ctrl[:] = (tau, tau)
    for _ in range(int(round(t_end / model.opt.timestep))):
        mujoco.mj_step(model, data)
    x, y, phi, v, w = read_state(data)
    dist = math.hypot(x - 1.0, y - 2.0)
    # straight along the initial heading: no turn, no sideways drift
    assert abs(phi - phi0) < 1e-6 and abs(w) < 1e-6
    assert abs(math.atan2(y - 2.0, x - 1.0) - phi0) < 1e-6
    # v' = 2 tau / (r m_eff), m_eff = m + 2 I_w / r^2 (wheel spin inertia, 0.25 kg wheels)
    m_eff = sc.robot.m + 2 * (0.5 * 0.25 * sc.robot.r**2) / sc.robot.r**2
    a = 2 * tau / (sc.robot.r * m_eff)
    assert v == pytest.approx(a * t_end, rel=0.01)
    assert dist == pytest.approx(0.5 * a * t_end**2, rel=0.01)


def test_differential_torque_turns_counterclockwise() -> None:
    """tau_r > tau_l turns left (w > 0) as in the model, w' = R (tau_r - tau_l) / (j_eff r)."""
    sc = eeso.load_scenario()
    model = build_model(sc)
    data = mujoco.MjData(model)
    set_state(model, data, 0.0, 0.0, 0.0, 0.0, 0.0)
    data.ctrl[:] = (0.1, -0.1)
    for _ in range(500):
        mujoco.mj_step(model, data)
    _, _, _, v, w = read_state(data)
    r, R = sc.robot.r, sc.robot.R
    j_eff = sc.robot.j + 2 * (0.5 * 0.25 * r**2) * R**2 / r**2
    assert abs(v) < 1e-9
    assert w == pytest.approx(R * 0.2 / (j_eff * r) * 0.5, rel=0.01)


@pytest.mark.slow
def test_paper_scenario_converges_and_eeso_beats_eso() -> None:
    sc = eeso.load_scenario(overrides=PAPER)
    res = simulate_mujoco(sc, controller="eeso")
    eso = simulate_mujoco(sc, controller="eso")
    m = res.metrics
    assert not m["diverged"]
    assert res.t.shape == (8001,)
    assert m["rms_error"] < 5e-3 and m["final_error"] < 5e-3
    assert m["max_torque"] <= 3.0
    assert m["rms_error"] < eso.metrics["rms_error"]
    # same metric definitions as the built-in plant: recompute one from the series
    steady = res.t >= sc.simulation.steady_state_from - 1e-12
    e = np.hypot(res.error[:, 0], res.error[:, 1])
    assert m["rms_error"] == pytest.approx(float(np.sqrt(np.mean(e[steady] ** 2))), rel=1e-12)
    # the ideal model gives nearly the same steady error for the EESO (within 5 %)
    ideal = eeso.simulate(sc, controller="eeso", backend="numpy").metrics["rms_error"]
    assert m["rms_error"] == pytest.approx(ideal, rel=0.05)


def test_plant_options_refused_by_name() -> None:
    with pytest.raises(ValueError, match=r"plant\.grip: unknown MuJoCo option"):
        MujocoOptions.from_mapping({"grip": 1.0})
    with pytest.raises(ValueError, match=r"plant\.friction"):
        MujocoOptions(friction=0.0)
    with pytest.raises(ValueError, match=r"plant\.integrator"):
        MujocoOptions(integrator="leapfrog")
    with pytest.raises(ValueError, match=r"plant\.wheel_mass"):
        build_model(eeso.load_scenario(), {"wheel_mass": 5.0})
    with pytest.raises(
        ValueError, match=r"plant.type must be one of \['ideal', 'motor', 'mujoco'\]"
    ):
        check_plant("gazebo")
    with pytest.raises(ValueError, match=r"controller\.type"):
        simulate_mujoco(eeso.load_scenario(), controller="ideal")


def test_cli_refuses_unknown_plant_and_mujoco_options_on_ideal(tmp_path) -> None:  # type: ignore[no-untyped-def]
    runner = CliRunner()
    res = runner.invoke(cli, ["run", "--plant", "gazebo"])
    assert res.exit_code == 2 and "--plant" in res.output
    out = tmp_path / "o"
    res = runner.invoke(cli, ["run", "--friction", "1.0", "--out", str(out)])
    assert res.exit_code == 2 and "plant.friction" in res.output and "'mujoco'" in res.output
    assert not out.exists()
    res = runner.invoke(cli, ["run", "--set", "plant.friction=1.0"])
    assert res.exit_code == 2 and "plant.friction" in res.output
    res = runner.invoke(cli, ["run", "--plant", "mujoco", "--backend", "numpy"])
    assert res.exit_code == 2 and "backend" in res.output
    res = runner.invoke(cli, ["run", "--plant", "mujoco", "--wheel-mass", "-1", "--out", str(out)])
    assert res.exit_code == 2 and "plant.wheel_mass" in res.output
    assert not out.exists()


def test_cli_runs_on_mujoco(tmp_path) -> None:  # type: ignore[no-untyped-def]
    sets = ["simulation.duration=1.0", "simulation.steady_state_from=0.5"]
    args = ["run", "--plant", "mujoco", "--friction", "1.5", "--json", "--out", str(tmp_path)]
    for s in [*sets, "actuator.torque_limit=3.0"]:
        args += ["--set", s]
    res = CliRunner().invoke(cli, args)
    assert res.exit_code == 0, res.output
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics.pop("provenance")["backend_resolved"]  # the rest: the metrics themselves
    assert metrics.pop("linearised_decay_rate") is None  # the linearised loop is the ideal plant's
    sc = eeso.load_scenario(
        overrides={
            "simulation.duration": 1.0,
            "simulation.steady_state_from": 0.5,
            "actuator.torque_limit": 3.0,
        }
    )
    direct = simulate_mujoco(sc, options={"friction": 1.5})
    assert metrics == json.loads(direct.metrics_json())  # deterministic, same numbers
    assert (tmp_path / "series.csv").read_text().count("\n") == 1002  # header + 1001 samples
