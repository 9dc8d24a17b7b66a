"""What ``potnav explore`` computes, without the browser: the request handlers.

The page sends what its drawing tools hold (an :class:`Edit`: start, goal, polygons, circles)
and what its controls say (a :class:`Settings`). :func:`edited_world` turns the edit into a
validated :class:`worlds.World` (or a one-line :class:`worlds.WorldError`),
:func:`field_view` computes what the page draws for one field kind (:class:`FieldView`:
the heat map, the −∇U arrows, the influence bands, the labelled descents, the minima
atlas), :func:`timed_run` times and executes a reached path, and :class:`Explorer` keeps
a page's last valid world, so that a bad edit is reported and never replaces it. The
edits are read in :mod:`potnav.explore.edits`, the world files written and read in
:mod:`potnav.explore.files`; their names are here too.

>>> from potnav import worlds
>>> from potnav.explore import session
>>> world = worlds.load("u_trap")
>>> edit = session.edit_of(world)
>>> moved = session.edited_world(world, edit._replace(start=(5.7, 5.0)))
Traceback (most recent call last):
...
potnav.worlds.io.WorldError: u_trap: obstacle 'u': start (5.7, 5) is inside the obstacle inflated by the robot radius 0.1
"""

from __future__ import annotations

import collections
import dataclasses
import json
import math
import threading
import time
from typing import Any, NamedTuple

import numpy as np
import shapely

from potnav import fields, worlds
from potnav import navigation as nav
from potnav.explore.edits import (
    MAX_OBSTACLES,
    MAX_VERTICES,
    Edit,
    FreshIds,
    MalformedEdit,
    box_rings,
    check_size,
    edit_columns,
    edit_from_sources,
    edit_of,
    edited_world,
    point,
)
from potnav.explore.files import FileExists, load_source, save_path, save_world
from potnav.jobs.common import build_field, random_starts
from potnav.navigation.planning.descent import member_keys
from potnav.worlds.checks import ParameterError, boolean, integer, one_of, positive, show

__all__ = [
    "Edit",
    "Settings",
    "Descent",
    "AtlasView",
    "FieldView",
    "Run",
    "Explorer",
    "Latest",
    "edit_of",
    "edited_world",
    "field_view",
    "timed_run",
    "save_world",
    "FileExists",
    "Answer",
    "load_source",
    "HEAT_RESOLUTION",
    "ARROWS",
    "MAX_MANY",
    "MAX_PROBES",
    "MAX_BAND_OBSTACLES",
    "MAX_OBSTACLES",
    "MAX_VERTICES",
    "MAX_GRID_NODES",
    "MAX_STEPS",
    "check_size",
    "MalformedEdit",
    "FreshIds",
    "edit_from_sources",
    "edit_columns",
    "box_rings",
    "save_path",
]

#: Points of the heat map along the longer side of the bounds.
HEAT_RESOLUTION = 160
#: −∇U arrows along the longer side.
ARROWS = 16
#: The most random starts of "many starts", and the most starts dropped by clicks.
MAX_MANY = 256
MAX_PROBES = 32
#: Worlds with more obstacles than this get no influence bands (a benchmark map's
#: thousands of buffered cells would cost more than the field).
MAX_BAND_OBSTACLES = 400
#: The most nodes of a grid kind's grid (harmonic, wavefront), and the most steps of a
#: descent, on the page.
MAX_GRID_NODES = 100_000
MAX_STEPS = 100_000


