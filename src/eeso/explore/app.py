"""The explorer page: Bokeh widgets over :class:`eeso.explore.core.Explorer`.

Every control change re-validates the scenario (the message of ``eeso run`` on a refused
value), then simulates the chosen controller with :func:`eeso.simulate` on the explorer's
worker thread (:class:`eeso.explore.guard.LatestRunner`), never on the server's event loop,
redraws the figures (:class:`eeso.explore.figures.PageFigures`) when it is done, and
simulates the other controllers after it. A newer change cancels the runs of an older one
that have not started and discards those that have. Series are decimated for drawing; the
metrics shown are those of the full run.
"""

from __future__ import annotations

import base64
import html
import time
from concurrent.futures import Future
from functools import partial
from typing import TYPE_CHECKING, Any

from bokeh.layouts import column, row
from bokeh.models import ColumnDataSource, CustomJS, InlineStyleSheet
from bokeh.models.widgets import Button, Div, Select, Slider, TextAreaInput
from bokeh.palettes import Viridis256

from eeso.explore.controls import (
    CONTROLLER_NAMES,
    SLIDERS,
    method_names,
    method_sliders,
    method_uses,
    slider_range,
)
from eeso.explore.core import Explorer, figures_zip
from eeso.explore.figures import PageFigures
from eeso.explore.views import (
    CONTROL_W,
    DOWNLOAD_B64_JS,
    DOWNLOAD_TEXT_JS,
    PLOT_W,
    SLIDER_CSS,
    command_html,
    metrics_html,
)
from eeso.plotting.maps import DIVERGED_COLOR, UNCONVERGED_COLOR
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
        choices: list[str | tuple[Any, str]] = list(method_names())
        self.controller = Select(
            title="controller (controller.type)",
            value=start["controller"],
            options=choices,
            width=CONTROL_W,
        )
        dt = ex.start.simulation.dt
        self.sliders = {
            s.name: _slider(
                s,
                start[s.name],
                dt,
                start[s.name] is None,
                f"eeso-slider-{s.name}",
                " (n/a for this scenario)" if start[s.name] is None else "",
            )
            for s in SLIDERS
        }
        # the methods' own parameters: enabled for the chosen method only
        self.params = {
            s.name: _slider(
                s,
                start[s.name],
                dt,
                not method_uses(start["controller"], s.key),
                "eeso-param-" + s.name.replace(".", "-"),
            )
            for s in method_sliders()
        }
        self.extra = TextAreaInput(
            title="more keys: section.key=value lines",
            value="",
            rows=3,
            width=CONTROL_W,
            css_classes=["eeso-extra"],
        )
        self.error = Div(text="", width=CONTROL_W, css_classes=["eeso-error"])
        self.status = Div(text="", width=CONTROL_W, css_classes=["eeso-status"])
        self.command = Div(text="", width=3 * PLOT_W, css_classes=["eeso-command"])
        self.metrics = Div(text="", width=PLOT_W, css_classes=["eeso-metrics"])
        self.legend = Div(
            text=(
                "Map (star: the current robot.l, observer.bandwidth): "
                f"<span style='color:{DIVERGED_COLOR}'>&#9632;</span> diverged, "
                f"<span style='color:{UNCONVERGED_COLOR}'>&#9632;</span> not converged, "
                "otherwise the colour is the steady RMS error, "
                f"<span style='color:{Viridis256[0]}'>&#9632;</span> 1e-6 m to "
                f"<span style='color:{Viridis256[-1]}'>&#9632;</span> 1 m."
            ),
            width=PLOT_W,
        )
        self.toml = ColumnDataSource(data={"text": [scenario_toml(ex.start, ex.command({}))]})
        self.toml_button = Button(
            label="Download scenario (TOML)", width=CONTROL_W, css_classes=["eeso-toml"]
        )
        self.toml_button.js_on_click(CustomJS(args={"src": self.toml}, code=DOWNLOAD_TEXT_JS))
        self.payload = ColumnDataSource(data={"name": [], "b64": []})
        self.payload.js_on_change(
            "data", CustomJS(args={"src": self.payload}, code=DOWNLOAD_B64_JS)
        )
        self.fig_button = Button(
            label="Download figures (PNG, zip)", width=CONTROL_W, css_classes=["eeso-figures"]
        )
        self.fig_button.on_click(self._download_figures)
        self.robot_t = Slider(
            title="robot drawn at t [s]",
            start=0.0,
            end=ex.start.simulation.duration,
            step=ex.start.sample_period,
            value=ex.start.simulation.duration,
            width=CONTROL_W,
            css_classes=["eeso-robot-t"],
            stylesheets=[InlineStyleSheet(css=SLIDER_CSS)],
        )
        self.figs = figs = PageFigures(ex, self.controller.value)
        for w in [self.controller, *self.sliders.values(), *self.params.values(), self.extra]:
            w.on_change("value", self._changed)
        self.controller.on_change("value", lambda attr, old, new: self._enable_params())
        self.robot_t.on_change("value", lambda attr, old, new: self._draw_robot())
        controls = column(
            self.controller,
            *self.sliders.values(),
            *self.params.values(),
            self.extra,
            self.error,
            self.toml_button,
            self.fig_button,
            self.status,
        )
        grid = column(
            row(figs.traj_fig, figs.err_fig, figs.map_fig),
            row(figs.tau_fig, figs.dist_fig, column(self.metrics, self.robot_t, self.legend)),
            self.command,
        )
        doc.add_root(row(controls, grid))
        doc.add_root(self.payload)  # not drawn, so a root of its own, or it would not sync
        doc.title = "eeso explore"
        doc.on_session_destroyed(lambda ctx: ex.runner.forget(self))
        self.refresh()

    def values(self) -> dict[str, Any]:
        """The controls' values by slider name (disabled sliders left out) and the controller."""
        out: dict[str, Any] = {n: w.value for n, w in self.sliders.items() if not w.disabled}
        out.update({n: w.value for n, w in self.params.items() if not w.disabled})
        out["controller"] = self.controller.value
        return out

    def _enable_params(self) -> None:
        """Enable the parameter sliders of the chosen method, disable the others."""
        for name, w in self.params.items():
            w.disabled = not method_uses(self.controller.value, name)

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
        self.ex.runner.forget(self)  # a run still going is older than the refused value: stale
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
        self.command.text = command_html(cmd)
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
                self.figs.draw_errors(res)

    def _draw_chosen(self, res: Result, sc: Any) -> None:
        self.figs.draw(res, sc)
        self.metrics.text = metrics_html(res)
        self.robot_t.end = float(res.t[-1]) if res.t.size else 0.0
        self.robot_t.value = min(self.robot_t.value, self.robot_t.end)
        self._draw_robot()

    def _draw_robot(self) -> None:
        res = self.results.get(self.scenario.controller.type)
        if res is not None:
            self.figs.draw_robot(res, self.scenario, self.robot_t.value)

    def _download_figures(self) -> None:
        if not self.results:
            return
        data = figures_zip(self.results, self.scenario, self.scenario.controller.type)
        self.payload.data = {
            "name": ["eeso-figures.zip"],
            "b64": [base64.b64encode(data).decode("ascii")],
        }


def _slider(
    s: Any, value: float | None, dt: float, disabled: bool, css: str, note: str = ""
) -> Slider:
    """The page's slider for control ``s`` at ``value`` (None: at its start, disabled)."""
    lo, hi, step = slider_range(s, value, dt)
    return Slider(
        title=s.label + note,
        start=lo,
        end=hi,
        step=step,
        value=lo if value is None else value,
        disabled=disabled,
        width=CONTROL_W,
        css_classes=[css],
        stylesheets=[InlineStyleSheet(css=SLIDER_CSS)],
    )


def build_document(doc: Document, explorer: Explorer) -> None:
    """Fill ``doc`` (one browser tab) with the explorer page."""
    Page(doc, explorer)


__all__ = ["Page", "build_document"]
