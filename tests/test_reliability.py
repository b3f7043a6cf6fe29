"""Hostile input and faults (issue 14): every refusal names the key and its range before any
work; integers stay integers; sweeps survive a full disk, changed, copied and duplicate parts,
another backend on resume, a bad scheduler address; Dask leaves nothing in the temp folder."""

from __future__ import annotations

import errno
import json
import math
import tempfile
import tracemalloc
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

import eeso
from eeso.cli import cli
from eeso.scenario import MAX_SEED, ScenarioError, load_scenario
from eeso.sweep import SweepError, load_results, load_sweep, run_sweep
from eeso.sweep.runner import connect

if TYPE_CHECKING:
    from distributed import Client

# --- scenario keys -----------------------------------------------------------------------

POSITIVE = [
    "robot.m", "robot.j", "robot.r", "robot.R", "robot.l", "reference.radius",
    "controller.kp", "controller.kd", "controller.sample_period", "controller.model.l",
    "simulation.duration", "simulation.dt", "simulation.divergence_threshold",
    "simulation.convergence_tolerance", "actuator.torque_limit", "actuator.torque_rate_limit",
    "actuator.wheel_speed_limit", "observer.bandwidth",
]  # fmt: skip
SIGNED = ["initial.x", "initial.y", "initial.phi", "initial.v", "reference.omega",
          "disturbance.v.amplitude", "disturbance.w.omega", "reference.phase"]  # fmt: skip
NON_NEGATIVE = ["simulation.steady_state_from", "sensor.delay_samples", "sensor.seed"]


def refusal(overrides: dict[str, Any]) -> str:
    with pytest.raises(ScenarioError) as err:
        load_scenario(overrides=overrides)
    return str(err.value)


@pytest.mark.parametrize("key", POSITIVE + SIGNED + NON_NEGATIVE)
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, 1e308, -1e308])
def test_every_numeric_key_refuses_non_finite_and_huge_values(key: str, value: float) -> None:
    msg = refusal({key: value})
    assert key in msg and ("expects" in msg or "finite" in msg)


@pytest.mark.parametrize("key", POSITIVE)
@pytest.mark.parametrize("value", [0.0, -1.0])
def test_positive_keys_refuse_zero_and_negative_naming_the_range(key: str, value: float) -> None:
    msg = refusal({key: value})
    assert key in msg and "(0, " in msg  # the open lower end of the allowed range


@pytest.mark.parametrize("key", NON_NEGATIVE)
def test_non_negative_keys_refuse_negative(key: str) -> None:
    msg = refusal({key: -1})
    assert key in msg and "[0, " in msg


def test_a_billion_second_run_is_refused_with_its_step_count_and_memory() -> None:
    msg = refusal({"simulation.duration": 1e9})
    steps = 1e9 / 1e-3  # the default dt
    assert f"{steps:.3g} steps" in msg
    assert f"{steps * 580 / 1024**4:.1f} TiB" in msg  # 580 B per recorded step


def test_seeds_stay_integers_up_to_the_documented_maximum() -> None:
    assert MAX_SEED == 2**53
    sc = load_scenario(overrides={"sensor.seed": 2**53})
    assert type(sc.sensor.seed) is int and sc.sensor.seed == 9007199254740992
    for key in ("sensor.seed", "disturbance.v.0.seed"):
        overrides: dict[str, Any] = {key: 10**400}
        if key.startswith("disturbance"):
            overrides = {"disturbance.v": [{"type": "ou", "std": 1.0, "seed": 10**400}]}
        msg = refusal(overrides)
        assert "seed" in msg and "9007199254740992" in msg and "401 characters" in msg
    assert "sensor.seed" in refusal({"sensor.seed": 2**53 + 1})
    assert "sensor.seed" in refusal({"sensor.seed": 1.0})  # a float is not a seed


def test_neighbouring_large_seeds_give_different_noise() -> None:
    tiny = {"simulation.duration": 0.02, "simulation.steady_state_from": 0.0}
    noise = {"sensor.noise_std": [0.01, 0.01, 0.0], **tiny}
    a = eeso.simulate(load_scenario(overrides={**noise, "sensor.seed": 2**53}))
    b = eeso.simulate(load_scenario(overrides={**noise, "sensor.seed": 2**53 - 1}))
    assert not np.array_equal(a.measurement, b.measurement)


