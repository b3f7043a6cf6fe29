"""The explorer page: Bokeh widgets and figures over :class:`eeso.explore.core.Explorer`.

Every control change re-validates the scenario (the message of ``eeso run`` on a refused
value), then simulates the chosen controller with :func:`eeso.simulate` on the explorer's
worker thread (:class:`eeso.explore.guard.LatestRunner`), never on the server's event loop,
redraws when it is done, and simulates the other controllers after it. A newer change
cancels the runs of an older one that have not started and discards those that have.
Series are decimated for drawing; the metrics shown are those of the full run.
"""

from __future__ import annotations

import base64
import html
import time
from concurrent.futures import Future
from functools import partial
from typing import TYPE_CHECKING, Any

import numpy as np
from bokeh.layouts import column, row
from bokeh.models import ColumnDataSource, CustomJS, HoverTool, Range1d
from bokeh.models.widgets import Button, Div, Select, Slider, TextAreaInput
from bokeh.palettes import Viridis256
from bokeh.plotting import figure

from eeso.explore.core import (
    CONTROLLER_NAMES,
    SLIDERS,
    Explorer,
    control_values,
    decimate,
    figures_zip,
    slider_range,
)
from eeso.explore.views import (
    DOWNLOAD_B64_JS,
    DOWNLOAD_TEXT_JS,
    DRAW_POINTS,
    PLOT_H,
    PLOT_W,
    map_data,
    metrics_html,
    set_title,
)
from eeso.plotting.maps import DIVERGED_COLOR, UNCONVERGED_COLOR
from eeso.plotting.robot import robot_outline
from eeso.plotting.style import REFERENCE_COLOR, controller_color
from eeso.scenario import ScenarioError, scenario_toml

if TYPE_CHECKING:
    from bokeh.document import Document

    from eeso.sim.result import Result


