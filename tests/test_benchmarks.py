"""The benchmark harness (benchmarks/bench_engine.py) runs at a tiny size: correctness only."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parent.parent / "benchmarks" / "bench_engine.py"


@pytest.fixture(scope="module")
def bench():  # type: ignore[no-untyped-def]
    spec = importlib.util.spec_from_file_location("bench_engine", BENCH)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_tiny_run_reports_every_case(bench, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    out = bench.main(["--tiny", "--skip", "control", "--json", str(tmp_path / "b.json")])
    names = [r["case"] for r in out["episodes"]]
    assert names[0] == "eeso compiled (series)" and "eeso NumPy" in names
    assert out["episodes"][0]["ratio"] == 1.0
    assert all(r["median_s"] > 0 for r in out["episodes"])
    assert [b["n"] for b in out["batches"]] == [1, 300]
    assert all(b["robot_steps_per_s"] > 0 and b["diverged"] == 0 for b in out["batches"])
    assert (tmp_path / "b.json").stat().st_size > 0


def test_alternatives_agree_with_eeso(bench) -> None:  # type: ignore[no-untyped-def]
    """The independent loops track the paper circle like eeso does (same loop, same numbers)."""
    import eeso

    duration = 2.0
    sc = eeso.load_scenario(
        overrides={"simulation.duration": duration, "simulation.steady_state_from": 0.0}
    )
    res = eeso.simulate(sc, backend="numba")
    e = res.heading_error
    rms_eeso = math.sqrt(float((e[:-1] ** 2).mean()))
    assert bench.python_loop(duration) == pytest.approx(rms_eeso, rel=1e-9)
    sol = bench.scipy_loop(duration)
    assert sol.success
    # the continuous loop (no sampling) ends within 1 mm of the sampled one
    x, y, phi = sol.y[0, -1], sol.y[1, -1], sol.y[2, -1]
    assert abs(x - res.state[-1, 0]) < 1e-3 and abs(y - res.state[-1, 1]) < 1e-3
    assert abs(phi - res.state[-1, 2]) < 1e-3
    resp = bench.control_loop(0.2)
    assert resp.outputs.shape[-1] == 201
