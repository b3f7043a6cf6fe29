"""The documentation site's sources: generated references complete, nav whole, README a front door."""

from __future__ import annotations

import re
import sys
from pathlib import Path
from typing import Any

import click
import pytest
import yaml
from pydantic import BaseModel

import eeso
from eeso.cli import cli

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
sys.path.insert(0, str(DOCS / "gen"))

from cli_reference import cli_markdown  # noqa: E402
from scenario_reference import _unit, keys, scenario_markdown  # noqa: E402

SCHEMA = eeso.Scenario.model_json_schema()


def _tables(markdown: str) -> dict[str, dict[str, list[str]]]:
    """``{section heading: {key: [type, default, unit, allowed]}}`` from the generated page."""
    out: dict[str, dict[str, list[str]]] = {}
    head = ""
    for line in markdown.splitlines():
        if line.startswith("## "):
            head = line[3:]
            out[head] = {}
        m = re.match(r"^\| `([^`]+)` \| (.*) \|$", line)
        if m and head:
            out[head][m.group(1)] = [c.strip() for c in m.group(2).split(" | ")]
    return out


def _sections() -> dict[str, type[BaseModel]]:
    """Plain (non-union) scenario sections, walked through pydantic's ``model_fields``."""
    out: dict[str, type[BaseModel]] = {}

    def walk(prefix: str, model: type[BaseModel]) -> None:
        out[prefix] = model
        for name, field in model.model_fields.items():
            ann = field.annotation
            if isinstance(ann, type) and issubclass(ann, BaseModel):
                walk(f"{prefix}.{name}", ann)

    for name, field in eeso.Scenario.model_fields.items():
        ann = field.annotation
        if isinstance(ann, type) and issubclass(ann, BaseModel):
            walk(name, ann)
    return out


def test_scenario_reference_lists_every_key_with_its_default() -> None:
    tables = _tables(scenario_markdown(SCHEMA))
    defaults = eeso.Scenario().model_dump(mode="json", by_alias=True)  # keys as in the file
    sections = _sections()
    assert {"robot", "initial", "observer", "controller", "controller.model", "simulation"} <= set(
        sections
    )
    for section, model in sections.items():
        table = tables[f"`[{section}]`"]
        leaves = {
            f.alias or k
            for k, f in model.model_fields.items()
            if not (isinstance(f.annotation, type) and issubclass(f.annotation, BaseModel))
        }
        assert set(table) == leaves, section
        value: Any = defaults
        for part in section.split("."):
            value = value[part]
        for key in leaves:
            shown = table[key][1]
            expected = "unset" if value[key] is None else None
            if expected is None and not isinstance(value[key], (list, dict)):
                expected = f"`{value[key]!r}`".replace("'", '"')
            if expected is not None:
                assert shown == expected, f"{section}.{key}: {shown} != {expected}"


def test_scenario_reference_ranges_match_what_validation_refuses() -> None:
    table = _tables(scenario_markdown(SCHEMA))
    assert table["`[robot]`"]["l"][3] == "(0, 1e6]"
    assert table["`[simulation]`"]["substeps"][3] == "[1, 1000]"
    assert table["`[observer]`"]["discretisation"][3] == '`"euler"`, `"zoh"`'
    # the boundaries shown are the ones the schema enforces
    for good, bad in (
        ({"robot.l": 1e6}, {"robot.l": 0.0}),
        ({"simulation.substeps": 1000}, {"simulation.substeps": 1001}),
    ):
        eeso.load_scenario(overrides=good)
        with pytest.raises(ValueError, match=next(iter(bad))):
            eeso.load_scenario(overrides=bad)


def test_every_scenario_key_has_a_unit() -> None:
    missing = [
        dotted for dotted, model, field, node in keys(SCHEMA) if _unit(model, field, node) is None
    ]
    assert missing == [], f"add the unit of {missing} to docs/gen/scenario_reference.py UNITS"
    units = _tables(scenario_markdown(SCHEMA))
    assert units["`[robot]`"]["j"][2] == "kg m²"
    assert units["`[simulation]`"]["dt"][2] == "s"


def _commands(group: click.Group, prefix: str) -> dict[str, click.Command]:
    out: dict[str, click.Command] = {}
    for name, cmd in group.commands.items():
        out[f"{prefix} {name}"] = cmd
        if isinstance(cmd, click.Group):
            out.update(_commands(cmd, f"{prefix} {name}"))
    return out


def test_cli_reference_has_every_command_and_option() -> None:
    page = cli_markdown(cli)
    commands = _commands(cli, "eeso")
    assert {"eeso run", "eeso sweep", "eeso reproduce", "eeso analyze"} <= set(commands)
    for path, cmd in commands.items():
        section = page.split(f"## `{path}`\n", 1)[1].split("\n## ", 1)[0]
        for param in cmd.params:
            if isinstance(param, click.Option) and not param.hidden:
                assert max(param.opts, key=len) in section, f"{path} {param.opts}"
    assert "--plot" in page.split("## `eeso run`", 1)[1].split("\n## ", 1)[0]


def _nav_files(node: Any) -> list[str]:
    if isinstance(node, str):
        return [node]
    if isinstance(node, list):
        return [f for item in node for f in _nav_files(item)]
    if isinstance(node, dict):
        return [f for value in node.values() for f in _nav_files(value)]
    return []


def test_nav_pages_exist_or_are_generated() -> None:
    config = yaml.safe_load((ROOT / "mkdocs.yml").read_text())
    generated = {"reference/scenario.md", "reference/cli.md", "benchmarks.md"}
    pytest.importorskip("mkdocs", reason="the site's hooks need the docs extra (mkdocs)")
    from hooks import PENDING

    nav = _nav_files(config["nav"])
    assert {"reference/api.md", "reference/scenario.md", "reference/cli.md"} <= set(nav)
    for page in nav:
        assert (DOCS / page).is_file() or page in generated | set(PENDING), page
    python = config["plugins"][2]["mkdocstrings"]["handlers"]["python"]
    assert python["options"]["docstring_style"] == "numpy"


