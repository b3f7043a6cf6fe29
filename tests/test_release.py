"""The release: the core install without the optional extras, the wheel, the release files."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import sysconfig
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())

# Runs the CLI in a fresh interpreter in which the named top-level packages cannot be imported,
# as on a core install without their extra.
_HIDE = """
import importlib.abc, sys
HIDDEN = set(sys.argv[1].split(","))
class Hide(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in HIDDEN:
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return None
sys.meta_path.insert(0, Hide())
import importlib.util
_find = importlib.util.find_spec
def find_spec(name, package=None):
    return None if name.split(".")[0] in HIDDEN else _find(name, package)
importlib.util.find_spec = find_spec
from eeso.cli import main
sys.argv = ["eeso", *sys.argv[2:]]
main()
"""


def _without(hidden: str, *args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", _HIDE, hidden, *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=600,
    )


CORE_LEFT_OUT = ("dask", "distributed", "pyarrow", "sympy", "rich")


def test_core_dependencies_leave_out_the_heavy_extras() -> None:
    core = " ".join(PYPROJECT["project"]["dependencies"])
    for name in CORE_LEFT_OUT:
        assert name not in core, name
    extras = PYPROJECT["project"]["optional-dependencies"]
    assert any("dask" in d for d in extras["sweep"]) and any(
        "pyarrow" in d for d in extras["sweep"]
    )
    assert any("sympy" in d for d in extras["export"])
    assert "all" in extras


@pytest.mark.parametrize(
    ("args", "extra"),
    [
        (("sweep", "SWEEP.toml", "--out", "o"), "sweep"),
        (("bench", "--out", "o"), "sweep"),
        (("bench", "--scheduler", "tcp://127.0.0.1:1", "--out", "o"), "sweep"),
        (("export", "c", "--out", "o"), "export"),
        (("run", "--format", "parquet", "--out", "o"), "sweep"),
    ],
)
def test_commands_name_their_missing_extra(
    tmp_path: Path, args: tuple[str, ...], extra: str
) -> None:
    (tmp_path / "SWEEP.toml").write_text('[grid]\n"robot.l" = [0.5, 0.8]\n')
    r = _without("dask,distributed,pyarrow,sympy", *args, cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert f'pip install "eeso[{extra}]"' in lines[0]
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_main_job_runs_without_the_extras(tmp_path: Path) -> None:
    """The paper scenario's reproduction on a core install: the C-count claim says why not."""
    r = _without(
        "dask,distributed,pyarrow,sympy,rich,bokeh", "reproduce", "--out", "rep", cwd=tmp_path
    )
    assert r.returncode == 0, r.stderr[-3000:]
    report = (tmp_path / "rep" / "report.md").read_text()
    assert 'pip install "eeso[export]"' in report
    assert (tmp_path / "rep" / "figures").is_dir()


def test_release_files() -> None:
    assert "MIT License" in (ROOT / "LICENSE").read_text()
    changelog = (ROOT / "CHANGELOG.md").read_text()
    from eeso import __version__

    assert f"## [{__version__}]" in changelog
    for v in ("0.1.0", "0.2.0", "0.3.0"):
        assert f"## [{v}]" in changelog
    meta = PYPROJECT["project"]
    for key in ("authors", "keywords", "classifiers", "urls", "license"):
        assert meta.get(key), key


def test_citation_file_validates() -> None:
    cff = pytest.importorskip("cffconvert", reason="cffconvert is not installed (eeso[test])")
    from cffconvert.cli.create_citation import create_citation

    citation = create_citation(str(ROOT / "CITATION.cff"), None)
    citation.validate()  # raises on a file that breaks the Citation File Format schema
    text = (ROOT / "CITATION.cff").read_text()
    from eeso import __version__

    assert re.search(rf"^version: \"?{re.escape(__version__)}\"?$", text, re.M)
    assert "preferred-citation" in text and "Enhanced extended state observer" in text
    assert cff is not None


@pytest.mark.slow
def test_built_wheel_runs_the_main_job(tmp_path: Path) -> None:
    """Build the wheel, install it alone in a new venv, run the paper scenario from it.

    The new venv reaches the dependencies through a ``.pth`` file naming this environment's
    site-packages (so nothing is downloaded); its own site-packages, holding the wheel, comes
    first, and the test checks that ``eeso`` is imported from there.
    """
    wheels = tmp_path / "wheels"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(wheels), str(ROOT)],
        check=True,
        timeout=600,
    )
    (wheel,) = wheels.glob("eeso-*.whl")
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    py = venv / "bin" / "python"
    site = Path(
        subprocess.run(
            [str(py), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    )
    # the wheel first, into a venv that sees nothing else (through the .pth pip would find
    # this environment's eeso and install nothing), then the path to the dependencies
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "--python",
            str(py),
            "install",
            "--no-deps",
            "-q",
            str(wheel),
        ],
        check=True,
        timeout=600,
    )
    (site / "outer.pth").write_text(sysconfig.get_path("purelib") + "\n")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    where = subprocess.run(
        [str(py), "-c", "import eeso; print(eeso.__file__)"],
        capture_output=True,
        text=True,
        check=True,
        env=env,
        cwd=tmp_path,
    ).stdout
    assert where.startswith(str(site)), where
    r = subprocess.run(
        [str(venv / "bin" / "eeso"), "run", "--out", "paper", "--json"],
        capture_output=True,
        text=True,
        env=env,
        cwd=tmp_path,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr[-3000:]
    assert (tmp_path / "paper" / "metrics.json").exists()
