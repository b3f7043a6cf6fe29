"""Series files: a run's time series as CSV or Parquet, written a chunk at a time.

:class:`SeriesWriter` takes the series in chunks (a :class:`~eeso.sim.result.Result` each,
or the whole run at once) and appends them to one file, so a run of any length is written
with the memory of one chunk (of one Parquet row group).

- **CSV**: one row per sample, the columns of :meth:`Result.to_pandas`, each number printed
  as ``"%.10g"`` (10 significant digits) and NaN as an empty field: byte for byte what
  ``DataFrame.to_csv(float_format="%.10g")`` writes, from a compiled formatter that prints
  whole chunks at once (:func:`format_csv`).
- **Parquet**: row groups of :data:`ROW_GROUP` samples (the chunks gathered until there are
  that many), Zstandard-compressed with the byte-stream-split encoding; ``float64`` keeps
  every value exactly, ``float32`` halves the file and keeps about 7 significant digits.

:func:`estimated_bytes` sizes a file before it is written (the CLI refuses a run whose series
would not fit on its disk).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from eeso._types import FloatArray
from eeso.sim.trace import COLUMNS

FORMATS = ("csv", "parquet")
PRECISIONS = ("float64", "float32")
#: the most bytes a value takes in a file: a CSV field is at most 17 characters and a comma
#: or newline ("-1.234567891e-308,"); a Parquet value at most its width and the pages' and
#: row groups' headers (measured on the paper scenario: CSV 13.1, Parquet float64 5.5,
#: float32 2.0); the free-disk check uses these
BYTES_PER_VALUE = {("csv", "float64"): 18.0, ("parquet", "float64"): 8.25,
                   ("parquet", "float32"): 4.25}  # fmt: skip
_HEADER = 65_536  # a file's header row, or its Parquet footer (schema, row-group index)
#: samples per Parquet row group: 8 engine chunks, 10 MB of float64 columns; twice as fast to
#: compress as one row group per chunk of 4096, and 3 % smaller
ROW_GROUP = 32_768
#: columns of a series file: t, the components of the series, heading_error, phi_ref and
#: orientation_error (see :meth:`eeso.sim.result.Result.to_pandas`)
N_COLUMNS = 1 + sum(len(names) for names in COLUMNS.values()) + 3
_WIDTH = 18  # the longest "%.10g" field and its comma: "-1.234567891e-308,"


def check_format(fmt: str, precision: str = "float64") -> None:
    """``ValueError`` unless ``fmt`` is in :data:`FORMATS` and ``precision`` suits it."""
    if fmt not in FORMATS:
        raise ValueError(f"format must be one of {', '.join(FORMATS)}; got {fmt!r}")
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {', '.join(PRECISIONS)}; got {precision!r}")
    if fmt == "csv" and precision != "float64":
        raise ValueError("precision 'float32' is for format 'parquet' (CSV prints 10 digits)")


def estimated_bytes(n_samples: int, fmt: str = "csv", precision: str = "float64") -> int:
    """The most bytes a series file of ``n_samples`` rows may take.

    Parameters
    ----------
    n_samples : int
        Rows of the file (samples kept).
    fmt, precision : str
        As in :class:`SeriesWriter`.

    Returns
    -------
    int
        Bytes: :data:`BYTES_PER_VALUE` times the number of values, and a header's worth.

    Examples
    --------
    >>> round(estimated_bytes(2_000_001) / 1e9, 2)  # a 2000 s run at 1 kHz, as CSV
    1.37
    """
    check_format(fmt, precision)
    return int(n_samples * N_COLUMNS * BYTES_PER_VALUE[(fmt, precision)]) + _HEADER


class SeriesWriter:
    """Append a run's series to one CSV or Parquet file, chunk by chunk.

    Parameters
    ----------
    path : str or os.PathLike
        The file (overwritten).
    fmt : {"csv", "parquet"}
        File format.
    precision : {"float64", "float32"}
        Parquet only: the stored float type (``float64`` keeps every value exactly).

    Examples
    --------
    >>> import tempfile, pathlib, numpy as np
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "s.csv"
    >>> with SeriesWriter(path) as w:
    ...     w.write_columns({"t": np.array([0.0, 0.001]), "x": np.array([1 / 3, np.nan])})
    >>> print(path.read_text(), end="")
    t,x
    0,0.3333333333
    0.001,
    """

    def __init__(
        self, path: str | os.PathLike[str], fmt: str = "csv", precision: str = "float64"
    ) -> None:
        check_format(fmt, precision)
        self.path, self.fmt, self.precision = Path(path), fmt, precision
        self._file: Any = None
        self._parquet: Any = None
        self._names: list[str] | None = None
        self._pending: list[list[np.ndarray]] = []  # Parquet: chunks not yet written
        self._rows = 0

    def __enter__(self) -> SeriesWriter:
        return self

    def __exit__(self, kind: object, *exc: object) -> None:
        self.close(flush=kind is None)

    def write(self, result: Any) -> None:
        """Append the samples of ``result`` (a :class:`~eeso.sim.result.Result`)."""
        self.write_columns(result.series())

    def write_columns(self, columns: Mapping[str, FloatArray]) -> None:
        """Append equal-length columns (the same names, in the same order, every call)."""
        names = list(columns)
        if self._names is None:
            self._names = names
            self._open(names)
        elif names != self._names:
            raise ValueError(f"columns changed between chunks: {names} after {self._names}")
        if self.fmt == "csv":
            block = np.empty((len(next(iter(columns.values()))), len(names)))
            for j, values in enumerate(columns.values()):
                block[:, j] = values
            self._file.write(_csv_rows(block))
            return
        dtype = np.float32 if self.precision == "float32" else np.float64
        self._pending.append([np.array(v, dtype=dtype) for v in columns.values()])
        self._rows += self._pending[-1][0].size
        if self._rows >= ROW_GROUP:
            self._flush()

    def _flush(self, last: bool = False) -> None:
        """Write the gathered chunks as row groups of :data:`ROW_GROUP` samples.

        The rest waits for the next chunks (or, when ``last``, makes the last row group).
        """
        import pyarrow as pa

        if not self._pending:
            return
        assert self._names is not None
        columns = [np.concatenate(parts) for parts in zip(*self._pending, strict=True)]
        cut = self._rows if last else self._rows // ROW_GROUP * ROW_GROUP
        self._pending = [[c[cut:] for c in columns]] if cut < self._rows else []
        self._rows -= cut
        table = pa.Table.from_arrays([pa.array(c[:cut]) for c in columns], names=self._names)
        self._parquet.write_table(table, row_group_size=ROW_GROUP)

    def _open(self, names: list[str]) -> None:
        if self.fmt == "csv":
            self._file = open(self.path, "wb")  # noqa: SIM115 - closed by close()
            self._file.write((",".join(names) + "\n").encode())
            return
        import pyarrow as pa
        import pyarrow.parquet as pq

        kind = pa.float32() if self.precision == "float32" else pa.float64()
        self._parquet = pq.ParquetWriter(
            self.path,
            pa.schema([(n, kind) for n in names]),
            compression="zstd",
            compression_level=1,
            use_dictionary=False,
            use_byte_stream_split=True,
        )

    def close(self, flush: bool = True) -> None:
        """Finish the file (a file with no chunk written is not created).

        ``flush=False`` drops the Parquet samples not yet written (a run that failed).
        """
        if self._file is not None:
            self._file.close()
            self._file = None
        if self._parquet is not None:
            if flush:
                self._flush(last=True)
            self._parquet.close()
            self._parquet = None


def format_csv(block: FloatArray) -> bytes:
    r"""CSV rows of the ``(n, c)`` array ``block``: each value as ``"%.10g"``, NaN empty.

    The same bytes as ``pandas.DataFrame(block).to_csv(header=False, index=False,
    float_format="%.10g")``. A compiled pass splits each value into its 10 rounded digits
    and exponent; the few values within rounding error of a tie (about 2 in 1e5) are
    rounded by Python's own formatting; a second compiled pass prints the rows.

    Examples
    --------
    >>> format_csv(np.array([[0.1, -2.5e-7, np.nan], [np.inf, 1e300 / 3, 12.0]]))
    b'0.1,-2.5e-07,\ninf,3.333333333e+299,12\n'
    """
    return _csv_rows(block).tobytes()


def _csv_rows(block: FloatArray) -> np.ndarray:
    """:func:`format_csv` as a ``uint8`` array (written to a file without a copy)."""
    a = np.ascontiguousarray(block, dtype=np.float64)
    if a.ndim != 2:
        raise ValueError(f"block must be a 2-D array; got shape {a.shape}")
    digits, exponent, kind = _kernels()[0](a)
    for i, j in zip(*np.nonzero(kind == _HARD), strict=True):
        mantissa, _, exp = f"{abs(float(a[i, j])):.9e}".partition("e")
        digits[i, j] = int(mantissa.replace(".", ""))
        exponent[i, j] = int(exp)
        kind[i, j] = _NUMBER
    buf = np.empty(a.shape[0] * (a.shape[1] * _WIDTH + 1), dtype=np.uint8)
    used = _kernels()[1](a, digits, exponent, kind, buf)
    return buf[:used]


# kinds of value
_NUMBER, _NAN, _INF, _ZERO, _HARD = 0, 1, 2, 3, 4
_POW10 = np.array([10.0**k for k in range(23)])  # exact in binary
_LOG10_2 = math.log10(2.0)


def _split(a):  # type: ignore[no-untyped-def]
    """Per value: its 10 digits ``d`` (an integer in [1e9, 1e10)), its exponent and kind."""
    n, c = a.shape
    digits = np.zeros((n, c), dtype=np.int64)
    exponent = np.zeros((n, c), dtype=np.int64)
    kind = np.zeros((n, c), dtype=np.uint8)
    for i in range(n):
        for j in range(c):
            x = a[i, j]
            if x != x:
                kind[i, j] = _NAN
                continue
            ax = abs(x)
            if ax == np.inf:
                kind[i, j] = _INF
                continue
            if ax == 0.0:
                kind[i, j] = _ZERO
                continue
            e = int(np.floor((math.frexp(ax)[1] - 1) * _LOG10_2))  # the decade, or one below
            q, ops = 0.0, 0
            for _ in range(4):  # log10 may miss the decade by one near a power of ten
                q, ops = _scale(ax, 9 - e)
                if q < 1e9:
                    e -= 1
                elif q >= 1e10:
                    e += 1
                else:
                    break
            # each scaling step rounds once: |q - exact| <= ops * 1e10 * 2**-53 < ops * 1.2e-6
            margin = ops * 2e-6
            r = np.rint(q)
            if abs(q - np.floor(q) - 0.5) < margin or q < 1e9 + margin or q >= 1e10 - margin:
                kind[i, j] = _HARD
                continue
            digits[i, j] = np.int64(r)
            exponent[i, j] = e
    return digits, exponent, kind


def _scale(ax, k):  # type: ignore[no-untyped-def]
    """``ax * 10**k`` by exact powers of ten, and the number of rounding steps taken."""
    q, ops = ax, 1
    while k > 22:
        q *= 1e22
        k -= 22
        ops += 1
    while k < -22:
        q /= 1e22
        k += 22
        ops += 1
    return (q * _POW10[k] if k >= 0 else q / _POW10[-k]), ops


def _print(a, digits, exponent, kind, buf):  # type: ignore[no-untyped-def]
    """Write the rows into ``buf`` (``"%.10g"`` rules); return the bytes used."""
    n, c = a.shape
    d = np.empty(10, dtype=np.uint8)
    p = 0
    for i in range(n):
        for j in range(c):
            if j > 0:
                buf[p] = 44  # ','
                p += 1
            k = kind[i, j]
            if k == _NAN:
                continue
            if np.signbit(a[i, j]):
                buf[p] = 45  # '-'
                p += 1
            if k == _INF:
                buf[p], buf[p + 1], buf[p + 2] = 105, 110, 102  # 'inf'
                p += 3
                continue
            if k == _ZERO:
                buf[p] = 48
                p += 1
                continue
            r, e = digits[i, j], exponent[i, j]
            if r >= 10_000_000_000:  # rounded up to the next power of ten
                r //= 10
                e += 1
            for m in range(9, -1, -1):
                d[m] = 48 + r % 10
                r //= 10
            nd = 10
            while nd > 1 and d[nd - 1] == 48:
                nd -= 1
            if -4 <= e < 10:  # fixed notation
                if e >= 0:
                    for m in range(e + 1):
                        buf[p] = d[m] if m < nd else 48
                        p += 1
                    if nd > e + 1:
                        buf[p] = 46  # '.'
                        p += 1
                        for m in range(e + 1, nd):
                            buf[p] = d[m]
                            p += 1
                else:
                    buf[p], buf[p + 1] = 48, 46  # '0.'
                    p += 2
                    for _ in range(-e - 1):
                        buf[p] = 48
                        p += 1
                    for m in range(nd):
                        buf[p] = d[m]
                        p += 1
                continue
            buf[p] = d[0]  # scientific notation
            p += 1
            if nd > 1:
                buf[p] = 46
                p += 1
                for m in range(1, nd):
                    buf[p] = d[m]
                    p += 1
            buf[p] = 101  # 'e'
            buf[p + 1] = 43 if e >= 0 else 45
            p += 2
            ae = abs(e)
            if ae >= 100:
                buf[p] = 48 + ae // 100
                p += 1
            buf[p], buf[p + 1] = 48 + (ae // 10) % 10, 48 + ae % 10
            p += 2
        buf[p] = 10  # '\n'
        p += 1
    return p


_COMPILED: list[Any] = []


def _kernels() -> list[Any]:
    """The two passes, compiled by Numba on first use (cached on disk)."""
    if not _COMPILED:
        import numba

        jit = numba.njit(cache=True, error_model="numpy")
        globals()["_scale"] = jit(_scale)
        _COMPILED.extend([jit(_split), jit(_print)])
    return _COMPILED


__all__ = [
    "FORMATS",
    "ROW_GROUP",
    "N_COLUMNS",
    "PRECISIONS",
    "SeriesWriter",
    "check_format",
    "estimated_bytes",
    "format_csv",
]