class Page:
    """One browser tab: its widgets, figures and the runs currently shown."""

    def __init__(self, doc: Document, ex: Explorer) -> None:
        self.doc, self.ex = doc, ex
        self.results: dict[str, Result] = {}
        self.scenario = ex.start
        self.pending = False
        self.generation = 0
        self.runs = 0
        start = ex.start_values
        choices: list[str | tuple[Any, str]] = list(CONTROLLER_NAMES)
        self.controller = Select(
            title="controller (controller.type)",
            value=start["controller"],
            options=choices,
            width=280,
        )
        self.sliders: dict[str, Slider] = {}
        for s in SLIDERS:
            value = start[s.name]
            lo, hi, step = slider_range(s, value, ex.start.simulation.dt)
            self.sliders[s.name] = Slider(
                title=s.label + ("" if value is not None else " (n/a for this scenario)"),
                start=lo,
                end=hi,
                step=step,
                value=lo if value is None else value,
                disabled=value is None,
                width=280,
                css_classes=[f"eeso-slider-{s.name}"],
            )
        self.extra = TextAreaInput(
            title="more keys: section.key=value lines",
            value="",
            rows=3,
            width=280,
            css_classes=["eeso-extra"],
        )
        self.error = Div(text="", width=280, css_classes=["eeso-error"])
        self.status = Div(text="", width=280, css_classes=["eeso-status"])
        self.command = Div(text="", width=880, css_classes=["eeso-command"])
        self.metrics = Div(text="", width=300, css_classes=["eeso-metrics"])
        self.legend = Div(
            text=(
                "Map (star: the current robot.l, observer.bandwidth): "
                f"<span style='color:{DIVERGED_COLOR}'>&#9632;</span> diverged, "
                f"<span style='color:{UNCONVERGED_COLOR}'>&#9632;</span> not converged, "
                "otherwise the colour is the steady RMS error, "
                f"<span style='color:{Viridis256[0]}'>&#9632;</span> 1e-6 m to "
                f"<span style='color:{Viridis256[-1]}'>&#9632;</span> 1 m."
            ),
            width=300,
        )
        self.toml = ColumnDataSource(data={"text": [scenario_toml(ex.start, ex.command({}))]})
        self.toml_button = Button(
            label="Download scenario (TOML)", width=280, css_classes=["eeso-toml"]
        )
        self.toml_button.js_on_click(CustomJS(args={"src": self.toml}, code=DOWNLOAD_TEXT_JS))
        self.payload = ColumnDataSource(data={"name": [], "b64": []})
        self.payload.js_on_change(
            "data", CustomJS(args={"src": self.payload}, code=DOWNLOAD_B64_JS)
        )
        self.fig_button = Button(
            label="Download figures (PNG, zip)", width=280, css_classes=["eeso-figures"]
        )
        self.fig_button.on_click(self._download_figures)
        self.robot_t = Slider(
            title="robot drawn at t [s]",
            start=0.0,
            end=ex.start.simulation.duration,
            step=ex.start.sample_period,
            value=ex.start.simulation.duration,
            width=280,
            css_classes=["eeso-robot-t"],
        )
        self._figures()
        for w in [self.controller, *self.sliders.values(), self.extra]:
            w.on_change("value", self._changed)
        self.robot_t.on_change("value", lambda attr, old, new: self._draw_robot())
        controls = column(
            self.controller,
            *self.sliders.values(),
            self.extra,
            self.error,
            self.toml_button,
            self.fig_button,
            self.status,
        )
        grid = column(
            row(self.traj_fig, self.err_fig, self.map_fig),
            row(self.tau_fig, self.dist_fig, column(self.metrics, self.robot_t, self.legend)),
            self.command,
        )
        doc.add_root(row(controls, grid))
        doc.add_root(self.payload)  # not drawn, so a root of its own, or it would not sync
        doc.title = "eeso explore"
        doc.on_session_destroyed(lambda ctx: ex.runner.forget(self))
        self.refresh()

    def _figures(self) -> None:
        tools = "pan,wheel_zoom,box_zoom,reset,save"
        self.traj_fig = figure(
            title="trajectory", width=PLOT_W, height=PLOT_H, match_aspect=True, tools=tools
        )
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

        self.err_fig = figure(
            title="heading-point error |p - r| (log)",
            width=PLOT_W,
            height=PLOT_H,
            y_axis_type="log",
            tools=tools,
        )
        self.err_src: dict[str, ColumnDataSource] = {}
        self.err_lines = {}
        for name in CONTROLLER_NAMES:
            src = ColumnDataSource(data={"t": [], "e": []})
            self.err_src[name] = src
            self.err_lines[name] = self.err_fig.line(
                "t",
                "e",
                source=src,
                color=controller_color(name),
                legend_label=name,
                line_dash="dashed" if name == "ideal" else "solid",
            )
        self.err_fig.legend.location = "top_right"
        self.err_fig.legend.click_policy = "hide"
        self.err_fig.xaxis.axis_label, self.err_fig.yaxis.axis_label = "t [s]", "|p - r| [m]"

        self.tau_fig = figure(title="wheel torques", width=PLOT_W, height=PLOT_H, tools=tools)
        self.tau_src = ColumnDataSource(data={"t": [], "r": [], "l": []})
        self.tau_fig.line("t", "r", source=self.tau_src, color="#1f78b4", legend_label="tau_r")
        self.tau_fig.line("t", "l", source=self.tau_src, color="#e31a1c", legend_label="tau_l")
        self.tau_fig.xaxis.axis_label, self.tau_fig.yaxis.axis_label = "t [s]", "torque [N m]"

        self.dist_range = Range1d(start=-1.0, end=1.0)
        self.dist_fig = figure(
            title="disturbance estimate z3 vs truth",
            width=PLOT_W,
            height=PLOT_H,
            tools=tools,
            y_range=self.dist_range,
        )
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

        self.map_fig = figure(
            title="stability map at the start values",
            width=PLOT_W,
            height=PLOT_H,
            y_axis_type="log",
            tools="pan,wheel_zoom,reset,save",
        )
        self.map_src = ColumnDataSource(data=map_data(self.ex, self.controller.value))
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

    def values(self) -> dict[str, Any]:
        """The controls' values by slider name (disabled sliders left out) and the controller."""
        out: dict[str, Any] = {n: w.value for n, w in self.sliders.items() if not w.disabled}
        out["controller"] = self.controller.value
        return out

    def _changed(self, attr: str, old: Any, new: Any) -> None:
        # Coalesce a burst of slider events into one run with the newest values.
        if not self.pending:
            self.pending = True
            self.doc.add_next_tick_callback(self.refresh)

    def refresh(self) -> None:
        """Validate here, simulate the chosen controller on the worker; redraw when done."""
        self.pending = False
        self.generation += 1
        t0 = time.perf_counter()
        values, extra = self.values(), self.extra.value
        try:
            sc = self.ex.scenario(values, extra)
        except (ScenarioError, ValueError) as err:
            self._refused(err)
            return
        self.status.text = '<span data-role="status" data-state="running">simulating ...</span>'
        fut = self.ex.runner.submit(self, self._simulate, sc, None)
        fut.add_done_callback(
            lambda f: self._from_worker(partial(self._chosen_done, f, sc, values, extra, t0))
        )

    def _refused(self, err: Exception) -> None:
        self.error.text = f'<pre data-role="error" style="color:{DIVERGED_COLOR};white-space:pre-wrap">{html.escape(f"error: {err}")}</pre>'
        self.toml_button.disabled = True
        self.status.text = '<span data-role="status" data-state="refused">value refused; showing the last valid run</span>'

    def _simulate(self, sc: Any, controller: str | None) -> tuple[Result, float]:
        """On the worker thread: one run and its duration [ms]."""
        t0 = time.perf_counter()
        res = self.ex.run(sc, controller)
        return res, 1e3 * (time.perf_counter() - t0)

    def _from_worker(self, callback: Any) -> None:
        """Hand ``callback`` to the page's event loop (the thread-safe Bokeh call)."""
        try:
            self.doc.add_next_tick_callback(callback)
        except Exception:  # noqa: BLE001 - the page was closed meanwhile: nothing to draw
            pass

    def _current(self, fut: Future[Any]) -> bool:
        return not fut.cancelled() and self.ex.runner.is_latest(self, fut)

    def _chosen_done(
        self, fut: Future[Any], sc: Any, values: dict[str, Any], extra: str, t0: float
    ) -> None:
        if not self._current(fut):
            return  # a newer change superseded this run
        try:
            res, sim_ms = fut.result()
        except (ScenarioError, ValueError) as err:
            self._refused(err)
            return
        self.error.text = ""
        self.toml_button.disabled = False
        self.scenario = sc
        chosen = res.controller
        self.results = {chosen: res}  # the others' lines stay until their new runs replace them
        self._draw_chosen(res, sc)
        cmd = self.ex.command(values, extra)
        self.command.text = f"<code>{html.escape(cmd)}</code>"
        self.toml.data = {"text": [scenario_toml(sc, cmd)]}
        self.runs += 1
        self.status.text = (
            f'<span data-role="status" data-state="ok" data-run="{self.runs}" '
            f'data-sim-ms="{sim_ms:.1f}" data-total-ms="{1e3 * (time.perf_counter() - t0):.1f}">'
            f"run {self.runs}: {chosen} simulated in {sim_ms:.0f} ms</span>"
        )
        others = self.ex.runner.submit(self, self._simulate_others, sc, chosen, self.generation)
        others.add_done_callback(lambda f: self._from_worker(partial(self._others_done, f)))

    def _simulate_others(self, sc: Any, chosen: str, generation: int) -> dict[str, Result]:
        """On the worker thread: the other controllers, until a newer change comes."""
        out: dict[str, Result] = {}
        for name in CONTROLLER_NAMES:
            if name == chosen or generation != self.generation:
                continue
            try:
                out[name] = self.ex.run(sc, name)
            except ValueError:
                continue
        return out

    def _others_done(self, fut: Future[Any]) -> None:
        if not self._current(fut):
            return
        for name, res in fut.result().items():
            if name not in self.results:
                self.results[name] = res
                self.err_src[name].data = self._error_series(res)

    @staticmethod
    def _error_series(res: Result) -> dict[str, Any]:
        idx = decimate(res.t.size, DRAW_POINTS)
        return {"t": res.t[idx], "e": np.maximum(res.heading_error[idx], 1e-12)}

    def _draw_chosen(self, res: Result, sc: Any) -> None:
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
        self.err_src[res.controller].data = self._error_series(res)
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
        self.metrics.text = metrics_html(res)
        self.map_src.data = map_data(self.ex, res.controller)
        set_title(
            self.map_fig,
            f"{res.controller}: stability map at the start values"
            if self.ex.maps
            else f"stability map unavailable: {self.ex.map_error or 'not computed'}",
        )
        w = control_values(sc)["w_o"]
        self.here_src.data = {"x": [sc.robot.l], "y": [w]} if w is not None else {"x": [], "y": []}
        self.robot_t.end = float(res.t[-1]) if res.t.size else 0.0
        self.robot_t.value = min(self.robot_t.value, self.robot_t.end)
        self._draw_robot()

    def _draw_robot(self) -> None:
        res = self.results.get(self.scenario.controller.type)
        if res is None or res.t.size == 0:
            return
        i = int(np.clip(np.searchsorted(res.t, self.robot_t.value), 0, res.t.size - 1))
        x, y, phi = (float(v) for v in res.state[i, :3])
        o = robot_outline(x, y, phi, self.scenario.robot.build())
        parts = ("body", "wheel_right", "wheel_left")
        color = controller_color(res.controller)
        self.robot_src.data = {
            "xs": [o[p][:, 0].tolist() for p in parts],
            "ys": [o[p][:, 1].tolist() for p in parts],
            "fill": [color, "black", "black"],
        }
        self.head_src.data = {"x": [float(res.heading[i, 0])], "y": [float(res.heading[i, 1])]}

    def _download_figures(self) -> None:
        if not self.results:
            return
        data = figures_zip(self.results, self.scenario, self.scenario.controller.type)
        self.payload.data = {
            "name": ["eeso-figures.zip"],
            "b64": [base64.b64encode(data).decode("ascii")],
        }


def build_document(doc: Document, explorer: Explorer) -> None:
    """Fill ``doc`` (one browser tab) with the explorer page."""
    Page(doc, explorer)


__all__ = ["Page", "build_document"]
