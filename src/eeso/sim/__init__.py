"""Closed-loop simulation: :func:`simulate` (one robot) and :func:`simulate_batch` (many)."""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any, Literal, overload

import numpy as np

from eeso.metrics import BOOL_METRICS, METRIC_NAMES, metrics_row
from eeso.plants import PLANTS
from eeso.scenario import TRACE_BYTES_PER_STEP, Scenario, ScenarioError, with_overrides
from eeso.scenario.types import human_bytes
from eeso.sim.backends import BACKENDS, get_backend, resolve
from eeso.sim.external import run_external
from eeso.sim.fast_plan import vary_plan
from eeso.sim.plan import Plan, build_plan
from eeso.sim.result import BatchResult, Result, stream_series
from eeso.sim.series_io import check_format
from eeso.sim.trace import Trace

if TYPE_CHECKING:
    import pandas as pd


def simulate(
    scenario: Scenario,
    *,
    controller: str | None = None,
    backend: str = "auto",
) -> Result:
    """Simulate one scenario on a plant of eeso's loop (the paper's model, the motor-driven one).

    Returns its frozen :class:`Result`. :func:`eeso.simulate` dispatches here or to another
    plant.

    Parameters
    ----------
    scenario : Scenario
        A validated scenario on a plant of the loop (``plant.type``: ``"ideal"``, ``"motor"``).
    controller : str, optional
        ``"eeso"``, ``"eso"``, ``"eso-ff"`` or ``"ideal"``; default the scenario's.
    backend : str
        ``"numpy"``, ``"numba"`` (compiled) or ``"auto"`` (the fastest available: ``"numba"``
        when installed); both run the same sampled loop, bit for bit.

    Returns
    -------
    Result
        The frozen time series and metrics.

    Raises
    ------
    ValueError
        For something that is not a :class:`Scenario`, or a scenario for another plant.

    Examples
    --------
    >>> import eeso
    >>> sc = eeso.load_scenario(overrides={"simulation.duration": 6.0})
    >>> res = simulate(sc, controller="eeso")
    >>> res.metrics["rms_error"] < 1e-2
    True
    """
    check_series_memory(check_scenario(scenario), 1, 1, "simulate")
    plan = _ideal_plan(scenario, controller, "eeso.sim.simulate")
    trace, arrays = get_backend(backend)(plan, 1, True)
    assert trace is not None
    row, window = metrics_row(arrays, 0), scenario.simulation.steady_state_from
    return Result.from_trace(trace, 0, row, plan.controller.name, window, copy=False)


def simulate_metrics(
    scenario: Scenario, *, controller: str | None = None, backend: str = "auto"
) -> dict[str, Any]:
    """The metrics of one run, streamed: no time series is kept.

    Memory is independent of the number of steps. Same numbers as
    ``simulate(...).metrics`` (ideal plant).

    Examples
    --------
    >>> import eeso
    >>> sc = eeso.load_scenario(overrides={"simulation.duration": 6.0})
    >>> simulate_metrics(sc) == dict(eeso.simulate(sc).metrics)
    True
    """
    plan = _ideal_plan(scenario, controller, "simulate_metrics")
    _, arrays = get_backend(backend)(plan, 1, False)
    return metrics_row(arrays, 0)


def simulate_to_csv(
    scenario: Scenario,
    path: str | os.PathLike[str],
    *,
    controller: str | None = None,
    backend: str = "auto",
    every: int = 1,
) -> dict[str, Any]:
    """Simulate one scenario and write its time series to CSV as it is computed.

    The series goes to ``path`` chunk by chunk (at most a few thousand samples in memory,
    whatever the horizon: a 1e7-step run needs megabytes, not gigabytes); the columns are
    those of :meth:`Result.to_csv`, every ``every``-th sample. Metrics are streamed over
    every sample.

    Parameters
    ----------
    scenario : Scenario
        A validated scenario (ideal plant).
    path : str or os.PathLike
        The CSV file to write (overwritten).
    controller, backend : str, optional
        As in :func:`simulate`.
    every : int
        Keep every ``every``-th sample in the file.

    Returns
    -------
    dict
        The metrics, as :attr:`Result.metrics`.

    Examples
    --------
    >>> import eeso, tempfile, pathlib
    >>> sc = eeso.load_scenario(overrides={"simulation.duration": 6.0})
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "series.csv"
    >>> m = simulate_to_csv(sc, path)
    >>> m["rms_error"] == eeso.simulate(sc).metrics["rms_error"]
    True
    >>> len(path.read_text().splitlines())  # header + 6001 samples
    6002
    """
    plan = _ideal_plan(scenario, controller, "simulate_to_csv")
    arrays = stream_series(get_backend(backend), plan, path, "csv", every=int(every))
    return metrics_row(arrays, 0)


