"""Transient summary of a run, per axis, in the manner of python-control's ``step_info``.

A tracking run starts with an error ``e(0)`` and should remove it. Per axis (``x`` and ``y``
of the heading-point error ``p - r``, and the orientation error ``phi_e``) this module
reads the error as the step response ``y(t) = e(0) - e(t)`` from 0 to its final value
``e(0) - e_ss`` and measures it the way :func:`control.step_info` does:

- ``rise_time``: from 10 % to 90 % of the final value (the error falls from 90 % to 10 % of
  its initial distance to ``e_ss``);
- ``settling_time``: the first time after which ``|e - e_ss|`` stays below 2 % of
  ``|e(0) - e_ss|``;
- ``overshoot``: how far ``e`` crosses past ``e_ss`` to the other side, in percent of
  ``|e(0) - e_ss|``;
- ``steady_state_value`` ``e_ss``: the mean of ``e`` over the steady-state window
  (``t >= steady_state_from``), and ``steady_error`` its RMS over that window.

On the paper scenario ``e_ss`` of ``phi_e`` is ``-asin(l / radius)``, not 0: the body points
inside the circle (docs/reference/contracts.md), which this summary reports rather than counts as an error.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

import numpy as np

from eeso._types import FloatArray
from eeso.scenario.schema import Simulation

if TYPE_CHECKING:
    import pandas as pd

    from eeso.sim.result import Result

#: the axes :func:`response_info` reports, in order
AXES: tuple[str, ...] = ("x", "y", "phi")
#: the scenario default of ``simulation.steady_state_from`` [s], for a result without its own
DEFAULT_STEADY_STATE_FROM = float(Simulation.model_fields["steady_state_from"].default)


@dataclass(frozen=True)
class ResponseInfo:
    """Transient figures of one axis (NaN where undefined, e.g. a threshold never reached).

    Attributes
    ----------
    initial_error : float
        ``e(0)``, in the axis's unit (m, or rad for ``phi``).
    steady_state_value : float
        ``e_ss``, the mean of ``e`` over the steady-state window.
    steady_error : float
        RMS of ``e`` over the steady-state window.
    rise_time : float
        Seconds from 10 % to 90 % of the way from ``e(0)`` to ``e_ss``.
    settling_time : float
        Time [s] after which ``|e - e_ss|`` stays below the threshold times ``|e(0) - e_ss|``.
    overshoot : float
        Largest excursion of ``e`` past ``e_ss``, in percent of ``|e(0) - e_ss|``.
    peak_time : float
        Time [s] of the largest ``|e - e(0)|``.
    """

    initial_error: float
    steady_state_value: float
    steady_error: float
    rise_time: float
    settling_time: float
    overshoot: float
    peak_time: float

    def as_dict(self) -> dict[str, float]:
        """The figures as a plain dictionary.

        Returns
        -------
        dict of str to float
            Field name to value.
        """
        return asdict(self)


def signal_info(
    t: FloatArray,
    error: FloatArray,
    *,
    steady_state_from: float,
    settling_threshold: float = 0.02,
    rise_limits: tuple[float, float] = (0.1, 0.9),
) -> ResponseInfo:
    """Transient figures of one error signal (see the module description).

    Parameters
    ----------
    t : ndarray of float, shape (T,)
        Sample times [s], increasing.
    error : ndarray of float, shape (T,)
        The error signal at those times.
    steady_state_from : float
        Start [s] of the window that defines ``e_ss``; inside ``[t[0], t[-1]]``.
    settling_threshold : float, default 0.02
        Settling band as a fraction of ``|e(0) - e_ss|``, in ``(0, 1)``.
    rise_limits : tuple of float, default (0.1, 0.9)
        Fractions of the final value between which the rise time is measured.

    Returns
    -------
    ResponseInfo
        The figures; NaN where undefined.

    Raises
    ------
    ValueError
        If the arrays differ in shape, or an option is outside its range.

    Examples
    --------
    A first-order decay ``e = exp(-t)``: 10 % to 90 % of the way down takes ``ln 9`` s.

    >>> import numpy as np
    >>> t = np.linspace(0.0, 20.0, 200001)
    >>> info = signal_info(t, np.exp(-t), steady_state_from=15.0)
    >>> round(info.rise_time, 3), round(info.settling_time, 3), round(info.overshoot, 3)
    (2.197, 3.912, 0.0)
    """
    t = np.asarray(t, dtype=float)
    e = np.asarray(error, dtype=float)
    if t.ndim != 1 or t.shape != e.shape or t.size < 2:
        raise ValueError(
            f"t, error: equal 1-D arrays of 2 or more samples; got {t.shape}, {e.shape}"
        )
    if not 0.0 < settling_threshold < 1.0:
        raise ValueError(f"settling_threshold: in (0, 1); got {settling_threshold!r}")
    lo, hi = rise_limits
    if not 0.0 <= lo < hi <= 1.0:
        raise ValueError(f"rise_limits: 0 <= low < high <= 1; got {rise_limits!r}")
    window = t >= steady_state_from - 1e-12
    if not t[0] <= steady_state_from <= t[-1] or not window.any():
        raise ValueError(
            f"steady_state_from: within the run, [{t[0]:g}, {t[-1]:g}] s; got {steady_state_from!r}"
        )
    nan = math.nan
    steady = e[window]
    e_ss = float(np.mean(steady))
    rms = float(np.sqrt(np.mean(steady**2)))
    e0 = float(e[0])
    y = e0 - e  # the "step response": 0 at t = 0, e0 - e_ss at the end
    final = e0 - e_ss
    if not np.isfinite(final) or final == 0.0 or not np.isfinite(y).all():
        return ResponseInfo(e0, e_ss, rms, nan, nan, nan, nan)
    s = np.sign(final)
    lower = np.nonzero(s * (y - lo * final) >= 0)[0]
    upper = np.nonzero(s * (y - hi * final) >= 0)[0]
    rise = float(t[upper[0]] - t[lower[0]]) if lower.size and upper.size else nan
    outside = np.nonzero(np.abs(y / final - 1.0) >= settling_threshold)[0]
    settled = 0 if outside.size == 0 else int(outside[-1]) + 1
    settling = float(t[settled]) if settled < t.size else nan
    excess = float(np.max(s * y)) - abs(final)
    overshoot = 100.0 * excess / abs(final) if excess > 0 else 0.0
    peak_time = float(t[int(np.argmax(np.abs(y)))])
    return ResponseInfo(e0, e_ss, rms, rise, settling, overshoot, peak_time)


def response_info(
    result: Result,
    *,
    steady_state_from: float | None = None,
    settling_threshold: float = 0.02,
) -> dict[str, ResponseInfo]:
    """Rise time, settling time, overshoot and steady error of a run, per axis.

    Parameters
    ----------
    result : Result
        A run from :func:`eeso.simulate`.
    steady_state_from : float, optional
        Start [s] of the steady-state window; must lie within the run. Default: the
        window of the result's own metrics (``result.steady_state_from``, the scenario's
        ``simulation.steady_state_from``), else the scenario default, 5 s.
    settling_threshold : float, default 0.02
        Settling band as a fraction of the initial distance to the steady value.

    Returns
    -------
    dict of str to ResponseInfo
        Keys ``"x"`` and ``"y"`` (heading-point error ``p - r`` [m]) and ``"phi"``
        (orientation error [rad]).

    Raises
    ------
    ValueError
        If ``steady_state_from`` is outside the run (a diverged run may end early).

    Examples
    --------
    >>> import eeso
    >>> sc = eeso.load_scenario(overrides={"simulation.duration": 6.0})
    >>> info = eeso.response_info(eeso.simulate(sc, controller="eeso"))
    >>> sorted(info)
    ['phi', 'x', 'y']
    >>> info["x"].settling_time < 1.0, abs(info["x"].steady_error) < 5e-3
    (True, True)
    """
    if steady_state_from is None:
        own = getattr(result, "steady_state_from", None)
        steady_state_from = DEFAULT_STEADY_STATE_FROM if own is None else float(own)
    signals = {"x": result.error[:, 0], "y": result.error[:, 1], "phi": result.orientation_error}
    return {
        axis: signal_info(
            result.t,
            signals[axis],
            steady_state_from=steady_state_from,
            settling_threshold=settling_threshold,
        )
        for axis in AXES
    }


def response_table(info: Mapping[str, ResponseInfo]) -> pd.DataFrame:
    """The output of :func:`response_info` as a DataFrame, one row per axis.

    Parameters
    ----------
    info : mapping of str to ResponseInfo
        What :func:`response_info` returned.

    Returns
    -------
    pandas.DataFrame
        Index: the axes; columns: the :class:`ResponseInfo` fields.
    """
    import pandas as pd

    return pd.DataFrame({k: v.as_dict() for k, v in info.items()}).T


__all__ = ["AXES", "ResponseInfo", "response_info", "response_table", "signal_info"]
