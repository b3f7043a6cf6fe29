"""The metric family: what a metric member declares and the registry the loop composes.

A metric is folded sample by sample into a few accumulator rows of the work array while the
loop runs (every engine, the Gymnasium fleet, :func:`~eeso.sim.external.run_external`), and
from a stored trace by the same kernel (:func:`eeso.metrics.metric_arrays`); at the end its
``finish`` turns the accumulators into its value(s). A member (:class:`Metric`) declares

- ``outputs``: the column(s) it reports (:class:`Output`: name, unit, one line of doc,
  ``"float"`` or ``"bool"``), in the order of the results (``metrics.json``, tables);
- ``rows``: how many accumulator rows it uses, and ``start(n, steady_from, t_end)`` their
  initial values (``(rows, n)``; default zeros);
- ``accumulate(A, i, a, s)``: a ``jitable`` kernel that folds sample ``s`` (a
  :data:`Sample`) of robot(s) ``i`` into its rows ``A[a], ..., A[a + rows - 1]``. It reads
  only ``s`` and its own rows, and stores with selects (``np.where``): ``i`` is an index in
  the compiled loop, a slice over the batch in the NumPy engine;
- ``finish(A, run)``: its rows ``(rows, N)`` to ``{output name: (N,) array}`` (NaN where
  undefined). ``run`` (:class:`Run`) has the divergence steps, the sample period, the
  convergence tolerance, the values of the members registered before it and their rows.

The accumulator rows follow the loop's own rows (``W_ACC``) and are laid out in registry
order when the kernels are composed (:func:`eeso.sim.streaming.composed`), so a member
registered after import is picked up by the next run. :func:`register_metric` adds one.
"""

from __future__ import annotations

from collections import namedtuple
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from eeso._jit import is_kernel
from eeso._types import FloatArray

#: what a metric's ``accumulate`` gets of each sample ``k`` (time ``tk``): ``valid`` (before
#: divergence), ``bad`` (the robot diverges at this sample; its recorded values are NaN),
#: ``steady`` (``tk`` in the steady-state window), the heading-point error ``e`` and its
#: square ``e2``, the applied torques ``tr, tl`` [N m], the disturbance estimate's error
#: ``est_x, est_y`` (``z3`` minus what it estimates) and the wrapped orientation error
#: ``ori`` [rad]. Scalars in the compiled loop, ``(N,)`` arrays in the NumPy engine.
Sample = namedtuple("Sample", "k tk valid bad steady e2 e tr tl est_x est_y ori")


@dataclass(frozen=True)
class Output:
    """A column a metric reports: its name, unit, one line of doc, ``"float"`` or ``"bool"``."""

    name: str
    unit: str = ""
    doc: str = ""
    kind: str = "float"


@dataclass(frozen=True)
class Run:
    """What a metric's ``finish`` may read besides its own rows.

    ``values``: the outputs of the members registered before it; ``rows(name)``: the
    accumulator rows of member ``name``.
    """

    diverged_step: np.ndarray
    ts: float
    tolerance: float
    values: dict[str, FloatArray]
    acc: Mapping[str, FloatArray]

    def rows(self, name: str) -> FloatArray:
        """The accumulator rows of member ``name`` (``(rows, N)``)."""
        return self.acc[name]


def zero_start(rows: int) -> Callable[[int, float, float], FloatArray]:
    """The default ``start``: ``rows`` rows of zeros."""
    return lambda n, steady_from, t_end: np.zeros((rows, n))


