"""What ``potnav explore`` computes, without the browser: the request handlers.

The page sends what its drawing tools hold (an :class:`Edit`: start, goal, polygons, circles)
and what its controls say (a :class:`Settings`). :func:`edited_world` turns the edit into a
validated :class:`worlds.World` (or a one-line :class:`worlds.WorldError`),
:func:`field_view` computes what the page draws for one field kind (:class:`FieldView`:
the heat map, the −∇U arrows, the influence bands, the labelled descents, the minima
atlas), :func:`timed_run` times and executes a reached path, and :class:`Explorer` keeps
a page's last valid world, so that a bad edit is reported and never replaces it.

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

import dataclasses
import threading
import time
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import shapely

from potnav import fields, worlds
from potnav import navigation as nav
from potnav.jobs.common import build_field, random_starts
from potnav.worlds.checks import ParameterError, boolean, integer, one_of, positive
from potnav.writers import slug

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
    "load_source",
    "HEAT_RESOLUTION",
    "ARROWS",
    "MAX_MANY",
    "MAX_PROBES",
    "MAX_BAND_OBSTACLES",
]

#: Points of the heat map along the longer side of the bounds.
HEAT_RESOLUTION = 160
#: −∇U arrows along the longer side.
ARROWS = 20
#: The most random starts of "many starts", and the most starts dropped by clicks.
MAX_MANY = 256
MAX_PROBES = 32
#: Worlds with more obstacles than this get no influence bands (a benchmark map's
#: thousands of buffered cells would cost more than the field).
MAX_BAND_OBSTACLES = 400
#: The field kinds that have an influence distance (ρ0): the additive ones.
BANDED_KINDS = ("khatib", "gnron")


class Edit(NamedTuple):
    """A world as the page's drawing tools hold it.

    Attributes:
      start, goal: ``(x, y)``, metres.
      polygons: ``(id, xs, ys)`` per polygon obstacle: its outer ring, without the closing
        point (holes are kept from the world the page loaded, by id).
      circles: ``(id, x, y, r)`` per circle obstacle.
    """

    start: tuple
    goal: tuple
    polygons: tuple = ()
    circles: tuple = ()


def edit_of(world: worlds.World) -> Edit:
    """The :class:`Edit` that draws ``world``."""
    polygons, circles = [], []
    for o in world.obstacles:
        shape: Any = o.shape
        if o.is_circle:
            circles.append((o.id, *map(float, shape.center), float(shape.radius)))
        else:
            xy = np.asarray(shape.exterior.coords, dtype=np.float64)[:-1]
            polygons.append((o.id, tuple(xy[:, 0].tolist()), tuple(xy[:, 1].tolist())))
    return Edit(tuple(world.start), tuple(world.goal), tuple(polygons), tuple(circles))


def _fresh_id(used: set, prefix: str) -> str:
    k = 1
    while f"{prefix}{k}" in used:
        k += 1
    used.add(f"{prefix}{k}")
    return f"{prefix}{k}"


def _point(value, what: str, where: str) -> tuple[float, float]:
    try:
        x, y = (float(v) for v in value)
    except (TypeError, ValueError):
        raise worlds.WorldError(f"{where}: {what} must be a point (x, y), got {value!r}") from None
    if not (np.isfinite(x) and np.isfinite(y)):
        raise worlds.WorldError(f"{where}: {what} must be finite, got ({x}, {y})")
    return x, y


def edited_world(base: worlds.World, edit: Edit) -> worlds.World:
    """``base`` with the start, goal and obstacles of ``edit``, validated as strictly as a
    world file (:func:`worlds.validate`). Obstacles without an id (drawn on the page) get
    fresh ones (``box1``, ``circle1``, ...); a polygon keeps the holes that the obstacle of
    its id had in ``base``.

    Raises:
      worlds.WorldError: the first problem, in one line naming the obstacle (a start inside
      an obstacle, an obstacle over the goal, a self-intersecting polygon, ...).
    """
    where = base.name
    start = _point(edit.start, "the start", where)
    goal = _point(edit.goal, "the goal", where)
    given = [str(p[0]) for p in edit.polygons] + [str(c[0]) for c in edit.circles]
    used = {i for i in given if i}
    obstacles = []
    for oid, xs, ys in edit.polygons:
        oid = str(oid) or _fresh_id(used, "polygon")
        if len(xs) != len(ys):
            raise worlds.WorldError(f"{where}: obstacle {oid}: {len(xs)} x but {len(ys)} y")
        if len(xs) < 3:
            raise worlds.WorldError(
                f"{where}: obstacle {oid}: a polygon needs at least 3 vertices, got {len(xs)}"
            )
        ring = [_point(v, "a vertex", f"{where}: obstacle {oid}") for v in zip(xs, ys)]
        holes: list = []
        try:
            old = base.obstacle(oid)
            if isinstance(old.shape, shapely.Polygon):
                holes = [list(h.coords) for h in old.shape.interiors]
        except KeyError:
            pass
        obstacles.append(worlds.Obstacle(oid, shapely.Polygon(ring, holes)))
    for oid, x, y, r in edit.circles:
        oid = str(oid) or _fresh_id(used, "circle")
        centre = _point((x, y), "a circle's centre", f"{where}: obstacle {oid}")
        try:
            radius = float(r)
        except (TypeError, ValueError):
            raise worlds.WorldError(
                f"{where}: obstacle {oid}: circle radius must be a number, got {r!r}"
            ) from None
        obstacles.append(worlds.Obstacle(oid, worlds.Circle(centre, radius)))
    for o in obstacles:  # duplicate ids: validate names the id, but say how it came about
        if sum(p.id == o.id for p in obstacles) > 1:
            raise worlds.WorldError(f"{where}: obstacle {o.id}: two obstacles have this id")
    world = base.replace(start=start, goal=goal, obstacles=tuple(obstacles))
    return worlds.validate(world, where)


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
        integer("Settings", "max_steps", self.max_steps, 1, 10**6)
        integer("Settings", "escapes", self.escapes, 0, 20)
        integer("Settings", "many", self.many, 0, MAX_MANY)
        integer("Settings", "atlas_resolution", self.atlas_resolution, 5, 61)
        integer("Settings", "seed", self.seed, 0, 2**31 - 1)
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
                    out[k] = v if isinstance(v, bool) else str(v).lower() in ("1", "true", "on")
                elif kind is int:
                    f = float(v)
                    if f != int(f):
                        raise ValueError
                    out[k] = int(f)
                elif kind is float:
                    out[k] = float(v)
                else:
                    out[k] = str(v)
            except (TypeError, ValueError):
                raise ParameterError(
                    f"Settings.{k} must be {'an integer' if kind is int else 'a number'}, got {v!r}"
                ) from None
        return cls(**out)

    def field_params(self) -> fields.FieldParams:
        return fields.FieldParams(zeta=self.zeta, eta=self.eta, rho0=self.rho0, d_star=self.d_star)

    def field_args(self, kind: str) -> dict:
        """The keywords of :func:`potnav.jobs.common.build_field` for ``kind``: each kind
        gets its own options only."""
        if kind in BANDED_KINDS:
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
    field: Any = dataclasses.field(repr=False, default=None)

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
    r = nav.descend_batch(f, starts, params, config, jax.random.key(settings.seed))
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
    if kind not in BANDED_KINDS or len(world.obstacles) > MAX_BAND_OBSTACLES:
        return []
    reach = settings.rho0 + world.robot_radius
    rings = []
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
    step = max(1, round(len(g.x) / ARROWS))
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
    f = build_field(world, **settings.field_args(kind))
    t1 = time.perf_counter()
    heat, x, y, cap, arrows = _heat(f, world)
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
    atlas = _atlas_view(f, settings.atlas_resolution) if settings.atlas else None
    return FieldView(
        kind=kind,
        heat=heat,
        x=x,
        y=y,
        cap=cap,
        arrows=arrows,
        bands=_bands(world, settings, kind),
        descents=descents,
        n_probes=len(probes),
        reach=reach,
        atlas=atlas,
        seconds=time.perf_counter() - t0,
        build_seconds=t1 - t0,
        field=f,
    )


def check_probe(world: worlds.World, q) -> tuple[float, float]:
    """A clicked start, if the robot fits there; else a one-line :class:`ParameterError`."""
    x, y = _point(q, "a clicked start", world.name)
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


def timed_run(world: worlds.World, view: FieldView, settings: Settings, profile="topp") -> Run:
    """The world's start's descent in ``view`` timed (:func:`potnav.jobs.plan.plan_and_time`,
    the same timing as ``potnav run``) and executed on the Pymunk robot.

    Raises:
      worlds.ParameterError: the start's descent did not reach the goal (nothing to time).
    """
    from potnav import envs
    from potnav.jobs.plan import Timing, plan_and_time

    first = view.descents[0]
    if first.status != "REACHED":
        raise ParameterError(
            f"the start's descent ended {first.label}: only a reached path is timed and "
            "executed (try escapes, or another field kind)"
        )
    params, config = settings.descent()
    timing = Timing(profile=profile, shortcut=0.05 if first.escapes else None)
    _, _, tr, summary = plan_and_time(world, view.field, params, config, settings.seed, timing)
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
        "peak_velocity": float(np.max(np.abs(s.qd))),
        "peak_acceleration": float(np.max(np.abs(s.qdd))),
        "within": bool(summary["limits"]["within"]),
        "reached_goal": bool(ex.reached_goal),
        "contacts": len(ex.contacts),
        "max_error": float(ex.max_error),
        "final_distance": float(ex.final_distance),
    }
    return Run(t, np.asarray(s.qd, float), np.asarray(s.qdd, float), frames, trace, summary)


def save_world(world: worlds.World, name: str, out_dir) -> Path:
    """Writes ``world`` renamed ``name`` as ``<out_dir>/<name>.json`` (a world file every
    command loads), creating the folder; returns the path."""
    name = str(name).strip()
    if not name:
        raise ParameterError("save: give the world a name")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    renamed = worlds.validate(world.replace(name=name), name)
    return worlds.save(renamed, out / f"{slug(name)}.json")


def load_source(source: str) -> worlds.World:
    """A built-in name or a world file (any format :func:`worlds.resolve` reads)."""
    source = str(source).strip()
    if not source:
        raise ParameterError("load: give a built-in world name or a world file")
    return worlds.resolve(source)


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


class Explorer:
    """One page's state: the world it loaded, its last valid edit, its clicked starts.

    :meth:`update` takes the page's edit and settings and answers with the views to draw
    and a message; a bad edit or setting leaves :attr:`world` and :attr:`settings` as
    they were (the page goes on showing the last valid world, and says why).
    """

    def __init__(self, world: worlds.World, settings: Settings = Settings()):
        self.base = world
        self.world = world
        self.settings = settings
        self.probes: list = []
        self.views: list[FieldView] = []

    def load(self, world: worlds.World) -> None:
        self.base = self.world = world
        self.probes = []

    def drop(self, q) -> tuple[float, float]:
        """Adds a clicked start (checked against the last valid world)."""
        p = check_probe(self.world, q)
        self.probes = (self.probes + [p])[-MAX_PROBES:]
        return p

    def clear_probes(self) -> None:
        self.probes = []

    def update(self, edit: Edit | None = None, settings: dict | Settings | None = None):
        """Applies ``edit`` and ``settings`` (each optional), then computes the views.

        Returns ``(views, message)``: the message is ``""`` when everything applied, else
        the one-line reason an edit or setting was refused (the views are then those of
        the last valid world and settings).
        """
        message = ""
        world, new = self.world, self.settings
        try:
            if edit is not None:
                world = edited_world(self.base, edit)
            if settings is not None:
                new = settings if isinstance(settings, Settings) else Settings.from_dict(settings)
        except (worlds.WorldError, ParameterError) as e:
            message = f"not applied: {e}"
        probes = [p for p in self.probes if world.signed_distance(p) > world.robot_radius]
        try:
            views = self._views(world, new, probes)
        except (worlds.WorldError, ParameterError) as e:
            message = f"not applied: {e}"
            if (world, new) == (self.world, self.settings) and self.views:
                return self.views, message
            world, new, probes = self.world, self.settings, self.probes
            views = self._views(world, new, probes)
        if len(probes) < len(self.probes) and not message:
            message = (
                f"{len(self.probes) - len(probes)} clicked start(s) now inside an obstacle: removed"
            )
        self.world, self.settings, self.views, self.probes = world, new, views, probes
        return views, message

    def _views(self, world, settings, probes) -> list[FieldView]:
        kinds = [settings.kind] + ([settings.compare] if settings.compare else [])
        return [field_view(world, settings, k, probes) for k in kinds]
