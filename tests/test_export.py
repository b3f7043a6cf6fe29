"""C export (issue 17): generated C99 controller, its interface, and lockstep with Python.

Independent references: the first torques and the first observer update are recomputed
here from the documented formulas (``Pi`` of docs/reference/contracts.md solved with numpy, the observer matrices
of the observers section built from ``beta``), not from eeso's kernels. The lockstep tests (C against
``eeso.Controller``) are consistency checks: both come from the same kernels.
"""

from __future__ import annotations

import json
import math
import os
import shlex
import shutil

import numpy as np
import pytest
from click.testing import CliRunner

import eeso
from eeso.cli import cli
from eeso.export import (
    DOUBLE_TOLERANCE,
    ERROR_CODES,
    CController,
    compile_code,
    generate_c,
    lockstep,
    undefined_symbols,
)

CC = shlex.split(os.environ.get("CC", "cc"))[0]
needs_cc = pytest.mark.skipif(
    shutil.which(CC) is None or shutil.which("nm") is None,
    reason=f"no C compiler ({CC!r}) or nm on PATH: the generated C cannot be compiled",
)
CODES = {name: value for name, value, _ in ERROR_CODES}
SHORT = {"simulation.duration": 6.0, "simulation.steady_state_from": 3.0}

# the scenarios of the "Done when": paper, lemniscate, 5 ms with a torque limit
# that binds, a nominal model that differs from the robot
SCENARIOS = {
    "paper": {},
    "lemniscate": {"reference.type": "lemniscate", "initial.x": 1.0, "initial.y": -1.0},
    "5ms-torque-limit": {
        "controller.sample_period": 0.005,
        "actuator.torque_limit": 15.0,
        "actuator.torque_rate_limit": 2000.0,
    },
    "mismatched-model": {
        "controller.model.m": 12.0,
        "controller.model.j": 0.4,
        "controller.model.l": 0.8,
        "observer.discretisation": "zoh",
    },
}


def scenario(name: str, **extra: object) -> eeso.Scenario:
    return eeso.load_scenario(overrides={**SHORT, **SCENARIOS[name], **extra})


def pi_matrix_spec(phi: float, m: float, j: float, r: float, big_r: float, l: float) -> np.ndarray:
    """``Pi(phi)`` as printed in docs/reference/contracts.md."""
    c, s = math.cos(phi), math.sin(phi)
    return (1.0 / r) * np.array(
        [
            [c / m - l * big_r * s / j, c / m + l * big_r * s / j],
            [s / m + l * big_r * c / j, s / m - l * big_r * c / j],
        ]
    )


# -- generation (no compiler needed) --------------------------------------------------


def test_constants_are_the_scenarios() -> None:
    sc = scenario("mismatched-model", **{"controller.kp": 90.0, "controller.kd": 19.0})
    src = generate_c(sc, "eso").source
    assert "static const eeso_real KP = 90.0;" in src
    assert "static const eeso_real KD = 19.0;" in src
    assert "static const eeso_real NOM_M = 12.0;" in src
    assert "static const eeso_real NOM_L = 0.8;" in src
    assert "TORQUE_LIMIT" not in src  # no limit: sympy folded the limit code away


def test_no_heap_io_or_mutable_globals() -> None:
    for prec in ("double", "single"):
        code = generate_c(scenario("5ms-torque-limit"), "eeso", precision=prec)
        text = code.header + code.source
        for banned in ("malloc", "free(", "printf", "stdio", "stdlib", "sincos(", "pow(", "fmin"):
            assert banned not in text, banned
        file_scope = [
            ln for ln in code.source.splitlines() if ln.startswith(("static", "eeso_real", "int "))
        ]
        for ln in file_scope:
            assert ln.startswith(
                ("static const", "static int", "static eeso_real", "static void", "int eeso_")
            ), ln
    assert "#define EESO_SAMPLE_PERIOD 0.005" in generate_c(scenario("5ms-torque-limit")).header


def test_bad_arguments_are_refused() -> None:
    with pytest.raises(ValueError, match="precision must be one of"):
        generate_c(scenario("paper"), precision="half")
    with pytest.raises(ValueError, match="controller.type must be one of"):
        generate_c(scenario("paper"), "ideal")


