"""A plant registered after ``import eeso``: its ``[plant]`` keys load, validate and reach it.

The plug-in below, written as a user outside the package would, registers two loop plants
whose wheels deliver ``k`` times the torque the controller holds, ``k`` a parameter:
``scaled-late`` reads it from the key ``plant.torque_gain`` (default 1), ``scaled-late-15``
has the default 1.5 (the value passed directly, with no key written). The same module is
imported here and by ``eeso --import`` in a process of its own.

Scaling both torques by ``k`` is the paper's robot with mass ``m / k`` and inertia ``j / k``
(``v' = (tau_r + tau_l) / (m r) + d_v``, ``w' = R (tau_r - tau_l) / (j r) + d_w``): the
built-in ideal plant with those parameters, and the controller's nominal model left at
``m, j``, is the independent reference.
"""

from __future__ import annotations

import importlib.util
import json
import os
import pickle
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

import eeso
from eeso.plants import PLANTS
from eeso.scenario import ScenarioError
from eeso.scenario import schema as S

PLUGIN = '''
import eeso
from eeso._rows import P_ROBOT, S_TAU, W_D, W_P, W_S, W_SLIP
from eeso.observers.family import Param
from eeso.plants import LoopPlant, PlantKind, register_plant
from eeso.plants.base import plant_param
from eeso.plants.rigid import rk4_step


@eeso.jitable
def scaled_step(W, i, h):
    """One RK4 step of the robot whose wheels deliver k times the held torque."""
    p, s, k = W_P + P_ROBOT, W_S, plant_param(W, i, 0)
    x, y, phi, v, w = rk4_step(
        (W[s, i], W[s + 1, i], W[s + 2, i], W[s + 3, i], W[s + 4, i]),
        (k * W[s + S_TAU, i] * W[W_SLIP, i], k * W[s + S_TAU + 1, i] * W[W_SLIP + 1, i]),
        (W[W_D, i], W[W_D + 1, i], W[W_D + 2, i]), (W[W_D + 3, i], W[W_D + 4, i], W[W_D + 5, i]),
        h, (W[p, i], W[p + 1, i], W[p + 2, i], W[p + 3, i]),
    )
    W[s, i] = x
    W[s + 1, i] = y
    W[s + 2, i] = phi
    W[s + 3, i] = v
    W[s + 4, i] = w


@eeso.jitable
def scaled_torque(W, i):
    """What the wheels get: k times the held torque."""
    k = plant_param(W, i, 0)
    return k * W[W_S + S_TAU, i], k * W[W_S + S_TAU + 1, i]


def gain(default):
    return Param("plant.torque_gain", default, "", 0.0, 2.0, doc="torque gain k of the drives")


for name, default in (("scaled-late", 1.0), ("scaled-late-15", 1.5)):
    member = LoopPlant(name, scaled_step, scaled_torque, (), (gain(default),))
    register_plant(PlantKind(name, "eeso.sim:simulate", "torques times k", backends=True,
                             member=member))
'''
SHORT = {"simulation.duration": 3.0, "simulation.steady_state_from": 1.0}
TOML = """
[simulation]
duration = 3.0
steady_state_from = 1.0

[plant]
type = "scaled-late"
torque_gain = 1.5
"""