@dataclasses.dataclass(frozen=True)
class Settings:
    """The page's controls: the field, the descent, and what to draw.

    Attributes:
      kind: the field (one of :data:`fields.KINDS`).
      zeta, eta, rho0, d_star, attractive, walls: the additive kinds' numbers and form
        (:class:`fields.FieldParams`, :class:`fields.FieldSpec`; the kind names the
        repulsive form).
      kappa: the navigation function's exponent.
      grid_resolution: the grid kinds' spacing, metres.
      method, step_size, max_steps, escapes, safeguard: the descent
        (:class:`navigation.DescentConfig`, :class:`navigation.DescentParams`).
      many: how many seeded random starts to descend from as well (0: none).
      atlas: whether to map the critical points and their basins, on an
        ``atlas_resolution``² grid of starts.
      compare: a second kind to draw beside the first, or ``""``.
      seed: the random starts' and the escapes' seed.
    """

    kind: str = "khatib"
    zeta: float = 1.0
    eta: float = 1.0
    rho0: float = 1.0
    d_star: float = 2.0
    attractive: str = "combined"
    walls: bool = True
    kappa: float = 4.0
    grid_resolution: float = fields.DEFAULT_RESOLUTION
    method: str = "fixed"
    step_size: float = 0.01
    max_steps: int = 1000
    escapes: int = 0
    safeguard: bool = True
    many: int = 0
    atlas: bool = False
    atlas_resolution: int = 21
    compare: str = ""
    seed: int = 0

    def __post_init__(self):
        one_of("Settings", "kind", self.kind, fields.KINDS)
        if self.compare:
            one_of("Settings", "compare", self.compare, fields.KINDS)
        one_of("Settings", "attractive", self.attractive, tuple(fields.ATTRACTIVE_FORMS))
        for name in ("zeta", "eta", "rho0", "d_star", "kappa", "grid_resolution", "step_size"):
            positive("Settings", name, getattr(self, name))
        integer("Settings", "max_steps", self.max_steps, 1, MAX_STEPS)
        integer("Settings", "escapes", self.escapes, 0, 20)
        integer("Settings", "many", self.many, 0, MAX_MANY)
        integer("Settings", "atlas_resolution", self.atlas_resolution, 5, 61)
        integer("Settings", "seed", self.seed, 0, 2**32 - 1)
        for name in ("walls", "safeguard", "atlas"):
            boolean("Settings", name, getattr(self, name))
        self.descent()  # the descent's own checks (the method, its ranges)
        self.field_params().validate()

    @classmethod
    def from_dict(cls, values: dict) -> Settings:
        """Settings from the page's values (numbers may arrive as strings or floats);
        unknown names are refused."""
        names = {f.name: f for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - set(names))
        if unknown:
            raise ParameterError(f"Settings: unknown setting(s) {', '.join(unknown)}")
        out: dict[str, Any] = {}
        for k, v in values.items():
            kind = type(getattr(cls, k))
            try:
                if kind is bool:
                    text = str(v).lower()
                    if not isinstance(v, bool) and text not in ("0", "1", "true", "false"):
                        raise ParameterError(f"Settings.{k} must be true or false, got {v!r}")
                    out[k] = v if isinstance(v, bool) else text in ("1", "true")
                elif kind is int:
                    f = float(v)
                    if not math.isfinite(f) or f != int(f):
                        raise ValueError
                    out[k] = int(f)
                elif kind is float:
                    out[k] = float(v)
                else:
                    out[k] = str(v)
            except (TypeError, ValueError, OverflowError):
                raise ParameterError(
                    f"Settings.{k} must be {'an integer' if kind is int else 'a number'}, "
                    f"got {show(v)}"
                ) from None
        return cls(**out)

    def field_params(self) -> fields.FieldParams:
        return fields.FieldParams(zeta=self.zeta, eta=self.eta, rho0=self.rho0, d_star=self.d_star)

    def field_args(self, kind: str) -> dict:
        """The keywords of :func:`potnav.jobs.common.build_field` for ``kind``: each kind
        gets its own options only."""
        if kind in fields.ADDITIVE_KINDS:
            return dict(
                kind=kind,
                params=self.field_params(),
                spec=fields.FieldSpec(self.attractive, kind, self.walls),
            )
        if kind == "navigation":
            return dict(kind=kind, kappa=self.kappa)
        return dict(kind=kind, grid_resolution=self.grid_resolution)

    def descent(self) -> tuple[nav.DescentParams, nav.DescentConfig]:
        params = nav.DescentParams(step_size=self.step_size).validate()
        config = nav.DescentConfig(
            method=self.method,
            max_steps=self.max_steps,
            safeguard=self.safeguard,
            escapes=self.escapes,
        )
        return params, config


class Descent(NamedTuple):
    """One labelled descent: ``path`` ``[n, 2]``, its outcome's name and the label drawn
    beside its end (the outcome, with the period of an oscillation and the escapes)."""

    start: tuple
    path: np.ndarray
    status: str
    label: str
    n_steps: int
    length: float
    period: int
    escapes: int


