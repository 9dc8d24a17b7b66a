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

import ast
import collections
import dataclasses
import json
import math
import os
import re
import stat
import threading
import time
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import shapely

from potnav import fields, worlds
from potnav import navigation as nav
from potnav.jobs.common import build_field, random_starts
from potnav.navigation.planning.descent import member_keys
from potnav.worlds.checks import ParameterError, boolean, integer, one_of, positive, show
from potnav.writers import Output, slug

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
#: The largest world the page draws and computes (one worker serves every tab, and a
#: redraw cannot be stopped): obstacles, and vertices of all polygons (a circle counts
#: one). Larger worlds are refused in one line, on Load and on an edit, before any work
#: (the CLI's commands take them).
MAX_OBSTACLES = 2_000
MAX_VERTICES = 10_000
#: The most nodes of a grid kind's grid (harmonic, wavefront), and the most steps of a
#: descent, on the page.
MAX_GRID_NODES = 100_000
MAX_STEPS = 100_000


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


class FreshIds:
    """Fresh obstacle ids (``box1``, ``circle1``, ...) not in ``used``: each prefix counts
    on from the last one it gave, so n new obstacles cost O(n), not O(n²)."""

    def __init__(self, used: set):
        self.used = used
        self.last: dict[str, int] = {}

    def __call__(self, prefix: str) -> str:
        k = self.last.get(prefix, 0) + 1
        while f"{prefix}{k}" in self.used:
            k += 1
        self.last[prefix] = k
        self.used.add(f"{prefix}{k}")
        return f"{prefix}{k}"


def check_size(n_obstacles: int, n_vertices: int, where: str) -> None:
    """Refuses a world larger than the page computes (:data:`MAX_OBSTACLES`,
    :data:`MAX_VERTICES`) in one :class:`worlds.WorldError` line."""
    if n_obstacles > MAX_OBSTACLES or n_vertices > MAX_VERTICES:
        raise worlds.WorldError(
            f"{where}: {n_obstacles:,} obstacles with {n_vertices:,} vertices, more than the "
            f"explorer draws ({MAX_OBSTACLES:,} obstacles, {MAX_VERTICES:,} vertices); the "
            "command-line commands (potnav field, plan, ...) take it"
        )


def _world_size(world: worlds.World) -> tuple[int, int]:
    vertices = 0
    for o in world.obstacles:
        if o.is_circle:
            vertices += 1
        else:
            shape: Any = o.shape
            vertices += sum(len(r.coords) - 1 for r in [shape.exterior, *shape.interiors])
    return len(world.obstacles), vertices


class MalformedEdit(worlds.WorldError):
    """A drawing the page cannot read (a column that is not a list, columns of different
    lengths, a role or an id that is not text): no tool draws one, so the page draws its
    last valid world again."""


def _column(value, what: str, where: str) -> list:
    """A column of the drawing (a list, as the tools send it), or a one-line
    :class:`MalformedEdit`: a number, text or null where a list belongs is refused."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if not isinstance(value, (list, tuple)):
        raise MalformedEdit(f"{where}: {what} must be a list, got {show(value)}")
    return list(value)


def _columns(data, names, what: str, where: str) -> list:
    """The columns ``names`` of a source's ``data``, of one length."""
    if not isinstance(data, dict):
        raise MalformedEdit(f"{where}: {what} must be columns, got {show(data)}")
    cols = [_column(data.get(n), f"{what}' {n}", where) for n in names]
    if len({len(c) for c in cols}) > 1:
        lengths = ", ".join(f"{n} {len(c)}" for n, c in zip(names, cols))
        raise MalformedEdit(f"{where}: {what}' columns differ in length ({lengths})")
    return cols


def edit_columns(polygons, where: str) -> list:
    """The polygons' columns ``xs``, ``ys``, ``id`` as lists (:class:`MalformedEdit` if
    they are not lists of one length)."""
    return _columns(polygons, ("xs", "ys", "id"), "the polygons", where)


def box_rings(boxes, where: str) -> list:
    """The boxes the box tool drew (its source's columns ``x``, ``y``, ``width``,
    ``height``: centres and sides) as rings ``(xs, ys)``; a box of no area is dropped.

    Raises:
      MalformedEdit: columns that are not lists of numbers of one length.
    """
    rings = []
    for x, y, w, h in zip(*_columns(boxes, ("x", "y", "width", "height"), "the boxes", where)):
        try:
            x, y, w, h = float(x), float(y), abs(float(w)), abs(float(h))
        except (TypeError, ValueError, OverflowError):
            raise MalformedEdit(
                f"{where}: a box must be numbers, got {show([x, y, w, h])}"
            ) from None
        if w > 0 and h > 0:
            rings.append(
                (
                    [x - w / 2, x + w / 2, x + w / 2, x - w / 2],
                    [y - h / 2, y - h / 2, y + h / 2, y + h / 2],
                )
            )
    return rings