def test_files_that_are_not_utf8_toml_or_are_folders_are_refused(tmp_path: Path) -> None:
    bad = tmp_path / "latin1.toml"
    bad.write_bytes("[robot]\n# r\xe9glage\nl = 0.8\n".encode("latin-1"))
    with pytest.raises(ScenarioError, match=r"not UTF-8 text \(byte 0xe9 at offset 11\)"):
        load_scenario(bad)
    with pytest.raises(ScenarioError, match="is a directory"):
        load_scenario("examples")
    csv = tmp_path / "ref.toml"
    csv.write_text('[reference]\ntype = "csv"\npath = "."\n')
    with pytest.raises(ScenarioError, match=r"reference.path: .*is a directory"):
        load_scenario(csv)
    with pytest.raises(ScenarioError, match="overrides: expected a mapping"):
        load_scenario(overrides=[("robot.l", 0.8)])  # type: ignore[arg-type]
    with pytest.raises(ScenarioError, match="path: expected a TOML file path"):
        load_scenario({"robot": {"l": 0.8}})  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "text",
    [
        "",  # the default: a list of one sine term
        '[disturbance]\nv = { type = "sine", amplitude = 1.0, omega = 1.0 }\n',
        '[disturbance]\nv = [{ type = "sine", amplitude = 1.0, omega = 1.0 }]\n',
    ],
)
def test_term_keys_work_with_and_without_index_whatever_the_file_form(
    tmp_path: Path, text: str
) -> None:
    path = tmp_path / "s.toml"
    path.write_text(text)
    by_index = load_scenario(path, {"disturbance.v.0.omega": 2.0})
    by_name = load_scenario(path, {"disturbance.v.amplitude": 2.0})
    assert by_index.disturbance.v[0].omega == 2.0  # type: ignore[union-attr]
    assert by_name.disturbance.v[0].amplitude == 2.0  # type: ignore[union-attr]
    with pytest.raises(ScenarioError) as err:
        load_scenario(path, {"disturbance.v.3.amplitude": 2.0})
    assert "disturbance.v.3.amplitude" in str(err.value) and "there is no term 3" in str(err.value)


def test_messages_name_the_key_as_typed_and_say_what_is_expected() -> None:
    msg = refusal({"robot.l": "abc"})
    assert "robot.l" in msg and "expects a finite number in (0, 1e+06]" in msg
    assert "l = 0" not in msg
    assert "l = 0 makes Pi singular" in refusal({"robot.l": 0.0})
    msg = refusal({"disturbance.v.amplitude": "x"})
    assert msg.split("\n")[1].lstrip().startswith("disturbance.v.amplitude")


def test_convergence_tolerance_has_a_documented_default_and_range() -> None:
    assert load_scenario().simulation.convergence_tolerance == 0.5
    assert load_scenario(overrides={"simulation.convergence_tolerance": 0.1}).simulation.convergence_tolerance == 0.1  # fmt: skip


@pytest.mark.parametrize(
    "setting",
    ["simulation.duration=1e308", "controller.sample_period=1e308",
     "simulation.divergence_threshold=1e308", f"sensor.seed={10**400}", "simulation.duration=1e9",
     "robot.l=abc", "disturbance.v.3.amplitude=1"],
)  # fmt: skip
def test_cli_exits_2_and_writes_nothing_on_hostile_settings(tmp_path: Path, setting: str) -> None:
    out = tmp_path / "out"
    res = CliRunner().invoke(cli, ["run", "--set", setting, "--out", str(out)])
    assert res.exit_code == 2, res.output
    assert setting.split("=")[0] in res.output
    assert not out.exists() or not any(out.iterdir())


# --- sweeps ------------------------------------------------------------------------------

BASE = "[simulation]\nduration = 0.1\ndt = 2e-3\nsteady_state_from = 0.05\n"
# 10 grid points x 4 samples x 2 controllers = 80 runs of 50 steps
SWEEP = """base = "base.toml"
controllers = ["eeso", "eso"]
seed = {seed}
samples = 4
[grid]
"initial.x" = {{ start = -2.0, stop = 2.0, num = 10 }}
[random]
"initial.y" = {{ dist = "uniform", low = -1.0, high = 1.0 }}
"""


def sweep_file(folder: Path, text: str | None = None, seed: int = 3) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "base.toml").write_text(BASE)
    path = folder / "sweep.toml"
    path.write_text(SWEEP.format(seed=seed) if text is None else text)
    return path


@pytest.fixture(scope="module")
def client() -> Iterator[Client]:
    with connect(workers=1, processes=False) as c:
        yield c


