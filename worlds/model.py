"""The world model: a rectangle (or a disk) of free space with polygon and circle obstacles.

Units are metres. A point is ``q = (x, y)``. Polygons may be non-convex and may have
holes; circles are exact (centre and radius), not polygons. Nothing here knows JAX: the
``fields`` layer compiles a :class:`World` into arrays once.
"""

from __future__ import annotations

import dataclasses

import shapely
from shapely.geometry import Point, Polygon

__all__ = ["Circle", "Obstacle", "World", "EXPECTATIONS"]

#: What a built-in world is for: the vocabulary of ``World.expect``. A test reads the tag,
#: the description says it in full.
EXPECTATIONS = {
    "reach": "plain descent from the start reaches the goal",
    "local_minimum": "plain descent from the start stops in a local minimum away from the goal",
    "blocked_passage": "the influence distance closes a passage: blocked at the default rho0, "
    "open when rho0 is small enough",
    "oscillation": "descent oscillates at a large step size and reaches the goal at a small one",
    "goal_unreachable": "Khatib repulsion moves the minimum off the goal; the goal-aware "
    "repulsion reaches it",
    "saddle": "a start on the symmetry axis stalls at a saddle point of the potential",
    "benchmark": "a fixed, seeded, cluttered world for measuring speed",
}


@dataclasses.dataclass(frozen=True)
class Circle:
    """An exact disk obstacle: ``center`` (x, y) in metres and ``radius`` > 0 in metres."""

    center: tuple[float, float]
    radius: float

    def to_shapely(self, quad_segs: int = 64) -> Polygon:
        """A polygonal approximation, for drawing and area; distances use the exact disk."""
        return Point(self.center).buffer(self.radius, quad_segs=quad_segs)

    def distance(self, q) -> float:
        """Exact signed distance from ``q`` to the disk boundary (negative inside)."""
        return Point(self.center).distance(Point(q)) - self.radius


Shape = Polygon | Circle


@dataclasses.dataclass(frozen=True)
class Obstacle:
    """One obstacle: an ``id`` unique in its world and a ``shape``.

    ``shape`` is a shapely :class:`~shapely.geometry.Polygon` (possibly non-convex, possibly
    with holes) or a :class:`Circle`.
    """

    id: str
    shape: Shape

    @property
    def is_circle(self) -> bool:
        return isinstance(self.shape, Circle)

    def geometry(self) -> Polygon:
        """The obstacle as a shapely polygon (circles are approximated, for drawing)."""
        return self.shape.to_shapely() if self.is_circle else self.shape

    def distance(self, q) -> float:
        """Exact signed distance from point ``q`` to the obstacle (negative inside), metres."""
        if self.is_circle:
            return self.shape.distance(q)
        p = Point(q)
        d = shapely.distance(self.shape.boundary, p)
        return -d if self.shape.contains(p) else d


@dataclasses.dataclass(frozen=True)
class World:
    """A polygon world (frozen; build one with :func:`worlds.load` or directly).

    Attributes:
      name: short identifier, e.g. ``"u_trap"``.
      description: what the world shows, in words.
      bounds: ``(xmin, ymin, xmax, ymax)`` in metres; the bounds are walls (with a disk
        ``workspace``, its bounding box, which grids and plots cover).
      obstacles: tuple of :class:`Obstacle`.
      start: ``(x, y)`` start of the robot, metres.
      goal: ``(x, y)`` goal, metres.
      robot_radius: radius of the disk robot, metres (0 is a point robot).
      expect: a tag of :data:`EXPECTATIONS` saying what the world demonstrates, or ``""``.
      workspace: ``None`` (the free space is the ``bounds`` rectangle) or a :class:`Circle`:
        the free space is that disk, whose boundary is the wall (the sphere worlds of
        Rimon and Koditschek's navigation functions).
    """

    name: str
    bounds: tuple[float, float, float, float]
    start: tuple[float, float]
    goal: tuple[float, float]
    obstacles: tuple[Obstacle, ...] = ()
    robot_radius: float = 0.0
    description: str = ""
    expect: str = ""
    workspace: Circle | None = None

    def obstacle(self, obstacle_id: str) -> Obstacle:
        for o in self.obstacles:
            if o.id == obstacle_id:
                return o
        raise KeyError(obstacle_id)

    def signed_distance(self, q) -> float:
        """Exact signed distance (shapely) from ``q`` to the nearest obstacle or wall, metres.

        This is the slow reference that ``fields.clearance`` is checked against; it does not
        subtract the robot radius.
        """
        x, y = float(q[0]), float(q[1])
        d = self.wall_distance((x, y))
        for o in self.obstacles:
            d = min(d, o.distance((x, y)))
        return d

    def wall_distance(self, q) -> float:
        """Signed distance from ``q`` to the wall (the bounds, or the disk workspace's
        circle): positive inside the free space, metres."""
        x, y = float(q[0]), float(q[1])
        if self.workspace is not None:
            return -self.workspace.distance((x, y))
        xmin, ymin, xmax, ymax = self.bounds
        wall = shapely.box(xmin, ymin, xmax, ymax)
        d = shapely.distance(wall.boundary, Point(x, y))
        return d if wall.contains(Point(x, y)) or wall.boundary.contains(Point(x, y)) else -d

    def replace(self, **changes) -> World:
        """A copy with some fields changed (not re-validated; use ``worlds.validate``)."""
        return dataclasses.replace(self, **changes)