class AtlasView(NamedTuple):
    """The minima atlas as drawn: ``labels`` ``[ny, nx]`` (the index of each start's
    critical point; -1 none; NaN outside the free space), its grid, the critical points
    (``kind``, ``x``, ``y``, ``basin_fraction``) and the goal's share of the free starts."""

    labels: np.ndarray
    x: np.ndarray
    y: np.ndarray
    points: tuple
    goal_share: float


@dataclasses.dataclass
class FieldView:
    """What the page draws for one field kind.

    Attributes:
      kind: the kind.
      heat: ``[ny, nx]`` log10(1 + U - min U), capped at its 98th percentile (the cap is
        ``cap``), NaN where the robot does not fit.
      x, y: the heat map's grid, metres.
      arrows: ``[k, 4]`` (x0, y0, x1, y1): −∇U's direction on a coarse grid.
      bands: the influence bands (obstacles grown by ρ0 plus the robot radius) as rings
        ``[(xs, ys), ...]``; empty for kinds without ρ0.
      descents: the world's start first, then the clicked starts, then the many starts.
      n_probes: how many of ``descents`` after the first are clicked starts.
      reach: ``(reached, total)`` over the many starts (or the start and clicks).
      atlas: an :class:`AtlasView`, or None.
      seconds: how long this took, s; ``build_seconds`` of it building the field.
    """

    kind: str
    heat: np.ndarray
    x: np.ndarray
    y: np.ndarray
    cap: float
    arrows: np.ndarray
    bands: list
    descents: list
    n_probes: int
    reach: tuple
    atlas: AtlasView | None
    seconds: float
    build_seconds: float

    @property
    def reach_rate(self) -> float:
        return self.reach[0] / self.reach[1] if self.reach[1] else float("nan")


def _label(status: str, period: int, escapes: int) -> str:
    text = status
    if status == "OSCILLATION" and period:
        text += f" (period {period})"
    if escapes:
        text += f", {escapes} escape{'s' * (escapes > 1)}"
    return text


def _descents(f, starts, settings) -> list[Descent]:
    import jax

    params, config = settings.descent()
    # Member 0, the world's start, gets the seed's key itself: its descent is then the one
    # ``descend(field, start, key=jax.random.key(seed))`` and ``potnav plan --seed`` make
    # (a batch would give it the first of the key's split).
    key = np.asarray(jax.random.key_data(jax.random.key(settings.seed)))
    keys = np.array(member_keys(key, len(starts)))
    keys[0] = key
    r = nav.descend_batch(f, starts, params, config, keys)
    n = np.asarray(r.n_steps)
    path = np.asarray(r.path, float)
    status, period = np.asarray(r.status), np.asarray(r.oscillation_period)
    length, escapes = np.asarray(r.path_length), np.asarray(r.n_escapes)
    out = []
    for i in range(len(n)):
        name = nav.Status(int(status[i])).name
        out.append(
            Descent(
                start=tuple(map(float, starts[i])),
                path=path[i, : n[i] + 1],
                status=name,
                label=_label(name, int(period[i]), int(escapes[i])),
                n_steps=int(n[i]),
                length=float(length[i]),
                period=int(period[i]),
                escapes=int(escapes[i]),
            )
        )
    return out


def _bands(world: worlds.World, settings: Settings, kind: str) -> list:
    """The rings where an obstacle repels: its outline grown by ρ0 plus the robot radius."""
    if kind not in fields.ADDITIVE_KINDS or len(world.obstacles) > MAX_BAND_OBSTACLES:
        return []
    reach = settings.rho0 + world.robot_radius
    rings = []
    if settings.walls:  # the walls repel too: the band inside them
        if world.workspace is not None:
            inner = shapely.Point(world.workspace.center).buffer(world.workspace.radius - reach)
        else:
            inner = shapely.box(*world.bounds).buffer(-reach, join_style="mitre")
        if not inner.is_empty:
            xy = np.asarray(inner.exterior.coords, float)
            rings.append((xy[:, 0], xy[:, 1]))
    for o in world.obstacles:
        grown = o.geometry().buffer(reach, quad_segs=8)
        for part in getattr(grown, "geoms", [grown]):
            xy = np.asarray(part.exterior.coords, float)
            rings.append((xy[:, 0], xy[:, 1]))
    return rings


