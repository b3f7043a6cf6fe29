"""Array type aliases and the one array convention of eeso.

Every time series is laid out **time first, then batch, then components**:
``(T, N, C)`` inside the engine, ``(T, C)`` for one robot in :class:`eeso.Result`.
Kernels are elementwise and accept scalars or arrays with a leading batch axis.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar, Union

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.floating[Any]]
BoolArray = NDArray[np.bool_]
ArrayLike = Union[float, FloatArray]

F = TypeVar("F", bound=Callable[..., Any])


def override(method: F) -> F:
    """Mark ``method`` as a family member's implementation of its protocol's method.

    Python 3.11's stand-in for ``typing.override`` (3.12): it sets ``__override__`` and
    returns ``method`` unchanged. The protocol's method carries the documentation; the
    member's method inherits it and needs no numpydoc sections of its own.

    Parameters
    ----------
    method : callable
        The overriding method.

    Returns
    -------
    callable
        ``method`` itself.

    Examples
    --------
    >>> class Half:
    ...     @override
    ...     def evaluate(self, t):
    ...         return t / 2
    >>> Half().evaluate(3.0), Half.evaluate.__override__
    (1.5, True)
    """
    try:
        method.__override__ = True  # type: ignore[attr-defined]
    except (AttributeError, TypeError):  # pragma: no cover - read-only attributes
        pass
    return method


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


def frozen(values: FloatArray) -> FloatArray:
    """A read-only view of the array ``values`` (no copy; :func:`readonly` copies).

    Examples
    --------
    >>> a = np.zeros(2)
    >>> frozen(a).flags.writeable, a.flags.writeable
    (False, True)
    """
    view = values.view()
    view.setflags(write=False)
    return view
