"""The explorer page's figures: trajectory, error, torques, disturbance estimate, stability map.

:class:`PageFigures` builds the Bokeh figures and their data sources once per browser tab
and redraws them from a :class:`eeso.sim.result.Result`; the widgets and the runs stay
with :class:`eeso.explore.app.Page`. Series are decimated for drawing.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from bokeh.models import ColumnDataSource, HoverTool, Range1d
from bokeh.models.annotations import Legend, LegendItem
from bokeh.plotting import figure

from eeso.explore.controls import CONTROLLER_NAMES, control_values, method_names
from eeso.explore.core import Explorer, decimate
from eeso.explore.views import DRAW_POINTS, PLOT_H, PLOT_W, map_data, set_title
from eeso.plotting.robot import robot_outline
from eeso.plotting.style import REFERENCE_COLOR, controller_color

if TYPE_CHECKING:
    from eeso.sim.result import Result


def _panel(title: str, name: str, **options: Any) -> Any:
    """A figure of the page's size with the CSS class ``eeso-fig-NAME`` (the page's layout)."""
    options.setdefault("tools", "pan,wheel_zoom,box_zoom,reset,save")
    return figure(
        title=title, width=PLOT_W, height=PLOT_H, css_classes=[f"eeso-fig-{name}"], **options
    )


class PageFigures:
    """The five figures of one page and the data sources they draw.

    Parameters
    ----------
    ex : Explorer
        The explorer whose stability maps the map figure shows.
    controller : str
        The controller whose map is drawn first.
    """

    def __init__(self, ex: Explorer, controller: str) -> None:
        self.ex = ex
        self.traj_fig = _panel("trajectory", "traj", match_aspect=True)
        self.traj_src = ColumnDataSource(
            data={"rx": [], "ry": [], "px": [], "py": [], "x": [], "y": []}
        )
        f = self.traj_fig
        f.line(
            "rx",
            "ry",
            source=self.traj_src,
            line_dash="dashed",
            color=REFERENCE_COLOR,
            legend_label="reference r",
        )
        self.traj_p = f.line(
            "px", "py", source=self.traj_src, line_width=2, legend_label="heading point p"
        )
        self.traj_b = f.line(
            "x", "y", source=self.traj_src, line_width=1, alpha=0.5, legend_label="body (x, y)"
        )
        self.robot_src = ColumnDataSource(data={"xs": [], "ys": [], "fill": []})
        f.patches(
            "xs", "ys", fill_color="fill", line_color="black", fill_alpha=0.6, source=self.robot_src
        )
        self.head_src = ColumnDataSource(data={"x": [], "y": []})
        f.scatter("x", "y", source=self.head_src, size=7, color="black")
        f.legend.location = "top_left"
        f.legend.label_text_font_size = "8pt"
        f.xaxis.axis_label, f.yaxis.axis_label = "x [m]", "y [m]"

        self.err_fig = _panel("heading-point error |p - r| (log)", "err", y_axis_type="log")
        self.err_src: dict[str, ColumnDataSource] = {}
        self.err_lines = {}
        self.err_items: dict[str, LegendItem] = {}
        for name in method_names():  # the compared four and the chosen method draw
            src = ColumnDataSource(data={"t": [], "e": []})
            self.err_src[name] = src
            self.err_lines[name] = self.err_fig.line(
                "t",
                "e",
                source=src,
                color=controller_color(name),
                line_dash="dashed" if name == "ideal" else "solid",
            )
            self.err_items[name] = LegendItem(label=name, renderers=[self.err_lines[name]])
        # the legend lists only the methods with a line drawn (:meth:`_list_drawn`)
        self.err_legend = Legend(
            items=[], location="top_right", click_policy="hide", name="eeso-err-legend"
        )
        self.err_fig.add_layout(self.err_legend)
        self.err_fig.xaxis.axis_label, self.err_fig.yaxis.axis_label = "t [s]", "|p - r| [m]"

        self.tau_fig = _panel("wheel torques", "tau")
        self.tau_src = ColumnDataSource(data={"t": [], "r": [], "l": []})
        self.tau_fig.line("t", "r", source=self.tau_src, color="#1f78b4", legend_label="tau_r")
        self.tau_fig.line("t", "l", source=self.tau_src, color="#e31a1c", legend_label="tau_l")
        self.tau_fig.xaxis.axis_label, self.tau_fig.yaxis.axis_label = "t [s]", "torque [N m]"

        self.dist_range = Range1d(start=-1.0, end=1.0)
        self.dist_fig = _panel("disturbance estimate z3 vs truth", "dist", y_range=self.dist_range)
        self.dist_src = ColumnDataSource(data={"t": [], "tx": [], "ty": [], "zx": [], "zy": []})
        d = self.dist_fig
        d.line(
            "t",
            "tx",
            source=self.dist_src,
            line_dash="dashed",
            color="#1f78b4",
            legend_label="true x",
        )
        d.line(
            "t",
            "ty",
            source=self.dist_src,
            line_dash="dashed",
            color="#e31a1c",
            legend_label="true y",
        )
        d.line("t", "zx", source=self.dist_src, color="#1f78b4", alpha=0.7, legend_label="z3 x")
        d.line("t", "zy", source=self.dist_src, color="#e31a1c", alpha=0.7, legend_label="z3 y")
        d.legend.label_text_font_size = "8pt"
        d.xaxis.axis_label, d.yaxis.axis_label = "t [s]", "[m/s^2]"

        self.map_fig = _panel(
            "stability map at the start values",
            "map",
            y_axis_type="log",
            tools="pan,wheel_zoom,reset,save",
        )
        self.map_src = ColumnDataSource(data=map_data(ex, controller))
        quads = self.map_fig.quad(
            left="left",
            right="right",
            bottom="bottom",
            top="top",
            fill_color="color",
            line_color="white",
            source=self.map_src,
        )
        self.map_fig.add_tools(
            HoverTool(
                renderers=[quads],
                tooltips=[
                    ("robot.l", "@l"),
                    ("observer.bandwidth", "@w"),
                    ("class", "@cls"),
                    ("steady RMS", "@rms"),
                ],
            )
        )
        self.here_src = ColumnDataSource(data={"x": [], "y": []})
        self.map_fig.scatter(
            "x",
            "y",
            source=self.here_src,
            marker="star",
            size=22,
            fill_color="white",
            line_color="black",
            line_width=1.5,
        )
        self.map_fig.xaxis.axis_label = "robot.l [m]"
        self.map_fig.yaxis.axis_label = "observer.bandwidth [rad/s]"

    @staticmethod
    def error_series(res: Result) -> dict[str, Any]:
        """The decimated heading-point error of ``res``, floored at 1e-12 for the log axis."""
        idx = decimate(res.t.size, DRAW_POINTS)
        return {"t": res.t[idx], "e": np.maximum(res.heading_error[idx], 1e-12)}

    def draw_errors(self, res: Result) -> None:
        """Redraw the error line of ``res.controller`` (the others' lines stay)."""
        self.err_src[res.controller].data = self.error_series(res)
        self._list_drawn()

    def _list_drawn(self) -> None:
        """Legend entries for the methods whose error line has points, in menu order."""
        drawn = [self.err_items[n] for n, src in self.err_src.items() if len(src.data["t"])]
        if list(self.err_legend.items) != drawn:  # the same items (LegendItem == is identity)
            self.err_legend.items = drawn

    def draw(self, res: Result, sc: Any) -> None:
        """Redraw every figure for the chosen controller's run ``res`` of scenario ``sc``."""
        idx = decimate(res.t.size, DRAW_POINTS)
        t = res.t[idx]
        color = controller_color(res.controller)
        self.traj_src.data = {
            "rx": res.reference[idx, 0],
            "ry": res.reference[idx, 1],
            "px": res.heading[idx, 0],
            "py": res.heading[idx, 1],
            "x": res.state[idx, 0],
            "y": res.state[idx, 1],
        }
        self.traj_p.glyph.line_color = color
        self.traj_b.glyph.line_color = color
        set_title(self.traj_fig, f"{res.controller}: trajectory")
        self.draw_errors(res)
        for name, src in self.err_src.items():  # a method chosen before: its line goes
            if name != res.controller and name not in CONTROLLER_NAMES and len(src.data["t"]):
                src.data = {"t": [], "e": []}
        self._list_drawn()
        for name, line in self.err_lines.items():
            line.glyph.line_width = 3 if name == res.controller else 1.2
            line.glyph.line_alpha = 1.0 if name == res.controller else 0.55
        self.tau_src.data = {"t": t, "r": res.tau[idx, 0], "l": res.tau[idx, 1]}
        true, est = res.estimate_target[idx], res.disturbance_estimate[idx]
        self.dist_src.data = {
            "t": t,
            "tx": true[:, 0],
            "ty": true[:, 1],
            "zx": est[:, 0],
            "zy": est[:, 1],
        }
        finite = true[np.isfinite(true)]
        lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (-1.0, 1.0)
        pad = 0.15 * max(hi - lo, 1e-9)
        self.dist_range.start, self.dist_range.end = lo - pad, hi + pad
        target = "D - r''" if res.controller == "eeso" else "D"
        set_title(
            self.dist_fig,
            "ideal: no observer (true D used)"
            if res.controller == "ideal"
            else f"{res.controller}: z3 vs true {target}",
        )
        self.map_src.data = map_data(self.ex, res.controller)
        if not self.ex.maps:
            title = f"stability map unavailable: {self.ex.map_error or 'not computed'}"
        elif res.controller in self.ex.maps:
            title = f"{res.controller}: stability map at the start values"
        else:
            title = f"stability map: computed for {', '.join(self.ex.maps)} only"
        set_title(self.map_fig, title)
        w = control_values(sc)["w_o"]
        self.here_src.data = {"x": [sc.robot.l], "y": [w]} if w is not None else {"x": [], "y": []}

    def draw_robot(self, res: Result, sc: Any, at: float) -> None:
        """Draw the robot of scenario ``sc`` in the trajectory figure at time ``at`` of ``res``."""
        if res.t.size == 0:
            return
        i = int(np.clip(np.searchsorted(res.t, at), 0, res.t.size - 1))
        x, y, phi = (float(v) for v in res.state[i, :3])
        o = robot_outline(x, y, phi, sc.robot.build())
        parts = ("body", "wheel_right", "wheel_left")
        color = controller_color(res.controller)
        self.robot_src.data = {
            "xs": [o[p][:, 0].tolist() for p in parts],
            "ys": [o[p][:, 1].tolist() for p in parts],
            "fill": [color, "black", "black"],
        }
        self.head_src.data = {"x": [float(res.heading[i, 0])], "y": [float(res.heading[i, 1])]}


__all__ = ["PageFigures"]
