r"""Exact any-angle shortest paths for the disk robot: a visibility graph, bracketed.

The robot's centre moves in the free configuration space: the bounds shrunk by the robot
radius :math:`r`, less every obstacle grown by :math:`r` (its Minkowski sum with the disk).
A shortest path there is a chain of straight segments between start, goal and the reflex
corners of that space (Lozano-Pérez and Wesley 1979): the visibility graph. Grown
obstacles have round corners, which shapely's buffers approximate by polygons, so the
length is **bracketed** by two graphs on two polygonal spaces:

* the *outer* one grows every obstacle by :math:`r / \cos(3\theta / 4)`, with chords of
  angle about :math:`\theta = \pi / (2 q)` (``q = quad_segs``; GEOS rounds a corner's
  chords to a whole number, so one spans at most :math:`1.5\theta`): each chord stays at
  least :math:`r` from the obstacle, so the space lies inside the true one and its shortest
  path (``length``, ``path``) is feasible and never shorter than the exact. A start or
  goal the robot fits at but that lies in the sliver between the two (within
  :math:`r (1/\cos(3\theta/4) - 1)`, 0.2% of the radius, of a wall) is joined to the outer
  space's nearest point;
* the *inner* one grows them by :math:`r` exactly, with its vertices on the true circles:
  the space contains the true one, so its shortest path (``lower``) is never longer.

The exact length lies in ``[lower, length]``; the gap is :math:`O(r \theta^2)` per unit of
the path's turning (a few parts in 10⁴ of a map's path at the default ``q = 16``). A disk
workspace's wall is bracketed the same way (its circle shrunk by :math:`r`, inscribed
outside and circumscribed inside). Circles are disks of the same polygons. A point robot
(:math:`r = 0`) grows nothing: its path may pass where two obstacles touch at a corner,
a pinch that no disk passes.

Which pairs of corners see each other: only a segment tangent at both ends can be part of
a shortest path (a taut string does not cut into a corner), so candidate pairs are first
filtered by that (vectorised), and the rest are tested exactly with shapely (the segment
is covered by the free space, its boundary included). The search is SciPy's Dijkstra
(``scipy.sparse.csgraph``). :class:`VisibilityGraph` builds the corner graph of a world
once and answers many queries (each adds its start and goal).
"""

from __future__ import annotations

import math
from typing import NamedTuple, cast

import numpy as np
import scipy.sparse
import scipy.sparse.csgraph
import shapely
from shapely.geometry import Point, Polygon, box
from shapely.geometry.polygon import orient

from potnav.worlds.checks import ParameterError, fail, integer
from potnav.worlds.model import Circle, World
from potnav.worlds.sources import resolve

__all__ = ["ShortestPath", "VisibilityGraph", "shortest_path", "QUAD_SEGS", "MAX_CORNERS"]

#: The chords per quarter circle of a grown corner.
QUAD_SEGS = 16
#: The most corners of a free space whose visibility graph is built (it tests their pairs).
MAX_CORNERS = 12_000
#: Segments tested per vectorised shapely call.
_CHUNK = 1 << 16


class ShortestPath(NamedTuple):
    """The shortest path from ``start`` to ``goal``: its ``length`` (metres; feasible, and
    at least the exact), the ``path`` ``[K, 2]`` that has it, and ``lower``, a length the
    exact is at least (see the module docstring). ``reachable`` is False (and the lengths
    inf, the path empty) when no free path joins them."""

    length: float
    path: np.ndarray
    lower: float
    reachable: bool


def _space(world: World, quad_segs: int, outer: bool):
    """The free configuration space of ``world``'s robot centre: every round part (a grown
    corner, a circle, a disk wall) circumscribed by its polygon when ``outer`` (the space
    inside the true one), inscribed otherwise (the space around it)."""
    r = float(world.robot_radius)
    theta = math.pi / (2 * quad_segs)
    # A circle of radius rho lies inside the polygon of radius rho * out: GEOS rounds a
    # corner's chords to a whole number, so one may span up to 1.5 theta.
    out = 1.0 / math.cos(0.75 * theta)
    if world.workspace is not None:
        (cx, cy), R = world.workspace.center, world.workspace.radius
        walls = Point(cx, cy).buffer((R - r) * (1.0 if outer else out), quad_segs=quad_segs)
    else:
        xmin, ymin, xmax, ymax = world.bounds
        walls = box(xmin + r, ymin + r, xmax - r, ymax - r)
    scale = out if outer else 1.0
    grown = []
    for o in world.obstacles:
        shape = o.shape
        if o.is_circle:
            c = cast(Circle, shape)
            rho = (c.radius + r) * scale
            grown.append(Point(c.center).buffer(rho, quad_segs=quad_segs))
        elif r > 0:
            grown.append(cast(Polygon, shape).buffer(r * scale, quad_segs=quad_segs))
        else:
            grown.append(shape)
    return walls.difference(shapely.union_all(grown)) if grown else walls


