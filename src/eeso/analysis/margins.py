"""Robustness margins of the sampled loop linearised about the reference.

The loop of :mod:`eeso.analysis.rotating` (turning frame, zero dynamics and the coupling of
``D`` to the state included) with two changes a real robot makes:

``delay_margin_samples``
    the largest whole number of samples by which the measured pose may be late
    (``sensor.delay_samples``) with the loop still stable;
``gain_margin``
    the range ``[low, high]`` of a scalar factor on the torque the plant gets, against
    the one the controller commands, over which it is stable: e.g. a wheel radius
    ``robot.r`` other than the controller's ``controller.model.r`` gives the factor
    ``model.r / robot.r`` (the observer is told the commanded torque).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from eeso.analysis.certificate import _build
from eeso.analysis.classes import NoCertificate
from eeso.analysis.l1 import OBSERVER_CONTROLLERS
from eeso.scenario import Scenario

#: search limits: delays up to this many samples, gain factors up to this
MAX_DELAY = 2000
MAX_GAIN = 1e3


@dataclass(frozen=True)
class Margins:
    """``delay_margin_samples`` (int or None), ``gain_margin`` (``[low, high]`` or None)."""

    delay_margin_samples: int | None
    gain_margin: tuple[float, float] | None
    reason: str | None = None

    def to_dict(self) -> dict[str, Any]:
        """The fields as a JSON-ready dict."""
        return {
            "delay_margin_samples": self.delay_margin_samples,
            "gain_margin": None if self.gain_margin is None else list(self.gain_margin),
            "reason": self.reason,
        }


def _stable(sc: Scenario, controller: str, gain: float = 1.0, delay: int = 0) -> bool:
    return _build(sc, controller, gain=gain, delay=delay, channels=False).spectral_radius < 1.0


def _edge(sc: Scenario, controller: str, lo: float, hi: float, lo_stable: bool) -> float:
    """Bisection on the gain between ``lo`` and ``hi`` (one stable, one not), to 1e-6."""
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if _stable(sc, controller, gain=mid) == lo_stable:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-6 * max(hi, 1e-9):
            break
    return lo if lo_stable else hi


def margins(sc: Scenario, controller: str | None = None) -> Margins:
    """The delay and gain margins of ``sc``'s loop for ``controller``.

    Examples
    --------
    >>> import eeso
    >>> m = margins(eeso.load_scenario(), "eeso")
    >>> m.delay_margin_samples > 0, m.gain_margin[0] < 1.0 < m.gain_margin[1]
    (True, True)
    """
    name = controller or sc.controller.type
    if name not in OBSERVER_CONTROLLERS:
        return Margins(None, None, f"not a linear method ({name!r})")
    try:
        if not _stable(sc, name):
            return Margins(None, None, "the linearised loop is unstable")
        low = hi_gain = None
        if _stable(sc, name, gain=1e-6):
            low = 0.0
        else:
            low = _edge(sc, name, 1e-6, 1.0, lo_stable=False)
        if _stable(sc, name, gain=MAX_GAIN):
            hi_gain = MAX_GAIN
        else:
            hi_gain = _edge(sc, name, 1.0, MAX_GAIN, lo_stable=True)
        # the delay margin: stability is lost once and for all in practice; scan up
        delay = 0
        step = 16
        while delay + step <= MAX_DELAY and _stable(sc, name, delay=delay + step):
            delay += step
        while step > 1:
            step //= 2
            if delay + step <= MAX_DELAY and _stable(sc, name, delay=delay + step):
                delay += step
    except NoCertificate as why:
        return Margins(None, None, str(why))
    return Margins(delay, (float(low), float(hi_gain)))


def linearised_decay_rate(sc: Scenario, controller: str | None = None) -> float | None:
    """The decay rate ``-ln(rho) / Ts`` [1/s] of the loop linearised about the reference.

    ``rho`` is the sampled loop's spectral radius (:mod:`eeso.analysis.rotating`): a
    positive rate decays, a negative one grows. None for a method that is not linear or a
    scenario outside the analysis (a reference other than a circle or a line, ...).

    Examples
    --------
    >>> import eeso
    >>> linearised_decay_rate(eeso.load_scenario(), "eeso") > 0
    True
    >>> linearised_decay_rate(eeso.load_scenario(overrides={"robot.l": 0.29}), "eeso") < 0
    True
    """
    import math

    name = controller or sc.controller.type
    if name not in OBSERVER_CONTROLLERS:
        return None
    try:
        loop = _build(sc, name, channels=False)
    except NoCertificate:
        return None
    return -math.log(loop.spectral_radius) / loop.sample_period


__all__ = ["MAX_DELAY", "MAX_GAIN", "Margins", "linearised_decay_rate", "margins"]
