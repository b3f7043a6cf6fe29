"""The ``Examples`` sections of the public docstrings run and give what they show.

Only modules with at least one real example (not ``# doctest: +SKIP``) are tested here;
a module without one is not counted as tested, and :func:`test_example_coverage` keeps the
count of modules that have one from shrinking.
"""

from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

import eeso

MODULES = ["eeso", *sorted(m.name for m in pkgutil.walk_packages(eeso.__path__, "eeso."))]
FINDER = doctest.DocTestFinder()
FLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE

#: fewest modules with a real example (the count when this test was written, of 97)
MIN_MODULES_WITH_EXAMPLES = 59


def real_examples(name: str) -> int:
    """Number of examples in module ``name`` that doctest runs (``+SKIP`` ones do not count)."""
    module = importlib.import_module(name)
    return sum(
        1
        for test in FINDER.find(module)
        for example in test.examples
        if not example.options.get(doctest.SKIP, False)
    )


COUNTS = {name: real_examples(name) for name in MODULES}
WITH_EXAMPLES = [name for name, n in COUNTS.items() if n > 0]


@pytest.mark.parametrize("name", WITH_EXAMPLES)
def test_docstring_examples(name: str) -> None:
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=FLAGS)
    assert result.attempted >= COUNTS[name] > 0
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples failed in {name}"


def test_example_coverage() -> None:
    assert sum(COUNTS.values()) >= 50
    assert len(WITH_EXAMPLES) >= MIN_MODULES_WITH_EXAMPLES, (
        f"{len(WITH_EXAMPLES)} of {len(MODULES)} modules have a real example; without one: "
        + ", ".join(n for n in MODULES if not COUNTS[n])
    )


def test_skipped_examples_are_not_counted() -> None:
    parser = doctest.DocTestParser()
    test = parser.get_doctest(
        ">>> 1 + 1  # doctest: +SKIP\n2\n>>> 2 * 3\n6\n", {}, "demo", "demo.py", 0
    )
    real = [e for e in test.examples if not e.options.get(doctest.SKIP, False)]
    assert [e.source.strip() for e in real] == ["2 * 3"]