def _atlas_view(f, resolution: int) -> AtlasView:
    found = nav.find_minima(f, resolution=resolution)
    labels = np.where(found.free, found.labels, np.nan).astype(float)
    points = tuple(
        (p.kind, float(p.position[0]), float(p.position[1]), float(p.basin_fraction))
        for p in found.points
    )
    goal = sum(p.basin_fraction for p in found.points if p.kind == "goal")
    x, y = found.grid
    return AtlasView(labels, np.asarray(x, float), np.asarray(y, float), points, float(goal))


def _heat(f, world) -> tuple:
    import jax.numpy as jnp

    g = fields.potential_grid(f, resolution=HEAT_RESOLUTION)
    xx, yy = np.meshgrid(g.x, g.y)
    q = jnp.asarray(np.stack([xx, yy], -1), f.world.bounds.dtype)
    free = np.asarray(f.clearance(q)) > 0
    value = np.asarray(g.value, float)
    ok = free & np.isfinite(value)
    heat = np.full(value.shape, np.nan)
    if ok.any():
        lifted = np.log10(1.0 + np.maximum(value - value[ok].min(), 0.0))
        cap = float(np.percentile(lifted[ok], 98))
        heat[ok] = np.minimum(lifted[ok], cap)
    else:
        cap = 0.0
    step = max(1, round(max(len(g.x), len(g.y)) / ARROWS))
    gx = np.asarray(g.gradient[::step, ::step, 0], float)
    gy = np.asarray(g.gradient[::step, ::step, 1], float)
    ax, ay = xx[::step, ::step], yy[::step, ::step]
    norm = np.hypot(gx, gy)
    keep = free[::step, ::step] & np.isfinite(norm) & (norm > 0)
    spacing = (g.x[1] - g.x[0]) * step
    length = 0.4 * spacing
    ux, uy = -gx[keep] / norm[keep], -gy[keep] / norm[keep]
    arrows = np.column_stack([ax[keep], ay[keep], ax[keep] + length * ux, ay[keep] + length * uy])
    return heat, np.asarray(g.x, float), np.asarray(g.y, float), cap, arrows


#: The fields (with their pictures) and atlases computed last, newest last.
_FIELDS: collections.OrderedDict = collections.OrderedDict()
_ATLASES: collections.OrderedDict = collections.OrderedDict()
#: How many of each are kept.
KEEP = 6


def _remember(cache: collections.OrderedDict, key, value) -> None:
    cache[key] = value
    while len(cache) > KEEP:
        cache.popitem(last=False)


def _world_key(world: worlds.World) -> str:
    """The world as a string, all but its start."""
    d = worlds.to_dict(world)
    d.pop("start")
    return json.dumps(d, sort_keys=True)


def _check_grid(world: worlds.World, spacing: float) -> None:
    """Refuses a grid kind's spacing that gives more than :data:`MAX_GRID_NODES` nodes on
    ``world``, naming the coarsest spacing that the page computes."""

    def nodes(h):
        nx, ny = fields.grid_shape(world.bounds, h)
        return nx * ny

    if nodes(spacing) > MAX_GRID_NODES:
        xmin, ymin, xmax, ymax = world.bounds
        least = math.sqrt((xmax - xmin) * (ymax - ymin) / MAX_GRID_NODES)
        while nodes(least) > MAX_GRID_NODES:
            least *= 1.01
        raise ParameterError(
            f"Settings.grid_resolution = {spacing:g} m gives {nodes(spacing):,} grid nodes on "
            f"this world, more than the explorer computes ({MAX_GRID_NODES:,}): at least "
            f"{math.ceil(least * 1e4) / 1e4:g} m"
        )