@dataclass(frozen=True)
class Metric:
    """A member of the metric family (see the module docstring).

    Parameters
    ----------
    name : str
        The member's name (unique).
    outputs : tuple of Output
        The column(s) it reports.
    rows : int
        Its accumulator rows (0: it finishes from the others' values only).
    accumulate : callable or None
        ``accumulate(A, i, a, s)``, a ``jitable`` kernel (None with no rows).
    finish : callable
        ``finish(A, run) -> {output: (N,) array}``.
    start : callable, optional
        ``start(n, steady_from, t_end) -> (rows, n)`` initial rows (default zeros).
    doc : str
        One line: what it measures.
    """

    name: str
    outputs: tuple[Output, ...]
    rows: int
    accumulate: Callable[..., Any] | None
    finish: Callable[[FloatArray, Run], Mapping[str, FloatArray]]
    start: Callable[[int, float, float], FloatArray] | None = None
    doc: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        if not self.name or not self.outputs:
            raise ValueError(f"metric needs a name and at least one output; got {self!r}")
        if not isinstance(self.rows, int) or self.rows < 0:
            raise ValueError(
                f"metric {self.name!r}: rows must be an integer >= 0; got {self.rows!r}"
            )
        if self.rows and (self.accumulate is None or not is_kernel(self.accumulate)):
            raise ValueError(
                f"metric {self.name!r}: accumulate must be a kernel marked with eeso.jitable"
            )
        kinds = {o.kind for o in self.outputs} - {"float", "bool"}
        if kinds:
            raise ValueError(
                f"metric {self.name!r}: output kind must be 'float' or 'bool'; got {kinds}"
            )

    def initial(self, n: int, steady_from: float, t_end: float) -> FloatArray:
        """Its initial accumulator rows for ``n`` robots, ``(rows, n)``."""
        a = (self.start or zero_start(self.rows))(n, steady_from, t_end)
        a = np.asarray(a, dtype=float)
        if a.shape != (self.rows, n):
            raise ValueError(
                f"metric {self.name!r}: start must give {(self.rows, n)}; got {a.shape}"
            )
        return a


METRICS: dict[str, Metric] = {}
BUILTIN: set[str] = set()  # the built-in members' names (kept: the loop reads some rows)


def register_metric(metric: Metric) -> Metric:
    """Add ``metric`` to the family (after the members already there) and return it.

    Its outputs must not clash with another member's; a built-in member stays.

    Examples
    --------
    >>> [m for m in METRICS][:3]
    ['tracking', 'torque', 'orientation']
    """
    if metric.name in BUILTIN and METRICS.get(metric.name) is not metric:
        raise ValueError(f"metric {metric.name!r} is built in; register yours under another name")
    taken = {o.name for m in METRICS.values() if m.name != metric.name for o in m.outputs}
    clash = sorted(taken & {o.name for o in metric.outputs})
    if clash:
        raise ValueError(f"metric {metric.name!r}: outputs {clash} are already reported")
    METRICS[metric.name] = metric
    return metric


def unregister_metric(name: str) -> None:
    """Remove the member ``name`` (not a built-in one)."""
    if name in BUILTIN:
        raise ValueError(f"metric {name!r} is built in and stays")
    METRICS.pop(name, None)


def offsets() -> dict[str, int]:
    """Each member's first accumulator row (relative to ``W_ACC``), in registry order."""
    out, row = {}, 0
    for m in METRICS.values():
        out[m.name] = row
        row += m.rows
    return out


def n_rows() -> int:
    """The accumulator rows of every registered member together."""
    return sum(m.rows for m in METRICS.values())


def layout_key() -> str:
    """The members and their rows in order (compiled copies carry it in their names)."""
    return ";".join(f"{m.name}:{m.rows}" for m in METRICS.values())


def registered() -> tuple[Metric, ...]:
    """The registered members in order (a key for what was composed from them)."""
    return tuple(METRICS.values())


def outputs() -> list[Output]:
    """Every registered output, in order."""
    return [o for m in METRICS.values() for o in m.outputs]


class Names(Sequence[str]):
    """A live view of the registered output names (all, or those of one ``kind``; not ``exclude``)."""

    def __init__(self, kind: str | None = None, exclude: tuple[str, ...] = ()) -> None:
        self._kind = kind
        self._exclude = exclude

    def _names(self) -> tuple[str, ...]:
        return tuple(o.name for o in outputs()
                     if self._kind in (None, o.kind) and o.name not in self._exclude)  # fmt: skip

    def __getitem__(self, i: Any) -> Any:
        return self._names()[i]

    def __len__(self) -> int:
        return len(self._names())

    def __iter__(self) -> Iterator[str]:
        return iter(self._names())

    def __contains__(self, name: object) -> bool:
        return name in self._names()

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Sequence) and tuple(self) == tuple(other)

    def __hash__(self) -> int:
        return hash(self._names())

    def __repr__(self) -> str:
        return repr(self._names())


__all__ = [
    "METRICS",
    "Metric",
    "Names",
    "Output",
    "Run",
    "Sample",
    "layout_key",
    "n_rows",
    "offsets",
    "outputs",
    "register_metric",
    "registered",
    "unregister_metric",
]
