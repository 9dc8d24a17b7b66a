"""What the page's drawing tools hold, as a world: the edit (:class:`Edit`), read from the
page's sources (:func:`edit_from_sources`) and checked as strictly as a world file
(:func:`edited_world`). A drawing no tool makes (a column that is not a list, a role or an
id that is not text) is a :class:`MalformedEdit`; a world larger than the page computes is
refused before any work (:func:`check_size`)."""

from __future__ import annotations

import collections
from typing import Any, NamedTuple

import numpy as np
import shapely

from potnav import worlds
from potnav.worlds.checks import show

__all__ = [
    "Edit",
    "MalformedEdit",
    "FreshIds",
    "MAX_OBSTACLES",
    "MAX_VERTICES",
    "edit_of",
    "edited_world",
    "edit_from_sources",
    "edit_columns",
    "box_rings",
    "check_size",
    "world_size",
    "point",
]

#: The largest world the page draws and computes (one worker serves every tab, and a
#: redraw cannot be stopped): obstacles, and vertices of all polygons (a circle counts
#: one). Larger worlds are refused in one line, on Load and on an edit, before any work
#: (the CLI's commands take them).
MAX_OBSTACLES = 2_000
MAX_VERTICES = 10_000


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


def world_size(world: worlds.World) -> tuple[int, int]:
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


def point(value, what: str, where: str) -> tuple[float, float]:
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
    start = point(edit.start, "the start", where)
    goal = point(edit.goal, "the goal", where)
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
        ring = [point(v, "a vertex", f"{where}: obstacle {oid}") for v in zip(xs, ys)]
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
        centre = point((x, y), "a circle's centre", f"{where}: obstacle {oid}")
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