def simulate_to_parquet(
    scenario: Scenario,
    path: str | os.PathLike[str],
    *,
    controller: str | None = None,
    backend: str = "auto",
    every: int = 1,
    precision: str = "float64",
) -> dict[str, Any]:
    """:func:`simulate_to_csv` into a Parquet file (see :meth:`Result.to_parquet`).

    Row groups of 32 768 samples; ``precision`` ``"float64"`` (every value exact) or
    ``"float32"``.

    Examples
    --------
    >>> import eeso, tempfile, pathlib, pandas as pd
    >>> sc = eeso.load_scenario(overrides={"simulation.duration": 6.0})
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "series.parquet"
    >>> m = simulate_to_parquet(sc, path)
    >>> pd.read_parquet(path).shape  # 6001 samples, 38 columns
    (6001, 38)
    """
    check_format("parquet", precision)
    plan = _ideal_plan(scenario, controller, "simulate_to_parquet")
    engine = get_backend(backend)
    arrays = stream_series(engine, plan, path, "parquet", precision, every=int(every))
    return metrics_row(arrays, 0)


#: Most memory [bytes] the recorded series of an in-memory run may need (``simulate``,
#: ``simulate_batch(keep="series")``): beyond it the run is refused before it starts.
MAX_SERIES_BYTES = 8 * 2**30


def check_series_memory(scenario: Scenario, runs: int, every: int, what: str) -> None:
    """``ValueError`` if ``runs`` recorded series of ``scenario`` would not fit in memory.

    That is more than :data:`MAX_SERIES_BYTES` for every ``every``-th sample; the message
    names the horizon and the run count.

    Examples
    --------
    >>> import eeso
    >>> check_series_memory(eeso.load_scenario(), 10**6, 1, "simulate_batch(keep='series')")
    Traceback (most recent call last):
    ...
    ValueError: simulate_batch(keep='series'): 1e+06 runs x 20001 samples (simulation.duration 20.0 s / controller.sample_period 0.001 s) would need about 10.6 TiB of memory for their series, more than the 8.0 GiB an in-memory run may hold; keep='metrics' streams the metrics with no series, every=k keeps every k-th sample, eeso.sweep runs that many runs to disk, resumably
    """
    samples = int(round(scenario.simulation.duration / scenario.sample_period)) // every + 1
    need = float(samples) * runs * TRACE_BYTES_PER_STEP
    if need <= MAX_SERIES_BYTES:
        return
    horizon = (
        f"{samples} samples (simulation.duration {scenario.simulation.duration!r} s / "
        f"controller.sample_period {scenario.sample_period!r} s"
        + (f", every {every}" if every > 1 else "")
        + ")"
    )
    if runs == 1:
        hint = (
            "eeso.simulate_metrics streams the metrics with no series, eeso.simulate_to_csv "
            "writes the series to a file as it goes; or shorten simulation.duration"
        )
        head = f"{what}: {horizon}"
    else:
        hint = (
            "keep='metrics' streams the metrics with no series, every=k keeps every k-th "
            "sample, eeso.sweep runs that many runs to disk, resumably"
        )
        head = f"{what}: {runs:.3g} runs x {horizon}"
    raise ValueError(
        f"{head} would need about {human_bytes(need)} of memory for "
        f"{'their' if runs > 1 else 'its'} series, more than the "
        f"{human_bytes(MAX_SERIES_BYTES)} an in-memory run may hold; {hint}"
    )