def test_api_page_documents_the_entry_points() -> None:
    page = (DOCS / "reference" / "api.md").read_text()
    for name in (
        "simulate",
        "simulate_batch",
        "Controller",
        "load_scenario",
        "Result",
        "BatchResult",
    ):
        assert f"::: eeso.{name}\n" in page
        assert hasattr(eeso, name)


def test_readme_is_a_front_door() -> None:
    text = (ROOT / "README.md").read_text()
    assert len(text.encode()) <= 12 * 1024
    assert "pip install . && eeso reproduce --out reproduction" in text
    assert 'pip install ".[test]" && python -m pytest' in text
    ci = (ROOT / ".ci" / "run").read_text()
    assert "mkdocs build --strict" in ci
    for target in re.findall(r"\]\(((?!https?://)[^)#]+)\)", text):
        assert (ROOT / target).exists(), target


def _readme_commands() -> tuple[str, str]:
    """The README's set-up and test commands: the one-line bash blocks under "Set up"."""
    text = (ROOT / "README.md").read_text()
    section = text.split("## Set up", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```bash\n(.*?)\n```", section, flags=re.S)
    assert len(blocks) == 2 and all("\n" not in b for b in blocks), blocks
    return blocks[0], blocks[1]


def test_ci_runs_the_readme_commands_as_written_before_anything_else() -> None:
    setup, tests = _readme_commands()
    assert setup.startswith("python3 -m venv .venv && ") and "pip install ." in setup
    assert tests == 'pip install ".[test]" && python -m pytest'
    lines = [ln.strip() for ln in (ROOT / ".ci" / "run").read_text().splitlines()]
    code = [ln for ln in lines if ln and not ln.startswith("#")]
    assert setup in code and tests in code
    # nothing pip-installs or makes another environment before the README's two lines
    first = code.index(setup)
    between = code[first + 1 : code.index(tests)]
    # nothing between them installs anything or makes another environment
    assert between and not any(re.search(r"\bpip\b|python3? -m venv", ln) for ln in between)
    assert not any(re.search(r"\bpip\b|venv", ln) for ln in code[:first])
    # and they run on a fresh copy, not in a checkout that may hold .venv or reproduction/
    assert any(ln.startswith('cd "$WORK"') for ln in code[:first])


@pytest.mark.slow
def test_example_notebook_runs_and_shows_the_headline() -> None:
    nbclient = pytest.importorskip("nbclient", reason="needs the docs extra")
    nbformat = pytest.importorskip("nbformat", reason="needs the docs extra")
    pytest.importorskip("ipykernel", reason="needs the docs extra (a Python kernel)")

    nb = nbformat.read(DOCS / "notebooks" / "headline.ipynb", as_version=4)
    nbclient.NotebookClient(nb, timeout=300, kernel_name="python3").execute()
    text = "".join(
        o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
    )
    ratio = float(re.search(r"ESO / EESO: ([0-9.]+)x", text).group(1))  # type: ignore[union-attr]
    assert 10.0 < ratio < 20.0  # README: 15x
    images = [o for c in nb.cells for o in c.get("outputs", []) if "image/png" in o.get("data", {})]
    assert len(images) == 2


def test_robustness_tutorial_step_4_prints_what_the_page_shows() -> None:
    page = (DOCS / "tutorials" / "robustness.md").read_text()
    step = page.split("## 4. Without Dask, in memory", 1)[1]
    code = re.search(r"```python\n(.*?)```", step, flags=re.S).group(1)  # type: ignore[union-attr]
    shown = re.search(r"```text\n(.*?)```", step, flags=re.S).group(1)  # type: ignore[union-attr]
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        exec(compile(code, "robustness.md", "exec"), {})
    lines = [ln.rstrip() for ln in buf.getvalue().splitlines()]
    assert lines == [ln.rstrip() for ln in shown.splitlines()]
    # the prose's claims, from the same output: the bandwidth moves the steady error
    means = [float(ln.split()[-2]) for ln in lines[8:12]]
    assert means == sorted(means, reverse=True) and means[0] > 5 * means[-1]


#: files the core-loop refactor rewrites and cleans itself (remove each once it is clean)
_NOT_YET_CLEAN: set[str] = set()


def test_no_shipped_file_cites_a_file_that_does_not_ship() -> None:
    # the contracts are docs/reference/contracts.md; nothing cites the specification and
    # style notes the project was built from, which are not part of it
    pattern = re.compile("|".join((r"\bSP" + r"EC\b", r"\bSTY" + r"LE\.md\b", "/work/" + "shared")))
    roots = ["src", "docs", "examples", "tests", "benchmarks"]
    files = [p for r in roots for p in (ROOT / r).rglob("*") if p.is_file()]
    files += [ROOT / n for n in ("README.md", "BENCHMARKS.md", "mkdocs.yml", "pyproject.toml")]
    offenders = []
    for path in files:
        rel = path.relative_to(ROOT).as_posix()
        if rel in _NOT_YET_CLEAN or path.suffix in (
            ".png",
            ".gif",
            ".pyc",
            ".parquet",
            ".nbi",
            ".nbc",
        ):
            continue
        text = path.read_text(encoding="utf-8", errors="replace")
        offenders += [
            f"{rel}:{text[: m.start()].count(chr(10)) + 1}" for m in pattern.finditer(text)
        ]
    assert offenders == []
    assert (DOCS / "reference" / "contracts.md").is_file()