@pytest.fixture(scope="module")
def clean(tmp_path_factory: pytest.TempPathFactory, client: Client) -> Any:
    """The 80-run sweep computed once, untouched: what every faulty folder must end up with."""
    folder = tmp_path_factory.mktemp("clean")
    sw = load_sweep(sweep_file(folder))
    run_sweep(sw, folder / "out", scheduler=client, chunk_size=20, backend="numpy")
    df = load_results(folder / "out")
    assert len(df) == 80 and df["run_id"].tolist() == list(range(80))
    return df


def test_uniform_on_the_whole_float_range_is_refused(tmp_path: Path) -> None:
    text = SWEEP.format(seed=0).replace("low = -1.0, high = 1.0", "low = -1e308, high = 1e308")
    with pytest.raises(ScenarioError, match=r'random\."initial\.y".*high - low .*finite'):
        load_sweep(sweep_file(tmp_path, text))


def test_seed_beyond_int64_is_refused_and_the_largest_is_kept_exactly(
    tmp_path: Path, client: Client
) -> None:
    with pytest.raises(ScenarioError, match="seed"):
        load_sweep(sweep_file(tmp_path / "a", seed=2**64))
    text = SWEEP.format(seed=2**63 - 1).replace("num = 10", "num = 1").replace("samples = 4", "samples = 1")  # fmt: skip
    sw = load_sweep(sweep_file(tmp_path / "b", text))
    run_sweep(sw, tmp_path / "b" / "out", scheduler=client, backend="numpy")
    assert load_results(tmp_path / "b" / "out")["seed"].tolist() == [2**63 - 1] * 2


def test_a_billion_samples_are_refused_at_once_with_the_memory_estimate(tmp_path: Path) -> None:
    text = SWEEP.format(seed=0).replace("samples = 4", "samples = 1000000000")
    tracemalloc.start()
    try:
        with pytest.raises(ScenarioError) as err:
            load_sweep(sweep_file(tmp_path, text))
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 64 * 2**20  # refused from the counts: no draw of the 1e9 samples was made
    msg = str(err.value)
    assert "2e+10 runs" in msg and ("GiB" in msg or "TiB" in msg)


def test_bad_scheduler_address_fails_fast_with_exit_2(tmp_path: Path) -> None:
    path = sweep_file(tmp_path)
    res = CliRunner().invoke(
        cli, ["sweep", str(path), "--out", str(tmp_path / "out"), "--scheduler", "not a url"]
    )
    assert res.exit_code == 2 and "--scheduler" in res.output
    assert not (tmp_path / "out").exists()


