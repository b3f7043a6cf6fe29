"""Frozen simulation results: one robot (:class:`Result`) and a batch (:class:`BatchResult`)."""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import numpy as np

from eeso._types import FloatArray, readonly
from eeso.metrics import heading_error, orientation_error
from eeso.sim.trace import Trace

if TYPE_CHECKING:
    import pandas as pd

COLUMNS = {
    "state": ("x", "y", "phi", "v", "w"),
    "measurement": ("mx", "my", "mphi"),
    "heading": ("px", "py"),
    "reference": ("rx", "ry", "drx", "dry", "ddrx", "ddry"),
    "error": ("ex", "ey"),
    "u": ("ux", "uy"),
    "u_observer": ("uox", "uoy"),
    "tau": ("tau_r", "tau_l"),
    "observer": ("z1x", "z1y", "z2x", "z2y", "z3x", "z3y"),
    "disturbance": ("dx", "dy"),
    "estimate_target": ("target_x", "target_y"),
}


@dataclass(frozen=True)
class Result:
    """One robot's closed-loop run: time series ``(T, C)`` and the SPEC §6 metrics.

    Series stop at the last sample before divergence. ``disturbance`` is the true
    lumped ``D``; ``disturbance_estimate`` is the observer's ``z3`` and
    ``estimate_target`` what it estimates (``D`` for the ESO, ``D - r''`` for the EESO).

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

    @property
    def disturbance_estimate(self) -> FloatArray:
        return self.observer[:, 4:6]

    @property
    def phi_ref(self) -> FloatArray:
        return np.arctan2(self.reference[:, 3], self.reference[:, 2])

    @property
    def diverged(self) -> bool:
        return bool(self.metrics["diverged"])

    @classmethod
    def from_trace(
        cls, trace: Trace, i: int, metrics: Mapping[str, Any], controller: str
    ) -> Result:
        stop = int(trace.diverged_step[i]) if trace.diverged_step[i] >= 0 else trace.t.size
        sl = slice(0, stop)
        e_vec = trace.heading[sl, i] - trace.reference[sl, i, :2]
        return cls(
            controller=controller,
            t=readonly(trace.t[sl]),
            state=readonly(trace.state[sl, i]),
            measurement=readonly(trace.measurement[sl, i]),
            heading=readonly(trace.heading[sl, i]),
            reference=readonly(trace.reference[sl, i]),
            error=readonly(e_vec),
            heading_error=readonly(heading_error(trace)[sl, i]),
            orientation_error=readonly(orientation_error(trace)[sl, i]),
            u=readonly(trace.u[sl, i]),
            u_observer=readonly(trace.u_observer[sl, i]),
            tau=readonly(trace.tau[sl, i]),
            observer=readonly(trace.observer[sl, i]),
            disturbance=readonly(trace.disturbance[sl, i]),
            estimate_target=readonly(trace.estimate_target[sl, i]),
            metrics=MappingProxyType(dict(metrics)),
        )

    def to_pandas(self) -> pd.DataFrame:
        """The time series as a DataFrame, one row per sample, indexed by nothing but ``t``."""
        import pandas as pd

        cols: dict[str, FloatArray] = {"t": self.t}
        for name, names in COLUMNS.items():
            values = getattr(self, name)
            for j, col in enumerate(names):
                cols[col] = values[:, j]
        cols["heading_error"] = self.heading_error
        cols["phi_ref"] = self.phi_ref
        cols["orientation_error"] = self.orientation_error
        return pd.DataFrame(cols)

    def to_csv(self, path: str | Path) -> None:
        """Write the time series as CSV (columns as in :meth:`to_pandas`)."""
        self.to_pandas().to_csv(path, index=False, float_format="%.10g")

    def metrics_json(self) -> str:
        """The metrics as a JSON document."""
        return json.dumps(dict(self.metrics), indent=2)


@dataclass(frozen=True)
class BatchResult:
    """A batch run: the raw ``(T, N, C)`` trace and one metrics row per robot."""

    controller: str
    trace: Trace
    metrics: pd.DataFrame

    def result(self, i: int) -> Result:
        """Robot ``i`` as a :class:`Result`."""
        row = {k: self.metrics.iloc[i][k] for k in self.metrics.columns}
        return Result.from_trace(self.trace, i, _clean(row), self.controller)


def _clean(row: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in row.items():
        if isinstance(v, float) and not np.isfinite(v):
            out[k] = None
        elif isinstance(v, (np.floating, np.bool_)):
            out[k] = v.item()
        else:
            out[k] = v
    return out
