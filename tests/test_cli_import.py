"""The CLI and members registered outside the package: ``eeso --import MODULE``, choices
read from the registries when the command line is parsed.

The plug-in written here registers a method (the EESO's observer and law under another
name, so its run must equal the built-in ``eeso`` run) and a metric (the time with the
heading-point error above 1 cm). Commands that import it run in their own process, so this
one's registries stay as they are.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from eeso.cli import cli

PLUGIN = """
import numpy as np
import eeso
from eeso.controllers import CONTROLLERS


@eeso.jitable
def above_accumulate(A, i, a, s):
    A[a, i] = A[a, i] + np.where(np.logical_and(s.valid, s.e > 0.01), 1.0, 0.0)


def above_finish(A, run):
    return {"time_above_1cm_plug": A[0] * run.ts}


eeso.register_metric(eeso.Metric(
    "above-plug", (eeso.Output("time_above_1cm_plug", "s", "time with e above 1 cm"),), 1,
    above_accumulate, above_finish))
base = CONTROLLERS["eeso"]
eeso.register_method(eeso.Method("eeso-plug", base.observer, base.output_weight, base.law,
                                 summary="the EESO under another name"))
"""
SHORT = ["--set", "simulation.duration=2.0", "--set", "simulation.steady_state_from=1.0",
         "--backend", "numpy"]  # fmt: skip


def eeso(
    *args: str, cwd: Path, env: dict[str, str] | None = None
) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "eeso", *args], capture_output=True, text=True,
                          cwd=cwd, env={**os.environ, **(env or {})}, check=False)  # fmt: skip


@pytest.fixture()
def plugin(tmp_path: Path) -> Path:
    (tmp_path / "eeso_plug_test.py").write_text(PLUGIN)
    return tmp_path


def test_an_imported_method_and_metric_can_be_chosen(plugin: Path) -> None:
    mine = eeso("--import", "eeso_plug_test.py", "run", "--controller", "eeso-plug", *SHORT,
                "--json", cwd=plugin)  # fmt: skip
    assert mine.returncode == 0, mine.stderr
    ours = eeso("run", "--controller", "eeso", *SHORT, "--json", cwd=plugin)
    got, want = json.loads(mine.stdout), json.loads(ours.stdout)
    assert got["rms_error"] == want["rms_error"]  # the same members under another name
    assert got["time_above_1cm_plug"] > 0.1 and "time_above_1cm_plug" not in want
    # by module name (found in the current folder, as python -m would) and from EESO_IMPORT
    shown = eeso("--import", "eeso_plug_test", "map", "--help", cwd=plugin)
    assert shown.returncode == 0, shown.stderr
    assert "time_above_1cm_plug" in shown.stdout and "eeso-plug" in shown.stdout
    env = eeso("run", "--help", cwd=plugin, env={"EESO_IMPORT": "eeso_plug_test.py"})
    assert "eeso-plug" in env.stdout


def test_a_module_that_does_not_import_exits_2(plugin: Path) -> None:
    (plugin / "broken_plug_test.py").write_text("raise RuntimeError('not today')\n")
    for module, why in (("broken_plug_test.py", "RuntimeError: not today"),
                        ("no_such_plug_test", "No module named 'no_such_plug_test'"),
                        ("missing.py", "missing.py: no such file")):  # fmt: skip
        r = eeso("--import", module, "run", "--help", cwd=plugin)
        assert r.returncode == 2
        assert "Invalid value for '--import'" in r.stderr and why in r.stderr, r.stderr


def test_a_member_not_registered_is_refused_naming_the_choices() -> None:
    r = CliRunner().invoke(cli, ["map", "--metric", "time_above_1cm_plug"])
    assert r.exit_code == 2
    assert "Invalid value for '--metric'" in r.output and "'rms_error'" in r.output
    r = CliRunner().invoke(cli, ["run", "--controller", "eeso-plug"])
    assert r.exit_code == 2
    assert "Invalid value for '--controller'" in r.output and "'eeso'" in r.output


def test_choices_follow_the_registry() -> None:
    """A method registered after the command was built is a choice of ``--controller``."""
    import eeso as api
    from eeso.controllers import CONTROLLERS

    base = CONTROLLERS["eeso"]
    api.register_method(api.Method("eeso-late-test", base.observer, base.output_weight,
                                   base.law))  # fmt: skip
    try:
        r = CliRunner().invoke(cli, ["analyze", "--help"])
        assert "eeso-late-test" in r.output
    finally:
        CONTROLLERS.pop("eeso-late-test")
    assert "eeso-late-test" not in CliRunner().invoke(cli, ["analyze", "--help"]).output
