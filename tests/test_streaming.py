"""Series streamed to disk chunk by chunk: the same file as the in-memory route, bounded memory."""

from __future__ import annotations

import tracemalloc
from pathlib import Path

import pytest

import eeso
from eeso.sim import simulate_to_csv


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_streamed_csv_equals_result_to_csv(tmp_path: Path, backend: str) -> None:
    sc = eeso.load_scenario(
        overrides={"simulation.duration": 6.0, "sensor.noise_std": [1e-3, 1e-3, 1e-3]}
    )
    res = eeso.simulate(sc, backend=backend)
    res.to_csv(tmp_path / "a.csv")
    metrics = simulate_to_csv(sc, tmp_path / "b.csv", backend=backend)
    assert (tmp_path / "a.csv").read_text() == (tmp_path / "b.csv").read_text()
    assert metrics == dict(res.metrics)


def test_streamed_csv_stops_at_divergence(tmp_path: Path) -> None:
    sc = eeso.load_scenario(
        overrides={"simulation.duration": 6.0, "robot.l": 0.15, "initial.x": -2.0,
                   "simulation.divergence_threshold": 20.0}
    )  # fmt: skip
    res = eeso.simulate(sc)
    assert res.diverged
    res.to_csv(tmp_path / "a.csv")
    simulate_to_csv(sc, tmp_path / "b.csv")
    assert (tmp_path / "a.csv").read_text() == (tmp_path / "b.csv").read_text()


def test_streamed_memory_does_not_grow_with_the_horizon(tmp_path: Path) -> None:
    simulate_to_csv(eeso.load_scenario(), tmp_path / "warm.csv")  # compile, load caches first

    def peak(duration: float) -> int:
        sc = eeso.load_scenario(overrides={"simulation.duration": duration})
        tracemalloc.start()
        simulate_to_csv(sc, tmp_path / f"{duration}.csv")
        _, top = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        return top

    short, long = peak(10.0), peak(100.0)  # 1e4 and 1e5 samples (the full trace: 58 MB)
    assert long < 1.2 * short and long < 30e6
    assert len((tmp_path / "100.0.csv").read_text().splitlines()) == 100_002


def test_eeso_run_out_streams_the_same_series(tmp_path: Path) -> None:
    # eeso run --out writes the series as it is computed: the file Result.to_csv writes
    from click.testing import CliRunner

    from eeso.cli import cli

    sets = ["--set", "simulation.duration=6.0"]
    r = CliRunner().invoke(cli, ["run", *sets, "--out", str(tmp_path / "o")])
    assert r.exit_code == 0, r.output
    sc = eeso.load_scenario(overrides={"simulation.duration": 6.0})
    eeso.simulate(sc).to_csv(tmp_path / "ref.csv")
    assert (tmp_path / "o" / "series.csv").read_text() == (tmp_path / "ref.csv").read_text()
