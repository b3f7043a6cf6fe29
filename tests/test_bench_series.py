"""benchmarks/bench_series.py and benchmarks/machine.py at a tiny size: correctness only."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parent.parent / "benchmarks"


def _load(name: str):  # type: ignore[no-untyped-def]
    sys.path.insert(0, str(BENCH))
    spec = importlib.util.spec_from_file_location(name, BENCH / f"{name}.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_machine_names_the_cpu_and_its_vector_width() -> None:
    info = _load("machine").cpu()
    assert info["model"] and info["vector_bits"] in (128, 256, 512) and info["cpus"] >= 1
    assert all(
        f in ("sse4_2", "avx", "avx2", "fma") or f.startswith("avx512") for f in info["flags"]
    )


def test_series_bench_runs_every_case(tmp_path: Path) -> None:
    bench = _load("bench_series")
    out = bench.main(["--samples", "3001", "--old-samples", "3001", "--repeats", "1",
                      "--json", str(tmp_path / "s.json")])  # fmt: skip
    names = [r["case"] for r in out["cases"]]
    assert names[0].startswith("simulate_metrics") and len(names) == 6
    files = [r for r in out["cases"] if r["bytes_per_sample"] == r["bytes_per_sample"]]
    assert len(files) == 4 and all(r["bytes_per_sample"] > 10 for r in files)
    assert out["cases"][0]["x_simulation"] == 1.0
    assert (tmp_path / "s.json").stat().st_size > 0
