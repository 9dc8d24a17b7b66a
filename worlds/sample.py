"""Free points of a world: where a robot can start or aim, drawn from a seeded generator.

One function serves every caller that needs random free configurations: the CLI's starts,
the env's random starts and goals, the tests. Distances are shapely's (exact, float64).
"""

from __future__ import annotations

import numpy as np
import shapely

from potnav.worlds.checks import ParameterError, finite, integer, positive
from potnav.worlds.model import World

__all__ = ["clearances", "clear_of_obstacles", "inside_walls", "sample_free"]


def clearances(world: World, points) -> np.ndarray:
    """The clearance ``[N]`` of the robot at each of ``points`` ``[N, 2]``: the distance
    from its centre to the nearest obstacle or wall minus its radius, metres, where a point
    inside an obstacle or outside the bounds counts as 0 distance (so its clearance is at
    most ``-robot_radius``)."""
    q = np.asarray(points, float).reshape(-1, 2)
    if world.workspace is not None:
        (cx, cy), r0 = world.workspace.center, world.workspace.radius
        d = np.maximum(r0 - np.hypot(q[:, 0] - cx, q[:, 1] - cy), 0.0)
    else:
        xmin, ymin, xmax, ymax = world.bounds
        d = np.maximum(
            np.minimum.reduce([q[:, 0] - xmin, xmax - q[:, 0], q[:, 1] - ymin, ymax - q[:, 1]]), 0.0
        )
    if world.obstacles:
        # GEOS can leave a floating-point flag set that NumPy's ufunc machinery then reports
        # as a warning of shapely's call (shapely/shapely#1709, #1552): not an error here.
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            geoms = shapely.points(q)
        for o in world.obstacles:
            if o.is_circle:
                (cx, cy), r = o.shape.center, o.shape.radius
                do = np.maximum(np.hypot(q[:, 0] - cx, q[:, 1] - cy) - r, 0.0)
            else:
                with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                    do = shapely.distance(o.shape, geoms)
            d = np.minimum(d, do)
    return d - world.robot_radius


def clear_of_obstacles(geoms, world: World, r: float) -> np.ndarray:
    """``[m]``: whether each shapely geometry (a segment, a triangle, a box swept by the
    robot) stays more than ``r`` from every obstacle: the clearance of a geometry, for the
    layers that load no JAX (the timing's checks)."""
    free = np.ones(len(geoms), bool)
    for o in world.obstacles:
        if o.is_circle:
            free &= shapely.distance(shapely.Point(o.shape.center), geoms) - o.shape.radius > r
        else:
            free &= ~shapely.intersects(o.shape, geoms) & (shapely.distance(o.shape, geoms) > r)
    return free


def inside_walls(pts, world: World, r: float) -> np.ndarray:
    """``[m]``: whether each point is more than ``r`` inside the walls (box or disk)."""
    if world.workspace is not None:
        (cx, cy), r0 = world.workspace.center, world.workspace.radius
        return np.hypot(pts[:, 0] - cx, pts[:, 1] - cy) < r0 - r
    xmin, ymin, xmax, ymax = world.bounds
    return (
        np.min([pts[:, 0] - xmin, xmax - pts[:, 0], pts[:, 1] - ymin, ymax - pts[:, 1]], axis=0) > r
    )


def sample_free(
    world: World,
    n: int,
    rng: np.random.Generator,
    *,
    margin: float = 0.05,
    include_start: bool = False,
    radius: float | None = None,
    away_from=None,
    min_distance: float = 0.0,
    rounds: int = 1000,
) -> np.ndarray:
    """``n`` points ``[n, 2]`` where the robot is clear of everything by more than
    ``margin`` metres, drawn uniformly from ``rng``.

    Args:
      world: the world.
      n: how many points.
      rng: a NumPy generator (``np.random.default_rng(seed)``, or an env's ``np_random``).
      margin: the least clearance, metres (the robot's surface to the nearest obstacle or
        wall).
      include_start: the world's start is the first point (as given, unchecked).
      radius: draw within this many metres of the world's start (uniform over the disk)
        instead of over the bounds.
      away_from, min_distance: keep only points at least ``min_distance`` metres from the
        point ``away_from``.
      rounds: batches of ``max(64, 4 n)`` candidates to try before giving up.

    Raises:
      ParameterError: when fewer than ``n`` free points turn up (the world is too full, or
        the disk too small).
    """
    n = integer("sample_free", "n", n, 0)
    margin = positive("sample_free", "margin", margin, zero=True)
    if radius is not None:
        radius = positive("sample_free", "radius", radius)
    if away_from is not None:
        away_from = finite("sample_free", "away_from", away_from, array=True)
    xmin, ymin, xmax, ymax = world.bounds
    out = [np.asarray(world.start, float)] if include_start else []
    for _ in range(rounds):
        if len(out) >= n:
            break
        q = rng.uniform((xmin, ymin), (xmax, ymax), (max(64, 4 * n), 2))
        if radius is not None:
            a = rng.uniform(0, 2 * np.pi, len(q))
            q = np.asarray(world.start) + radius * np.sqrt(rng.uniform(0, 1, len(q)))[
                :, None
            ] * np.stack([np.cos(a), np.sin(a)], axis=1)
        inside = np.all((q > (xmin, ymin)) & (q < (xmax, ymax)), axis=1)
        ok = inside & (clearances(world, q) > margin)
        if away_from is not None:
            ok &= np.hypot(q[:, 0] - away_from[0], q[:, 1] - away_from[1]) >= min_distance
        out += list(q[ok][: n - len(out)])
    if len(out) < n:
        within = f" within {radius:g} m of the start" if radius is not None else ""
        raise ParameterError(
            f"sample_free: found only {len(out)} of {n} free points{within} in "
            f"world {world.name!r} (clearance over {margin:g} m)"
        )
    return np.array(out[:n]).reshape(n, 2)