def test_every_precision_fills_the_one_c_template() -> None:
    """The float and the fixed-point .c text come from one template, each piece filled."""
    from eeso.export import fixed_text, templates
    from eeso.export.skeleton import c_source

    policy = "overrun policy: each missed sample advances the observer"
    for text in (templates.SOURCE, fixed_text.SOURCE):
        assert "@" not in text and text.count(policy) == 1
    assert "DBL_EPSILON" in templates.SOURCE and "LLONG_MIN" in fixed_text.SOURCE
    with pytest.raises(ValueError, match="piece 'about' not given"):
        c_source()
    with pytest.raises(ValueError, match="no piece named 'bogus'"):
        c_source(bogus="")


# -- compiled --------------------------------------------------------------------------


@needs_cc
@pytest.mark.parametrize("precision", ["double", "single"])
def test_object_needs_only_sin_cos_sqrt_fabs(tmp_path, precision: str) -> None:
    sc = scenario("5ms-torque-limit")
    allowed = (
        {"sin", "cos", "sqrt", "fabs"}
        if precision == "double"
        else {"sinf", "cosf", "sqrtf", "fabsf"}
    )
    for ctrl in ("eeso", "eso", "eso-ff"):
        obj = compile_code(generate_c(sc, ctrl, precision=precision), tmp_path / ctrl, shared=False)
        need = undefined_symbols(obj)
        assert need <= allowed, need - allowed
        assert {"sin", "cos"} <= need or {"sinf", "cosf"} <= need


@needs_cc
def test_first_steps_match_the_spec_formulas() -> None:
    """Torque = Pi^-1 U (the plant and controllers) and z+ = (I + Ts A) z + Ts B [U; y] (the observers, Euler)."""
    sc = scenario("mismatched-model", **{"observer.discretisation": "euler"})
    c = CController.from_scenario(sc, "eeso")
    nm, nj, nr, nR, nl = 12.0, 0.4, 0.05, 0.25, 0.8
    kp, kd, ts, wo = 103.0, 20.0, 0.001, 30.0
    b1, b2, b3 = 3 * wo, 3 * wo**2, wo**3
    pose = np.array([3.0, 1.0, 0.3])
    ref = np.array([5.0, 0.2, -0.4, 5.0, -5.0, 0.1])
    c.reset(0.0, pose, ref)
    p = pose[:2] + nl * np.array([math.cos(pose[2]), math.sin(pose[2])])
    z = np.zeros(6)
    z[0:2] = p - ref[:2]  # z1 from the first measurement, EESO: y = p - r
    np.testing.assert_allclose(c.z, z, rtol=0, atol=1e-15)
    for k, (dpose, dref) in enumerate([(0.0, 0.0), (0.01, 0.02)]):
        pose_k, ref_k = pose + dpose, ref + dref
        p = pose_k[:2] + nl * np.array([math.cos(pose_k[2]), math.sin(pose_k[2])])
        u = -kp * (p - ref_k[:2]) - kd * z[2:4] - z[4:6]
        pi = pi_matrix_spec(pose_k[2], nm, nj, nr, nR, nl)
        tau = np.linalg.solve(pi, u)
        got = c.step(k * ts, pose_k, ref_k)
        np.testing.assert_allclose(got, tau, rtol=1e-12)
        y = p - ref_k[:2]
        z1, z2, z3 = z[0:2], z[2:4], z[4:6]
        e = y - z1
        z = np.concatenate([z1 + ts * (z2 + b1 * e), z2 + ts * (u + z3 + b2 * e), z3 + ts * b3 * e])
        np.testing.assert_allclose(c.z, z, rtol=1e-12, atol=1e-12)


@pytest.mark.slow
@needs_cc
@pytest.mark.parametrize("name", list(SCENARIOS))
def test_lockstep_double(name: str) -> None:
    sc = scenario(name)
    for ctrl in ("eeso", "eso") if name == "paper" else ("eeso",):
        report = lockstep(sc, ctrl)
        assert report.steps == int(round(6.0 / sc.sample_period)) + 1
        assert report.max_rel_diff <= DOUBLE_TOLERANCE, report.lines()
        assert report.passed
    if name == "5ms-torque-limit":  # the limit really binds, so the limit code is exercised
        assert report.max_torque == pytest.approx(15.0)


@needs_cc
def test_lockstep_single_is_close_not_exact() -> None:
    report = lockstep(scenario("paper"), "eeso", precision="single", closed_loop=False)
    assert report.tolerance is None and report.passed
    assert 1e-9 < report.max_rel_diff < 1e-3  # float rounding shows, but stays small