def edit_from_sources(points, polygons, circles, where: str) -> Edit:
    """The :class:`Edit` that the page's sources hold (their ``data``: the points ``x``,
    ``y``, ``role``; the polygons ``xs``, ``ys``, ``id``; the circles ``x``, ``y``, ``r``,
    ``id``). A polygon being drawn (new, with fewer than 3 vertices) is not part of it yet.

    Raises:
      MalformedEdit: columns that are not lists or differ in length, a role or an id that
        is not text.
      worlds.WorldError: the start or the goal is missing.
    """
    x, y, role = _columns(points, ("x", "y", "role"), "the points", where)
    if not all(isinstance(r, str) for r in role):
        raise MalformedEdit(f"{where}: the points' roles must be text, got {show(role)}")
    if sorted(role) != ["goal", "start"]:
        raise worlds.WorldError(
            f"{where}: the start and the goal are both needed (one was deleted; press Revert)"
        )
    s, g = role.index("start"), role.index("goal")
    xs, ys, ids = edit_columns(polygons, where)
    rings = [
        (_column(a, "a polygon's x", where), _column(b, "a polygon's y", where))
        for a, b in zip(xs, ys)
    ]
    ids = [_id(i, where) for i in ids]
    cx, cy, cr, cids = _columns(circles, ("x", "y", "r", "id"), "the circles", where)
    return Edit(
        start=(x[s], y[s]),
        goal=(x[g], y[g]),
        polygons=tuple(
            (i, tuple(a), tuple(b)) for i, (a, b) in zip(ids, rings) if i or len(a) >= 3
        ),
        circles=tuple(zip([_id(i, where) for i in cids], cx, cy, cr)),
    )


def _id(value, where: str) -> str:
    """An obstacle's id as the drawing holds it: text (``""`` or null: a new obstacle)."""
    if value is None:
        return ""
    if not isinstance(value, str):
        raise MalformedEdit(f"{where}: an obstacle id must be text, got {show(value)}")
    return value


def _point(value, what: str, where: str) -> tuple[float, float]:
    try:
        x, y = (float(v) for v in value)
    except (TypeError, ValueError, OverflowError):
        raise worlds.WorldError(
            f"{where}: {what} must be a point (x, y), got {show(value)}"
        ) from None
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
    polygons = _column(edit.polygons, "the polygons", where)
    circles = _column(edit.circles, "the circles", where)
    for what, rows, width in (("polygon", polygons, 3), ("circle", circles, 4)):
        for k, row in enumerate(rows):
            if not isinstance(row, (list, tuple)) or len(row) != width:
                raise MalformedEdit(f"{where}: {what} {k} is malformed, got {show(row)}")
    rings = [
        (_column(xs, "a polygon's x", where), _column(ys, "a polygon's y", where))
        for _, xs, ys in polygons
    ]
    check_size(len(polygons) + len(circles), sum(len(x) for x, _ in rings) + len(circles), where)
    given = [_id(p[0], where) for p in polygons] + [_id(c[0], where) for c in circles]
    # (new obstacles never take the id of one of the base's: they would inherit its holes)
    fresh = FreshIds({i for i in given if i} | {o.id for o in base.obstacles})
    obstacles = []
    for (oid, _, _), (xs, ys) in zip(polygons, rings):
        oid = _id(oid, where) or fresh("polygon")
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
        except KeyError:
            old = None
        if old is not None and isinstance(old.shape, shapely.Polygon) and old.shape.interiors:
            holes = [np.asarray(h.coords, dtype=np.float64) for h in old.shape.interiors]
            before = np.asarray(old.shape.exterior.coords, dtype=np.float64)[:-1]
            moved = (
                np.asarray(ring, dtype=np.float64) - before if len(ring) == len(before) else None
            )
            if moved is not None and np.allclose(moved, moved[0], rtol=0, atol=1e-9):
                holes = [h + moved[0] for h in holes]  # the polygon was dragged: its holes too
        obstacles.append(worlds.Obstacle(oid, shapely.Polygon(ring, holes)))
    for oid, x, y, r in circles:
        oid = _id(oid, where) or fresh("circle")
        centre = _point((x, y), "a circle's centre", f"{where}: obstacle {oid}")
        try:
            radius = float(r)
        except (TypeError, ValueError, OverflowError):
            raise worlds.WorldError(
                f"{where}: obstacle {oid}: circle radius must be a number, got {show(r)}"
            ) from None
        obstacles.append(worlds.Obstacle(oid, worlds.Circle(centre, radius)))
    twice = [i for i, n in collections.Counter(o.id for o in obstacles).items() if n > 1]
    if twice:
        raise worlds.WorldError(f"{where}: obstacle {twice[0]}: two obstacles have this id")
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