@pytest.fixture(scope="module")
def plugin(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """The plug-in's folder; the module imported here after ``import eeso``."""
    folder = tmp_path_factory.mktemp("plug")
    (folder / "eeso_scaled_late.py").write_text(PLUGIN)
    spec = importlib.util.spec_from_file_location(
        "eeso_scaled_late", folder / "eeso_scaled_late.py"
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["eeso_scaled_late"] = module  # as an import would (cloudpickle carries it by value)
    spec.loader.exec_module(module)
    yield folder
    for name in ("scaled-late", "scaled-late-15"):
        PLANTS.pop(name, None)
    sys.modules.pop("eeso_scaled_late", None)


def _reference(k: float) -> eeso.Result:
    """The ideal plant with ``m / k``, ``j / k``; the controller's model the robot's ``m, j``."""
    robot = eeso.load_scenario().robot
    return eeso.simulate(eeso.load_scenario(overrides={
        **SHORT, "robot.m": robot.m / k, "robot.j": robot.j / k,
        "controller.model.m": robot.m, "controller.model.j": robot.j,
    }), backend="numpy")  # fmt: skip


def test_its_keys_load_from_a_file_and_reach_the_plant(plugin: Path) -> None:
    path = plugin / "scaled.toml"
    path.write_text(TOML)
    sc = eeso.load_scenario(path)
    assert sc.plant.torque_gain == 1.5  # type: ignore[attr-defined]
    assert sc.plant.settings() == {"plant.torque_gain": 1.5}
    got = eeso.simulate(sc, backend="numpy")
    # the value as written directly (the other plant's default): the same run, bit for bit
    direct = eeso.simulate(eeso.load_scenario(overrides={**SHORT, "plant.type": "scaled-late-15"}),
                           backend="numpy")  # fmt: skip
    np.testing.assert_array_equal(got.state, direct.state)
    assert got.metrics == direct.metrics
    # the independent route: the ideal plant with m / k, j / k
    ref = _reference(1.5)
    np.testing.assert_allclose(got.state, ref.state, rtol=0, atol=1e-9)
    assert got.metrics["rms_error"] == pytest.approx(ref.metrics["rms_error"], rel=1e-9)
    # the key matters: its default (k = 1) is another run, the ideal plant's
    plain = eeso.simulate(eeso.with_overrides(sc, {"plant.torque_gain": None}), backend="numpy")
    assert np.abs(plain.state - got.state).max() > 1e-3
    ideal = eeso.simulate(eeso.load_scenario(overrides=SHORT), backend="numpy")
    np.testing.assert_allclose(plain.state, ideal.state, rtol=0, atol=1e-12)


def test_a_batch_varies_it(plugin: Path) -> None:
    sc = eeso.load_scenario(overrides={**SHORT, "plant.type": "scaled-late"})
    batch = eeso.simulate_batch(sc, vary={"plant.torque_gain": [1.5, 0.8]}, backend="numpy",
                                keep="metrics")  # fmt: skip
    for row, k in enumerate((1.5, 0.8)):
        alone = eeso.simulate(eeso.with_overrides(sc, {"plant.torque_gain": k}), backend="numpy")
        assert batch["rms_error"].iloc[row] == alone.metrics["rms_error"]
        assert alone.metrics["rms_error"] == pytest.approx(_reference(k).metrics["rms_error"],
                                                           rel=1e-9)  # fmt: skip


def test_a_bad_value_is_refused_naming_the_key(plugin: Path) -> None:
    with pytest.raises(ScenarioError) as err:
        eeso.load_scenario(overrides={"plant.type": "scaled-late", "plant.torque_gain": 5.0})
    (line,) = str(err.value).splitlines()[1:]
    assert line.strip().startswith("plant.torque_gain:") and "(0, 2]" in line and "5.0" in line
    with pytest.raises(ScenarioError, match="plant.torque_gain: only for plant.type"):
        eeso.load_scenario(overrides={"plant.torque_gain": 1.5})  # the ideal plant's scenario


def test_the_schema_is_rebuilt_only_when_the_registries_change(
    plugin: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    eeso.load_scenario()  # the sections follow the plug-in's plants (whichever test ran first)
    rebuilt = []
    original = S._rebuild

    def counted() -> None:
        rebuilt.append(1)
        original()

    monkeypatch.setattr(S, "_rebuild", counted)
    keys = {"plant.type": "scaled-late", "plant.torque_gain": 1.2}
    for _ in range(3):
        assert eeso.load_scenario(overrides=keys).plant.model_dump()["torque_gain"] == 1.2
    assert rebuilt == []  # the plug-in's keys are in; nothing changed since
    kind = PLANTS.pop("scaled-late")
    try:
        with pytest.raises(ScenarioError, match="plant.type must be one of"):
            eeso.load_scenario(overrides=keys)
        with pytest.raises(
            ScenarioError, match="plant.torque_gain: only for plant.type = 'scaled-late-15'"
        ):
            eeso.load_scenario(overrides={"plant.torque_gain": 1.2})
        assert rebuilt == [1]  # one plant fewer; the other still reads the key
    finally:
        PLANTS["scaled-late"] = kind
    assert eeso.load_scenario(overrides=keys).plant.model_dump()["torque_gain"] == 1.2


def test_a_load_on_another_thread_waits_for_a_rebuild(
    plugin: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """While one thread rebuilds the sections, a load on another sees them whole, not half-built."""
    from eeso.observers.family import Param
    from eeso.plants import LoopPlant, PlantKind, register_plant

    started = threading.Event()
    original = S._rebuild

    def slow() -> None:
        started.set()
        time.sleep(0.3)  # the other thread's load arrives meanwhile
        original()

    monkeypatch.setattr(S, "_rebuild", slow)
    plug = sys.modules["eeso_scaled_late"]
    gain = Param("plant.thread_gain", 1.0, "", 0.0, 2.0, doc="torque gain k of the drives")
    member = LoopPlant("scaled-thread", plug.scaled_step, plug.scaled_torque, (), (gain,))
    register_plant(PlantKind("scaled-thread", "eeso.sim:simulate", "torques times k",
                             backends=True, member=member))  # fmt: skip
    keys = {"plant.type": "scaled-thread", "plant.thread_gain": 1.2}
    got: list[object] = []

    def other() -> None:
        started.wait(5)
        try:
            got.append(eeso.load_scenario(overrides=keys).plant.model_dump()["thread_gain"])
        except ScenarioError as err:
            got.append(err)

    thread = threading.Thread(target=other)
    thread.start()
    try:
        assert eeso.load_scenario(overrides=keys).plant.model_dump()["thread_gain"] == 1.2
    finally:
        thread.join()
        PLANTS.pop("scaled-thread")
    assert got == [1.2]
    eeso.load_scenario()  # the sections without it again


def test_every_way_in_and_out_of_a_scenario_knows_its_keys(plugin: Path) -> None:
    """From a mapping, from JSON and to JSON, right after a plant with a new key is registered."""
    from eeso.observers.family import Param
    from eeso.plants import LoopPlant, PlantKind, register_plant

    plug = sys.modules["eeso_scaled_late"]
    gain = Param("plant.json_gain", 1.0, "", 0.0, 2.0, doc="torque gain k of the drives")
    member = LoopPlant("scaled-json", plug.scaled_step, plug.scaled_torque, (), (gain,))
    register_plant(PlantKind("scaled-json", "eeso.sim:simulate", "torques times k",
                             backends=True, member=member))  # fmt: skip
    try:
        sc = eeso.Scenario.model_validate({"plant": {"type": "scaled-json", "json_gain": 1.5}})
        assert sc.plant.settings() == {"plant.json_gain": 1.5}
        text = sc.model_dump_json()
        assert '"json_gain":1.5' in text
        again = eeso.Scenario.model_validate_json(text)
        assert again.plant.settings() == {"plant.json_gain": 1.5}
    finally:
        PLANTS.pop("scaled-json")
    with pytest.raises(ValueError, match="json_gain"):
        eeso.Scenario.model_validate_json(text)  # gone with its plant


def test_process_workers_keep_its_key(plugin: Path, tmp_path: Path) -> None:
    """A sweep on worker processes, which register the plant only after they unpickled the
    scenario holding its key: every run has the value it was given."""
    pytest.importorskip("distributed")
    from eeso.sweep import build_sweep, load_results, run_sweep

    sc = eeso.load_scenario(overrides={**SHORT, "plant.type": "scaled-late"})
    sweep = build_sweep(sc, grid={"plant.torque_gain": [1.5, 0.8]}, controllers=("eeso",))
    run_sweep(sweep, tmp_path / "sweep", workers=1, backend="numpy", processes=True)
    got = load_results(tmp_path / "sweep").sort_values("run_id")["rms_error"].tolist()
    here = eeso.simulate_batch(sc, vary={"plant.torque_gain": [1.5, 0.8]}, backend="numpy")
    assert got == here["rms_error"].tolist()
    assert got[0] != got[1]


def test_a_scenario_unpickled_before_its_plant_is_registered_keeps_its_key(
    plugin: Path, tmp_path: Path
) -> None:
    """As on a worker process that gets a task before the members it carries are registered:
    the first use after registering (a dump, new overrides) sees the key."""
    sc = eeso.load_scenario(
        overrides={**SHORT, "plant.type": "scaled-late", "plant.torque_gain": 1.5}
    )
    (tmp_path / "sc.pkl").write_bytes(pickle.dumps(sc))
    code = (
        "import pickle, sys, eeso\n"
        "sc = pickle.loads(open(sys.argv[1], 'rb').read())\n"
        "import eeso_scaled_late\n"
        "again = eeso.with_overrides(sc, {'controller.kp': 90.0})\n"
        "print(again.plant.settings()['plant.torque_gain'], sc.model_dump()['plant']['torque_gain'])\n"
    )
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(plugin), *sys.path])}
    out = subprocess.run([sys.executable, "-c", code, str(tmp_path / "sc.pkl")], cwd=plugin,
                         capture_output=True, text=True, env=env, check=False)  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["1.5", "1.5"]


def _eeso(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "eeso", *args], capture_output=True, text=True,
                          cwd=cwd, env=dict(os.environ), check=False)  # fmt: skip