def field_view(
    world: worlds.World, settings: Settings, kind: str | None = None, probes=()
) -> FieldView:
    """Everything the page draws for the field of ``kind`` (default ``settings.kind``) on
    ``world``: see :class:`FieldView`. ``probes`` are the starts the user dropped by
    clicking; a probe where the robot does not fit is refused by name.

    Raises:
      worlds.ParameterError: a setting out of range, a grid too large for memory, a probe
      inside an obstacle.
    """
    kind = kind or settings.kind
    t0 = time.perf_counter()
    args = settings.field_args(kind)
    if kind in fields.GRID_KINDS:
        _check_grid(world, settings.grid_resolution)
    # The field, its pictures and its atlas do not depend on the start: a dragged start
    # reuses them (the last few are kept).
    key = (_world_key(world), repr(sorted(args.items())))
    if key not in _FIELDS:
        f = build_field(world, **args)
        _remember(_FIELDS, key, (f, _heat(f, world), _bands(world, settings, kind)))
    f, (heat, x, y, cap, arrows), bands = _FIELDS[key]
    t1 = time.perf_counter()
    probes = [tuple(map(float, p)) for p in probes][:MAX_PROBES]
    many = (
        random_starts(world, settings.many + 1, settings.seed)[1:]
        if settings.many
        else np.zeros((0, 2))
    )
    starts = np.concatenate([np.asarray([world.start], float), np.reshape(probes, (-1, 2)), many])
    descents = _descents(f, starts, settings)
    pool = descents[1 + len(probes) :] if settings.many else descents
    reach = (sum(d.status == "REACHED" for d in pool), len(pool))
    atlas = None
    if settings.atlas:
        akey = key + (settings.atlas_resolution,)
        if akey not in _ATLASES:
            _remember(_ATLASES, akey, _atlas_view(f, settings.atlas_resolution))
        atlas = _ATLASES[akey]
    return FieldView(
        kind=kind,
        heat=heat,
        x=x,
        y=y,
        cap=cap,
        arrows=arrows,
        bands=bands,
        descents=descents,
        n_probes=len(probes),
        reach=reach,
        atlas=atlas,
        seconds=time.perf_counter() - t0,
        build_seconds=t1 - t0,
    )


def check_probe(world: worlds.World, q) -> tuple[float, float]:
    """A clicked start, if the robot fits there; else a one-line :class:`ParameterError`."""
    x, y = point(q, "a clicked start", world.name)
    d = world.signed_distance((x, y)) - world.robot_radius
    if d <= 0:
        raise ParameterError(
            f"no start dropped at ({x:.2f}, {y:.2f}): the robot (radius "
            f"{world.robot_radius:g} m) does not fit there; click in free space"
        )
    return x, y


class Run(NamedTuple):
    """A reached path, timed and executed: the samples of its timing law (``t``, ``v``
    ``[n, 2]``, ``a`` ``[n, 2]``), the executed trace (``trace_t``, ``trace`` ``[m, 2]``)
    and the summary (duration, peaks, contacts, tracking error, reached)."""

    t: np.ndarray
    v: np.ndarray
    a: np.ndarray
    trace_t: np.ndarray
    trace: np.ndarray
    summary: dict


#: Samples of the timing plots, and frames per second of the execution's playback.
TIMING_SAMPLES, PLAYBACK_FPS = 400, 20


def timed_run(world: worlds.World, view: FieldView, profile: str = "topp") -> Run:
    """The world's start's descent, as ``view`` drew it, timed as ``potnav run`` times a
    path (:func:`potnav.jobs.plan.time_path`: 0.5 m/s and 0.5 m/s² per axis; shortcuts
    5 cm clear when the descent made escapes) and executed on the Pymunk robot.

    Raises:
      worlds.ParameterError: the start's descent did not reach the goal (nothing to time).
    """
    from potnav import envs
    from potnav.jobs.plan import Timing, time_path

    first = view.descents[0]
    if first.status != "REACHED":
        raise ParameterError(
            f"the start's descent ended {first.label}: only a reached path is timed and "
            "executed (try escapes, or another field kind)"
        )
    timing = Timing(profile=profile, shortcut=0.05 if first.escapes else None)
    tr, limits = time_path(world, first.path, timing)
    t = np.linspace(0.0, tr.duration, TIMING_SAMPLES)
    s = tr.sample(t)
    ex = envs.execute(world, tr)
    frames = np.arange(0.0, ex.t[-1] + 1e-9, 1.0 / PLAYBACK_FPS)
    trace = np.column_stack(
        [np.interp(frames, ex.t, ex.position[:, 0]), np.interp(frames, ex.t, ex.position[:, 1])]
    )
    summary = {
        "duration": float(tr.duration),
        "profile": profile,
        "v_max": timing.v_max,
        "a_max": timing.a_max,
        "peak_velocity": float(np.max(limits["peak_velocity"])),
        "peak_acceleration": float(np.max(limits["peak_acceleration"])),
        "within": bool(limits["within"]),
        "clear": bool(limits["clear"]),
        "reached_goal": bool(ex.reached_goal),
        "contacts": len(ex.contacts),
        "max_error": float(ex.max_error),
        "final_distance": float(ex.final_distance),
    }
    return Run(t, np.asarray(s.qd, float), np.asarray(s.qdd, float), frames, trace, summary)