class FileExists(ParameterError):
    """A save would replace a file that is there (say so, and let the user choose)."""


def save_path(name: str, out_dir) -> Path:
    """Where :func:`save_world` writes the world named ``name``: ``<out_dir>/<slug>.json``."""
    name = str(name).strip()
    if not name:
        raise ParameterError("save: give the world a name")
    return Path(out_dir) / f"{slug(name)}.json"


def save_world(world: worlds.World, name: str, out_dir, overwrite: bool = False) -> Path:
    """Writes ``world`` renamed ``name`` as ``<out_dir>/<name>.json`` (a world file every
    command loads), creating the folder; returns the path. A regular file that is there is
    replaced only with ``overwrite`` (else :class:`FileExists`); anything else there (a
    symbolic link, a folder, a device) is refused: Save writes only a regular file inside
    ``out_dir``. The file is written beside and moved into place (:class:`writers.Output`),
    so a failed save (a full disk) leaves the file that was there as it was."""
    path = save_path(name, out_dir)
    name = str(name).strip()
    renamed = worlds.validate(world.replace(name=name), name)
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        mode = None
    except OSError as e:
        raise ParameterError(f"not saved: {path}: {e.strerror or e}") from None
    if mode is not None:
        if stat.S_ISLNK(mode):
            raise ParameterError(
                f"{path} is a symbolic link: not replaced (Save writes only regular files "
                "in the out folder)"
            )
        if not stat.S_ISREG(mode):
            raise ParameterError(f"{path} is not a regular file: not replaced")
        if not overwrite:
            raise FileExists(f"{path} exists")
    with Output(path.parent) as out:
        target = out / path.name
        worlds.save(renamed, target.staged)
    return path


#: A quoted span of a message: '...' or "..." (an id, a name, a line of the file).
_QUOTED = re.compile(r"'(?:[^'\\]|\\.)*'|\"(?:[^\"\\]|\\.)*\"")


def _file_text(source: str) -> str:
    """The text of ``source`` if it is a regular file (at most the readers' limit), else
    ``""``."""
    try:
        if not stat.S_ISREG(os.stat(source).st_mode):
            return ""
        with open(source, "rb") as f:
            return f.read(worlds.MAX_FILE_BYTES).decode("utf-8", "replace")
    except OSError:
        return ""


def _files_text(source: str, message: str) -> str:
    """The text of ``source`` and of every file that ``message`` names as ``path:`` (a file
    that ``source`` refers to, such as a ``.cfg``'s obstacles), beside it or as given."""
    texts = [_file_text(source)]
    folder = os.path.dirname(source)
    for name in set(re.findall(r"(\S+?):(?:\s|$)", message)) - {source}:
        for path in {name, os.path.join(folder, name)}:
            texts.append(_file_text(path))
    return "\n".join(texts)


def _unquoted(message: str, text: str) -> str:
    """``message`` with every quoted span that holds some of ``text`` (a file's content)
    replaced by '…' (a span shortened with '...' counts if any piece of it is in there;
    one that cannot be read back is replaced too)."""

    def hide(m):
        try:
            inner = str(ast.literal_eval(m.group(0)))
        except (ValueError, SyntaxError):
            return "'…'"
        pieces = [p for p in inner.split("...") if p]
        return "'…'" if any(p in text for p in pieces) else m.group(0)

    return _QUOTED.sub(hide, message)


def load_source(source: str) -> worlds.World:
    """A built-in name or a world file (any format :func:`worlds.resolve` reads), no larger
    than the page computes (:func:`check_size`). A refusal names the source as the user
    typed it and the problem, but quotes nothing of the file's own text (a name, an id, a
    line: shown as '…'): the page shows what it is told, and a file may hold what its owner
    would not show."""
    source = str(source).strip()
    if not source:
        raise ParameterError("load: give a built-in world name or a world file")
    try:
        world = worlds.resolve(source)
    except Exception as e:  # noqa: BLE001 - any refusal of the file, said without its text
        text = str(e) if isinstance(e, worlds.WorldError) else f"{type(e).__name__}: {e}"
        head = source + ": " if text.startswith(source + ": ") else ""
        body = _unquoted(text[len(head) :], _files_text(source, text))
        if not isinstance(e, worlds.WorldError):
            body = f"not read ({body})"
        raise worlds.WorldError((head or source + ": ") + body) from None
    check_size(*_world_size(world), source)
    return world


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
