"""Operations per sample in the generated C: counted, and checked against hand counts."""

from __future__ import annotations

import pytest

import eeso

pytest.importorskip("sympy")  # the C export traces the sample symbolically

from eeso.analysis.operations import operation_counts, written_ops  # noqa: E402


@pytest.fixture(scope="module")
def counts() -> dict[str, object]:
    sc = eeso.load_scenario()
    return {c: operation_counts(sc, c) for c in ("eeso", "eso", "eso-ff")}


def test_observer_update_matches_a_hand_count(counts) -> None:  # type: ignore[no-untyped-def]
    # forward Euler of the third-order observer, per axis, with e1 = y - z1 folded into
    # each line as the generated C writes it:
    #   z1+ = a y + b z1 + Ts z2                      3 mul, 2 add
    #   z2+ = Ts U + c y - c z1 + z2 + Ts z3          4 mul, 4 add
    #   z3+ = d y - d z1 + z3                         2 mul, 2 add
    per_axis = (3 + 2) + (4 + 4) + (2 + 2)
    for c in counts.values():
        assert c.observer_folded == 2 * per_axis  # type: ignore[attr-defined]
        # as written: the 1.0 * z2, 1.0 * z3 factors of both axes on top
        assert c.observer_written == 2 * per_axis + 4  # type: ignore[attr-defined]


def test_the_differences_are_the_laws_terms(counts) -> None:  # type: ignore[no-untyped-def]
    ee, es, ff = counts["eeso"], counts["eso"], counts["eso-ff"]
    # the ESO's law has z2 - r' where the EESO's has z2 (its y = p - r is the law's e):
    # one subtraction per axis; eso-ff adds r'' on each axis
    assert es.folded - ee.folded == 2  # type: ignore[attr-defined]
    assert ff.folded - es.folded == 2  # type: ignore[attr-defined]
    assert ee.reference_parts == ("r",)  # type: ignore[attr-defined]
    assert es.reference_parts == ("r", "r'")  # type: ignore[attr-defined]
    assert ff.reference_parts == ("r", "r'", "r''")  # type: ignore[attr-defined]
    assert ee.trig_calls_written == es.trig_calls_written > 2  # type: ignore[attr-defined]


def test_written_ops_counts_unary_minus_and_calls() -> None:
    assert written_ops("a*b + c/d - e") == {"add": 2, "mul": 1, "div": 1, "neg": 0, "call": 0}
    assert written_ops("-(a + b)*eeso_sin(-x)") == {
        "add": 1,
        "mul": 1,
        "div": 0,
        "neg": 2,
        "call": 1,
    }
