"""The page of ``potnav explore``: a Bokeh document over :mod:`potnav.explore.session`.

The world is drawn with Bokeh's edit tools, which move points and vertices in the browser
and send the result when a drag ends: ``PointDrawTool`` (the start, the goal, circles),
``PolyDrawTool`` (drag a polygon; double-click to draw a new one), ``PolyEditTool``
(double-click a polygon, then drag its vertices) and ``BoxEditTool`` (shift-drag to draw a
box). Every change of the drawing or of a control asks for a redraw: at once when the page
is idle, else debounced (the changes made while one redraw is computed, within
:data:`DEBOUNCE_MS` of each other, make one request). Requests are computed one at a time on
a worker thread, and an answer is drawn only if no newer request was made meanwhile
(:class:`session.Latest`). The page
names its models (``pn-message``, ``pn-info``, ...) so that tests and scripts can read it.
"""

from __future__ import annotations

import concurrent.futures
import functools
import html
import logging
import queue
import threading
import time
from typing import Any

import numpy as np

from potnav import fields, worlds
from potnav import navigation as nav
from potnav.explore import session
from potnav.plots import BASIN_PALETTE, COLORS, CRITICAL_MARKERS, OUTCOME_COLORS

__all__ = ["Page", "make_document", "DEBOUNCE_MS", "WORKER", "Worker"]

log = logging.getLogger(__name__)

#: How long the page waits after a change before it asks for a redraw, ms.
DEBOUNCE_MS = 60


class Worker:
    """The one thread that computes, for every page (JAX already uses both cores): jobs run
    one at a time, in the order given. A daemon thread, so that stopping the server never
    waits for a redraw to end (``concurrent.futures`` would join it at exit)."""

    def __init__(self):
        self._jobs: queue.SimpleQueue = queue.SimpleQueue()
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._running = 0

    def submit(self, fn) -> concurrent.futures.Future:
        """Runs ``fn()`` after the jobs before it; its future holds the result."""
        future: concurrent.futures.Future = concurrent.futures.Future()
        with self._lock:
            if self._thread is None:
                self._thread = threading.Thread(target=self._run, name="explore", daemon=True)
                self._thread.start()
            self._running += 1
        self._jobs.put((fn, future))
        return future

    def busy(self) -> bool:
        """Whether a job is running or waiting."""
        with self._lock:
            return self._running > 0

    def _run(self) -> None:
        while True:
            fn, future = self._jobs.get()
            try:
                if future.set_running_or_notify_cancel():
                    try:
                        future.set_result(fn())
                    except BaseException as e:  # noqa: BLE001 - kept in the future
                        log.exception("explore: a job failed")
                        future.set_exception(e)
            finally:
                with self._lock:
                    self._running -= 1


WORKER = Worker()
#: The most points of a drawn descent path (longer ones are thinned, ends kept).
PATH_POINTS = 400
#: Bokeh markers of the critical points (the colours are the figures').
MARKERS = {
    "goal": "star",
    "local_minimum": "x",
    "saddle": "cross",
    "maximum": "triangle",
    "stall": "square",
}
HELP = (
    "<b>Drag</b> the start (blue) or goal (green) with the point tool (also moves circles). "
    "<b>Polygon tool</b>: drag an obstacle; press and hold in empty space to start a new "
    "polygon, tap to add vertices, press and hold to finish. <b>Vertex tool</b>: press and "
    "hold an obstacle, then drag its vertices. <b>Box tool</b>: shift-drag to draw a box. "
    "Tap an obstacle and press Backspace (or Remove selected) to delete it. "
    "<b>Double-click</b> free space to drop a start and see its descent."
)


def _slider(*, title, start, end, step, value, name):
    """A slider whose range holds ``value`` (a value set on the command line may lie
    beyond the range a hand usually wants)."""
    from bokeh.models.widgets import Slider

    return Slider(
        title=title,
        start=min(start, value),
        end=max(end, value),
        step=step,
        value=value,
        name=name,
    )


def _rgba(hex_colour: str, alpha: float) -> int:
    h = hex_colour.lstrip("#")
    r, g, b = (int(h[i : i + 2], 16) for i in (0, 2, 4))
    return (int(alpha * 255) << 24) | (b << 16) | (g << 8) | r


def _thin(path: np.ndarray) -> np.ndarray:
    if len(path) <= PATH_POINTS:
        return path
    idx = np.unique(np.linspace(0, len(path) - 1, PATH_POINTS).round().astype(int))
    return path[idx]