def test_the_command_line_sets_it(plugin: Path) -> None:
    short = ["--set", "simulation.duration=3.0", "--set", "simulation.steady_state_from=1.0",
             "--backend", "numpy", "--json"]  # fmt: skip
    run = _eeso("--import", "eeso_scaled_late.py", "run", "--set", "plant.type=scaled-late",
                "--set", "plant.torque_gain=1.5", *short, cwd=plugin)  # fmt: skip
    assert run.returncode == 0, run.stderr
    here = eeso.simulate(
        eeso.load_scenario(
            overrides={**SHORT, "plant.type": "scaled-late", "plant.torque_gain": 1.5}
        ),
        backend="numpy",
    )
    assert json.loads(run.stdout)["rms_error"] == here.metrics["rms_error"]
    (plugin / "cli.toml").write_text(TOML)
    from_file = _eeso("--import", "eeso_scaled_late.py", "run", "cli.toml", "--backend", "numpy",
                      "--json", cwd=plugin)  # fmt: skip
    assert from_file.returncode == 0, from_file.stderr
    assert json.loads(from_file.stdout)["rms_error"] == here.metrics["rms_error"]
    bad = _eeso("--import", "eeso_scaled_late.py", "run", "--set", "plant.type=scaled-late",
                "--set", "plant.torque_gain=5", *short, cwd=plugin)  # fmt: skip
    assert bad.returncode == 2
    assert "plant.torque_gain" in bad.stderr and "(0, 2]" in bad.stderr
    assert "Traceback" not in bad.stderr


