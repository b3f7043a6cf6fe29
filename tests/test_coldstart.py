"""What the compiled engine compiles, and when: only what a command uses, nothing at import.

Each check runs in a fresh interpreter (this process may have compiled anything already) and
reads, after the step, which compiled functions hold machine code (compiled now or loaded
from the disk cache: both fill a dispatcher's ``overloads``).
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

pytest.importorskip("numba")

# the names of the compiled shells and shared functions that hold machine code, one JSON line
_REPORT = """
def held():
    from numba.core.registry import CPUDispatcher
    from eeso.sim import compiled
    from eeso.controllers import get_controller
    out = [n for n, f in vars(compiled).items() if isinstance(f, CPUDispatcher) and f.overloads]
    s = compiled.shells(get_controller("eeso"))
    out += [f"advance.{k}" for k, f in s.advance.items() if f.overloads]
    out += [n for n in ("controller_sample", "plant_sample") if getattr(s, n).overloads]
    print(json.dumps(sorted(out)))
"""

SHORT = {"simulation.duration": 0.05, "simulation.steady_state_from": 0.0}


def _held_after(*steps: str) -> list[list[str]]:
    """What holds machine code after each of ``steps``, run in turn in one fresh interpreter."""
    code = f"import json\n{_REPORT}\nimport eeso\nsc = eeso.load_scenario(overrides={SHORT!r})\n"
    code += "".join(f"{step}\nheld()\n" for step in steps)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=600)  # fmt: skip
    return [list(json.loads(line)) for line in out.stdout.strip().splitlines()[-len(steps) :]]


@pytest.fixture(scope="module")
def single_run() -> list[list[str]]:
    return _held_after(
        "import eeso.cli, eeso.sim.numba_engine",
        "eeso.simulate(sc, controller='eeso', backend='numba')",
        "eeso.sim.simulate_metrics(sc, controller='eeso', backend='numba')",
    )


def test_importing_the_engine_compiles_nothing(single_run: list[list[str]]) -> None:
    assert single_run[0] == []


def test_one_robot_compiles_its_methods_block_shell_only(single_run: list[list[str]]) -> None:
    # no parallel variant, no controller or plant-stepper shell, no shared helper
    assert single_run[1] == ["advance.serial"]


def test_a_metrics_only_run_uses_the_same_shell_as_the_series(
    single_run: list[list[str]],
) -> None:
    assert single_run[2] == ["advance.serial"]


@pytest.mark.slow
def test_a_batch_over_one_block_compiles_the_parallel_shell_only() -> None:
    from eeso.sim.compiled import BLOCK

    step = (f"eeso.simulate_batch(sc, {{'initial.x': [0.01 * i for i in range({BLOCK + 1})]}}, "
            "controller='eeso', backend='numba')")  # fmt: skip
    assert _held_after(step) == [["advance.parallel"]]
