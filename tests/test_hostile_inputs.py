"""Hostile input, round four (issue 39): files that are not files, the suite file, the user's
policy and registered members, outputs that cannot be written, pickling, up-front limits.

Every case ends in one clear line with the documented exit status (2 bad input, 1 an output
that cannot be written), with no traceback, no hang and nothing left in ``--out``.
"""

from __future__ import annotations

import errno
import os
import pickle
import subprocess
import sys
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from click.testing import CliRunner

import eeso
from eeso.cli import cli
from eeso.scenario import ScenarioError, load_scenario

TINY = {"simulation.duration": 0.2, "simulation.steady_state_from": 0.1}
TINY_SETS = [w for k, v in TINY.items() for w in ("--set", f"{k}={v}")]
DEEP = "x = " + "[" * 50_000 + "]" * 50_000 + "\n"

SUITE_HEAD = '[suite]\nname = "t"\nversion = "1"\n'
CASE = '[[case]]\nid = "a"\nfamily = "f"\ndescription = "d"\n'
TINY_OVERRIDES = (
    'overrides = { "simulation.duration" = 0.2, "simulation.steady_state_from" = 0.1 }\n'
)


def invoke(*args: str, **env: str) -> Any:
    return CliRunner().invoke(cli, list(args), env=env or None)


def one_line_error(r: Any, status: int) -> str:
    """The result exited ``status`` through eeso's own handling with one ``error:`` line
    (an invalid scenario adds one indented line per refused key)."""
    assert r.exit_code == status, r.output
    assert isinstance(r.exception, SystemExit), repr(r.exception)  # not a raw traceback
    lines = r.stderr.strip().splitlines()
    assert lines[0].startswith("error: ") and all(x.startswith("  ") for x in lines[1:]), r.stderr
    assert len(lines) == 1 or lines[0] == "error: invalid scenario:", r.stderr
    return str(r.stderr.strip())


@pytest.fixture
def fifo(tmp_path: Path) -> Path:
    path = tmp_path / "pipe.toml"
    os.mkfifo(path)
    return path


# --- one reader: regular files only, a size cap, bounded nesting, decoding errors named -------


def test_the_reader_refuses_devices_pipes_and_folders_without_reading(
    tmp_path: Path, fifo: Path
) -> None:
    from eeso._io import InputError, read_input

    with pytest.raises(InputError, match=r"/dev/zero is not a regular file \(a character device\)"):
        read_input("/dev/zero", "scenario file")
    with pytest.raises(InputError, match=r"is not a regular file \(a named pipe\)"):
        read_input(fifo, "scenario file")  # would block forever waiting for a writer
    with pytest.raises(InputError, match="is a directory"):
        read_input(tmp_path, "suite file")
    with pytest.raises(ScenarioError, match="not a regular file"):
        load_scenario("/dev/zero")
    csv = tmp_path / "ref.toml"
    csv.write_text(f'[reference]\ntype = "csv"\npath = "{fifo.name}"\n')
    with pytest.raises(ScenarioError, match=r"reference.path: .*a named pipe"):
        load_scenario(csv)


def test_a_named_pipe_as_scenario_ends_at_once_in_the_installed_command(fifo: Path) -> None:
    r = subprocess.run([sys.executable, "-m", "eeso", "run", str(fifo)], capture_output=True,
                       text=True, timeout=120)  # fmt: skip
    assert r.returncode == 2 and "named pipe" in r.stderr and "Traceback" not in r.stderr


def test_files_above_the_size_cap_are_refused_before_parsing(tmp_path: Path) -> None:
    cap = 16 * 2**20  # eeso._io.MAX_TOML_BYTES
    big = tmp_path / "big.toml"
    big.write_bytes(b"[robot]\nl = 0.8\n" + b"#" * cap)
    with pytest.raises(ScenarioError, match=r"larger than the 16 MiB eeso reads"):
        load_scenario(big)


@pytest.mark.parametrize("command", ["run", "sweep", "bench"])
def test_deep_nesting_is_one_line_exit_2_for_every_loader(tmp_path: Path, command: str) -> None:
    deep = tmp_path / "deep.toml"
    deep.write_text(DEEP)
    args = [command, str(deep)] + (["--out", str(tmp_path / "out")] if command != "run" else [])
    msg = one_line_error(invoke(*args), 2)
    assert "nests tables or arrays more than 32 deep" in msg
    assert not (tmp_path / "out").exists()


def test_a_deeply_nested_set_value_is_refused_by_the_key_type() -> None:
    msg = one_line_error(invoke("run", "--set", "robot.l=" + "[" * 20_000 + "]" * 20_000), 2)
    assert "robot.l" in msg and "characters" in msg  # the value is shown cut