class _Panel:
    """One figure of a field: its heat map, arrows, bands, descents and atlas (the world's
    obstacles come from the page's shared sources)."""

    def __init__(self, page, title, x_range=None, y_range=None):
        from bokeh.models import (
            ColumnDataSource,
            LinearColorMapper,
        )
        from bokeh.palettes import Viridis256
        from bokeh.plotting import figure

        self._field_key: tuple = ()
        kw = dict(x_range=x_range, y_range=y_range) if x_range is not None else {}
        self.fig = figure(
            title=title,
            match_aspect=True,
            tools="pan,wheel_zoom,reset,save",
            width=620,
            height=620,
            **kw,
        )
        self.fig.grid.visible = False
        self.mapper = LinearColorMapper(palette=Viridis256, low=0, high=1, nan_color=(0, 0, 0, 0))
        self.heat = ColumnDataSource(dict(image=[], x=[], y=[], dw=[], dh=[]))
        self.fig.image(
            "image",
            x="x",
            y="y",
            dw="dw",
            dh="dh",
            source=self.heat,
            color_mapper=self.mapper,
            level="image",
        )
        self.basins = ColumnDataSource(dict(image=[], x=[], y=[], dw=[], dh=[]))
        self.fig.image_rgba(
            "image", x="x", y="y", dw="dw", dh="dh", source=self.basins, level="image"
        )
        self.bands = ColumnDataSource(dict(xs=[], ys=[]))
        self.fig.multi_line(
            "xs",
            "ys",
            source=self.bands,
            line_color=COLORS["influence"],
            line_dash="dashed",
            line_width=1.5,
        )
        # -grad U: a shaft and a triangle at its tip (glyphs: Bokeh's Arrow annotations
        # drew 400 arrows in 130 ms, these in a few).
        self.arrows = ColumnDataSource(dict(x0=[], y0=[], x1=[], y1=[], angle=[]))
        self.fig.segment(
            "x0", "y0", "x1", "y1", source=self.arrows, line_color="white", line_alpha=0.7
        )
        self.fig.scatter(
            "x1",
            "y1",
            source=self.arrows,
            marker="triangle",
            size=5,
            angle="angle",
            color="white",
            alpha=0.8,
        )
        # The world: the page's sources, drawn in every panel.
        self.fig.patches(
            "xs",
            "ys",
            source=page.polygons,
            fill_color=COLORS["obstacle"],
            line_color="black",
            fill_alpha=0.9,
        )
        self.fig.circle(
            "x",
            "y",
            radius="r",
            source=page.circles,
            fill_color=COLORS["obstacle"],
            line_color="black",
            fill_alpha=0.9,
        )
        self.fig.multi_line("xs", "ys", source=page.wall, line_color=COLORS["wall"], line_width=3)
        self.paths = ColumnDataSource(dict(xs=[], ys=[], color=[], width=[], alpha=[]))
        self.fig.multi_line(
            "xs",
            "ys",
            source=self.paths,
            line_color="color",
            line_width="width",
            line_alpha="alpha",
        )
        self.labels = ColumnDataSource(dict(x=[], y=[], text=[], color=[]))
        self.fig.scatter("x", "y", source=self.labels, color="color", size=7)
        self.fig.text(
            "x",
            "y",
            text="text",
            source=self.labels,
            text_color="color",
            text_font_size="11px",
            x_offset=6,
            y_offset=-4,
            background_fill_color="white",
            background_fill_alpha=0.75,
        )
        self.critical = ColumnDataSource(dict(x=[], y=[], marker=[], color=[]))
        self.fig.scatter(
            "x",
            "y",
            marker="marker",
            color="color",
            line_color="black",
            size=16,
            line_width=2,
            source=self.critical,
        )

    def show(self, view: session.FieldView, n_start_probes: int) -> None:
        key = (view.heat.tobytes(), view.arrows.tobytes(), view.cap) + tuple(
            b[0].tobytes() + b[1].tobytes() for b in view.bands
        )
        if key != self._field_key:  # (a start dragged: the field is the same, not re-sent)
            self._field_key = key
            self._show_field(view)
        self._show_descents(view, n_start_probes)

    def _show_field(self, view: session.FieldView) -> None:
        x, y = view.x, view.y
        dx, dy = x[1] - x[0], y[1] - y[0]
        self.mapper.high = max(view.cap, 1e-9)
        self.heat.data = dict(
            image=[view.heat.astype(np.float32)],
            x=[x[0] - dx / 2],
            y=[y[0] - dy / 2],
            dw=[x[-1] - x[0] + dx],
            dh=[y[-1] - y[0] + dy],
        )
        a = view.arrows
        angle = np.arctan2(a[:, 3] - a[:, 1], a[:, 2] - a[:, 0]) - np.pi / 2
        self.arrows.data = dict(x0=a[:, 0], y0=a[:, 1], x1=a[:, 2], y1=a[:, 3], angle=angle)
        self.bands.data = dict(
            xs=[list(b[0]) for b in view.bands], ys=[list(b[1]) for b in view.bands]
        )

    def _show_descents(self, view: session.FieldView, n_start_probes: int) -> None:
        xs, ys, colour, width, alpha = [], [], [], [], []
        lx, ly, text, lc = [], [], [], []
        for i, d in enumerate(view.descents):
            p = _thin(d.path)
            xs.append(p[:, 0].tolist())
            ys.append(p[:, 1].tolist())
            colour.append(OUTCOME_COLORS[d.status])
            labelled = i <= n_start_probes
            width.append(2.5 if i == 0 else 2.0 if labelled else 1.0)
            alpha.append(1.0 if labelled else 0.6)
            if labelled:
                lx.append(float(d.path[-1, 0]))
                ly.append(float(d.path[-1, 1]))
                text.append(d.label)
                lc.append(OUTCOME_COLORS[d.status])
        self.paths.data = dict(xs=xs, ys=ys, color=colour, width=width, alpha=alpha)
        self.labels.data = dict(x=lx, y=ly, text=text, color=lc)
        at = view.atlas
        if at is None:
            self.basins.data = dict(image=[], x=[], y=[], dw=[], dh=[])
            self.critical.data = dict(x=[], y=[], marker=[], color=[])
            return
        colours = np.array(
            [_rgba("#bbbbbb", 0.45)]
            + [_rgba(BASIN_PALETTE[i % len(BASIN_PALETTE)], 0.45) for i in range(len(at.points))],
            np.uint32,
        )
        free = np.isfinite(at.labels)
        cells = np.zeros(at.labels.shape, np.uint32)
        cells[free] = colours[at.labels[free].astype(int) + 1]
        # Each pixel of the heat map takes the colour of its nearest atlas start: the
        # basins line up with their starts and stop at the bounds.
        ax, ay = at.x, at.y
        ix = np.clip(np.rint((view.x - ax[0]) / (ax[1] - ax[0])), 0, len(ax) - 1).astype(int)
        iy = np.clip(np.rint((view.y - ay[0]) / (ay[1] - ay[0])), 0, len(ay) - 1).astype(int)
        img = cells[np.ix_(iy, ix)]
        x, y = view.x, view.y
        dx, dy = x[1] - x[0], y[1] - y[0]
        self.basins.data = dict(
            image=[img],
            x=[x[0] - dx / 2],
            y=[y[0] - dy / 2],
            dw=[x[-1] - x[0] + dx],
            dh=[y[-1] - y[0] + dy],
        )
        self.critical.data = dict(
            x=[p[1] for p in at.points],
            y=[p[2] for p in at.points],
            marker=[MARKERS[p[0]] for p in at.points],
            color=[CRITICAL_MARKERS[p[0]][1] for p in at.points],
        )