class Latest:
    """Tickets for requests: only the newest one's answer is drawn.

    >>> latest = Latest()
    >>> a, b = latest.next(), latest.next()
    >>> latest.is_current(a), latest.is_current(b)
    (False, True)
    """

    def __init__(self):
        self._n = 0
        self._lock = threading.Lock()

    def next(self) -> int:
        with self._lock:
            self._n += 1
            return self._n

    def is_current(self, ticket: int) -> bool:
        with self._lock:
            return ticket == self._n

    def current(self) -> int:
        """The newest ticket."""
        with self._lock:
            return self._n


class Answer(NamedTuple):
    """What one request computed: the world and settings it applied (the last valid ones
    where the request's were refused), the clicked starts still free in that world, the
    views, and the message (``""``: everything applied)."""

    world: worlds.World
    settings: Settings
    probes: tuple
    views: list
    message: str


class Explorer:
    """One page's state: the world it loaded, its last valid edit, its clicked starts.

    :meth:`answer` computes what a request asks for without changing anything (a worker
    thread calls it); :meth:`commit` makes an answer the page's state (the page's own
    thread calls it, for the newest answer only); :meth:`update` does both. A bad edit or
    setting leaves :attr:`world` and :attr:`settings` as they were: the page goes on
    showing the last valid world, and says why.
    """

    def __init__(self, world: worlds.World, settings: Settings = Settings()):
        self.base = world
        self.world = world
        self.settings = settings
        self.probes: tuple = ()
        self.views: list[FieldView] = []

    def load(self, world: worlds.World) -> None:
        self.base = self.world = world
        self.probes, self.views = (), []

    def drop(self, q) -> tuple[float, float]:
        """Adds a clicked start (checked against the last valid world)."""
        p = check_probe(self.world, q)
        self.probes = (self.probes + (p,))[-MAX_PROBES:]
        return p

    def clear_probes(self) -> None:
        self.probes = ()

    def answer(
        self, edit: Edit | None = None, settings: dict | Settings | None = None, probes=None
    ) -> Answer:
        """What ``edit`` and ``settings`` (each optional: None keeps the last valid one) and
        the clicked starts ``probes`` (default the page's) give. Each part that is refused
        is named in the message; a world that is valid is drawn even while the settings
        are not, and the other way round."""
        base, last_world, last_settings = self.base, self.world, self.settings
        probes = tuple(self.probes if probes is None else probes)
        problems = []
        world, new = last_world, last_settings
        if edit is not None:
            try:
                world = edited_world(base, edit)
            except worlds.WorldError as e:
                problems.append(str(e))
        if settings is not None:
            try:
                new = settings if isinstance(settings, Settings) else Settings.from_dict(settings)
            except ParameterError as e:
                problems.append(str(e))
        views, used = None, probes
        tries = [
            (world, new),
            (world, last_settings),
            (last_world, new),
            (last_world, last_settings),
        ]
        for w, st in dict.fromkeys(tries):
            free = tuple(p for p in probes if w.signed_distance(p) > w.robot_radius)
            try:
                views = self._views(w, st, free)
            except (worlds.WorldError, ParameterError) as e:
                if str(e) not in problems:
                    problems.append(str(e))
                continue
            world, new, used = w, st, free
            break
        message = "not applied: " + "; ".join(problems) if problems else ""
        if views is None:  # even the last valid world and settings fail: say so, draw nothing
            return Answer(last_world, last_settings, probes, [], message)
        if len(used) < len(probes) and not message:
            message = f"{len(probes) - len(used)} clicked start(s) now inside an obstacle: removed"
        return Answer(world, new, used, views, message)

    def commit(self, answer: Answer) -> None:
        self.world, self.settings, self.probes = answer.world, answer.settings, answer.probes
        if answer.views:
            self.views = answer.views

    def update(self, edit: Edit | None = None, settings: dict | Settings | None = None):
        """:meth:`answer`, then :meth:`commit`: returns ``(views, message)``."""
        a = self.answer(edit, settings)
        self.commit(a)
        return (a.views or self.views), a.message

    def _views(self, world, settings, probes) -> list[FieldView]:
        kinds = [settings.kind] + ([settings.compare] if settings.compare else [])
        return [field_view(world, settings, k, probes) for k in kinds]
