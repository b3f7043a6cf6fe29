"""MkDocs hooks: pages generated at build time (never written into ``docs/``).

- ``reference/scenario.md`` from the scenario schema (:mod:`scenario_reference`);
- ``reference/cli.md`` from the click commands (:mod:`cli_reference`);
- ``benchmarks.md`` from the repository's ``BENCHMARKS.md``;
- a short placeholder for a page of the navigation whose file another change has not
  written yet (an existing file is always used as it is).
"""

from __future__ import annotations

import logging
import re
import sys
from pathlib import Path
from typing import Any

from mkdocs.structure.files import File, Files

sys.path.insert(0, str(Path(__file__).parent))

from cli_reference import cli_markdown  # noqa: E402
from scenario_reference import scenario_markdown  # noqa: E402

#: nav pages other work writes; a placeholder stands in until the file exists
PENDING = {
    "bounds.md": "Bounds",
    "reliability.md": "Reliability",
    "c_export.md": "C export",
    "explorer.md": "Explorer",
}

#: docstring defects in modules this site does not own, reported to their owners: a
#: warning at exactly these places is shown as information (any other one still fails)
KNOWN_DOCSTRING_DEFECTS = ("src/eeso/embedded.py:276:",)


class _KnownDefects(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        if record.levelno == logging.WARNING and any(
            k in record.getMessage() for k in KNOWN_DOCSTRING_DEFECTS
        ):
            record.levelno, record.levelname = logging.INFO, "INFO"
        return True


logging.getLogger("mkdocs.plugins.griffe").addFilter(_KnownDefects())

_LINK = re.compile(r"\[([^\]]*)\]\((?!https?://|#)([^)]+)\)")


def _repo_links_as_text(text: str) -> str:
    """Links into the repository (not the site) become code spans: the site has no such page."""
    return _LINK.sub(lambda m: f"{m.group(1)} (`{m.group(2)}`)", text)


def on_files(files: Files, config: Any) -> Files:
    """Add the generated pages to the site's files."""
    import eeso
    from eeso.cli import cli

    root = Path(config["docs_dir"]).parent
    pages = {
        "reference/scenario.md": scenario_markdown(eeso.Scenario.model_json_schema()),
        "reference/cli.md": cli_markdown(cli),
        "benchmarks.md": _repo_links_as_text((root / "BENCHMARKS.md").read_text()),
    }
    for name, title in PENDING.items():
        if not (Path(config["docs_dir"]) / name).exists():
            pages[name] = f"# {title}\n\nThis page is being written.\n"
    for uri, content in pages.items():
        files.append(File.generated(config, uri, content=content))
    return files