def test_full_disk_is_a_clear_error_and_a_rerun_completes(
    tmp_path: Path, client: Client, clean: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    sw = load_sweep(sweep_file(tmp_path))
    out = tmp_path / "out"
    real = pq.write_table
    written = []

    def full_after_two(table: Any, where: Any, **kw: Any) -> None:
        if len(written) >= 2:
            raise OSError(errno.ENOSPC, "No space left on device", str(where))
        written.append(where)
        real(table, where, **kw)

    monkeypatch.setattr(pq, "write_table", full_after_two)
    with pytest.raises(SweepError, match="No space left on device.*rerun to resume"):
        run_sweep(sw, out, scheduler=client, chunk_size=20, backend="numpy")
    assert len(list((out / "results").glob("part-*.parquet"))) == 2
    assert not list((out / "results").glob(".*.tmp"))
    monkeypatch.setattr(pq, "write_table", real)
    report = run_sweep(sw, out, scheduler=client, chunk_size=20, backend="numpy")
    assert (report.done_before, report.computed) == (40, 40)
    assert load_results(out).equals(clean)


def test_cli_full_disk_exits_1_with_a_message(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = sweep_file(tmp_path)

    def full(*args: Any, **kw: Any) -> None:
        raise OSError(errno.ENOSPC, "No space left on device", "part")

    monkeypatch.setattr(pq, "write_table", full)
    res = CliRunner().invoke(
        cli, ["sweep", str(path), "--out", str(tmp_path / "out"), "--workers", "1", "--no-progress",
              "--backend", "numpy"],
    )  # fmt: skip
    assert res.exit_code == 1, res.output
    assert "No space left on device" in res.output and "Traceback" not in res.output


def test_changed_bytes_in_a_part_are_caught_set_aside_and_recomputed(
    tmp_path: Path, client: Client, clean: Any
) -> None:
    sw = load_sweep(sweep_file(tmp_path))
    out = tmp_path / "out"
    run_sweep(sw, out, scheduler=client, chunk_size=20, backend="numpy")
    part = sorted((out / "results").glob("part-*.parquet"))[1]
    meta = pq.ParquetFile(part).metadata
    col = meta.schema.names.index("rms_error")
    chunk = meta.row_group(0).column(col)
    end = chunk.data_page_offset + chunk.total_compressed_size
    data = bytearray(part.read_bytes())
    data[end - 14 : end - 2] = bytes(b ^ 0x5A for b in data[end - 14 : end - 2])  # 12 bytes
    part.write_bytes(bytes(data))
    assert data[-4:] == b"PAR1"  # footer intact
    with pytest.raises(ValueError, match="corrupt"):
        load_results(out)
    report = run_sweep(sw, out, scheduler=client, chunk_size=20, backend="numpy")
    assert report.computed == 20 and any("corrupt" in m for m in report.set_aside)
    assert (out / "results" / f".{part.name}.corrupt").exists()  # kept, not deleted
    assert load_results(out).equals(clean)


def test_copied_part_is_set_aside_not_counted_twice(
    tmp_path: Path, client: Client, clean: Any
) -> None:
    sw = load_sweep(sweep_file(tmp_path))
    out = tmp_path / "out"
    run_sweep(sw, out, scheduler=client, chunk_size=40, backend="numpy")
    first = sorted((out / "results").glob("part-*.parquet"))[0]
    copy = first.with_name("part-9999999999-copy.parquet")
    copy.write_bytes(first.read_bytes())
    with pytest.raises(ValueError, match="foreign"):
        load_results(out)
    report = run_sweep(sw, out, scheduler=client, chunk_size=40, backend="numpy")
    assert report.computed == 0 and any("foreign" in m for m in report.set_aside)
    df = load_results(out)
    assert len(df) == 80 and df.equals(clean)


def test_duplicate_part_with_a_digest_is_set_aside(
    tmp_path: Path, client: Client, clean: Any
) -> None:
    sw = load_sweep(sweep_file(tmp_path))
    out = tmp_path / "out"
    run_sweep(sw, out, scheduler=client, chunk_size=40, backend="numpy")
    first = sorted((out / "results").glob("part-*.parquet"))[0]
    twin = first.with_name("part-zz-twin.parquet")
    twin.write_bytes(first.read_bytes())
    with (out / "digests.jsonl").open("a") as f:  # as if it had been written by this sweep
        line = json.loads((out / "digests.jsonl").read_text().splitlines()[0])
        f.write(json.dumps({**line, "file": twin.name}) + "\n")
    report = run_sweep(sw, out, scheduler=client, chunk_size=40, backend="numpy")
    assert any("duplicate" in m for m in report.set_aside)
    assert load_results(out).equals(clean)


def test_resume_with_another_backend_is_refused(tmp_path: Path, client: Client) -> None:
    path = sweep_file(tmp_path)
    out = tmp_path / "out"
    run_sweep(load_sweep(path), out, scheduler=client, chunk_size=40, backend="numpy")
    assert json.loads((out / "manifest.json").read_text())["backend"] == "numpy"
    with pytest.raises(ScenarioError, match="^backend: .*'numpy'"):  # the library's argument
        run_sweep(load_sweep(path), out, scheduler=client, backend="numba")
    res = CliRunner().invoke(cli, ["sweep", str(path), "--out", str(out), "--backend", "numba"])
    assert res.exit_code == 2 and "--backend:" in res.output and "'numpy'" in res.output


def test_embedded_cluster_leaves_no_scratch_space_in_the_temp_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    temp = tmp_path / "tmp"
    temp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(temp))
    with connect(workers=1, processes=False) as c:
        assert c.submit(sum, [1, 2]).result() == 3
        inside = [p.name for p in temp.iterdir()]
        assert len(inside) == 1 and inside[0].startswith("eeso-dask-")
    assert list(temp.iterdir()) == []


def test_sweep_base_folder_and_non_utf8_sweep_file_are_refused(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match=r"base = '\.'.*is a directory"):
        load_sweep(sweep_file(tmp_path, 'base = "."\n'))
    binary = tmp_path / "binary.toml"
    binary.write_bytes(b"\xff\xfeseed = 1\n")
    with pytest.raises(ScenarioError, match=r"sweep file .* is not UTF-8 text \(byte 0xff"):
        load_sweep(binary)


# -- issue 27: the embeddable controller's guards, in-memory runs refused up front ---------


def test_controller_step_before_reset_is_refused() -> None:
    """The defect: ``eeso.Controller.step`` ran before ``reset`` (the C code refuses it)."""
    ctrl = eeso.Controller.from_scenario(load_scenario())
    with pytest.raises(ValueError, match="step before reset"):
        ctrl.step(0.0, (3.0, 1.0, 0.0))
    ctrl.reset(0.0, (3.0, 1.0, 0.0))
    assert ctrl.step(0.0, (3.0, 1.0, 0.0)) == pytest.approx((20.6, 30.9))


@pytest.mark.parametrize("t", ["0.001", b"0", True, None, [0.0], complex(0, 1)])
def test_controller_time_must_be_a_real_number(t: object) -> None:
    """The defect: ``step`` accepted ``"0.001"`` for ``t``."""
    ctrl = eeso.Controller.from_scenario(load_scenario())
    with pytest.raises(ValueError, match="t0 must be a real number"):
        ctrl.reset(t, (3.0, 1.0, 0.0))  # type: ignore[arg-type]
    ctrl.reset(np.float64(0.0), (3.0, 1.0, 0.0))
    with pytest.raises(ValueError, match="t must be a real number"):
        ctrl.step(t, (3.0, 1.0, 0.0))  # type: ignore[arg-type]
    assert ctrl.step(0, (3.0, 1.0, 0.0)) == pytest.approx((20.6, 30.9))  # an int is a number


def test_a_huge_in_memory_horizon_is_refused_up_front() -> None:
    """The defect: ``eeso.simulate`` with a 2e7-step horizon ran 128 s, then a raw
    MemoryError. Refused before anything is allocated, naming the horizon and the way out."""
    sc = load_scenario(overrides={"simulation.duration": 2e4})
    tracemalloc.start()
    try:
        with pytest.raises(ValueError) as err:
            eeso.simulate(sc)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    msg = str(err.value)
    assert "simulation.duration" in msg and "20000001 samples" in msg
    assert "GiB" in msg and "simulate_metrics" in msg and "simulate_to_csv" in msg
    assert peak < 50e6  # nothing of the 11 GB series was allocated


def test_a_huge_series_batch_is_refused_like_a_sweep() -> None:
    """The defect: ``simulate_batch(keep="series")`` with 1e6 runs gave a raw MemoryError."""
    sc = load_scenario()
    xs = np.zeros(10**6)
    with pytest.raises(ValueError) as err:
        eeso.simulate_batch(sc, vary={"initial.x": xs}, keep="series")
    msg = str(err.value)
    assert "1e+06 runs" in msg and "TiB" in msg and "keep='metrics'" in msg
    assert "eeso.sweep" in msg and "every=k" in msg
    short = load_scenario(
        overrides={"simulation.duration": 0.1, "simulation.steady_state_from": 0.0}
    )
    batch = eeso.simulate_batch(
        short, vary={"initial.x": [0.0, 1.0]}, keep="series", backend="numpy"
    )
    assert batch.trace.t.size == 101  # a small batch still runs


@pytest.mark.slow
def test_temp_folders_of_a_killed_sweep_are_removed_at_the_next_start(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The defect: after a SIGKILL, ``eeso-dask-*`` and ``pymp-*`` folders stayed in the temp
    folder. A process with an embedded cluster (worker processes) kills itself; the next
    start removes what it left, and only that: folders of live processes stay."""
    import os
    import subprocess
    import sys

    temp = tmp_path / "tmp"
    temp.mkdir()
    code = (
        "import os, signal, multiprocessing.util\n"
        "from eeso.sweep.runner import connect\n"
        "if __name__ == '__main__':\n"
        "    multiprocessing.util.get_temp_dir()  # this process's pymp-* folder\n"
        "    with connect(workers=1, processes=True) as c:\n"
        "        assert c.submit(sum, [1, 2]).result() == 3\n"
        "        os.kill(os.getpid(), signal.SIGKILL)\n"
    )
    script = tmp_path / "killed.py"
    script.write_text(code)
    env = {**os.environ, "TMPDIR": str(temp)}
    proc = subprocess.run([sys.executable, str(script)], env=env, capture_output=True, timeout=300)
    assert proc.returncode == -9, proc.stderr.decode()[-2000:]
    left = sorted(p.name for p in temp.iterdir())
    assert any(n.startswith("eeso-dask-") for n in left) and any(
        n.startswith("pymp-") for n in left
    )
    live = temp / f"eeso-dask-{os.getppid()}-alive"  # a live process's: kept
    live.mkdir()
    legacy = temp / "eeso-dask-nopid"  # no owner to ask: kept
    legacy.mkdir()
    foreign = temp / "pymp-someone-else"  # listed by no eeso folder: kept
    foreign.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(temp))
    with connect(workers=1, processes=False) as c:
        assert c.submit(sum, [1, 2]).result() == 3
    assert sorted(p.name for p in temp.iterdir()) == sorted([live.name, legacy.name, foreign.name])