@pytest.mark.parametrize(
    ("name", "content", "expected"),
    [
        ("nosuch.toml", None, "suite file not found"),
        ("folder", "DIR", "is a directory"),
        ("bad.toml", "x = [", "is not valid TOML"),
        ("latin.toml", b"# r\xe9glage\n", "not UTF-8 text (byte 0xe9 at offset 3)"),
        ("single.toml", SUITE_HEAD + CASE.replace("[[case]]", "[case]"), "write [[case]]"),
        ("dotted.toml", SUITE_HEAD + CASE + 'overrides = { controller.type = "eso" }\n',
         "controller.type: the methods are chosen per run"),
        ("zero.toml", SUITE_HEAD + CASE + 'scenario = "/dev/zero"\n', "a character device"),
    ],
)  # fmt: skip
def test_bad_suite_files_are_one_line_exit_2_and_nothing_written(
    tmp_path: Path, name: str, content: Any, expected: str
) -> None:
    path = tmp_path / name
    if content == "DIR":
        path.mkdir()
    elif isinstance(content, bytes):
        path.write_bytes(content)
    elif content is not None:
        path.write_text(content)
    out = tmp_path / "X"
    msg = one_line_error(invoke("bench", str(path), "--out", str(out)), 2)
    assert msg.startswith("error: SUITE: ") and expected in msg
    assert not out.exists()


# --- one guard for the user's code ---------------------------------------------------------

POLICIES = """
import sys, time

def exit0(t, pose, ref):
    sys.exit(0)

def exit3(t, pose, ref):
    sys.exit(3)

def strings(t, pose, ref):
    return ("1.0", "2.0")

def complex_torque(t, pose, ref):
    return (1 + 2j, 0.0)

def infinite(t, pose, ref):
    return (float("inf"), 0.0)

def slow(t, pose, ref):
    time.sleep(30)
    return (0.0, 0.0)

def busy(t, pose, ref):
    try:
        while True:
            pass
    except Exception:
        return (0.0, 0.0)

def chatty(t, pose, ref):
    print("policy output")
    return (0.0, 0.0)

def interrupt(t, pose, ref):
    raise KeyboardInterrupt

def wordy(t, pose, ref):
    raise ValueError("much to say " * 100000)

class NeedsArgs:
    def __init__(self, gain):
        self.gain = gain

    def __call__(self, t, pose, ref):
        return (0.0, 0.0)

class ResetExits:
    def reset(self, t0, pose, ref):
        sys.exit(7)

    def __call__(self, t, pose, ref):
        return (0.0, 0.0)

class Broken:
    def __init__(self):
        raise SystemExit(4)

    def __call__(self, t, pose, ref):
        return (0.0, 0.0)
"""


@pytest.fixture
def policies(tmp_path: Path) -> Path:
    path = tmp_path / "hostile_policies.py"
    path.write_text(POLICIES)
    return path


@pytest.mark.parametrize(
    ("name", "expected"),
    [
        ("exit0", "its call at t = 0 s raised SystemExit: 0"),
        ("exit3", "raised SystemExit: 3"),
        ("strings", "returned ('1.0', '2.0'); expected two finite real wheel torques"),
        ("complex_torque", "returned ((1+2j), 0.0)"),
        ("infinite", "returned (inf, 0.0)"),
        ("NeedsArgs", "creating NeedsArgs() raised TypeError"),
        ("Broken", "creating Broken() raised SystemExit: 4"),
        ("ResetExits", "its reset at t = 0 s raised SystemExit: 7"),
        ("wordy", "much to say (1200000 characters)"),
        ("slow", "took longer than its time limit of 0.2 s"),
        ("busy", "took longer than its time limit of 0.2 s"),
    ],
)
def test_whatever_the_policy_does_is_a_policy_error_naming_it(
    policies: Path, name: str, expected: str
) -> None:
    from eeso.bench import PolicyError, load_policy, run_policy

    policy = load_policy(f"{policies}:{name}", timeout=0.2)  # "busy" never returns by itself
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no raw NumPy warning for an infinite torque either
        with pytest.raises(PolicyError) as err:
            run_policy(load_scenario(overrides=TINY), policy, "case-1")
    assert f'{policies}:{name} on case "case-1"' in str(err.value) and expected in str(err.value)
    assert len(str(err.value)) < 1000 and "\n" not in str(err.value)