def test_a_method_registered_after_import_adds_its_keys() -> None:
    """A law reading keys of a ``[controller.late_test]`` section no built-in member has:
    the PID law under other key names, so its run must be ``pid``'s with the same values."""
    from eeso.controllers import CONTROLLERS, Law, get_controller
    from eeso.controllers.family import param_rows
    from eeso.observers.family import Param

    pid = get_controller("pid")
    keys = (
        Param("controller.late_test.ki", 200.0, "1/s^3", 0.0, 1e9, False, doc="k_i"),
        Param("controller.late_test.filter", 0.01, "s", 0.0, 10.0, False, doc="T_f"),
    )
    law = Law("pid-late-test", pid.law.control, pid.law.start, pid.law.after,
              lambda settings: param_rows(settings, keys), keys, n_states=pid.law.n_states)  # fmt: skip
    eeso.register_method(eeso.Method("pid-late-test", None, 1.0, law, linear=False))
    try:
        mine = eeso.load_scenario(overrides={**SHORT, "controller.type": "pid-late-test",
                                             "controller.late_test.ki": 150.0,
                                             "controller.late_test.filter": 0.02})  # fmt: skip
        assert mine.controller.model_dump()["late_test"]["ki"] == 150.0
        theirs = eeso.load_scenario(overrides={**SHORT, "controller.type": "pid",
                                               "controller.ki": 150.0,
                                               "controller.derivative_filter": 0.02})  # fmt: skip
        a, b = (eeso.simulate(sc, backend="numpy") for sc in (mine, theirs))
        np.testing.assert_array_equal(a.state, b.state)
        assert a.metrics == b.metrics
        with pytest.raises(ScenarioError, match=r"controller.late_test.filter: .*\[0, 10\]"):
            eeso.with_overrides(mine, {"controller.late_test.filter": 11.0})
    finally:
        CONTROLLERS.pop("pid-late-test")
    with pytest.raises(ScenarioError, match="controller.late_test: unknown key"):
        eeso.load_scenario(overrides={"controller.late_test.ki": 150.0})
