"""Series files: the compiled CSV formatter against pandas and Python's own "%.10g", Parquet
round trips, the streamed files against the in-memory ones, and the CLI's free-disk check."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

import eeso
from eeso.cli import cli
from eeso.sim import simulate_to_csv, simulate_to_parquet
from eeso.sim.series_io import SeriesWriter, estimated_bytes, format_csv

pq = pytest.importorskip("pyarrow.parquet")

SHORT = {"simulation.duration": 6.0, "sensor.noise_std": [1e-3, 1e-3, 1e-3]}


def awkward_values() -> np.ndarray:
    """Specials, ties at the tenth digit, decade edges, subnormals and every exponent."""
    rng = np.random.default_rng(7)
    special = [0.0, -0.0, np.nan, np.inf, -np.inf, 5e-324, -5e-324, 2.2250738585072014e-308,
               1.7976931348623157e308, 1e-5, 1e-4, 9.9999999995e-5, 0.00099999999995, 1e10,
               9999999999.5, 9999999999.4, 1234567890.5, 1234567891.5, 12345678905.0, 0.5,
               1e16, 1e22, 1e23, 123.0, 0.1, 1 / 3, 999999999.95, 1e9, 0.125]  # fmt: skip
    wide = rng.standard_normal(6000) * 10.0 ** rng.integers(-330, 308, 6000)
    rounded = [round(float(v), int(d)) for v, d in zip(rng.standard_normal(6000),
                                                        rng.integers(0, 13, 6000), strict=True)]  # fmt: skip
    halves = rng.integers(1, 10**6, 2000) * 0.5 * 10.0 ** rng.integers(-6, 6, 2000)
    x = np.concatenate([special, wide, rounded, halves, rng.standard_normal(2000)])
    return x[: x.size // 7 * 7].reshape(-1, 7)


def test_csv_formatter_prints_what_pandas_prints() -> None:
    x = awkward_values()
    expected = pd.DataFrame(x).to_csv(header=False, index=False, float_format="%.10g")
    assert format_csv(x).decode() == expected


def test_csv_values_round_trip_to_python_ten_digits() -> None:
    # independent reference: Python's own "%.10g" of each value, parsed back exactly
    x = awkward_values()
    lines = format_csv(x).decode().splitlines()
    back = np.array([[float(f) if f else np.nan for f in line.split(",")] for line in lines])
    want = np.array([[float(f"{v:.10g}") for v in row] for row in x])
    np.testing.assert_array_equal(back, want)  # NaN == NaN here


def test_result_to_csv_is_the_pandas_file(tmp_path: Path) -> None:
    res = eeso.simulate(eeso.load_scenario(overrides=SHORT))
    res.to_csv(tmp_path / "new.csv")
    res.to_pandas().to_csv(tmp_path / "old.csv", index=False, float_format="%.10g")
    assert (tmp_path / "new.csv").read_bytes() == (tmp_path / "old.csv").read_bytes()


@pytest.mark.parametrize("controller", ["eeso", "ideal"])  # ideal: NaN observer columns
def test_parquet_keeps_every_value(tmp_path: Path, controller: str) -> None:
    res = eeso.simulate(eeso.load_scenario(overrides=SHORT), controller=controller)
    res.to_parquet(tmp_path / "s.parquet")
    back = pd.read_parquet(tmp_path / "s.parquet")
    assert list(back.columns) == list(res.to_pandas().columns)
    for name, values in res.series().items():
        np.testing.assert_array_equal(back[name].to_numpy(), values, err_msg=name)
    res.to_parquet(tmp_path / "f.parquet", precision="float32")
    small = pd.read_parquet(tmp_path / "f.parquet")
    assert small["x"].dtype == np.float32
    np.testing.assert_array_equal(small["tau_r"].to_numpy(), res.tau[:, 0].astype(np.float32))


def test_streamed_parquet_equals_result_to_parquet(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import eeso.sim.series_io as sio

    monkeypatch.setattr(sio, "ROW_GROUP", 5000)  # several row groups from 20001 samples
    sc = eeso.load_scenario(overrides={**SHORT, "simulation.duration": 20.0})
    res = eeso.simulate(sc)
    metrics = simulate_to_parquet(sc, tmp_path / "s.parquet")
    assert metrics == dict(res.metrics)
    f = pq.ParquetFile(tmp_path / "s.parquet")
    sizes = [f.metadata.row_group(g).num_rows for g in range(f.metadata.num_row_groups)]
    assert sizes == [5000, 5000, 5000, 5000, 1]
    pd.testing.assert_frame_equal(f.read().to_pandas(), res.to_pandas())
    every = simulate_to_parquet(sc, tmp_path / "e.parquet", every=10)
    assert every == metrics
    pd.testing.assert_frame_equal(
        pd.read_parquet(tmp_path / "e.parquet"), res.to_pandas().iloc[::10].reset_index(drop=True)
    )


def test_streamed_csv_every_keeps_every_kth_row(tmp_path: Path) -> None:
    sc = eeso.load_scenario(overrides=SHORT)
    simulate_to_csv(sc, tmp_path / "s.csv", every=7)
    full = eeso.simulate(sc).to_pandas().iloc[::7].reset_index(drop=True)
    lines = (tmp_path / "s.csv").read_text().splitlines()
    assert lines[0].split(",") == list(full.columns)
    back = np.array([[float(f) if f else np.nan for f in line.split(",")] for line in lines[1:]])
    want = np.vectorize(lambda v: float(f"{v:.10g}"))(full.to_numpy())
    np.testing.assert_array_equal(back, want)


def test_writer_checks_its_arguments(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="format must be one of csv, parquet"):
        SeriesWriter(tmp_path / "a", "hdf5")
    with pytest.raises(ValueError, match="precision 'float32' is for format 'parquet'"):
        SeriesWriter(tmp_path / "a", "csv", "float32")
    with pytest.raises(ValueError, match="precision must be one of"):
        eeso.simulate(eeso.load_scenario(overrides=SHORT)).to_parquet(
            tmp_path / "a", precision="f16"
        )
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize(("fmt", "precision"), [("csv", "float64"), ("parquet", "float64"),
                                                  ("parquet", "float32")])  # fmt: skip
def test_size_estimate_is_generous(tmp_path: Path, fmt: str, precision: str) -> None:
    res = eeso.simulate(eeso.load_scenario(overrides={**SHORT, "simulation.duration": 20.0}))
    path = tmp_path / "s"
    with SeriesWriter(path, fmt, precision) as w:
        w.write(res)
    size = path.stat().st_size
    assert size <= estimated_bytes(res.t.size, fmt, precision) <= 3 * size


def test_run_writes_parquet(tmp_path: Path) -> None:
    out = tmp_path / "o"
    r = CliRunner().invoke(cli, ["run", "--set", "simulation.duration=6.0", "--out", str(out),
                                 "--format", "parquet"])  # fmt: skip
    assert r.exit_code == 0, r.output
    assert sorted(p.name for p in out.iterdir()) == [
        ".eeso-written.json", "metrics.json", "scenario.toml", "series.parquet"]  # fmt: skip
    res = eeso.simulate(eeso.load_scenario(overrides={"simulation.duration": 6.0}))
    pd.testing.assert_frame_equal(pd.read_parquet(out / "series.parquet"), res.to_pandas())
    assert json.loads((out / "metrics.json").read_text())["rms_error"] == res.metrics["rms_error"]


def test_run_refuses_float32_csv(tmp_path: Path) -> None:
    r = CliRunner().invoke(cli, ["run", "--set", "simulation.duration=6.0", "--out",
                                 str(tmp_path / "o"), "--precision", "float32"])  # fmt: skip
    assert r.exit_code == 2 and "--format parquet" in r.output
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("fmt", ["csv", "parquet"])
def test_run_refuses_a_series_the_disk_cannot_hold(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, fmt: str
) -> None:
    import shutil

    need = estimated_bytes(200_001, fmt)  # 200 s at 1 kHz
    total = shutil.disk_usage(tmp_path).total

    def usage(path: object, free: int = need - 1) -> tuple[int, int, int]:
        return shutil._ntuple_diskusage(total, total - free, free)  # type: ignore[attr-defined]

    monkeypatch.setattr(shutil, "disk_usage", usage)
    out = tmp_path / "new" / "o"
    sets = ["--set", "simulation.duration=200", "--out", str(out), "--format", fmt]
    r = CliRunner().invoke(cli, ["run", *sets])
    assert r.exit_code == 2
    assert "simulation.duration = 200 s" in r.output and "200001 samples" in r.output
    assert not (tmp_path / "new").exists()
    fits = estimated_bytes(6001, fmt) + 1
    monkeypatch.setattr(shutil, "disk_usage", lambda p: usage(p, fits))
    r = CliRunner().invoke(cli, ["run", "--set", "simulation.duration=6", *sets[2:]])
    assert r.exit_code == 0, r.output  # a series that just fits is written
    assert (out / f"series.{fmt}").is_file()


def test_run_in_the_other_format_removes_the_old_series(tmp_path: Path) -> None:
    out = tmp_path / "o"
    base = ["run", "--set", "simulation.duration=6.0", "--out", str(out)]
    assert CliRunner().invoke(cli, base).exit_code == 0
    assert CliRunner().invoke(cli, [*base, "--format", "parquet"]).exit_code == 0
    assert (out / "series.parquet").is_file() and not (out / "series.csv").exists()


def test_size_estimate_bounds_the_longest_fields() -> None:
    x = np.full((100, 38), -1.234567891e-308)  # 17 characters a field, the longest
    assert len(format_csv(x)) == 100 * 38 * 18 <= estimated_bytes(100)


def test_run_writes_a_held_series_as_parquet(tmp_path: Path) -> None:
    # MuJoCo runs keep their series in memory: it goes through Result.to_parquet
    pytest.importorskip("mujoco")
    from eeso.plants.mujoco import simulate_mujoco

    sets = {"simulation.duration": 1.0, "simulation.steady_state_from": 0.5,
            "actuator.torque_limit": 3.0}  # fmt: skip
    args = [a for k, v in sets.items() for a in ("--set", f"{k}={v}")]
    out = tmp_path / "o"
    r = CliRunner().invoke(cli, ["run", "--plant", "mujoco", *args, "--out", str(out),
                                 "--format", "parquet", "--precision", "float32"])  # fmt: skip
    assert r.exit_code in (0, 3), r.output
    want = simulate_mujoco(eeso.load_scenario(overrides=sets)).to_pandas().astype(np.float32)
    pd.testing.assert_frame_equal(pd.read_parquet(out / "series.parquet"), want)
