"""Trade-off front: steady error against noise gain and torque, over observer and controller bandwidths.

A faster observer (or controller) lowers the steady tracking error and passes more of
the measurement noise to the wheels. :func:`tradeoff_front` sweeps, for each method,

``observer``
    the observer bandwidth ``w_o`` (``beta = (3 w_o, 3 w_o^2, w_o^3)``) at the scenario's
    controller gains;
``controller``
    the controller bandwidth ``w_c = sqrt(kp)`` at the scenario's damping
    (``kd = 2 zeta w_c``) at the scenario's observer,

each point simulated twice (one batch each, :func:`eeso.simulate_batch`): with the
scenario's sensor (the paper's is noise-free) and with Gaussian noise of ``noise_std``
on the measured pose ``(x, y, phi)``, the same seeded noise for every point. Per point:

- ``steady_error``: steady RMS heading-point error without noise [m];
- ``noisy_error``: the same with noise [m];
- ``noise_gain``: steady RMS of ``tau_noisy - tau_clean`` over the largest noise standard
  deviation [N m per m]: how much of the sensor's noise reaches the wheels;
- ``torque_rms``: steady RMS of ``|tau|`` with noise [N m].
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from eeso.scenario import Scenario, with_overrides

if TYPE_CHECKING:
    from matplotlib.figure import Figure

#: bandwidth factors swept, relative to the scenario's ``w_o`` and ``w_c``
FACTORS = (0.5, 1.0, 2.0, 4.0)
DEFAULT_NOISE = (1e-3, 1e-3, 1e-3)
CONTROLLERS = ("eeso", "eso", "eso-ff")
KNOBS = ("observer", "controller")


@dataclass(frozen=True)
class TradeoffPoint:
    """One point of the front (see the module text for the quantities)."""

    controller: str
    knob: str
    factor: float
    observer_bandwidth: float
    kp: float
    kd: float
    steady_error: float
    noisy_error: float
    noise_gain: float
    torque_rms: float

    def to_dict(self) -> dict[str, Any]:
        """The fields as a dict."""
        return dict(self.__dict__)


@dataclass(frozen=True)
class Tradeoff:
    """The front: the noise used and one :class:`TradeoffPoint` per method, knob and factor."""

    noise_std: tuple[float, float, float]
    points: tuple[TradeoffPoint, ...]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        return {"noise_std": list(self.noise_std), "points": [p.to_dict() for p in self.points]}


def _steady_tau(batch: Any, t_ss: float) -> np.ndarray:
    """``(K, N, 2)`` held torques of the steady window (the last sample holds nothing)."""
    t = np.asarray(batch.trace.t)
    sel = (t >= t_ss - 1e-12)[:-1]
    return np.asarray(batch.trace.tau)[:-1][sel]


def tradeoff_front(
    sc: Scenario,
    *,
    controllers: Sequence[str] = CONTROLLERS,
    factors: Sequence[float] = FACTORS,
    noise_std: Sequence[float] = DEFAULT_NOISE,
    backend: str = "auto",
) -> Tradeoff:
    """Sweep observer and controller bandwidths for each method, without and with noise.

    Parameters
    ----------
    sc : Scenario
        Its gains are the centre of both sweeps (factor 1); its sensor is the noise-free
        case (noise, if any, is replaced by ``noise_std`` for the noisy case).
    controllers : sequence of str
        Methods with a linear observer: ``"eeso"``, ``"eso"``, ``"eso-ff"``.
    factors : sequence of float
        Bandwidth factors (> 0) of each sweep.
    noise_std : three floats
        Noise standard deviation on ``(x, y, phi)`` of the noisy case, > 0 somewhere.
    backend : str
        Simulation engine.

    Returns
    -------
    Tradeoff
    """
    from eeso.analysis.matching import _bandwidth, _scalar_gains
    from eeso.sim import simulate_batch

    noise = tuple(float(v) for v in noise_std)
    if len(noise) != 3 or min(noise) < 0.0 or max(noise) <= 0.0:
        raise ValueError(f"noise_std: three values >= 0, one > 0; got {list(noise_std)!r}")
    fs = [float(f) for f in factors]
    if not fs or min(fs) <= 0.0 or not all(math.isfinite(f) for f in fs):
        raise ValueError(f"factors: finite values > 0; got {list(factors)!r}")
    for c in controllers:
        if c not in CONTROLLERS:
            raise ValueError(f"controllers: each one of {list(CONTROLLERS)}; got {c!r}")
    kp, kd = _scalar_gains(sc)
    w_o, w_c = _bandwidth(sc), math.sqrt(kp)
    zeta = kd / (2.0 * w_c)
    vary: dict[str, list[float]] = {
        "observer.bandwidth": [w_o * f for f in fs] + [w_o] * len(fs),
        "controller.kp": [kp] * len(fs) + [(w_c * f) ** 2 for f in fs],
        "controller.kd": [kd] * len(fs) + [2.0 * zeta * w_c * f for f in fs],
    }
    knobs = ["observer"] * len(fs) + ["controller"] * len(fs)
    t_ss = float(sc.simulation.steady_state_from)
    noisy_sc = with_overrides(sc, {"sensor.noise_std": list(noise)})
    points = []
    for c in controllers:
        clean = simulate_batch(sc, vary, controller=c, backend=backend, keep="series")
        noisy = simulate_batch(noisy_sc, vary, controller=c, backend=backend, keep="series")
        tc, tn = _steady_tau(clean, t_ss), _steady_tau(noisy, t_ss)
        gain = np.sqrt(((tn - tc) ** 2).sum(axis=2).mean(axis=0)) / max(noise)
        rms_tau = np.sqrt((tn**2).sum(axis=2).mean(axis=0))
        for i, knob in enumerate(knobs):
            diverged = bool(clean.metrics["diverged"].iloc[i] or noisy.metrics["diverged"].iloc[i])
            nan = float("nan")
            points.append(
                TradeoffPoint(
                    controller=c,
                    knob=knob,
                    factor=fs[i % len(fs)],
                    observer_bandwidth=vary["observer.bandwidth"][i],
                    kp=vary["controller.kp"][i],
                    kd=vary["controller.kd"][i],
                    steady_error=nan if diverged else float(clean.metrics["rms_error"].iloc[i]),
                    noisy_error=nan if diverged else float(noisy.metrics["rms_error"].iloc[i]),
                    noise_gain=nan if diverged else float(gain[i]),
                    torque_rms=nan if diverged else float(rms_tau[i]),
                )
            )
    return Tradeoff(noise, tuple(points))


def tradeoff_rows(front: Tradeoff) -> list[list[str]]:
    """Table rows (header first): method, knob, gains, the four quantities."""
    rows = [
        ["controller", "swept", "w_o", "k_p", "k_d", "steady RMS error [m]",
         "with noise [m]", "noise gain [N m/m]", "steady torque RMS [N m]"],
    ]  # fmt: skip
    for p in front.points:
        rows.append(
            [p.controller, f"{p.knob} x{p.factor:g}", f"{p.observer_bandwidth:.4g}",
             f"{p.kp:.4g}", f"{p.kd:.3g}", f"{p.steady_error:.3g}", f"{p.noisy_error:.3g}",
             f"{p.noise_gain:.4g}", f"{p.torque_rms:.3g}"]
        )  # fmt: skip
    return rows


def tradeoff_text(front: Tradeoff) -> str:
    """The front as a plain-text table (``eeso analyze --tradeoff``)."""
    rows = tradeoff_rows(front)
    widths = [max(len(r[k]) for r in rows) for k in range(len(rows[0]))]
    head = f"trade-off front: noise std {list(front.noise_std)} on (x [m], y [m], phi [rad])"
    return "\n".join([head] + ["  ".join(c.rjust(w) for c, w in zip(r, widths, strict=True)) for r in rows])


def tradeoff_markdown(front: Tradeoff) -> str:
    """The front as a Markdown table."""
    rows = tradeoff_rows(front)
    lines = ["| " + " | ".join(rows[0]) + " |", "|" + "---|" * len(rows[0])]
    lines += ["| " + " | ".join(r) + " |" for r in rows[1:]]
    return "\n".join(lines)


def plot_tradeoff(front: Tradeoff) -> Figure:
    """Two panels, log-log: steady error against noise gain and against steady torque RMS.

    One colour per method; solid lines sweep the observer bandwidth, dashed the
    controller bandwidth; the scenario's own gains (factor 1) are the filled circles.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    colours = {"eeso": "tab:blue", "eso": "tab:red", "eso-ff": "tab:green"}
    fig = Figure(figsize=(10.0, 4.2), layout="constrained")
    axes = fig.subplots(1, 2)
    for ax, key, label in (
        (axes[0], "noise_gain", "noise gain: RMS tau change / noise std [N m per m]"),
        (axes[1], "torque_rms", "steady torque RMS with noise [N m]"),
    ):
        for c in dict.fromkeys(p.controller for p in front.points):
            for knob, style in (("observer", "-o"), ("controller", "--s")):
                pts = [p for p in front.points if p.controller == c and p.knob == knob]
                ax.plot(
                    [getattr(p, key) for p in pts], [p.steady_error for p in pts], style,
                    color=colours.get(c, "black"), mfc="white", ms=5,
                    label=f"{c}, {knob} bandwidth",
                )  # fmt: skip
                home = [p for p in pts if p.factor == 1.0]
                ax.plot(
                    [getattr(p, key) for p in home], [p.steady_error for p in home], "o",
                    color=colours.get(c, "black"), ms=6,
                )  # fmt: skip
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(label)
        ax.set_ylabel("steady RMS error, noise-free [m]")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle(
        f"Trade-off over bandwidths x{', '.join(f'{f:g}' for f in sorted({p.factor for p in front.points}))}"
        f" (noise std {front.noise_std[0]:g} on the measured pose; filled: the scenario's gains)",
        fontsize=9,
    )
    return fig


__all__ = [
    "CONTROLLERS",
    "DEFAULT_NOISE",
    "FACTORS",
    "Tradeoff",
    "TradeoffPoint",
    "plot_tradeoff",
    "tradeoff_front",
    "tradeoff_markdown",
    "tradeoff_rows",
    "tradeoff_text",
]
