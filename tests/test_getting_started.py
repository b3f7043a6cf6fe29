"""docs/getting-started.md names every ``eeso`` command in its table of commands."""

from __future__ import annotations

import re
from pathlib import Path

from eeso.cli import cli

PAGE = Path(__file__).resolve().parents[1] / "docs" / "getting-started.md"


def test_every_command_is_in_the_getting_started_table() -> None:
    text = PAGE.read_text()
    table = text.split("## On the command line", 1)[1].split("\n\n", 2)[1]
    listed = set(re.findall(r"^\| `eeso (\w+)", table, flags=re.M))
    assert listed == set(cli.commands), sorted(set(cli.commands) ^ listed)
