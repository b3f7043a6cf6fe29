"""benchmarks/bench_one_robot.py at a tiny size: every stage is timed (no timing asserted)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

pytest.importorskip("numba")
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))


def test_every_stage_is_timed() -> None:
    import bench_one_robot

    out = bench_one_robot.main(["--duration", "0.2", "--repeats", "1"])
    assert len(out) == 11
    for stage in ("inputs (InputStream, NumPy)", "compiled loop, metrics only",
                  "Result.from_trace (views, as eeso.simulate)", "whole: eeso.simulate (series)"):
        assert stage in out
    assert all(sec >= 0.0 for sec in out.values())