def _corners(free):
    """The reflex corners of ``free`` (its boundary turns away from the free side there)
    and, for each, its two neighbours along the boundary: ``(xy, prev, next)``."""
    xy, prev, nxt = [], [], []
    for part in shapely.get_parts(free):
        part = orient(part, 1.0)  # free space on the left of every ring
        for ring in [part.exterior, *part.interiors]:
            c = np.asarray(ring.coords)[:-1]
            if len(c) < 3:
                continue
            p, n = np.roll(c, 1, axis=0), np.roll(c, -1, axis=0)
            turn = (c[:, 0] - p[:, 0]) * (n[:, 1] - c[:, 1]) - (c[:, 1] - p[:, 1]) * (
                n[:, 0] - c[:, 0]
            )
            reflex = turn < 0
            xy.append(c[reflex])
            prev.append(p[reflex])
            nxt.append(n[reflex])
    if not xy:
        return np.zeros((0, 2)), np.zeros((0, 2)), np.zeros((0, 2))
    return np.concatenate(xy), np.concatenate(prev), np.concatenate(nxt)


def _tangent(u, pu, nu, v):
    """Whether the line from corner ``u`` (neighbours ``pu``, ``nu``) towards ``v`` leaves
    both neighbours on one side: it does not cut into the corner."""
    d = v - u
    a = d[..., 0] * (pu[..., 1] - u[..., 1]) - d[..., 1] * (pu[..., 0] - u[..., 0])
    b = d[..., 0] * (nu[..., 1] - u[..., 1]) - d[..., 1] * (nu[..., 0] - u[..., 0])
    return a * b >= -1e-12 * (a * a + b * b)


def _tangents(xy, prev, nxt) -> np.ndarray:
    """``[n, n]`` bool: the segment between corners ``i`` and ``j`` is tangent at both
    ends (:func:`_tangent`), computed in blocks of rows."""
    n = len(xy)
    out = np.zeros((n, n), bool)
    for lo in range(0, n, 1024):
        u = xy[lo : lo + 1024, None, :]
        d = xy[None, :, :] - u
        a = d[..., 0] * (prev[lo : lo + 1024, None, 1] - u[..., 1]) - d[..., 1] * (
            prev[lo : lo + 1024, None, 0] - u[..., 0]
        )
        b = d[..., 0] * (nxt[lo : lo + 1024, None, 1] - u[..., 1]) - d[..., 1] * (
            nxt[lo : lo + 1024, None, 0] - u[..., 0]
        )
        out[lo : lo + 1024] = a * b >= -1e-12 * (a * a + b * b)
    return out & out.T


def _visible(free, a, b):
    """Whether each segment from ``a[i]`` to ``b[i]`` lies in ``free`` (boundary included)."""
    out = np.zeros(len(a), bool)
    for lo in range(0, len(a), _CHUNK):
        seg = np.stack([a[lo : lo + _CHUNK], b[lo : lo + _CHUNK]], axis=1)
        out[lo : lo + _CHUNK] = shapely.covers(free, shapely.linestrings(seg))
    return out


