"""Array type aliases and the one array convention of eeso.

Every time series is laid out **time first, then batch, then components**:
``(T, N, C)`` inside the engine, ``(T, C)`` for one robot in :class:`eeso.Result`.
Kernels are elementwise and accept scalars or arrays with a leading batch axis.
"""

from __future__ import annotations

from typing import Any, Union

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.floating[Any]]
BoolArray = NDArray[np.bool_]
ArrayLike = Union[float, FloatArray]


def readonly(values: ArrayLike | list[float] | tuple[float, ...]) -> FloatArray:
    """A read-only float copy of ``values`` (what frozen results hold).

    Parameters
    ----------
    values : float, ndarray, list or tuple
        Anything :func:`numpy.array` turns into floats.

    Returns
    -------
    ndarray of float
        A new array with ``writeable = False``; ``values`` is not changed.

    Examples
    --------
    >>> a = readonly([1, 2])
    >>> a.dtype, a.flags.writeable
    (dtype('float64'), False)
    """
    a = np.array(values, dtype=float)
    a.setflags(write=False)
    return a