def _ideal_plan(scenario: Any, controller: str | None, what: str) -> Plan:
    """The one-robot :class:`Plan` of ``scenario`` on a plant of eeso's loop, or ``ValueError``."""
    check_scenario(scenario)
    if PLANTS[scenario.plant.type].member is None:
        raise ValueError(
            f"plant.type {scenario.plant.type!r}: {what} runs the plants of eeso's own loop "
            f"({', '.join(n for n, p in PLANTS.items() if p.member is not None)}); "
            "eeso.simulate dispatches to the others"
        )
    return build_plan([scenario], controller)


def check_scenario(scenario: Any) -> Scenario:
    """``scenario`` if it is a :class:`Scenario`, else ``ValueError`` saying what is expected.

    Examples
    --------
    >>> check_scenario("paper.toml")
    Traceback (most recent call last):
    ...
    ValueError: scenario must be a Scenario (from eeso.load_scenario); got str 'paper.toml': load a file with eeso.load_scenario('paper.toml')
    """
    if isinstance(scenario, Scenario):
        return scenario
    hint = (
        f": load a file with eeso.load_scenario({scenario!r})"
        if isinstance(scenario, (str, os.PathLike))
        else ": build one with eeso.load_scenario(overrides={...})"
        if isinstance(scenario, Mapping)
        else ""
    )
    raise ValueError(
        f"scenario must be a Scenario (from eeso.load_scenario); got "
        f"{type(scenario).__name__} {scenario!r}"[:200]
        + hint
    )


def expand_vary(scenario: Scenario, vary: Mapping[str, Sequence[Any]]) -> list[Scenario]:
    """One validated scenario per index of the equal-length ``vary`` arrays."""
    if not vary:
        return [scenario]
    columns = _columns(vary)
    n = len(next(iter(columns.values())))
    cache: dict[tuple[Any, ...], Scenario] = {}
    out = []
    for i in range(n):
        values = {k: columns[k][i] for k in vary}
        key = tuple(repr(v) for v in values.values())
        if key not in cache:
            cache[key] = with_overrides(scenario, values)
        out.append(cache[key])
    return out


def _columns(vary: Mapping[str, Sequence[Any]]) -> dict[str, list[Any]]:
    """The ``vary`` arrays as equal-length lists of plain Python values (``_plain``)."""
    columns = {}
    for k, v in vary.items():
        if isinstance(v, np.ndarray) and v.ndim == 1 and v.dtype.kind in "biuf":
            columns[k] = v.tolist()  # what _plain makes of each element, at once
        else:
            columns[k] = [plain_value(x) for x in np.atleast_1d(np.asarray(v, dtype=object))]
    lengths = {k: len(c) for k, c in columns.items()}
    if len(set(lengths.values())) != 1:
        raise ScenarioError(f"vary: every array must have the same length; got {lengths}")
    return columns


def batch_plan(
    scenario: Scenario, vary: Mapping[str, Sequence[Any]], controller: str | None = None
) -> Plan:
    """``build_plan(expand_vary(scenario, vary), controller)``, fast for common numeric keys.

    Keys the fast route handles (:func:`eeso.sim.fast_plan.vary_plan`: robot, initial state,
    controller gains and nominal model, observer bandwidth, reference and disturbance-term
    numbers) are validated once per key for the whole batch and written straight into the
    Plan; any other key takes the per-scenario route. Both give the same Plan.
    """
    return _batch_plan(scenario, vary, _columns(vary) if vary else {}, controller)


def _batch_plan(
    scenario: Scenario,
    vary: Mapping[str, Sequence[Any]],
    columns: dict[str, list[Any]],
    controller: str | None,
) -> Plan:
    plan = vary_plan(scenario, columns, controller) if columns else None
    return plan if plan is not None else build_plan(expand_vary(scenario, vary), controller)


def plain_value(v: Any) -> Any:
    """A NumPy scalar or array as the plain Python value a scenario holds."""
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    return v


@overload
def simulate_batch(
    scenario: Scenario,
    vary: Mapping[str, Sequence[Any]] | None = ...,
    *,
    controller: str | None = ...,
    backend: str = ...,
    keep: Literal["metrics"] = ...,
    every: int = ...,
) -> pd.DataFrame: ...


