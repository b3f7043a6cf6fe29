"""Frozen simulation results: one robot (:class:`Result`) and a batch (:class:`BatchResult`)."""

from __future__ import annotations

import html
import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import numpy as np

from eeso._io import json_ready
from eeso._types import FloatArray, frozen, readonly
from eeso.metrics import heading_error, orientation_error
from eeso.sim.trace import COLUMNS, Trace

if TYPE_CHECKING:
    import pandas as pd
    from matplotlib.figure import Figure

#: metrics shown by ``repr`` and the notebook view, with their units
UNITS = {
    "rms_error": "m",
    "max_error": "m",
    "settling_time": "s",
    "max_torque": "N m",
    "control_energy": "N^2 m^2 s",
    "diverged": "",
}
HEADLINE = tuple(UNITS)


@dataclass(frozen=True)
class Result:
    """One robot's closed-loop run: time series ``(T, C)`` and its metrics.

    Series stop at the last sample before divergence. ``disturbance`` is the true
    lumped ``D``; ``disturbance_estimate`` is the observer's ``z3`` and
    ``estimate_target`` what it estimates (``D`` for the ESO, ``D - r''`` for the EESO).
    ``steady_state_from`` is the start [s] of the steady-state window the metrics used
    (the scenario's ``simulation.steady_state_from``; ``None`` when not known), the
    default of :func:`eeso.response_info`.

    Examples
    --------
    >>> import eeso
    >>> sc = eeso.load_scenario(
    ...     overrides={"simulation.duration": 1.0, "simulation.steady_state_from": 0.5}
    ... )
    >>> res = eeso.simulate(sc)
    >>> res.state.shape
    (1001, 5)
    """

    controller: str
    t: FloatArray
    state: FloatArray
    measurement: FloatArray
    heading: FloatArray
    reference: FloatArray
    error: FloatArray
    heading_error: FloatArray
    orientation_error: FloatArray
    u: FloatArray
    u_observer: FloatArray
    tau: FloatArray
    observer: FloatArray
    disturbance: FloatArray
    estimate_target: FloatArray
    metrics: Mapping[str, Any] = field(default_factory=dict)
    steady_state_from: float | None = None

    @property
    def disturbance_estimate(self) -> FloatArray:
        """The observer's disturbance estimate ``z3``, ``(T, 2)`` (NaN for ``ideal``)."""
        return self.observer[:, 4:6]

    @property
    def phi_ref(self) -> FloatArray:
        """The orientation reference ``atan2(r_y', r_x')`` [rad], ``(T,)``."""
        return np.arctan2(self.reference[:, 3], self.reference[:, 2])

    @property
    def diverged(self) -> bool:
        """Whether the run diverged (its series then stop at ``metrics["diverged_at"]``)."""
        return bool(self.metrics["diverged"])

    def __reduce__(self) -> tuple[Any, ...]:
        """Pickle by value: the metrics as a dict (a mapping proxy does not pickle)."""
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        return (_unpickle_result, (values | {"metrics": dict(self.metrics)},))

    def __repr__(self) -> str:
        return (
            f"Result(controller={self.controller!r}, samples={self.t.size}, "
            f"t=[{_num(self.t[0] if self.t.size else None)}, "
            f"{_num(self.t[-1] if self.t.size else None)}] s, "
            + ", ".join(f"{k}={_num(self.metrics.get(k))}" for k in HEADLINE)
            + ")"
        )

    def _repr_html_(self) -> str:
        rows = "".join(
            f"<tr><td>{k}</td><td>{_num(self.metrics.get(k))}</td><td>{UNITS[k]}</td></tr>"
            for k in HEADLINE
        )
        return (
            f"<div><b>eeso.Result</b> &mdash; controller <code>{html.escape(self.controller)}"
            f"</code>, {self.t.size} samples, t = {_num(self.t[0] if self.t.size else None)}"
            f" .. {_num(self.t[-1] if self.t.size else None)} s"
            f"<table><tr><th>metric</th><th>value</th><th>unit</th></tr>{rows}</table></div>"
        )

    def plot(self, panels: str | Sequence[str] | None = None) -> Figure:
        """Draw the run against time (see :mod:`eeso.plotting.result`).

        Parameters
        ----------
        panels : str or sequence of str, optional
            Any of ``"tracking"``, ``"errors"``, ``"torques"``, ``"estimates"``, top to
            bottom; default all four.

        Returns
        -------
        matplotlib.figure.Figure
            One axes per panel, sharing the time axis.

        Raises
        ------
        ValueError
            If ``panels`` names an unknown panel.

        Examples
        --------
        >>> import eeso
        >>> res = eeso.simulate(eeso.load_scenario(overrides={"simulation.duration": 0.5,
        ...                     "simulation.steady_state_from": 0.1}))
        >>> fig = res.plot(["errors", "torques"])
        >>> len(fig.axes)
        2
        """
        from eeso.plotting.result import plot_result

        return plot_result(self, panels)

    @classmethod
    def from_trace(
        cls,
        trace: Trace,
        i: int,
        metrics: Mapping[str, Any],
        controller: str,
        steady_state_from: float | None = None,
        *,
        copy: bool = True,
    ) -> Result:
        """Robot ``i`` of a batch trace, cut at its divergence step.

        Parameters
        ----------
        trace : Trace
            The ``(T, N, C)`` series a backend returned.
        i : int
            Robot index in ``0..N-1``.
        metrics : mapping
            That robot's metrics.
        controller : str
            Name of the controller that ran.
        steady_state_from : float, optional
            Start [s] of the steady-state window the metrics used.
        copy : bool
            Copy the series (default); False: read-only views of a trace no one else keeps.

        Returns
        -------
        Result
            Read-only ``(T, C)`` arrays.
        """
        stop = int(trace.diverged_step[i]) if trace.diverged_step[i] >= 0 else trace.t.size
        sl = slice(0, stop)
        keep = readonly if copy else frozen
        e_vec = trace.heading[sl, i] - trace.reference[sl, i, :2]
        return cls(
            controller=controller,
            t=keep(trace.t[sl]),
            state=keep(trace.state[sl, i]),
            measurement=keep(trace.measurement[sl, i]),
            heading=keep(trace.heading[sl, i]),
            reference=keep(trace.reference[sl, i]),
            error=frozen(e_vec),
            heading_error=frozen(heading_error(trace)[sl, i]),
            orientation_error=frozen(orientation_error(trace)[sl, i]),
            u=keep(trace.u[sl, i]),
            u_observer=keep(trace.u_observer[sl, i]),
            tau=keep(trace.tau[sl, i]),
            observer=keep(trace.observer[sl, i]),
            disturbance=keep(trace.disturbance[sl, i]),
            estimate_target=keep(trace.estimate_target[sl, i]),
            metrics=MappingProxyType(dict(metrics)),
            steady_state_from=None if steady_state_from is None else float(steady_state_from),
        )

    def series(self) -> dict[str, FloatArray]:
        """The time series as named columns, one value per sample.

        Returns
        -------
        dict of str to ndarray
            ``t``, then the component names of :data:`COLUMNS`, then ``heading_error``,
            ``phi_ref``, ``orientation_error``: the columns of :meth:`to_pandas`.
        """
        cols: dict[str, FloatArray] = {"t": self.t}
        for name, names in COLUMNS.items():
            values = getattr(self, name)
            for j, col in enumerate(names):
                cols[col] = values[:, j]
        cols["heading_error"] = self.heading_error
        cols["phi_ref"] = self.phi_ref
        cols["orientation_error"] = self.orientation_error
        return cols

    def to_pandas(self) -> pd.DataFrame:
        """The time series as a DataFrame, one row per sample.

        Returns
        -------
        pandas.DataFrame
            The columns of :meth:`series`; a plain range index.
        """
        import pandas as pd

        return pd.DataFrame(self.series())

    def to_csv(self, path: str | Path) -> None:
        """Write the time series as CSV (columns as in :meth:`to_pandas`).

        Each number is printed with 10 significant digits (``"%.10g"``), NaN as an empty
        field: the file ``to_pandas().to_csv(path, index=False, float_format="%.10g")``
        writes, written several times faster.

        Parameters
        ----------
        path : str or pathlib.Path
            File to write (overwritten).
        """
        from eeso.sim.series_io import SeriesWriter

        with SeriesWriter(path, "csv") as w:
            w.write(self)

    def to_parquet(self, path: str | Path, *, precision: str = "float64") -> None:
        """Write the time series as Parquet (columns as in :meth:`to_pandas`).

        Zstandard-compressed, byte-stream-split floats: ``float64`` keeps every value
        exactly (about 5.5 bytes a value on the paper scenario, 40 % of the CSV);
        ``float32`` keeps about 7 significant digits in 2 bytes a value.

        Parameters
        ----------
        path : str or pathlib.Path
            File to write (overwritten); read it back with ``pandas.read_parquet``.
        precision : {"float64", "float32"}
            The stored float type.

        Raises
        ------
        ValueError
            For another ``precision``.

        Examples
        --------
        >>> import eeso, tempfile, pathlib, pandas as pd
        >>> res = eeso.simulate(eeso.load_scenario(overrides={"simulation.duration": 0.5,
        ...                     "simulation.steady_state_from": 0.1}))
        >>> path = pathlib.Path(tempfile.mkdtemp()) / "series.parquet"
        >>> res.to_parquet(path)
        >>> bool((pd.read_parquet(path)["x"].to_numpy() == res.state[:, 0]).all())
        True
        """
        from eeso.sim.series_io import SeriesWriter

        with SeriesWriter(path, "parquet", precision) as w:
            w.write(self)

    def metrics_json(self) -> str:
        """The metrics as a JSON document.

        Returns
        -------
        str
            Indented JSON; undefined metrics are ``null``.
        """
        return json.dumps(dict(self.metrics), indent=2)


