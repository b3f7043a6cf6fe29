"""Pure drawing helpers of the explorer page: the metrics table and the map's cells."""

from __future__ import annotations

import html
from typing import TYPE_CHECKING, Any

import numpy as np
from bokeh.models.annotations import Title
from bokeh.palettes import Viridis256

from eeso.explore.core import MAP_X, MAP_Y, Explorer, map_classes
from eeso.plotting.maps import DIVERGED_COLOR, UNCONVERGED_COLOR

if TYPE_CHECKING:
    from eeso.sim.result import Result

DRAW_POINTS = 1500  # samples per drawn series: enough for the eye, cheap to send
#: widths [px] chosen so that the controls and three figures side by side fit a 1400 px window
PLOT_W, PLOT_H = 350, 310
CONTROL_W = 290
#: long slider titles wrap, so the value at their end stays in view (Bokeh keeps them on one line)
SLIDER_CSS = ".bk-slider-title { white-space: normal; overflow-wrap: anywhere; }"
METRICS_SHOWN = (
    ("rms_error", "steady RMS error [m]", ".3e"),
    ("max_error", "steady max error [m]", ".3e"),
    ("final_error", "final error [m]", ".3e"),
    ("iae", "IAE [m s]", ".4g"),
    ("settling_time", "settling time [s]", ".3g"),
    ("max_torque", "peak torque [N m]", ".3g"),
    ("control_energy", "control energy", ".4g"),
    ("orientation_rms_error", "orientation RMS error [rad]", ".3e"),
    ("disturbance_estimate_rms_error", "disturbance estimate RMS error", ".3e"),
)

DOWNLOAD_TEXT_JS = """
const blob = new Blob([src.data.text[0]], {type: "application/toml"});
const a = document.createElement("a");
a.href = URL.createObjectURL(blob);
a.download = "scenario.toml";
document.body.appendChild(a);
a.click();
a.remove();
setTimeout(() => URL.revokeObjectURL(a.href), 1000);
"""
DOWNLOAD_B64_JS = """
if (src.data.b64.length === 0) { return; }
const bytes = Uint8Array.from(atob(src.data.b64[0]), (c) => c.charCodeAt(0));
const blob = new Blob([bytes], {type: "application/zip"});
const a = document.createElement("a");
a.href = URL.createObjectURL(blob);
a.download = src.data.name[0];
document.body.appendChild(a);
a.click();
a.remove();
setTimeout(() => URL.revokeObjectURL(a.href), 1000);
"""


VALUE_CELL = "text-align:right;font-family:monospace;padding-left:0.8em"


def _fmt(value: Any, spec: str) -> str:
    if value is None:
        return "n/a"
    if isinstance(value, bool):
        return "yes" if value else "no"
    return format(float(value), spec)


def metrics_html(res: Result) -> str:
    """The headline metrics as an HTML table; each value cell carries its full-precision value.

    ``data-metric`` names the metric and ``data-value`` holds ``repr`` of the float, so a
    test reads exactly what was computed; the text is formatted as ``eeso run`` prints it.

    Examples
    --------
    >>> import eeso
    >>> res = eeso.simulate(eeso.load_scenario(overrides={"simulation.duration": 6.0}))
    >>> f'data-metric="rms_error" data-value="{res.metrics["rms_error"]!r}"' in metrics_html(res)
    True
    """
    m = res.metrics
    rows = []
    if m.get("diverged"):
        at = m.get("diverged_at")
        rows.append(
            f'<tr><td colspan="2" style="color:{DIVERGED_COLOR};font-weight:bold" '
            f'data-metric="diverged" data-value="true">DIVERGED at t = {_fmt(at, ".3f")} s</td></tr>'
        )
    for key, label, spec in METRICS_SHOWN:
        value = m.get(key)
        rows.append(
            f"<tr><td>{label}</td><td style='{VALUE_CELL}' "
            f'data-metric="{key}" data-value="{value!r}">{_fmt(value, spec)}</td></tr>'
        )
    head = f"<b>{res.controller}</b>: headline metrics"
    return f"{head}<table style='border-collapse:collapse'>{''.join(rows)}</table>"


def command_html(cmd: str) -> str:
    """The line under the figures: the ``eeso run`` command that gives the run shown.

    Examples
    --------
    >>> command_html("eeso run --set robot.l=0.5")
    'The same run from the command line: <code>eeso run --set robot.l=0.5</code>'
    """
    return f"The same run from the command line: <code>{html.escape(cmd)}</code>"


def _edges(v: np.ndarray, geometric: bool) -> np.ndarray:
    w = np.log(v) if geometric else np.asarray(v, dtype=float)
    mid = 0.5 * (w[1:] + w[:-1])
    e = np.concatenate([[2 * w[0] - mid[0]], mid, [2 * w[-1] - mid[-1]]])
    return np.exp(e) if geometric else e


def map_data(ex: Explorer, controller: str) -> dict[str, list[Any]]:
    """Quads of the controller's start-up stability map, coloured by class (diverged, not converged, converged)."""
    df = ex.maps.get(controller)
    if df is None:
        return {k: [] for k in ("left", "right", "bottom", "top", "color", "cls", "l", "w", "rms")}
    ls = np.unique(df[MAP_X].to_numpy(dtype=float))
    ws = np.unique(df[MAP_Y].to_numpy(dtype=float))
    le, we = _edges(ls, False), _edges(ws, True)
    ix = np.searchsorted(ls, df[MAP_X].to_numpy(dtype=float))
    iy = np.searchsorted(ws, df[MAP_Y].to_numpy(dtype=float))
    rms = df["rms_error"].to_numpy(dtype=float)
    cls = map_classes(df)
    logs = np.log10(np.clip(rms, 1e-9, None))
    lo, hi = -6.0, 0.0
    shade = np.clip(((logs - lo) / (hi - lo) * 255).round(), 0, 255).astype(int)
    colors = [
        DIVERGED_COLOR
        if c == "diverged"
        else UNCONVERGED_COLOR
        if c == "not converged"
        else Viridis256[int(s)]
        for c, s in zip(cls, shade, strict=True)
    ]
    return {
        "left": le[ix].tolist(),
        "right": le[ix + 1].tolist(),
        "bottom": we[iy].tolist(),
        "top": we[iy + 1].tolist(),
        "color": colors,
        "cls": cls.tolist(),
        "l": ls[ix].tolist(),
        "w": ws[iy].tolist(),
        "rms": rms.tolist(),
    }


def set_title(fig: Any, text: str) -> None:
    """Set the title text of a Bokeh figure."""
    if isinstance(fig.title, Title):
        fig.title.text = text


__all__ = [
    "DOWNLOAD_B64_JS",
    "DOWNLOAD_TEXT_JS",
    "DRAW_POINTS",
    "CONTROL_W",
    "METRICS_SHOWN",
    "PLOT_H",
    "PLOT_W",
    "SLIDER_CSS",
    "command_html",
    "map_data",
    "metrics_html",
    "set_title",
]
