"""Seeded random worlds: the ``cluttered`` benchmark world and worlds for tests and agents.

Randomness comes only from ``numpy.random.default_rng(seed)``, so a seed fixes a world
exactly, on every machine.
"""

from __future__ import annotations

import numpy as np
import shapely
from shapely.geometry import Point, Polygon

from potnav.worlds.checks import ParameterError, integer, one_of
from potnav.worlds.io import validate
from potnav.worlds.model import Circle, Obstacle, World

__all__ = ["random_world", "large_world", "cluttered", "CLUTTERED_SEED"]

#: The obstacle kinds :func:`random_world` draws.
KINDS = ("box", "rotated", "circle", "polygon", "l_shape")
#: The seed of the built-in ``cluttered`` world (shipped as ``library/cluttered.json``).
CLUTTERED_SEED = 2026


def random_world(
    seed: int,
    n_obstacles: int = 20,
    *,
    bounds=(0.0, 0.0, 10.0, 10.0),
    robot_radius: float = 0.1,
    kinds=("box",),
    size=(0.4, 1.2),
    gap: float = 0.3,
    start=None,
    goal=None,
    name: str | None = None,
    max_tries: int = 10_000,
) -> World:
    """A seeded world of ``n_obstacles`` non-overlapping obstacles.

    Args:
      seed: seed of ``numpy.random.default_rng``.
      n_obstacles: how many obstacles.
      bounds: ``(xmin, ymin, xmax, ymax)``, metres.
      robot_radius: metres.
      kinds: obstacle kinds to draw from: ``"box"`` (axis-aligned), ``"rotated"`` (a rotated
        rectangle), ``"circle"``, ``"polygon"`` (a random star-shaped, generally non-convex
        polygon), ``"l_shape"`` (non-convex).
      size: range of obstacle extents, metres.
      gap: minimum free distance between obstacles, and from obstacles to start and goal
        beyond the robot radius, metres.
      start, goal: fixed positions; by default 1.2 m in from the lower-left and
        upper-right corners.

    Returns:
      A validated :class:`World`. Raises ``ValueError`` if the obstacles do not fit.
    """
    integer("random_world", "seed", seed, 0)
    for kind in kinds:
        one_of("random_world", "kinds", kind, KINDS)
    rng = np.random.default_rng(seed)
    xmin, ymin, xmax, ymax = (float(b) for b in bounds)
    # 1.2 m in from the corners: beyond the default influence distance of the walls, so
    # that the walls do not move the goal's minimum.
    start = tuple(start) if start is not None else (xmin + 1.2, ymin + 1.2)
    goal = tuple(goal) if goal is not None else (xmax - 1.2, ymax - 1.2)
    keep_out = [Point(start).buffer(robot_radius + gap), Point(goal).buffer(robot_radius + gap)]
    placed: list[Obstacle] = []
    shapes: list = []
    # Only obstacles whose boxes come within the gap can be within it: a spatial hash of
    # cells of twice the largest extent finds them (the same decisions as testing all).
    hashed = _SpatialHash(2.0 * float(size[1]) + gap, gap)
    tries = 0
    while len(placed) < n_obstacles:
        tries += 1
        if tries > max_tries:
            raise ParameterError(
                f"random_world: could not place {n_obstacles} obstacles "
                f"(placed {len(placed)}); use fewer, smaller or a smaller gap"
            )
        kind = kinds[int(rng.integers(len(kinds)))]
        lo, hi = size
        cx = float(rng.uniform(xmin + hi / 2, xmax - hi / 2))
        cy = float(rng.uniform(ymin + hi / 2, ymax - hi / 2))
        w, h = (float(v) for v in rng.uniform(lo, hi, size=2))
        if kind == "box":
            shape = Polygon(
                _rounded(
                    [
                        (cx - w / 2, cy - h / 2),
                        (cx + w / 2, cy - h / 2),
                        (cx + w / 2, cy + h / 2),
                        (cx - w / 2, cy + h / 2),
                    ]
                )
            )
        elif kind == "rotated":
            a = float(rng.uniform(0, np.pi))
            c, s = np.cos(a), np.sin(a)
            corners = [(-w / 2, -h / 2), (w / 2, -h / 2), (w / 2, h / 2), (-w / 2, h / 2)]
            shape = Polygon(
                _rounded([(cx + c * x - s * y, cy + s * x + c * y) for x, y in corners])
            )
        elif kind == "circle":
            shape = Circle((round(cx, 6), round(cy, 6)), round(min(w, h) / 2, 6))
        elif kind == "polygon":
            n = int(rng.integers(5, 10))
            angles = np.sort(rng.uniform(0, 2 * np.pi, size=n))
            radii = rng.uniform(0.4, 1.0, size=n) * max(w, h) / 2
            shape = Polygon(
                _rounded([(cx + r * np.cos(t), cy + r * np.sin(t)) for r, t in zip(radii, angles)])
            )
        elif kind == "l_shape":
            t = min(w, h) / 3
            x0, y0 = cx - w / 2, cy - h / 2
            shape = Polygon(
                _rounded(
                    [
                        (x0, y0),
                        (x0 + w, y0),
                        (x0 + w, y0 + t),
                        (x0 + t, y0 + t),
                        (x0 + t, y0 + h),
                        (x0, y0 + h),
                    ]
                )
            )
        else:
            raise AssertionError(kind)  # (checked above)
        geom = shape.to_shapely() if isinstance(shape, Circle) else shape
        if not geom.is_valid:
            continue
        near = hashed.near(geom.bounds)
        if any(shapely.distance(geom, shapes[j]) < gap for j in near) or any(
            shapely.distance(geom, other) < gap for other in keep_out
        ):
            continue
        hashed.add(len(shapes), geom.bounds)
        shapes.append(geom)
        placed.append(Obstacle(f"o{len(placed)}", shape))
    world = World(
        name=name or f"random_{seed}",
        description=f"{n_obstacles} seeded random obstacles ({', '.join(kinds)}), seed {seed}.",
        bounds=(xmin, ymin, xmax, ymax),
        start=start,
        goal=goal,
        obstacles=tuple(placed),
        robot_radius=robot_radius,
    )
    return validate(world)