class Page:
    """One browser page: the sources the tools edit, the controls, the panels."""

    def __init__(self, doc, world: worlds.World, out_dir, settings=session.Settings()):
        self.doc = doc
        self.out_dir = out_dir
        self.explorer = session.Explorer(world, settings)
        self.latest = session.Latest()
        self._quiet = False
        self._timer = None
        self._in_flight = False
        self._load_armed = False
        self._save_armed: Any = None  # the path a second press of Save replaces
        self._loads = 0  # the Load presses: only the newest one's world is drawn
        self._drawing = threading.Lock()
        self.saved = world
        self._build(settings)
        self.saved_settings = self.settings()
        self._draw_world(world)
        self.request(now=True)

    # -- building -------------------------------------------------------------------------
    def _build(self, st: session.Settings) -> None:
        from bokeh.events import DocumentReady, DoubleTap
        from bokeh.layouts import column, row
        from bokeh.models import (
            BoxEditTool,
            ColumnDataSource,
            CustomJS,
            PointDrawTool,
            PolyDrawTool,
            PolyEditTool,
        )
        from bokeh.models.widgets import (
            Button,
            Checkbox,
            Div,
            Select,
            Slider,
            Spinner,
            TextInput,
        )
        from bokeh.plotting import figure

        self.points = ColumnDataSource(dict(x=[], y=[], role=[], color=[]), name="pn-points")
        self.polygons = ColumnDataSource(dict(xs=[], ys=[], id=[]), name="pn-polygons")
        self.circles = ColumnDataSource(dict(x=[], y=[], r=[], id=[]), name="pn-circles")
        self.boxes = ColumnDataSource(dict(x=[], y=[], width=[], height=[]))
        self.probe_marks = ColumnDataSource(dict(x=[], y=[]))
        self.wall = ColumnDataSource(dict(xs=[], ys=[]))

        self.main = _Panel(self, "the field")
        fig = self.main.fig
        fig.name = "pn-main"
        self.main.labels.name = "pn-labels"
        poly_r = fig.patches("xs", "ys", source=self.polygons, fill_alpha=0.0, line_alpha=0.0)
        vertex_r = fig.scatter([], [], size=9, color="white", line_color="black")
        circle_r = fig.circle(
            "x", "y", radius="r", source=self.circles, fill_alpha=0.0, line_alpha=0.0
        )
        box_r = fig.rect(
            "x",
            "y",
            "width",
            "height",
            source=self.boxes,
            fill_color=COLORS["obstacle"],
            fill_alpha=0.5,
        )
        point_r = fig.scatter(
            "x", "y", source=self.points, color="color", size=16, line_color="black", line_width=1.5
        )
        fig.scatter(
            "x",
            "y",
            source=self.probe_marks,
            marker="circle_x",
            size=10,
            color="black",
            fill_color="white",
        )
        self.trace = ColumnDataSource(dict(x=[], y=[]))
        fig.line(
            "x", "y", source=self.trace, line_color="#1f77b4", line_width=2, line_dash="dotted"
        )
        self.robot = ColumnDataSource(dict(x=[], y=[], r=[]), name="pn-robot")
        fig.circle(
            "x",
            "y",
            radius="r",
            source=self.robot,
            fill_color="#1f77b4",
            line_color="white",
            line_width=2,
        )
        draw_points = PointDrawTool(
            renderers=[point_r, circle_r],
            add=False,
            description="Drag the start, the goal, circles",
        )
        draw_polys = PolyDrawTool(
            renderers=[poly_r],
            drag=True,
            empty_value="",
            description="Drag a polygon (double-click: draw a new one)",
        )
        edit_polys = PolyEditTool(
            renderers=[poly_r],
            vertex_renderer=vertex_r,
            description="Edit a polygon's vertices (double-click it)",
        )
        draw_boxes = BoxEditTool(renderers=[box_r], description="Shift-drag: draw a box")
        fig.add_tools(draw_points, draw_polys, edit_polys, draw_boxes)
        fig.toolbar.active_drag = draw_points
        fig.on_event(DoubleTap, self._tapped)

        x_range, y_range = fig.x_range, fig.y_range
        self.second = _Panel(self, "side by side", x_range, y_range)
        self.second.fig.name = "pn-second"
        for source, marker, size in (
            (self.points, "circle", 16),
            (self.probe_marks, "circle_x", 10),
        ):
            self.second.fig.scatter(
                "x",
                "y",
                source=source,
                marker=marker,
                size=size,
                line_color="black",
                **({"color": "color"} if source is self.points else {"fill_color": "white"}),
            )
        self.second.fig.visible = False

        # -- controls
        # What quotes the user's files, names and typing is shown as text, never as markup
        # (a world file's name or id is not HTML the page would run); the two Divs that
        # are markup escape every value they show.
        self.message = Div(
            text="",
            name="pn-message",
            width=320,
            render_as_text=True,
            styles={"color": "#b00020", "font-weight": "bold"},
        )
        self.status = Div(
            text="starting: the first redraw compiles (seconds)",
            name="pn-status",
            width=320,
            render_as_text=True,
        )
        self.info = Div(text="", name="pn-info", width=320)
        self.dirty = Div(
            text="", name="pn-dirty", width=320, render_as_text=True, styles={"color": "#8a6d00"}
        )
        self.world_select = Select(
            title="world",
            value=self.explorer.world.name if self.explorer.world.name in worlds.names() else "",
            options=list[Any]([""] + worlds.names()),
            name="pn-world",
        )
        self.world_file = TextInput(
            title="or a world file", placeholder="path/to/world.json", name="pn-world-file"
        )
        load = Button(label="Load", name="pn-load")
        load.on_click(self._load)
        add_box = Button(label="Add box", name="pn-add-box")
        add_box.on_click(functools.partial(self._add, "box"))
        add_circle = Button(label="Add circle", name="pn-add-circle")
        add_circle.on_click(functools.partial(self._add, "circle"))
        remove = Button(label="Remove selected", name="pn-remove")
        remove.on_click(self._remove)
        revert = Button(label="Revert to last valid", name="pn-revert")
        revert.on_click(self._revert)
        clear = Button(label="Clear clicked starts", name="pn-clear")
        clear.on_click(self._clear_probes)
        self.save_name = TextInput(
            title="save as (name)", value=f"{self.explorer.world.name}_edited", name="pn-save-name"
        )
        save = Button(label="Save world file", button_type="success", name="pn-save")
        save.on_click(self._save)
        self.clicks = Checkbox(label="a double-click drops a start", active=True, name="pn-clicks")

        kinds = list(fields.KINDS)
        self.w: dict = {}
        w = self.w
        w["kind"] = Select(title="field", value=st.kind, options=kinds, name="pn-kind")
        w["compare"] = Select(
            title="side by side with",
            value=st.compare,
            options=list[Any]([("", "nothing")] + [(k, k) for k in kinds]),
            name="pn-compare",
        )
        w["zeta"] = _slider(
            title="ζ (attraction)", start=0.1, end=5, step=0.1, value=st.zeta, name="pn-zeta"
        )
        w["eta"] = _slider(
            title="η (repulsion)", start=0.1, end=10, step=0.1, value=st.eta, name="pn-eta"
        )
        w["rho0"] = _slider(
            title="ρ0 (influence, m)", start=0.1, end=3, step=0.05, value=st.rho0, name="pn-rho0"
        )
        w["d_star"] = _slider(
            title="d* (quadratic to conic, m)",
            start=0.1,
            end=10,
            step=0.1,
            value=st.d_star,
            name="pn-d_star",
        )
        w["attractive"] = Select(
            title="attraction",
            value=st.attractive,
            options=list(fields.ATTRACTIVE_FORMS),
            name="pn-attractive",
        )
        w["walls"] = Checkbox(label="walls repel", active=st.walls, name="pn-walls")
        w["kappa"] = _slider(
            title="κ (navigation function)",
            start=1,
            end=20,
            step=0.5,
            value=st.kappa,
            name="pn-kappa",
        )
        w["grid_resolution"] = Spinner(
            title="grid spacing, m (harmonic, wavefront)",
            low=0.0001,
            step=0.01,
            value=st.grid_resolution,
            name="pn-grid_resolution",
        )
        w["method"] = Select(
            title="descent", value=st.method, options=list(nav.METHODS), name="pn-method"
        )
        w["step_size"] = _slider(
            title="step size",
            start=0.001,
            end=0.3,
            step=0.001,
            value=st.step_size,
            name="pn-step_size",
        )
        w["max_steps"] = Spinner(
            title="most steps",
            low=1,
            high=session.MAX_STEPS,
            step=500,
            value=st.max_steps,
            name="pn-max_steps",
        )
        w["escapes"] = Spinner(
            title="random-walk escapes", low=0, high=20, step=1, value=st.escapes, name="pn-escapes"
        )
        w["safeguard"] = Checkbox(
            label="safeguard (cap steps by the clearance)", active=st.safeguard, name="pn-safeguard"
        )
        w["many"] = Spinner(
            title="many starts (random)",
            low=0,
            high=session.MAX_MANY,
            step=16,
            value=st.many,
            name="pn-many",
        )
        w["atlas"] = Checkbox(
            label="minima atlas (critical points, basins)", active=st.atlas, name="pn-atlas"
        )
        w["atlas_resolution"] = Spinner(
            title="atlas starts per side",
            low=5,
            high=61,
            step=2,
            value=st.atlas_resolution,
            name="pn-atlas_resolution",
        )
        w["seed"] = Spinner(title="seed", low=0, step=1, value=st.seed, name="pn-seed")
        for name, widget in w.items():
            prop = "active" if isinstance(widget, Checkbox) else "value"
            widget.on_change(prop, self._changed)
        for source in (self.points, self.polygons, self.circles):
            source.on_change("data", self._changed)
        self.boxes.on_change("data", self._boxes_drawn)

        # -- timing and execution
        self.profile = Select(
            title="timing profile", value="topp", options=list(nav.PROFILES), name="pn-profile"
        )
        run = Button(label="Time and execute the start's path", name="pn-run")
        run.on_click(self._run)
        self.timing = ColumnDataSource(dict(t=[], vx=[], vy=[], ax=[], ay=[]))
        self.v_fig = figure(
            title="velocity (m/s) against t (s)",
            width=620,
            height=180,
            tools="pan,wheel_zoom,reset",
            name="pn-velocity",
        )
        self.v_fig.line("t", "vx", source=self.timing, legend_label="vx", color="#1f77b4")
        self.v_fig.line("t", "vy", source=self.timing, legend_label="vy", color="#ff7f0e")
        self.a_fig = figure(
            title="acceleration (m/s²) against t (s)",
            width=620,
            height=180,
            tools="pan,wheel_zoom,reset",
            x_range=self.v_fig.x_range,
            name="pn-acceleration",
        )
        self.a_fig.line("t", "ax", source=self.timing, legend_label="ax", color="#1f77b4")
        self.a_fig.line("t", "ay", source=self.timing, legend_label="ay", color="#ff7f0e")
        self.t_marks = ColumnDataSource(dict(t=[0.0]))
        for f in (self.v_fig, self.a_fig):
            f.legend.location = "top_right"
            f.ray("t", 0, length=0, angle=np.pi / 2, source=self.t_marks, color="black")
            f.ray("t", 0, length=0, angle=-np.pi / 2, source=self.t_marks, color="black")
        self.playback = ColumnDataSource(dict(t=[], x=[], y=[]), name="pn-playback")
        self.clock = Slider(
            title="execution playback, t (s)",
            start=0,
            end=1,
            step=1 / session.PLAYBACK_FPS,
            value=0,
            name="pn-clock",
            width=460,
        )
        self.clock.js_on_change(
            "value",
            CustomJS(
                args=dict(
                    play=self.playback,
                    robot=self.robot,
                    marks=self.t_marks,
                    fps=session.PLAYBACK_FPS,
                ),
                code="""
            const t = play.data.t, n = t.length;
            if (!n) return;
            let i = Math.min(n - 1, Math.max(0, Math.round(cb_obj.value * fps)));
            robot.data = {x: [play.data.x[i]], y: [play.data.y[i]], r: [robot.data.r[0]]};
            marks.data = {t: [cb_obj.value]};
        """,
            ),
        )
        play = Button(label="▶ play", name="pn-play", width=100)
        play.js_on_click(  # in real time: a frame every 1/fps s
            CustomJS(
                args=dict(clock=self.clock, fps=session.PLAYBACK_FPS),
                code="""
            if (window._pn_play) { clearInterval(window._pn_play); window._pn_play = null; return; }
            if (clock.value >= clock.end) clock.value = 0;
            window._pn_play = setInterval(() => {
                const v = Math.min(clock.end, clock.value + 1 / fps);
                clock.value = v;
                if (v >= clock.end) { clearInterval(window._pn_play); window._pn_play = null; }
            }, 1000 / fps);
        """,
            )
        )
        self.run_info = Div(text="", name="pn-run-info", width=620)

        # -- a reload loses an unsaved edit: the browser asks first
        # The server's word (pn-dirty) comes after a round trip; until then the page's own
        # flag, set by every edit and change in the browser, cleared by the server's answer.
        self.saved_mark = Div(text="", visible=False, tags=[0], name="pn-saved-mark")
        mark = CustomJS(code="window._pn_dirty = true;")
        for source in (self.points, self.polygons, self.circles, self.boxes):
            source.js_on_change("data", mark)
        for widget in self.w.values():
            widget.js_on_change("active" if isinstance(widget, Checkbox) else "value", mark)
        self.saved_mark.js_on_change("tags", CustomJS(code="window._pn_dirty = false;"))
        doc_ready = CustomJS(
            args=dict(flag=self.dirty),
            code="""
            window.addEventListener('beforeunload', (e) => {
                if (flag.text || window._pn_dirty) { e.preventDefault(); e.returnValue = ''; }
            });
        """,
        )
        self.doc.js_on_event(DocumentReady, doc_ready)

        world_box = column(
            Div(text="<h3>potnav explore</h3>"),
            self.message,
            self.status,
            self.info,
            self.dirty,
            self.saved_mark,
            self.world_select,
            self.world_file,
            load,
            row(add_box, add_circle),
            row(remove, revert),
            clear,
            self.clicks,
            self.save_name,
            save,
            width=340,
        )
        field_box = column(
            *(
                w[k]
                for k in (
                    "kind",
                    "compare",
                    "zeta",
                    "eta",
                    "rho0",
                    "d_star",
                    "attractive",
                    "walls",
                    "kappa",
                    "grid_resolution",
                )
            ),
            width=260,
        )
        descent_box = column(
            *(
                w[k]
                for k in (
                    "method",
                    "step_size",
                    "max_steps",
                    "escapes",
                    "safeguard",
                    "many",
                    "atlas",
                    "atlas_resolution",
                    "seed",
                )
            ),
            self.profile,
            run,
            width=260,
        )
        timing_box = column(self.run_info, row(play, self.clock), self.v_fig, self.a_fig)
        self.root = column(
            row(world_box, field_box, descent_box),
            Div(text=HELP, width=1240),
            row(self.main.fig, self.second.fig),
            timing_box,
        )
        self.doc.add_root(self.root)
        self.doc.title = "potnav explore"

    # -- the world in the sources ---------------------------------------------------------
    def _draw_world(self, world: worlds.World) -> None:
        e = session.edit_of(world)
        self._quiet = True
        try:
            self.points.data = dict(
                x=[e.start[0], e.goal[0]],
                y=[e.start[1], e.goal[1]],
                role=["start", "goal"],
                color=[COLORS["start"], COLORS["goal"]],
            )
            self.polygons.data = dict(
                xs=[list(p[1]) for p in e.polygons],
                ys=[list(p[2]) for p in e.polygons],
                id=[p[0] for p in e.polygons],
            )
            self.circles.data = dict(
                x=[c[1] for c in e.circles],
                y=[c[2] for c in e.circles],
                r=[c[3] for c in e.circles],
                id=[c[0] for c in e.circles],
            )
            xmin, ymin, xmax, ymax = world.bounds
            if world.workspace is not None:
                (cx, cy), r0 = world.workspace.center, world.workspace.radius
                a = np.linspace(0, 2 * np.pi, 181)
                self.wall.data = dict(
                    xs=[list(cx + r0 * np.cos(a))], ys=[list(cy + r0 * np.sin(a))]
                )
            else:
                self.wall.data = dict(
                    xs=[[xmin, xmax, xmax, xmin, xmin]], ys=[[ymin, ymin, ymax, ymax, ymin]]
                )
            fig = self.main.fig
            pad = 0.02 * max(xmax - xmin, ymax - ymin)
            fig.x_range.start, fig.x_range.end = xmin - pad, xmax + pad
            fig.y_range.start, fig.y_range.end = ymin - pad, ymax + pad
            self.trace.data = dict(x=[], y=[])
            self.robot.data = dict(x=[], y=[], r=[])
            self.timing.data = dict(t=[], vx=[], vy=[], ax=[], ay=[])
            self.playback.data = dict(t=[], x=[], y=[])
            self.run_info.text = ""
            self.probe_marks.data = dict(x=[], y=[])
        finally:
            self._quiet = False

    def edit(self) -> session.Edit:
        """The drawing as the tools hold it now (a polygon being drawn, new and of fewer
        than 3 vertices, is not part of it yet): :func:`session.edit_from_sources`."""
        return session.edit_from_sources(
            self.points.data, self.polygons.data, self.circles.data, self.explorer.base.name
        )

    def settings(self) -> dict:
        from bokeh.models.widgets import Checkbox

        return {k: (v.active if isinstance(v, Checkbox) else v.value) for k, v in self.w.items()}

    # -- events ---------------------------------------------------------------------------
    def _changed(self, attr, old, new) -> None:
        if self._quiet:
            return
        try:
            self.edit()
        except session.MalformedEdit as e:
            self._snap_back(str(e))
            return
        except worlds.WorldError:
            pass  # refused by name when the request is computed (the drawing is kept)
        except Exception as e:  # noqa: BLE001 - a drawing no check foresaw
            self._snap_back(f"{self.explorer.base.name}: {type(e).__name__}: {e}")
            return
        self.request()

    def _snap_back(self, problem: str) -> None:
        """A drawing the page cannot read (a column of the wrong kind or length, a role
        that is not text): said on the page, and the last valid world drawn again, so that
        the picture and the field agree."""
        log.warning("explore: a malformed edit was refused: %s", problem)
        self._draw_world(self.explorer.world)
        self.message.text = f"not applied: {problem}; the last valid world is drawn again"

    def _boxes_drawn(self, attr, old, new) -> None:
        """A box drawn with the box tool becomes a polygon obstacle."""
        if self._quiet:
            return
        problem, rings = "", []
        try:
            rings = session.box_rings(self.boxes.data, self.explorer.base.name)
        except session.MalformedEdit as e:
            problem = str(e)
        self._quiet = True
        try:
            self.boxes.data = dict(x=[], y=[], width=[], height=[])
        finally:
            self._quiet = False
        if problem:
            self._snap_back(problem)
            return
        if not rings:
            return
        try:
            p = dict(
                zip(
                    ("xs", "ys", "id"),
                    session.edit_columns(self.polygons.data, self.explorer.base.name),
                )
            )
        except session.MalformedEdit as e:
            self._snap_back(str(e))
            return
        for xs, ys in rings:
            p["xs"].append(xs)
            p["ys"].append(ys)
            p["id"].append("")
        self.polygons.data = p  # asks for a redraw

    def _tapped(self, event) -> None:
        """A double-click drops a start (single clicks belong to the edit tools: select,
        add a vertex)."""
        if not self.clicks.active:
            return
        try:
            self.explorer.drop((event.x, event.y))
        except (worlds.WorldError, worlds.ParameterError) as e:
            self.message.text = str(e)
            return
        self._mark_probes()
        self.request(keep_run=True)

    def _mark_probes(self) -> None:
        self.probe_marks.data = dict(
            x=[p[0] for p in self.explorer.probes], y=[p[1] for p in self.explorer.probes]
        )

    def _clear_probes(self) -> None:
        self.explorer.clear_probes()
        self._mark_probes()
        self.request(keep_run=True)

    def _add(self, what: str) -> None:
        """A box or a circle in the middle of the view, a tenth of the world across."""
        fig = self.main.fig
        cx = (fig.x_range.start + fig.x_range.end) / 2
        cy = (fig.y_range.start + fig.y_range.end) / 2
        xmin, ymin, xmax, ymax = self.explorer.world.bounds
        h = 0.05 * min(xmax - xmin, ymax - ymin)
        if what == "box":
            p = {k: list(v) for k, v in self.polygons.data.items()}
            p["xs"].append([cx - h, cx + h, cx + h, cx - h])
            p["ys"].append([cy - h, cy - h, cy + h, cy + h])
            p["id"].append("")
            self.polygons.data = p
        else:
            c = {k: list(v) for k, v in self.circles.data.items()}
            c["x"].append(cx)
            c["y"].append(cy)
            c["r"].append(h)
            c["id"].append("")
            self.circles.data = c

    def _remove(self) -> None:
        changed = False
        for source in (self.polygons, self.circles):
            gone = set(source.selected.indices)
            if gone:
                data = {
                    k: [v for i, v in enumerate(col) if i not in gone]
                    for k, col in source.data.items()
                }
                source.selected.indices = []
                source.data = data
                changed = True
        if not changed:
            self.message.text = "select an obstacle first (tap it with the polygon or point tool)"

    def _revert(self) -> None:
        self._draw_world(self.explorer.world)
        self.message.text = ""
        self.request()

    def _load(self) -> None:
        source = self.world_file.value.strip() or self.world_select.value
        if self._unsaved() and not self._load_armed:
            self._load_armed = True
            self.message.text = (
                f"unsaved edits: save them first, or press Load again to discard them and "
                f"load {source}"
            )
            return
        self._load_armed = False
        self._loads += 1
        n = self._loads
        self.status.text = f"loading {source} ..."
        # (on the worker: reading a large file must not stop the server's IO loop)
        self._compute(
            lambda: session.load_source(source), functools.partial(self._loaded, n, source)
        )

    def _loaded(self, n: int, source: str, out) -> None:
        if n != self._loads:
            return  # a newer Load was pressed meanwhile
        if isinstance(out, Exception):
            self.message.text = f"not loaded: {out}"
            self.status.text = "ready (not loaded)"
            return
        world = out
        self.explorer.load(world)
        self.saved = world
        self._draw_world(world)
        self._quiet = True
        try:
            self.world_file.value = ""  # (else the next Load would read the file again)
            self.world_select.value = world.name if world.name in worlds.names() else ""
        finally:
            self._quiet = False
        self.save_name.value = f"{world.name}_edited"
        self.message.text = f"loaded {source}"
        self.request(now=True)

    def _save(self) -> None:
        try:
            current = session.edited_world(self.explorer.base, self.edit())
            note = ""
        except worlds.WorldError as e:
            current = self.explorer.world
            note = f" (the drawing is not valid: {e}; saved the last valid world)"
        try:
            path = session.save_path(self.save_name.value, self.out_dir)
            # The guard is armed for one path: a second press replaces that file only.
            session.save_world(
                current, self.save_name.value, self.out_dir, overwrite=self._save_armed == path
            )
        except session.FileExists as e:
            self._save_armed = path
            self.message.text = f"{e}: press Save again to overwrite it"
            return
        except (OSError, worlds.WorldError, worlds.ParameterError) as e:
            self._save_armed = None
            self.message.text = f"not saved: {e}"
            return
        self._save_armed = None
        self.saved = current
        self.saved_settings = self.settings()
        self._set_dirty()
        self.message.text = note.strip()
        self.status.text = f"saved {path}"

    def _run(self) -> None:
        views = self.explorer.views
        if not views:
            self.message.text = "wait for the first redraw"
            return
        world, view, ticket = self.explorer.world, views[0], self.latest.current()
        profile = self.profile.value
        self.status.text = "timing and executing ..."
        self._compute(
            lambda: session.timed_run(world, view, profile),
            functools.partial(self._show_run, world, ticket),
        )

    def _compute(self, fn, then) -> None:
        """Runs ``fn()`` on the worker and hands what it returns, or its refusal (an
        internal failure as a ``RuntimeError`` that names it), to ``then`` on the page's
        thread."""

        def work():
            try:
                out = fn()
            except (worlds.WorldError, worlds.ParameterError) as e:
                out = e
            except Exception as e:  # noqa: BLE001 - shown on the page, the server goes on
                out = RuntimeError(f"internal error: {type(e).__name__}: {e}")
            self._post(functools.partial(then, out))

        WORKER.submit(work)

    def _show_run(self, world, ticket, out) -> None:
        if not self.latest.is_current(ticket):
            self.status.text = "the world or the settings changed: time and execute again"
            return
        if isinstance(out, Exception):
            self.message.text = str(out)
            self.status.text = "ready"
            return
        s = out.summary
        self.timing.data = dict(
            t=out.t, vx=out.v[:, 0], vy=out.v[:, 1], ax=out.a[:, 0], ay=out.a[:, 1]
        )
        self.playback.data = dict(t=out.trace_t, x=out.trace[:, 0], y=out.trace[:, 1])
        self.trace.data = dict(x=out.trace[:, 0], y=out.trace[:, 1])
        r = max(world.robot_radius, 0.01 * (world.bounds[2] - world.bounds[0]))
        self.robot.data = dict(x=[out.trace[0, 0]], y=[out.trace[0, 1]], r=[r])
        self.clock.end = float(out.trace_t[-1]) if len(out.trace_t) > 1 else 1.0
        self.clock.value = 0.0
        self.run_info.text = (
            f"<b>{html.escape(str(s['profile']))}</b>: {s['duration']:.2f} s, peak |v| {s['peak_velocity']:.3f} "
            f"m/s, peak |a| {s['peak_acceleration']:.3f} m/s² per axis "
            f"({'within' if s['within'] else 'NOT within'} {s['v_max']:g} m/s, "
            f"{s['a_max']:g} m/s²); Pymunk: "
            f"{'reached the goal' if s['reached_goal'] else 'did NOT reach the goal'}, "
            f"{s['contacts']} contact(s), tracking error ≤ {1000 * s['max_error']:.1f} mm"
        )
        self.status.text = "ready"

    def _clear_run(self) -> None:
        for source, cols in (
            (self.timing, ("t", "vx", "vy", "ax", "ay")),
            (self.playback, ("t", "x", "y")),
            (self.trace, ("x", "y")),
            (self.robot, ("x", "y", "r")),
        ):
            if len(source.data[cols[0]]):
                source.data = {c: [] for c in cols}
        if self.run_info.text:
            self.run_info.text = ""

    # -- redraws --------------------------------------------------------------------------
    def request(self, now: bool = False, keep_run: bool = False) -> None:
        """Asks for a redraw: at once when none is being computed, else after
        :data:`DEBOUNCE_MS` of quiet (the changes made meanwhile make one request). Every
        change takes a new ticket at once, so no answer to an older one is drawn."""
        self.latest.next()
        self._load_armed, self._save_armed = False, None
        if self._timer is not None:
            try:
                self.doc.remove_timeout_callback(self._timer)
            except ValueError:
                pass
            self._timer = None
        if not keep_run:
            self._clear_run()
        self._set_dirty()
        if now or not self._in_flight:
            self._submit()
        else:
            self._timer = self.doc.add_timeout_callback(self._submit, DEBOUNCE_MS)

    def _unsaved(self) -> str:
        """What a reload would lose: ``""`` or what it is."""
        what = []
        try:
            edited = session.edited_world(self.explorer.base, self.edit()) != self.saved
        except Exception:  # noqa: BLE001 - a drawing that is not a valid world is unsaved
            edited = True
        if edited:
            what.append("the edited world")
        if self.settings() != self.saved_settings:
            what.append("the settings")
        if self.explorer.probes:
            what.append("the clicked starts")
        return " and ".join(what)

    def _set_dirty(self) -> None:
        what = self._unsaved()
        text = (
            f"unsaved: {what} (a reload starts again from the loaded world; Save keeps the world)"
            if what
            else ""
        )
        if text != self.dirty.text:
            self.dirty.text = text
        self.saved_mark.tags = [self.saved_mark.tags[0] + 1]  # the page's own flag: cleared

    def _submit(self) -> None:
        self._timer = None
        self._in_flight = True
        ticket = self.latest.current()
        try:
            edit, edit_error = self.edit(), ""
        except worlds.WorldError as e:
            edit, edit_error = None, f"not applied: {e}"
        settings, probes = self.settings(), self.explorer.probes
        drawing = sum(
            1
            for i, xs in zip(self.polygons.data["id"], self.polygons.data["xs"])
            if not i and len(xs) < 3
        )
        self.status.text = f"computing (request {ticket}) ..." + (
            " (a polygon is being drawn)" if drawing else ""
        )

        def work():
            if not self.latest.is_current(ticket):
                return  # a newer request is queued: skip this one
            t0 = time.perf_counter()
            try:
                answer = self.explorer.answer(edit, settings, probes)
            except Exception as e:  # noqa: BLE001 - shown on the page, the server goes on
                answer = e
            seconds = time.perf_counter() - t0
            self._post(functools.partial(self._apply, ticket, answer, edit_error, seconds))

        WORKER.submit(work)

    def _post(self, callback) -> None:
        """Hands ``callback`` to the page's thread (from the worker), never while the page
        is drawing under ``hold`` (Bokeh keeps the events of a held document in a list
        that is not for two threads at once)."""
        with self._drawing:
            self.doc.add_next_tick_callback(callback)

    def _apply(self, ticket, answer, edit_error, seconds) -> None:
        if not self.latest.is_current(ticket):
            return  # stale: a newer answer is on its way
        self._in_flight = False
        if isinstance(answer, Exception):
            self.message.text = f"internal error: {type(answer).__name__}: {answer}"
            self.status.text = "error"
            return
        self.explorer.commit(answer)
        with self._drawing:
            self.doc.hold("combine")  # one message to the browser, one repaint
            try:
                self._draw(ticket, answer, edit_error, seconds)
            finally:
                self.doc.unhold()
        if not answer.message and not edit_error:  # ids for the obstacles drawn on the page
            self._name_new(answer.world)  # (after unhold: a held change would ask again)

    def _draw(self, ticket, answer, edit_error, seconds) -> None:
        self.message.text = edit_error or answer.message
        views = answer.views
        if not views:
            self.status.text = "error: nothing to draw"
            return
        n = views[0].n_probes
        self.main.show(views[0], n)
        self.main.fig.title.text = f"{views[0].kind}: {views[0].descents[0].label}"
        if len(views) > 1:
            self.second.show(views[1], n)
            self.second.fig.title.text = f"{views[1].kind}: {views[1].descents[0].label}"
            self.second.fig.visible = True
        else:
            self.second.fig.visible = False
        self._mark_probes()
        self.info.text = "<br>".join(_describe(v) for v in views)
        self.status.text = f"ready (request {ticket}, {1000 * seconds:.0f} ms)"

    def _name_new(self, world: worlds.World) -> None:
        """The ids the server gave to obstacles drawn on the page (this answer is the
        newest, so the sources are still the drawing it was computed from)."""
        ids = [o.id for o in world.obstacles]
        p_ids = list(self.polygons.data["id"])
        c_ids = list(self.circles.data["id"])
        n_poly = sum(1 for i, xs in zip(p_ids, self.polygons.data["xs"]) if i or len(xs) >= 3)
        self._quiet = True
        try:
            fresh = iter(ids[:n_poly])
            patch = []
            for k, (i, xs) in enumerate(zip(p_ids, self.polygons.data["xs"])):
                if i or len(xs) >= 3:
                    new = next(fresh)
                    if not i:
                        patch.append((k, new))
            if patch:
                self.polygons.patch({"id": patch})
            fresh_c = [(k, ids[n_poly + k]) for k, i in enumerate(c_ids) if not i]
            if fresh_c:
                self.circles.patch({"id": fresh_c})
        finally:
            self._quiet = False


def _describe(v: session.FieldView) -> str:
    d = v.descents[0]
    text = (
        f"<b>{html.escape(v.kind)}</b>: from ({d.start[0]:.2f}, {d.start[1]:.2f}) "
        f"<span class='pn-label'>{html.escape(d.label)}</span> at "
        f"({d.path[-1, 0]:.2f}, {d.path[-1, 1]:.2f}), "
        f"{d.n_steps} steps, {d.length:.2f} m"
    )
    reached, total = v.reach
    text += f"; reach {reached}/{total} ({100 * reached / max(total, 1):.0f}%)"
    if v.atlas is not None:
        minima = sum(p[0] == "local_minimum" for p in v.atlas.points)
        text += (
            f"; goal basin {100 * v.atlas.goal_share:.1f}%, {minima} local "
            f"minim{'um' if minima == 1 else 'a'}"
        )
    return text


def make_document(world: worlds.World, out_dir, settings=session.Settings()):
    """A Bokeh application function: builds one :class:`Page` per browser page."""

    def build(doc):
        Page(doc, world, out_dir, settings)

    return build