class _Graph:
    """The corner graph of one free space."""

    def __init__(self, free, sliver=0.0):
        self.free, self.sliver = free, sliver
        shapely.prepare(free)
        self.xy, self.prev, self.next = _corners(free)
        if len(self.xy) > MAX_CORNERS:
            raise ParameterError(
                f"shortest_path: the free space has {len(self.xy)} corners, at most "
                f"{MAX_CORNERS} (the visibility graph tests pairs of corners: a MovingAI map "
                "of about 40 x 40 cells of random blocks; fewer quad_segs give fewer)"
            )
        I, J = np.nonzero(np.triu(_tangents(self.xy, self.prev, self.next), 1))
        seen = _visible(free, self.xy[I], self.xy[J])
        self.rows, self.cols = I[seen], J[seen]
        self.weights = np.linalg.norm(self.xy[self.rows] - self.xy[self.cols], axis=1)

    def query(self, start, goal):
        s0, g0 = np.asarray(start, float), np.asarray(goal, float)
        # A point in the sliver between the outer space and the true one (the robot fits
        # there) is joined to the outer space's nearest point.
        s, g = (self._into(q) for q in (s0, g0))
        if s is None or g is None:
            return math.inf, np.zeros((0, 2))
        length, path = self._search(s, g)
        if not np.isfinite(length):
            return length, path
        path = np.vstack([s0[None], path, g0[None]])
        path = path[np.r_[True, np.any(np.diff(path, axis=0) != 0, axis=1)]]
        return float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1))), path

    def _into(self, q):
        if self.free.covers(Point(q)):
            return q
        if self.free.is_empty:
            return None
        near = np.asarray(shapely.shortest_line(Point(q), self.free).coords[-1])
        return near if np.linalg.norm(near - q) <= self.sliver else None

    def _search(self, s, g):
        n = len(self.xy)
        rows, cols, wts = [self.rows], [self.cols], [self.weights]
        for k, q in ((n, s), (n + 1, g)):
            if n:
                ok = _tangent(self.xy, self.prev, self.next, np.broadcast_to(q, self.xy.shape))
                j = np.flatnonzero(ok)
                j = j[_visible(self.free, np.broadcast_to(q, (len(j), 2)), self.xy[j])]
                rows.append(np.full(len(j), k))
                cols.append(j)
                wts.append(np.linalg.norm(self.xy[j] - q, axis=1))
        if _visible(self.free, s[None], g[None])[0]:
            rows.append(np.array([n]))
            cols.append(np.array([n + 1]))
            wts.append(np.array([max(float(np.linalg.norm(g - s)), 1e-300)]))
        graph = scipy.sparse.csr_matrix(
            (np.concatenate(wts), (np.concatenate(rows), np.concatenate(cols))),
            shape=(n + 2, n + 2),
        )
        dist, pred = scipy.sparse.csgraph.dijkstra(
            graph, directed=False, indices=n, return_predecessors=True
        )
        if not np.isfinite(dist[n + 1]):
            return math.inf, np.zeros((0, 2))
        nodes = np.vstack([self.xy, s, g])
        chain = [n + 1]
        while chain[-1] != n:
            chain.append(int(pred[chain[-1]]))
        path = nodes[chain[::-1]]
        path[0], path[-1] = s, g
        return float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1))), path


class VisibilityGraph:
    """The bracketing corner graphs of ``world`` (see the module docstring), built once;
    :meth:`shortest_path` answers a query from start to goal.

    >>> from potnav import worlds
    >>> g = worlds.VisibilityGraph("open")
    >>> round(g.shortest_path((1.0, 1.0), (4.0, 5.0)).length, 9)
    5.0
    """

    def __init__(self, world, *, quad_segs: int = QUAD_SEGS):
        self.world = resolve(world)
        self.quad_segs = integer("VisibilityGraph", "quad_segs", quad_segs, 1, 1024)
        theta = math.pi / (2 * self.quad_segs)
        sliver = 2.0 * self.world.robot_radius * (1.0 / math.cos(0.75 * theta) - 1.0) + 1e-9
        self._outer = _Graph(_space(self.world, self.quad_segs, True), sliver)
        self._inner = _Graph(_space(self.world, self.quad_segs, False))

    @property
    def free(self) -> Polygon:
        """The (outer) free configuration space: where the robot's centre may go."""
        return self._outer.free

    @property
    def n_corners(self) -> int:
        return len(self._outer.xy)

    def shortest_path(self, start=None, goal=None) -> ShortestPath:
        """The shortest path from ``start`` to ``goal`` (default the world's); a start or
        goal outside the free space is refused."""
        s = np.asarray(self.world.start if start is None else start, float)
        g = np.asarray(self.world.goal if goal is None else goal, float)
        for label, q in (("start", s), ("goal", g)):
            if q.shape != (2,) or not np.all(np.isfinite(q)):
                fail("shortest_path", label, "a finite point (x, y)", q)
            if self.world.signed_distance(q) - self.world.robot_radius < 0:
                fail(
                    "shortest_path",
                    label,
                    "a point where the robot is clear of every obstacle and wall",
                    q,
                )
        length, path = self._outer.query(s, g)
        lower, _ = self._inner.query(s, g)
        if not np.isfinite(length) and np.isfinite(lower):
            lower = math.inf  # not connected by a feasible path at this tolerance
        return ShortestPath(length, path, min(lower, length), bool(np.isfinite(length)))


def shortest_path(world, start=None, goal=None, *, quad_segs: int = QUAD_SEGS) -> ShortestPath:
    """The exact any-angle shortest path of ``world``'s disk robot from ``start`` to
    ``goal`` (default the world's), bracketed (see the module docstring).

    >>> from potnav import worlds
    >>> round(worlds.shortest_path("open").length, 6)  # a straight line across
    9.899495
    """
    return VisibilityGraph(world, quad_segs=quad_segs).shortest_path(start, goal)