class _SpatialHash:
    """The indices of boxes in square cells of side ``cell``, each entered in every cell its
    box, grown by ``gap``, overlaps: every box within ``gap`` of a query's is found."""

    def __init__(self, cell: float, gap: float):
        self.cell, self.gap = cell, gap
        self.cells: dict[tuple[int, int], list[int]] = {}

    def _keys(self, bounds):
        x0, y0, x1, y1 = bounds
        g, c = self.gap, self.cell
        for i in range(int(np.floor((x0 - g) / c)), int(np.floor((x1 + g) / c)) + 1):
            for j in range(int(np.floor((y0 - g) / c)), int(np.floor((y1 + g) / c)) + 1):
                yield i, j

    def add(self, index: int, bounds) -> None:
        for key in self._keys(bounds):
            self.cells.setdefault(key, []).append(index)

    def near(self, bounds) -> list[int]:
        found = {j for key in self._keys(bounds) for j in self.cells.get(key, ())}
        return sorted(found)


def large_world(seed: int = 0, n_obstacles: int = 2400, *, side: float = 100.0) -> World:
    """A large seeded world: ``n_obstacles`` obstacles of every kind (boxes, rotated
    rectangles, star polygons, L shapes and circles) in a square of ``side`` metres, about
    10,000 edges for the default 2,400: for measuring what a world's size costs."""
    return random_world(
        seed,
        n_obstacles,
        bounds=(0.0, 0.0, side, side),
        kinds=KINDS,
        size=(0.4, 1.6),
        max_tries=100 * n_obstacles,
        name=f"large_{seed}",
    )


def _rounded(points):
    # Six decimals (a micrometre) keeps the files readable and the round trip exact.
    return [(round(float(x), 6), round(float(y), 6)) for x, y in points]


def cluttered(seed: int = CLUTTERED_SEED) -> World:
    """The ``cluttered`` benchmark world: 20 seeded boxes (80 edges) in a 10 m square."""
    w = random_world(seed, 20, kinds=("box",), name="cluttered")
    return w.replace(
        description=(
            "Twenty seeded random boxes (80 edges) between opposite corners: the "
            f"fixed benchmark world (worlds.generate.cluttered(seed={seed}))."
        ),
        expect="benchmark",
    )