def test_an_interrupt_in_the_policy_still_interrupts(policies: Path) -> None:
    from eeso.bench import load_policy, run_policy

    with pytest.raises(KeyboardInterrupt):
        run_policy(load_scenario(overrides=TINY), load_policy(f"{policies}:interrupt"))


def test_what_a_policy_prints_goes_to_stderr(
    policies: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from eeso.bench import load_policy, run_policy

    run_policy(load_scenario(overrides=TINY), load_policy(f"{policies}:chatty"))
    out, err = capsys.readouterr()
    assert "policy output" not in out and "policy output" in err


def test_a_policy_module_that_exits_on_import_is_refused(tmp_path: Path) -> None:
    from eeso.bench import PolicyError, load_policy

    mod = tmp_path / "exits_on_import.py"
    mod.write_text("import sys\nsys.exit(0)\n")
    with pytest.raises(PolicyError, match=r"importing .*exits_on_import.py.* raised SystemExit: 0"):
        load_policy(f"{mod}:f")


def test_a_policy_module_that_hangs_on_import_is_stopped(tmp_path: Path, monkeypatch: Any) -> None:
    from eeso.bench import PolicyError, load_policy

    monkeypatch.setattr("eeso.bench.policy.IMPORT_TIMEOUT", 0.3)
    mod = tmp_path / "hangs_on_import.py"
    slept = tmp_path / "slept"  # written only if the import's sleep ran to its end
    mod.write_text(f"import time\ntime.sleep(60)\nopen({str(slept)!r}, 'w').close()\n")
    with pytest.raises(PolicyError, match=r"importing .* took longer than its time limit of 0.3 s"):
        load_policy(f"{mod}:f")
    assert not slept.exists()  # stopped during the sleep, not judged after it


def test_bench_with_a_policy_that_exits_0_is_exit_2_with_nothing_left_in_out(
    tmp_path: Path, policies: Path
) -> None:
    suite = tmp_path / "suite.toml"
    suite.write_text(SUITE_HEAD + CASE + TINY_OVERRIDES)
    out = tmp_path / "out"
    r = invoke("bench", str(suite), "--out", str(out), "--methods", "ideal", "--workers", "1",
               "--no-figures", "--no-progress", "--policy", f"{policies}:exit0")  # fmt: skip
    assert r.exit_code == 2 and isinstance(r.exception, SystemExit), r.output
    assert "raised SystemExit: 0" in r.stderr and "nothing was written" in r.stderr
    assert not out.exists()  # the runs of the built-in methods went too
    assert "Traceback" not in r.output


def test_a_registered_members_hooks_are_guarded(tmp_path: Path, monkeypatch: Any) -> None:
    from eeso.controllers import CONTROLLERS
    from eeso.controllers.tracking import EESO
    from eeso.observers import OBSERVERS
    from eeso.plants import PLANTS, PlantKind, register_plant

    def rows(settings: Any, gains: Any, ts: float) -> Any:
        sys.exit(5)

    linear = OBSERVERS["linear"]
    kind = eeso.register_observer(eeso.ObserverKind("exits-test", linear.update, rows, ()))
    method = eeso.register_method(eeso.Method("exits-eso-test", kind, 1.0, EESO.law))
    (tmp_path / "hostile_plant_mod.py").write_text("import sys\ndef run(sc, controller=None):\n"
                                                   "    sys.exit(6)\n")  # fmt: skip
    monkeypatch.syspath_prepend(str(tmp_path))
    plant = register_plant(PlantKind("exits-plant-test", "hostile_plant_mod:run"))
    try:
        sc = load_scenario(overrides={**TINY, "controller.type": method.name})
        with pytest.raises(
            ValueError, match="observer 'exits-test': its rows raised SystemExit: 5"
        ):
            eeso.simulate(sc, backend="numpy")
        sc = load_scenario(overrides={**TINY, "plant.type": plant.name})
        with pytest.raises(ValueError, match="plant 'exits-plant-test'.* raised SystemExit: 6"):
            eeso.simulate(sc)
    finally:
        CONTROLLERS.pop(method.name)
        OBSERVERS.pop(kind.name)
        PLANTS.pop(plant.name)


# --- one write path: OSError -> one line, exit 1, no partial output --------------------------


@pytest.mark.parametrize(
    ("target", "below", "reason"),
    [
        ("out", "", "a symbolic link loop"),  # out -> out
        ("out", "sub", "a symbolic link loop"),
        ("nowhere/x", "", "a symbolic link to nothing"),
    ],
)
def test_out_through_a_broken_link_is_one_line_exit_1(
    tmp_path: Path, target: str, below: str, reason: str
) -> None:
    link = tmp_path / "out"
    os.symlink(target, link)
    out = link / below if below else link
    msg = one_line_error(invoke("run", *TINY_SETS, "--out", str(out)), 1)
    assert reason in msg and str(out) in msg


def test_a_read_only_file_system_is_one_line_exit_1(tmp_path: Path, monkeypatch: Any) -> None:
    def refuse(path: Any, *args: Any, **kwargs: Any) -> None:
        raise OSError(errno.EROFS, "Read-only file system", str(path))

    monkeypatch.setattr(os, "mkdir", refuse)
    out = tmp_path / "out"
    msg = one_line_error(invoke("run", *TINY_SETS, "--out", str(out)), 1)
    assert "Read-only file system" in msg and str(out) in msg


@pytest.mark.parametrize(
    ("args", "failing"),
    [
        (["map", "--x", "robot.l=0.5:1.0:2", "--y", "observer.bandwidth=30:30:1", *TINY_SETS],
         "write_text"),
        (["tune", *TINY_SETS, "--maxiter", "1", "--popsize", "2"], "write_text"),
        (["analyze", "--no-sim", "--h-bar", "2"], "savefig"),  # its second file
    ],
    ids=["map", "tune", "analyze"],
)  # fmt: skip
def test_a_full_disk_is_one_line_exit_1_with_nothing_written(
    tmp_path: Path, monkeypatch: Any, args: list[str], failing: str
) -> None:
    from matplotlib.figure import Figure

    def full(*args: Any, **kwargs: Any) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(Path if failing == "write_text" else Figure, failing, full)
    out = tmp_path / "out"
    msg = one_line_error(invoke(*args, "--out", str(out)), 1)
    assert "no space left" in msg.lower()
    assert not out.exists() or not [p for p in out.rglob("*") if p.is_file()]


# --- pickling --------------------------------------------------------------------------------


@pytest.mark.parametrize("controller", ["eeso", "smc", "kinematic"])
def test_scenarios_pickle(controller: str) -> None:
    sc = load_scenario(overrides={"controller.type": controller, "robot.l": 0.8})
    back = pickle.loads(pickle.dumps(sc))
    assert back == sc and back.robot.l == 0.8 and type(back.controller) is type(sc.controller)


def test_results_pickle_with_their_series_read_only() -> None:
    res = eeso.simulate(load_scenario(overrides=TINY), backend="numpy")
    back = pickle.loads(pickle.dumps(res))
    assert dict(back.metrics) == dict(res.metrics)
    np.testing.assert_array_equal(back.state, res.state)
    assert not back.state.flags.writeable
    with pytest.raises(TypeError):
        back.metrics["rms_error"] = 0.0  # type: ignore[index]


def test_a_controller_pickled_mid_run_continues_exactly() -> None:
    ctrl = eeso.Controller.from_scenario(load_scenario())
    ctrl.reset(0.0, (3.0, 1.0, 0.0))
    ctrl.step(0.0, (3.0, 1.0, 0.0))
    copy = pickle.loads(pickle.dumps(ctrl))
    for k in range(1, 6):
        pose = (3.0 - 0.01 * k, 1.0 + 0.02 * k, 0.01 * k)
        assert copy.step(k * 1e-3, pose) == ctrl.step(k * 1e-3, pose)


def test_the_environments_pickle_and_continue_exactly() -> None:
    import gymnasium as gym

    import eeso.gym  # noqa: F401 - registers the environments

    env = gym.make("eeso/Tracking-v0").unwrapped
    env.reset(seed=3)
    copy = pickle.loads(pickle.dumps(env))
    a = np.array([1.0, -0.5])
    np.testing.assert_array_equal(copy.step(a)[0], env.step(a)[0])
    vec = eeso.gym.TrackingVectorEnv(3)
    vec.reset(seed=4)
    vcopy = pickle.loads(pickle.dumps(vec))
    actions = np.ones((3, 2))
    np.testing.assert_array_equal(vcopy.step(actions)[0], vec.step(actions)[0])


# --- up-front limits and the low items -------------------------------------------------------


def test_a_huge_map_is_refused_before_anything_runs(tmp_path: Path, monkeypatch: Any) -> None:
    monkeypatch.chdir(tmp_path)
    msg = one_line_error(invoke("map", "--x", "robot.l=0.1:2:10000",
                                "--y", "observer.bandwidth=1:100:10000"), 2)  # fmt: skip
    assert "1e+08 cells" in msg and "1e+06 cells" in msg and "eeso sweep" in msg
    assert not any(tmp_path.iterdir())


def test_long_values_are_cut_in_messages() -> None:
    with pytest.raises(ScenarioError) as err:
        load_scenario(overrides={"controller.type": "a" * 100_000})
    assert len(str(err.value)) < 1000 and "100002 characters" in str(err.value)
    msg = one_line_error(invoke("run", "--set", f"robot.{'b' * 100_000}=1"), 2)
    assert len(msg) < 1000 and "characters" in msg


@pytest.mark.parametrize(
    ("kwargs", "expected"),
    [
        ({"measurement": ("3", "1", "0")}, "measurement must be 3 finite numbers"),
        ({"measurement": (1e300, 1.0, 0.0)}, r"magnitude at most 1e\+06"),
        ({"measurement": (3.0, 1.0, 0.0), "reference": ("0",) * 6}, "reference must be 6"),
        ({"t": 1e12, "rediscretise": True}, "more than the 1000 sample periods"),
    ],
)
def test_the_controller_refuses_strings_huge_values_and_huge_gaps(
    kwargs: dict[str, Any], expected: str
) -> None:
    ctrl = eeso.Controller.from_scenario(load_scenario())
    ctrl.reset(0.0, (3.0, 1.0, 0.0))
    if "t" in kwargs:
        ctrl.step(0.0, (3.0, 1.0, 0.0))
    args = {"t": 0.0, "measurement": (3.0, 1.0, 0.0), **kwargs}
    with pytest.raises(ValueError, match=expected):
        ctrl.step(args.pop("t"), args.pop("measurement"), **args)


@pytest.mark.parametrize("action", [(1 + 2j, 0.0), ("1", "2"), (True, False), [object(), 1.0]])
def test_gym_actions_must_be_real_numbers(action: Any) -> None:
    import gymnasium as gym

    import eeso.gym  # noqa: F401

    env = gym.make("eeso/Tracking-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="real numbers"):
        env.step(action)


def test_a_billion_robot_vector_env_is_refused_up_front() -> None:
    import gymnasium as gym

    import eeso.gym  # noqa: F401

    with pytest.raises(ValueError, match=r"num_envs must be an integer in \[1, 1000000\]"):
        gym.make_vec("eeso/Tracking-v0", num_envs=10**9, vectorization_mode="vector_entry_point")


def test_an_unbalanced_quote_in_cc_is_exit_2_naming_cc(tmp_path: Path) -> None:
    out = tmp_path / "c"
    msg = one_line_error(invoke("export", "c", "--out", str(out), "--verify", CC='cc "'), 2)
    assert "CC: 'cc \"' is not a command line" in msg and not out.exists()


def test_a_kernel_without_a_module_is_not_eeso_s() -> None:
    from eeso._jit import is_kernel

    namespace: dict[str, Any] = {}
    exec("def kernel(x):\n    return x\n", namespace)  # no __name__: __module__ is None
    assert namespace["kernel"].__module__ is None
    assert is_kernel(namespace["kernel"]) is False


def test_a_sweep_into_a_link_loop_names_the_loop(tmp_path: Path) -> None:
    (tmp_path / "base.toml").write_text("[simulation]\nduration = 0.2\nsteady_state_from = 0.1\n")
    sweep = tmp_path / "sweep.toml"
    sweep.write_text('base = "base.toml"\ncontrollers = ["eeso"]\n[grid]\n"robot.l" = [0.8, 1.2]\n')
    os.symlink("out", tmp_path / "out")
    r = invoke("sweep", str(sweep), "--out", str(tmp_path / "out"), "--workers", "1")
    assert r.exit_code == 1 and isinstance(r.exception, SystemExit), r.output
    assert "a symbolic link loop" in r.stderr and "Traceback" not in r.output


def test_the_bench_eta_holds_for_a_slow_policy() -> None:
    """100 built-in runs in 10 s, then 4 policy cases of 20 s each: after each case the ETA
    is the cases left x 20 s (counted in runs, it would say under a second)."""
    from eeso.cli.bench import PolicyWeights
    from eeso.cli.progress import eta_seconds

    times = iter([0.0, 10.0, 30.0, 50.0, 70.0])
    weigh = PolicyWeights(100, 4, lambda: next(times))
    weigh(100, 104)  # the built-in runs are done at t = 10 s
    for case, now in enumerate([30.0, 50.0, 70.0], start=1):
        done, total, label = weigh(100 + case, 104)
        assert eta_seconds(now, done, total) == pytest.approx((4 - case) * 20.0)
        assert label == f"policy case {case}/4"
    assert eta_seconds(30.0, 101, 104) < 1.0  # what the count of runs alone would say
