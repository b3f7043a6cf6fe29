"""MISRA C:2012 (cppcheck's addon): no finding outside the deviation list shipped with the code.

Every method and precision is exported for the paper scenario and for one with every
actuator limit set (so that the limit code is printed too) and checked with
``cppcheck --addon=misra --std=c99``. Skips without cppcheck (``apt-get install cppcheck``;
``.ci/run`` installs it).
"""

from __future__ import annotations

from pathlib import Path

import pytest

import eeso
from eeso.embedded import embeddable
from eeso.export import PRECISIONS, generate_c
from eeso.export.misra import DEVIATIONS, cppcheck, deviation_text, findings, undeviated
from eeso.export.templates import MARKER

pytestmark = pytest.mark.skipif(cppcheck() is None, reason="no cppcheck (apt-get install cppcheck)")

LIMITS = {
    "actuator.torque_limit": 40.0,
    "actuator.torque_rate_limit": 5000.0,
    "actuator.wheel_speed_limit": 30.0,
}
FIXED = ("eeso", "eso", "eso-ff", "pid", "smc")  # the methods --precision fixed exports
SHORT = {"simulation.duration": 2.5, "simulation.steady_state_from": 1.5}  # fixed: its range run


def _cases() -> list[tuple[str, str]]:
    return [
        (m, p) for p in PRECISIONS for m in embeddable() if p != "fixed" or m in FIXED
    ]  # fmt: skip


@pytest.mark.parametrize("limits", [False, True], ids=["paper", "limits"])
@pytest.mark.parametrize("method, precision", _cases())
def test_no_finding_outside_the_deviation_list(
    tmp_path: Path, method: str, precision: str, limits: bool
) -> None:
    if precision == "fixed" and limits:
        pytest.skip("precision 'fixed' refuses a torque limit (tests/test_export_fixed.py)")
    sc = eeso.load_scenario(overrides=SHORT | (LIMITS if limits else {}))
    generate_c(sc, method, precision=precision).write(tmp_path)
    found = findings(tmp_path)
    assert found, "the addon reported nothing at all: was it run?"  # 2.5 on the header
    assert undeviated(found) == []


def test_the_check_sees_a_finding_that_is_not_deviated(tmp_path: Path) -> None:
    """A rule broken where no deviation allows it is reported (the check can fail): an
    early return (15.5, deviated only in the functions named) in another function."""
    generate_c(eeso.load_scenario(), "eso").write(tmp_path)
    src = tmp_path / "eeso_controller.c"
    extra = (
        "int eeso_extra(int a)\n{\n    if (a > 0) {\n        return 1;\n    }\n    return 0;\n}\n"
    )
    src.write_text(src.read_text() + extra)
    left = undeviated(findings(tmp_path))
    assert {f.rule for f in left} == {"8.4", "15.5"}  # no prototype; an early return
    assert [f.scope for f in left if f.rule == "15.5"] == ["eeso_extra"]


def test_the_deviation_list_ships_beside_the_code() -> None:
    code = generate_c(eeso.load_scenario(), "eeso")
    text = code.files["eeso_controller_misra.txt"]
    assert text == deviation_text(MARKER) and text.startswith(MARKER)
    for d in DEVIATIONS:
        assert f"Rule {d.rule}" in text and d.where in text and d.why in text
    docs = (Path(__file__).resolve().parents[1] / "docs" / "c_export.md").read_text()
    for d in DEVIATIONS:  # and in the docs, rule by rule
        assert f"| {d.rule.split()[0]} |" in docs
