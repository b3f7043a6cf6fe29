"""``precision="fixed"``: integer-only C, in lockstep within its a-priori bound, closing the loop.

The reference is :class:`eeso.Controller` (Python, double precision) given the same
measurements; the bound is the one the export computed before any C ran. A 2.5 s run of
the paper scenario keeps each case to a few seconds (the full 20 s closed loop is
measured in docs/c_export.md).
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import eeso
from eeso.cli import cli
from eeso.export import CController, generate_c, lockstep
from eeso.export.build import compile_code, undefined_symbols
from eeso.export.fixed_code import check_integer_only

FIXED = ("eeso", "eso", "eso-ff", "pid")
SHORT = {"simulation.duration": 2.5, "simulation.steady_state_from": 1.5}
needs_cc = pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler (cc)")
# independent of the generator's own check: a type name or a real literal outside comments
_REAL = re.compile(r"\b(float|double)\b|(?<![\w.])(\d+\.\d*|\.\d+|\d+[eE][+-]?\d+)")
_COMMENT = re.compile(r"/\*.*?\*/", re.S)


@pytest.fixture(scope="module")
def short() -> tuple[object, object]:
    sc = eeso.load_scenario(overrides=SHORT)
    return sc, eeso.simulate(sc, backend="numpy")


@pytest.mark.parametrize("method", FIXED)
def test_the_files_hold_no_floating_point(short, method: str) -> None:
    sc, run = short
    code = generate_c(sc, method, precision="fixed", run=run)
    for name in ("eeso_controller.h", "eeso_controller.c"):
        text = _COMMENT.sub(" ", code.files[name])
        assert _REAL.search(text) is None, (name, _REAL.search(text))
        assert "math.h" not in text and "float.h" not in text
    assert "typedef int32_t eeso_real;" in code.header
    assert code.libm == ()


@needs_cc
def test_the_object_needs_nothing_from_outside(short, tmp_path: Path) -> None:
    """No libm, no soft-float or division helper: the object file has no undefined symbol."""
    sc, run = short
    obj = compile_code(generate_c(sc, "eeso", precision="fixed", run=run), tmp_path, shared=False)
    assert undefined_symbols(obj) == set()


@needs_cc
def test_the_integer_sine_is_within_the_error_the_bound_assumes(short, tmp_path: Path) -> None:
    """eeso_sin_turn against numpy's sin over 400 001 turns: within TABLE_ERROR (and not
    far below it: the bound is not a loose guess)."""
    import ctypes
    from dataclasses import replace

    from eeso.export.fixed import F_TRIG, TABLE_ERROR

    sc, run = short
    code = generate_c(sc, "eeso", precision="fixed", run=run)
    probe = "int32_t eeso_probe_sin(uint32_t u);\n"
    probe += "int32_t eeso_probe_sin(uint32_t u) { return eeso_sin_turn(u); }\n"
    lib = ctypes.CDLL(str(compile_code(replace(code, source=code.source + probe), tmp_path)))
    lib.eeso_probe_sin.argtypes, lib.eeso_probe_sin.restype = [ctypes.c_uint32], ctypes.c_int32
    rng = np.random.default_rng(1)
    u = np.concatenate([np.linspace(0, 2**32 - 1, 200_001), rng.uniform(0, 2**32, 200_000)])
    u = u.astype(np.uint64)
    got = np.array([lib.eeso_probe_sin(int(x)) for x in u]) * 2.0**-F_TRIG
    err = float(np.max(np.abs(got - np.sin(2 * np.pi * u / 2.0**32))))
    assert TABLE_ERROR / 10 < err <= TABLE_ERROR, (err, TABLE_ERROR)


def test_the_integer_check_refuses_floating_point() -> None:
    check_integer_only("/* 1.5 double */ int32_t x = 3;")
    for bad in ("int32_t x = 1.5;", "double y;", "int32_t z = 1e3;", "float w;"):
        with pytest.raises(ValueError, match="precision 'fixed'"):
            check_integer_only(bad)


def test_the_formats_are_in_the_header_and_beside_every_value(short) -> None:
    sc, run = short
    code = generate_c(sc, "eso", precision="fixed", run=run)
    f = code.fixed
    for grp in ("POS", "PHI", "VEL", "ACC", "TAU"):
        assert re.search(rf"#define EESO_Q_{grp} \d+ ", code.header)
    assert f"#define EESO_Q_POS {f.pose[0]} " in code.header
    assert f"#define EESO_Q_TAU {f.tau} " in code.header
    # every format holds 4 times the largest magnitude of the run, with no bit to spare
    big = float(np.max(np.abs(run.measurement[:, :2])))
    big = max(big, float(np.max(np.abs(run.reference[:, :2]))))
    assert 4 * big < 2.0 ** (31 - f.pose[0]) <= 8 * big
    assert "#define EESO_SAMPLE_PERIOD 1000000LL" in code.header  # Ts = 1 ms in ns
    ops = [ln for ln in code.source.splitlines() if ln.strip().startswith("const eeso_real q")]
    assert ops and all(re.search(r"/\* Q-?\d+ \*/$", ln) for ln in ops)


@needs_cc
@pytest.mark.parametrize("method", FIXED)
def test_lockstep_within_the_a_priori_bound(short, method: str) -> None:
    sc, _ = short
    report = lockstep(sc, method, precision="fixed", closed_loop=False)
    assert report.bound is not None and np.isfinite(report.bound)
    assert report.within_bound and report.passed, report.lines()
    assert 0 < report.max_abs_diff  # the integers do round
    assert report.bound < 1e-3 * report.max_torque  # and the bound says something


@needs_cc
def test_a_sample_outside_the_bound_fails_the_check(short) -> None:
    """The check can fail: the same code with a bound a thousand times too small."""
    from dataclasses import replace

    sc, run = short
    code = generate_c(sc, "eso", precision="fixed", run=run)
    tight = replace(code, fixed=replace(code.fixed, bound=code.fixed.bound * 1e-3))
    report = lockstep(sc, "eso", closed_loop=False, c_controller=CController(tight))
    assert not report.within_bound and not report.passed
    assert "EXCEEDED" in report.lines()[0]


@needs_cc
@pytest.mark.parametrize("method", ["eeso", "pid"])
def test_the_closed_loop_converges_as_with_double(method: str) -> None:
    from eeso.sim import run_external

    sc = eeso.load_scenario(overrides=SHORT | {"simulation.duration": 4.0})
    ref = run_external(sc, eeso.Controller.from_scenario(sc, method))
    got = run_external(sc, CController.from_scenario(sc, method, precision="fixed"))
    assert got.metrics["converged"] and ref.metrics["converged"]
    a, b = ref.metrics["rms_error"], got.metrics["rms_error"]
    assert abs(b - a) <= 1e-3 * a, (a, b)


@pytest.mark.parametrize(
    "method, message",
    [("kinematic", "reads wheel speeds"), ("nleso", "has no integer form")],
)
def test_a_law_without_integer_form_is_refused(short, method: str, message: str) -> None:
    sc, run = short
    with pytest.raises(ValueError, match=message):
        generate_c(sc, method, precision="fixed", run=run)


def test_a_torque_limit_is_refused() -> None:
    sc = eeso.load_scenario(overrides=SHORT | {"actuator.torque_limit": 40.0})
    with pytest.raises(ValueError, match="actuator.torque_limit"):
        generate_c(sc, "eso", precision="fixed")


def test_a_sample_period_off_the_nanosecond_grid_is_refused() -> None:
    sc = eeso.load_scenario(overrides=SHORT | {"controller.sample_period": 1.00000003e-3})
    with pytest.raises(ValueError, match="controller.sample_period"):
        generate_c(sc, "eso", precision="fixed")


def test_cli_export_fixed_prints_the_bound(tmp_path: Path) -> None:
    out = tmp_path / "c"
    args = ["export", "c", "--precision", "fixed", "--controller", "pid", "--out", str(out)]
    args += [w for k, v in SHORT.items() for w in ("--set", f"{k}={v}")]
    res = CliRunner().invoke(cli, args)
    assert res.exit_code == 0, res.output
    assert re.search(r"a-priori torque error bound \d\.\d+e-0\d N m", res.output)
    assert "typedef int32_t eeso_real;" in (out / "eeso_controller.h").read_text()


def test_cli_export_fixed_refuses_a_law_without_integer_form(tmp_path: Path) -> None:
    out = tmp_path / "c"
    args = ["export", "c", "--precision", "fixed", "--controller", "nleso", "--out", str(out)]
    res = CliRunner().invoke(cli, [*args, "--set", "simulation.duration=0.5", "--set",
                                   "simulation.steady_state_from=0.2"])  # fmt: skip
    assert res.exit_code == 2
    assert "--precision fixed" in res.output and not out.exists()


@needs_cc
def test_cli_run_with_the_fixed_point_c_controller() -> None:
    args = ["run", "--controller-impl", "c", "--precision", "fixed", "--controller", "eso"]
    res = CliRunner().invoke(cli, [*args, "--set", "simulation.duration=3", "--set",
                                   "simulation.steady_state_from=2"])  # fmt: skip
    assert res.exit_code == 0, res.output
    assert "converged" in res.output
    res = CliRunner().invoke(cli, ["run", "--precision", "fixed"])
    assert res.exit_code == 2 and "--controller-impl c" in res.output