def _unpickle_result(values: dict[str, Any]) -> Result:
    """A pickled :class:`Result` back, its series read-only and its metrics a proxy again."""
    for name, value in values.items():
        if isinstance(value, np.ndarray):
            values[name] = readonly(value)
    return Result(**{**values, "metrics": MappingProxyType(values["metrics"])})


@dataclass(frozen=True)
class BatchResult:
    """A batch run: the raw ``(T, N, C)`` trace and one metrics row per robot.

    What ``simulate_batch(..., keep="series")`` returns. :attr:`metrics` is the very
    DataFrame ``keep="metrics"`` returns, and the batch reads like it for metrics use:
    ``batch["rms_error"]``, ``len(batch)``; :meth:`result` gives one robot's
    :class:`Result`.

    Examples
    --------
    >>> import eeso
    >>> sc = eeso.load_scenario(overrides={"simulation.duration": 0.5,
    ...                         "simulation.steady_state_from": 0.1})
    >>> batch = eeso.simulate_batch(sc, vary={"initial.x": [0.0, 3.0]}, keep="series")
    >>> batch
    BatchResult(controller='eeso', robots=2, samples=501, diverged=0, ...)
    >>> batch.result(1).state[0, 0]
    np.float64(3.0)
    >>> len(batch), list(batch["initial.x"])
    (2, [0.0, 3.0])
    """

    controller: str
    trace: Trace
    metrics: pd.DataFrame
    steady_state_from: float | None = None

    def __len__(self) -> int:
        """The number of robots (rows of :attr:`metrics`)."""
        return len(self.metrics)

    def __getitem__(self, key: Any) -> Any:
        """A column (or columns) of :attr:`metrics`, as of the DataFrame ``keep="metrics"`` returns.

        ``batch["rms_error"]`` is ``df["rms_error"]``.
        """
        return self.metrics[key]

    def __repr__(self) -> str:
        n = int(self.trace.state.shape[1])
        rms = self.metrics["rms_error"] if "rms_error" in self.metrics else None
        median = None if rms is None or rms.dropna().empty else float(rms.median())
        return (
            f"BatchResult(controller={self.controller!r}, robots={n}, "
            f"samples={self.trace.t.size}, diverged={int(self.trace.diverged.sum())}, "
            f"median rms_error={_num(median)})"
        )

    def _repr_html_(self) -> str:
        return f"<div><b>eeso.BatchResult</b> &mdash; {html.escape(repr(self))}</div>" + (
            self.metrics.describe().T.to_html(float_format=lambda v: f"{v:.4g}")
        )

    def plot(
        self, panels: str | Sequence[str] | None = None, *, robots: Sequence[int] | None = None
    ) -> Figure:
        """Draw several robots on shared axes (see :mod:`eeso.plotting.result`).

        Parameters
        ----------
        panels : str or sequence of str, optional
            Any of ``"tracking"``, ``"errors"``, ``"torques"``, ``"estimates"``; default all.
        robots : sequence of int, optional
            Robots to draw; default the first 20.

        Returns
        -------
        matplotlib.figure.Figure
            One axes per panel, one shade of the controller colour per robot.

        Raises
        ------
        ValueError
            If ``panels`` or ``robots`` is out of range.
        """
        from eeso.plotting.result import plot_batch

        return plot_batch(self, panels, robots=robots)

    def result(self, i: int) -> Result:
        """Robot ``i`` as a :class:`Result`.

        Parameters
        ----------
        i : int
            Robot index, ``0..N-1``.

        Returns
        -------
        Result
            Its series and metrics.
        """
        row = {k: self.metrics.iloc[i][k] for k in self.metrics.columns}
        window = row.get("simulation.steady_state_from", self.steady_state_from)  # if varied
        return Result.from_trace(self.trace, i, json_ready(row), self.controller, window)


def _num(v: Any) -> str:
    if v is None:
        return "None"
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v))
    return f"{float(v):.4g}"


def stream_series(
    engine: Any,
    plan: Any,
    path: str | os.PathLike[str],
    fmt: str = "csv",
    precision: str = "float64",
    *,
    every: int = 1,
) -> dict[str, FloatArray]:
    """Run ``engine`` on the one-robot ``plan``, its series going to ``path`` as computed.

    Parameters
    ----------
    engine : callable
        ``engine(plan, every, record, sink)``, as :func:`eeso.sim.backends.get_backend` returns.
    plan : Plan
        One robot.
    path, fmt, precision
        As in :class:`SeriesWriter`.
    every : int
        Keep every ``every``-th sample.

    Returns
    -------
    dict
        The engine's metric arrays (streamed over every sample).
    """
    from eeso.sim.series_io import SeriesWriter

    name = plan.controller.name
    with SeriesWriter(path, fmt, precision) as writer:

        def sink(trace: Any) -> None:
            writer.write(Result.from_trace(trace, 0, {}, name, copy=False))

        _, arrays = engine(plan, every, True, sink)
    return dict(arrays)