@needs_cc
def test_error_codes_leave_state_unchanged() -> None:
    sc = scenario("5ms-torque-limit")
    c = CController.from_scenario(sc, "eeso")
    pose, ref = [3.0, 1.0, 0.0], [5.0, 0.0, 0.0, 5.0, -5.0, 0.0]
    rc, tau = c.raw_step(0.0, pose, ref)
    assert rc == CODES["EESO_ERR_NOT_INITIALISED"] and tau == (0.0, 0.0)
    with pytest.raises(ValueError, match="finite"):
        c.reset(0.0, [math.nan, 1.0, 0.0], ref)
    assert c.raw_step(0.0, pose, ref)[0] == CODES["EESO_ERR_NOT_INITIALISED"]

    c.reset(0.0, pose, ref)
    assert c.raw_step(0.0, pose, ref)[0] == CODES["EESO_OK"]
    z, tau_prev = c.z, c.tau
    ts = sc.sample_period
    bad = [
        (CODES["EESO_ERR_INPUT"], ts, [3.0, math.nan, 0.0], ref),
        (CODES["EESO_ERR_INPUT"], ts, pose, [5.0, 0.0, math.inf, 5.0, -5.0, 0.0]),
        (CODES["EESO_ERR_INPUT"], math.nan, pose, ref),
        (CODES["EESO_ERR_TIME_ORDER"], 0.0, pose, ref),  # the same sample again
        (CODES["EESO_ERR_TIME_ORDER"], -ts, pose, ref),  # before it
        (CODES["EESO_ERR_TIMING"], ts * 1.2, pose, ref),  # beyond the 10 % tolerance
        (CODES["EESO_ERR_TIMING"], ts * 1002, pose, ref),  # more than 1000 samples late
        (CODES["EESO_ERR_NUMERIC"], ts, [1e307, 1.0, 0.0], ref),  # k_p e overflows
    ]
    for code, t, p, r in bad:
        rc, tau = c.raw_step(t, p, r)
        assert rc == code, (t, p, r)
        assert tau == (0.0, 0.0)
        np.testing.assert_array_equal(c.z, z)
        assert c.tau == tau_prev
    assert c.raw_step(ts * 1.05, pose, ref)[0] == CODES["EESO_OK"]  # within the tolerance
    assert c.step(ts * 2.05, [1e307, 1.0, 0.0], ref) == (pytest.approx(math.nan, nan_ok=True),) * 2
    assert c.last_code == CODES["EESO_ERR_NUMERIC"]
    with pytest.raises(ValueError, match="EESO_ERR_TIMING"):
        c.step(ts * 9.5, pose, ref)
    with pytest.raises(ValueError, match="EESO_ERR_TIME_ORDER"):
        c.step(ts * 1.0, pose, ref)


# -- CLI -------------------------------------------------------------------------------


def test_cli_writes_the_files(tmp_path) -> None:
    out = tmp_path / "c"
    res = CliRunner().invoke(
        cli, ["export", "c", "--controller", "eso", "--precision", "single", "--out", str(out)]
    )
    assert res.exit_code == 0, res.output
    assert sorted(p.name for p in out.iterdir()) == [
        "eeso_controller.c",
        "eeso_controller.h",
        "eeso_controller_misra.txt",
    ]
    header = (out / "eeso_controller.h").read_text()
    assert "typedef float eeso_real;" in header
    assert '#define EESO_CONTROLLER_NAME "eso"' in header
    assert "--controller eso --precision single" in header  # how to regenerate


@pytest.mark.parametrize(
    "args, message",
    [
        (["--set", "controller.type=ideal"], "controller.type must be one of"),
        (["--set", "robot.l=0"], "robot.l"),
        (["--precision", "half"], "--precision"),
    ],
)
def test_cli_bad_input_exits_2_and_writes_nothing(tmp_path, args: list[str], message: str) -> None:
    out = tmp_path / "c"
    res = CliRunner().invoke(cli, ["export", "c", *args, "--out", str(out)])
    assert res.exit_code == 2, res.output
    assert message in res.output
    assert not out.exists()


def test_cli_out_must_be_a_folder(tmp_path) -> None:
    f = tmp_path / "file"
    f.write_text("x")
    res = CliRunner().invoke(cli, ["export", "c", "--out", str(f)])
    assert res.exit_code == 2 and "--out" in res.output and "is a file" in res.output
    assert f.read_text() == "x"