@overload
def simulate_batch(
    scenario: Scenario,
    vary: Mapping[str, Sequence[Any]] | None = ...,
    *,
    controller: str | None = ...,
    backend: str = ...,
    keep: Literal["series"],
    every: int = ...,
) -> BatchResult: ...


def simulate_batch(
    scenario: Scenario,
    vary: Mapping[str, Sequence[Any]] | None = None,
    *,
    controller: str | None = None,
    backend: str = "auto",
    keep: Literal["metrics", "series"] = "metrics",
    every: int = 1,
) -> pd.DataFrame | BatchResult:
    """Simulate many robots at once, one per index of the ``vary`` arrays.

    Parameters
    ----------
    scenario : Scenario
        The base scenario.
    vary : mapping of str to sequence, optional
        Dotted scenario keys to equal-length arrays, e.g. ``{"initial.x": xs}``.
    controller, backend : str, optional
        As in :func:`simulate`.
    keep : {"metrics", "series"}
        ``"metrics"`` returns a DataFrame (one row per run: the varied keys, then every
        metric), streamed (memory independent of the number of steps: no series is stored);
        ``"series"`` returns a :class:`BatchResult` holding the ``(T, N, C)`` trace and that
        very DataFrame as ``.metrics``. The rule is the return type, by ``keep`` alone (the
        type checkers see it too): metrics code written for the DataFrame runs on a
        ``BatchResult`` as well, which reads like it (``batch["rms_error"]``,
        ``len(batch)``).
    every : int
        With ``keep="series"``, keep every ``every``-th sample of the trace (metrics are still
        computed from every sample); its ``diverged_step`` counts kept samples.

    Returns
    -------
    pandas.DataFrame or BatchResult
        A DataFrame for ``keep="metrics"``, a :class:`BatchResult` for ``keep="series"``.

    Examples
    --------
    >>> import eeso
    >>> sc = eeso.load_scenario(overrides={"simulation.duration": 6.0})
    >>> df = eeso.simulate_batch(sc, vary={"initial.x": [-2.0, 0.0]})
    >>> list(df["initial.x"])
    [-2.0, 0.0]
    """
    import pandas as pd

    check_scenario(scenario)
    if keep not in ("metrics", "series"):
        raise ValueError(f"keep must be 'metrics' or 'series'; got {keep!r}")
    if isinstance(every, bool) or not isinstance(every, (int, np.integer)) or every < 1:
        raise ValueError(f"every must be an integer >= 1; got {every!r}")
    vary = dict(vary or {})
    name = resolve(backend)
    columns = _columns(vary) if vary else {}
    if keep == "series":
        runs = len(next(iter(columns.values()))) if columns else 1
        check_series_memory(scenario, runs, int(every), "simulate_batch(keep='series')")
    plan = _batch_plan(scenario, vary, columns, controller)
    trace, arrays = BACKENDS[name](plan, int(every), keep == "series")
    table: dict[str, Any] = dict(columns)
    table["controller"] = [plan.controller.name] * plan.n
    for name in METRIC_NAMES:
        table[name] = arrays[name].astype(bool) if name in BOOL_METRICS else arrays[name]
    df = pd.DataFrame(table)
    if keep == "metrics":
        return df
    assert trace is not None
    window = scenario.simulation.steady_state_from
    return BatchResult(
        controller=plan.controller.name, trace=trace, metrics=df, steady_state_from=window
    )


def decimate(trace: Trace, every: int) -> Trace:
    """Every ``every``-th sample of ``trace``; ``diverged_step`` counts the kept samples."""
    import dataclasses

    kept = {
        f.name: getattr(trace, f.name)[::every]
        for f in dataclasses.fields(trace)
        if f.name != "diverged_step"
    }
    d = trace.diverged_step
    return Trace(**kept, diverged_step=np.where(d >= 0, -(-d // every), -1))


__all__ = [
    "BACKENDS",
    "MAX_SERIES_BYTES",
    "BatchResult",
    "Plan",
    "Result",
    "Trace",
    "batch_plan",
    "build_plan",
    "check_scenario",
    "check_series_memory",
    "decimate",
    "expand_vary",
    "plain_value",
    "run_external",
    "simulate",
    "simulate_batch",
    "simulate_metrics",
    "simulate_to_csv",
    "simulate_to_parquet",
]