@needs_cc
def test_cli_verify_reports_and_passes(tmp_path) -> None:
    out = tmp_path / "c"
    sets = [w for k, v in SHORT.items() for w in ("--set", f"{k}={v}")]
    res = CliRunner().invoke(cli, ["export", "c", *sets, "--verify", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert "largest torque difference" in res.output and "PASS" in res.output
    assert (out / "eeso_controller.c").exists()


def test_cli_verify_without_compiler_exits_2(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("CC", "no-such-compiler-eeso")
    out = tmp_path / "c"
    res = CliRunner().invoke(cli, ["export", "c", "--verify", "--out", str(out)])
    assert res.exit_code == 2 and "no C compiler" in res.output
    assert not out.exists()


@needs_cc
def test_docs_loop_example_compiles(tmp_path) -> None:
    """The 1 kHz loop and the reference function of docs/c_export.md compile against the header."""
    import re
    import subprocess
    from pathlib import Path

    doc = (Path(__file__).resolve().parent.parent / "docs" / "c_export.md").read_text()
    blocks = re.findall(r"```c\n(.*?)```", doc, flags=re.S)
    loop = next(b for b in blocks if "control_tick" in b)
    ref = next(b for b in blocks if b.lstrip().startswith("void reference_at"))
    generate_c(scenario("paper")).write(tmp_path)
    (tmp_path / "loop.c").write_text(loop + "\n#include <math.h>\n" + ref)
    cmd = [CC, "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-c", "loop.c"]
    proc = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr


@needs_cc
def test_benchmark_harness_runs() -> None:
    """benchmarks/bench_export.py at tiny size: it reports the three timings (their order is
    the benchmark's business, not a test's)."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parent.parent / "benchmarks" / "bench_export.py"
    spec = importlib.util.spec_from_file_location("bench_export", path)
    assert spec is not None and spec.loader is not None
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    out = bench.main(["--tiny"])
    assert all(out[k] > 0 for k in ("c_ns", "ctypes_ns", "python_ns"))


@needs_cc
@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_closed_loop_c_metrics_equal_python(name: str) -> None:
    """The generated C in the closed loop (eeso.sim.run_external) gives the Python metrics."""
    from eeso.sim import run_external

    sc = scenario(name)
    c = run_external(sc, CController.from_scenario(sc))
    py = eeso.simulate(sc)
    assert c.metrics["rms_error"] == pytest.approx(py.metrics["rms_error"], rel=1e-9)
    assert c.metrics["control_energy"] == pytest.approx(py.metrics["control_energy"], rel=1e-9)


@needs_cc
def test_run_controller_impl_c(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from eeso.cli import cli

    sets = ["--set", "simulation.duration=6.0"]
    a = CliRunner().invoke(cli, ["run", *sets, "--json", "--controller-impl", "c"])
    b = CliRunner().invoke(cli, ["run", *sets, "--json"])
    assert a.exit_code == 0 and b.exit_code == 0, a.output + b.output
    ma, mb = json.loads(a.output), json.loads(b.output)
    assert ma["rms_error"] == pytest.approx(mb["rms_error"], rel=1e-9)


# -- a controller for a real robot: time, missed samples, init status (issue 27) -----------


@needs_cc
def test_a_missed_sample_is_caught_up_not_latched() -> None:
    """The defect: one missed sample made every later step EESO_ERR_TIMING with zero torque
    until re-init. Now the late step advances the observer over the missed samples (held
    input, its own prediction as the measurement: z+ = (I + Ts A) z + Ts B U, Euler) and
    steps; the estimates are kept. Reference: the Euler observer and Pi^-1 U written here."""
    sc = scenario("mismatched-model", **{"observer.discretisation": "euler"})
    c = CController.from_scenario(sc, "eeso")
    nm, nj, nr, nR, nl = 12.0, 0.4, 0.05, 0.25, 0.8
    kp, kd, ts, wo = 103.0, 20.0, 0.001, 30.0
    b1, b2, b3 = 3 * wo, 3 * wo**2, wo**3
    pose = np.array([3.0, 1.0, 0.3])
    ref = np.array([5.0, 0.2, -0.4, 5.0, -5.0, 0.1])
    c.reset(0.0, pose, ref)

    def law(z: np.ndarray, pose_k: np.ndarray, ref_k: np.ndarray) -> tuple[np.ndarray, ...]:
        p = pose_k[:2] + nl * np.array([math.cos(pose_k[2]), math.sin(pose_k[2])])
        u = -kp * (p - ref_k[:2]) - kd * z[2:4] - z[4:6]
        return np.linalg.solve(pi_matrix_spec(pose_k[2], nm, nj, nr, nR, nl), u), u, p - ref_k[:2]

    def observe(z: np.ndarray, u: np.ndarray, y: np.ndarray) -> np.ndarray:
        e = y - z[0:2]
        return np.concatenate(
            [z[0:2] + ts * (z[2:4] + b1 * e), z[2:4] + ts * (u + z[4:6] + b2 * e),
             z[4:6] + ts * b3 * e]
        )  # fmt: skip

    z = c.z
    tau, u, y = law(z, pose, ref)
    np.testing.assert_allclose(c.step(0.0, pose, ref), tau, rtol=1e-12)
    z = observe(z, u, y)
    # samples 1 and 2 are missed; sample 3 comes
    for _ in range(2):
        z = observe(z, u, z[0:2])  # held U, the prediction as the measurement: no correction
    pose3, ref3 = pose + 0.01, ref + 0.02
    tau, u, y = law(z, pose3, ref3)
    got = c.step(3 * ts, pose3, ref3)
    assert c.last_code == CODES["EESO_LATE"] and c.missed == 2
    np.testing.assert_allclose(got, tau, rtol=1e-11)
    z = observe(z, u, y)
    np.testing.assert_allclose(c.z, z, rtol=1e-11, atol=1e-12)
    # and the next sample on time is an ordinary step
    tau, u, y = law(z, pose3, ref3)
    np.testing.assert_allclose(c.step(4 * ts, pose3, ref3), tau, rtol=1e-11)
    assert c.last_code == CODES["EESO_OK"] and c.missed == 2
    assert np.all(c.z != 0.0)  # the estimates were never zeroed


@needs_cc
@pytest.mark.parametrize("t0", [32768.0, 1e9])
def test_single_precision_time_never_repeats(t0: float) -> None:
    """The defect: a float time stops advancing (32768 + 0.001 == 32768 in float) and the
    repeated timestamps were accepted. Time is a double with a sample counter: the steps at
    t0 + k Ts give the torques of the same inputs started at 0, and a repeat is refused."""
    sc = scenario("paper")
    ts = sc.sample_period
    late, early = (CController.from_scenario(sc, precision="single") for _ in range(2))
    pose, ref = (3.0, 1.0, 0.0), (5.0, 0.0, 0.0, 5.0, -5.0, 0.0)
    late.reset(t0, pose, ref)
    early.reset(0.0, pose, ref)
    assert np.float32(t0) + np.float32(ts) == np.float32(t0)  # a float clock would stall
    for k in range(300):
        p = (3.0 + 0.001 * k, 1.0, 0.01 * k)
        assert late.step(t0 + k * ts, p, ref) == early.step(k * ts, p, ref)
        assert late.last_code == CODES["EESO_OK"]
    assert late.raw_step(t0 + 299 * ts, pose, ref)[0] == CODES["EESO_ERR_TIME_ORDER"]
    assert late.raw_step(t0 + 100 * ts, pose, ref)[0] == CODES["EESO_ERR_TIME_ORDER"]
    assert late.raw_step(t0 + 300 * ts, pose, ref)[0] == CODES["EESO_OK"]


@needs_cc
def test_init_returns_a_status() -> None:
    """The defect: init returned void, so a failed init showed only at the first step."""
    import ctypes

    c = CController.from_scenario(scenario("paper"))
    init = c._lib.eeso_controller_init
    assert init.restype is ctypes.c_int
    nan_pose = (c._real * 3)(math.nan, 0.0, 0.0)
    ref = (c._real * 6)(*([0.0] * 6))
    assert init(ctypes.byref(c._state), 0.0, nan_pose, ref) == CODES["EESO_ERR_INPUT"]
    assert (
        init(ctypes.byref(c._state), math.inf, (c._real * 3)(0, 0, 0), ref)
        == CODES["EESO_ERR_INPUT"]
    )
    assert init(None, 0.0, (c._real * 3)(0, 0, 0), ref) == CODES["EESO_ERR_INPUT"]
    assert init(ctypes.byref(c._state), 0.0, (c._real * 3)(0, 0, 0), ref) == CODES["EESO_OK"]
    assert "int eeso_controller_init(" in c.code.header


@needs_cc
def test_c_controller_time_must_be_a_number() -> None:
    c = CController.from_scenario(scenario("paper"))
    with pytest.raises(ValueError, match="t0 must be a real number"):
        c.reset("0.0", (3.0, 1.0, 0.0))  # type: ignore[arg-type]
    c.reset(0.0, (3.0, 1.0, 0.0))
    for bad in ("0.001", True, None, [0.0]):
        with pytest.raises(ValueError, match="t must be a real number"):
            c.step(bad, (3.0, 1.0, 0.0))  # type: ignore[arg-type]
    assert c.step(np.float64(0.0), (3.0, 1.0, 0.0)) == pytest.approx((20.6, 30.9))
