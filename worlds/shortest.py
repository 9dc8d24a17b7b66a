r"""Exact any-angle shortest paths for the disk robot: a visibility graph, bracketed.

The robot's centre moves in the free configuration space: the bounds shrunk by the robot
radius :math:`r`, less every obstacle grown by :math:`r` (its Minkowski sum with the disk).
A shortest path there is a chain of straight segments between start, goal and the reflex
corners of that space (Lozano-Pérez and Wesley 1979): the visibility graph. Grown
obstacles have round corners (and circles, and a disk workspace's wall, are round), which
polygons approximate with chords of angle at most :math:`\theta = \pi / (2 q)`
(``q = quad_segs``), so the length is **bracketed** by two graphs on two polygonal spaces.
In both, every straight edge is grown by exactly :math:`r`: only the round parts differ.

* the *outer* one circumscribes every round part: at each convex corner a fan of tangents
  to the corner's circle, from one edge's normal to the other's (so it reaches exactly
  :math:`r` along both, and never narrows a passage between straight edges), circles by
  circumscribed polygons, a disk wall by its inscribed one. The space lies inside the true
  one, so its shortest path (``length``, ``path``) is feasible and never shorter than the
  exact. A start or goal the robot fits at but that lies in the sliver between the two
  spaces (near a round part: up to :math:`(R + r)(1/\cos(\theta/2) - 1)` beside a circle
  of radius :math:`R`) is joined to the outer space's nearest point, where that segment is
  free (tested exactly);
* the *inner* one inscribes them (vertices on the true circles): the space contains the
  true one, so its shortest path (``lower``) is never longer.

The exact length lies in ``[lower, length]``; the gap is :math:`O(r \theta^2)` per unit of
the path's turning (a few parts in 10⁴ of a map's path at the default ``q = 16``). A pair in
sight of each other (the straight segment is free, tested exactly) gets that segment, and
``lower = length``. A pair that the inner space does not join is unreachable (nothing joins
it in the true one); one that the inner space joins but the outer does not passes a pinch
that the round parts' chords close (or open), and is tried again with chords a quarter the
angle (a sixteenth the gap), up to :data:`MAX_QUAD_SEGS`, while the bracket is wider than
:data:`PINCH_GAP` of its length. A point robot (:math:`r = 0`) grows
nothing: its path may pass where two obstacles touch at a corner, a pinch that no disk
passes.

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

__all__ = [
    "ShortestPath",
    "VisibilityGraph",
    "shortest_path",
    "QUAD_SEGS",
    "MAX_QUAD_SEGS",
    "MAX_CORNERS",
]

#: The chords per quarter circle of a grown corner.
QUAD_SEGS = 16
#: The finest chords a pinch is resolved with (per quarter circle).
MAX_QUAD_SEGS = 256
#: A bracket wider than this share of its length is a pinch's (the chords alone leave a
#: few parts in 10^4): it is resolved with finer chords.
PINCH_GAP = 0.01
#: The most corners of a free space whose visibility graph is built (it tests their pairs).
MAX_CORNERS = 12_000
#: Segments tested per vectorised shapely call.
_CHUNK = 1 << 16


class ShortestPath(NamedTuple):
    """The shortest path from ``start`` to ``goal``: its ``length`` (metres; feasible, and
    at least the exact), the ``path`` ``[K, 2]`` that has it, and ``lower``, a length the
    exact is at least (see the module docstring): the exact length lies in ``[lower,
    length]``. ``reachable`` is False (and both lengths inf, the path empty) only when no
    free path joins them: not even the space that contains the true one has one. A pinch
    that even :data:`MAX_QUAD_SEGS` chords per quarter circle cannot tell open from closed
    (within about ``5e-6`` of a round part's radius of closing) leaves the bracket wide:
    ``length`` is then the shortest path that avoids it (inf, with ``reachable`` True, if
    none does)."""

    length: float
    path: np.ndarray
    lower: float
    reachable: bool


def _regular(center, radius: float, quad_segs: int, outer: bool) -> Polygon:
    """The circle of ``radius`` about ``center`` as a regular polygon of ``4 quad_segs``
    sides: circumscribed (the circle inside it) when ``outer``, inscribed otherwise."""
    n = 4 * quad_segs
    a = (np.arange(n) + 0.5) * (2.0 * math.pi / n)
    rho = radius / math.cos(math.pi / n) if outer else radius
    return Polygon(np.column_stack([center[0] + rho * np.cos(a), center[1] + rho * np.sin(a)]))


def _grown_outer(poly: Polygon, r: float, theta: float) -> list:
    """``poly`` grown by ``r`` with its round corners circumscribed, as pieces to union:
    the polygon, each edge's rectangle (the edge moved out by exactly ``r``), and at each
    convex vertex the fan from the vertex to the tangents of its circle of radius ``r``
    between the normals of its two edges, every ``theta`` or less. A fan reaches exactly
    ``r`` along both edges' normals (it never narrows a passage between straight edges)
    and at most ``r / cos(theta / 2)`` elsewhere. Rectangles and fans meet at the very same
    points, so their union has no slivers of rounding."""
    pieces = [poly]
    # The obstacle on the left of every ring, and no edge of length 0 (a repeated vertex
    # would hide the corner it repeats: no normal, no fan).
    poly = orient(shapely.remove_repeated_points(poly), 1.0)
    for ring in [poly.exterior, *poly.interiors]:
        c = np.asarray(ring.coords)[:-1]
        nxt = np.roll(c, -1, axis=0)
        d = nxt - c  # edge k runs from c[k] to c[k + 1]
        phi = np.arctan2(-d[:, 0], d[:, 1])  # its outward normal: d turned right
        normal = np.column_stack([np.cos(phi), np.sin(phi)])
        start, end = c + r * normal, nxt + r * normal  # the edge moved out
        pieces.extend(shapely.polygons(np.stack([c, nxt, end, start], axis=1)))
        d_in = np.roll(d, 1, axis=0)
        cross = d_in[:, 0] * d[:, 1] - d_in[:, 1] * d[:, 0]
        phi_in, end_in = np.roll(phi, 1), np.roll(end, 1, axis=0)
        turn = np.mod(phi - phi_in, 2.0 * math.pi)
        for k in np.flatnonzero(cross > 0):
            m = max(1, math.ceil(turn[k] / theta - 1e-9))
            step = turn[k] / m
            mid = phi_in[k] + (np.arange(m) + 0.5) * step
            chain = c[k] + (r / math.cos(step / 2)) * np.column_stack([np.cos(mid), np.sin(mid)])
            pieces.append(Polygon(np.vstack([c[k], end_in[k], chain, start[k]])))
    return pieces


def _space(world: World, quad_segs: int, outer: bool):
    """The free configuration space of ``world``'s robot centre: every round part (a grown
    corner, a circle, a disk wall) circumscribed by its polygon when ``outer`` (the space
    inside the true one), inscribed otherwise (the space around it); straight edges are
    grown by exactly the robot radius in both."""
    r = float(world.robot_radius)
    theta = math.pi / (2 * quad_segs)
    if world.workspace is not None:
        disk = world.workspace
        walls = _regular(disk.center, disk.radius - r, quad_segs, not outer)
    else:
        xmin, ymin, xmax, ymax = world.bounds
        walls = box(xmin + r, ymin + r, xmax - r, ymax - r)
    grown = []
    for o in world.obstacles:
        shape = o.shape
        if o.is_circle:
            c = cast(Circle, shape)
            grown.append(_regular(c.center, c.radius + r, quad_segs, outer))
        elif r > 0:
            if outer:
                grown.extend(_grown_outer(cast(Polygon, shape), r, theta))
            else:  # GEOS's round joins put their vertices on the circles: inscribed
                grown.append(cast(Polygon, shape).buffer(r, quad_segs=quad_segs))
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

    def __init__(self, free):
        self.free = free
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
        self.scale = 1.0 + (
            float(np.max(np.abs(shapely.bounds(free)))) if not free.is_empty else 0.0
        )

    def nearest(self, q):
        """A point of the space (covered by it, as shapely decides) nearest ``q``: ``q``
        itself when it is in the space, else the nearest point of the space's boundary,
        moved into it by the least of a few rounding steps (the point shapely finds on the
        boundary may lie just outside by rounding, and no segment from it would then be
        covered); None if there is none."""
        if self.free.covers(Point(q)):
            return q
        if self.free.is_empty:
            return None
        near = np.asarray(shapely.shortest_line(Point(q), self.free).coords[-1])
        d = near - q
        length = float(np.hypot(d[0], d[1]))
        u = d / length if length > 0 else np.zeros(2)
        for k in range(24):
            p = near + (0.0 if k == 0 else 2.0**k * 1e-16 * self.scale) * u
            if self.free.covers(Point(p)):
                return p
        return None

    def search(self, s, g):
        """The shortest path from ``s`` to ``g`` (both in the space) through the corners:
        ``(length, path [K, 2])``, ``(inf, [])`` when none."""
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
        return _length(path), path


def _length(path) -> float:
    return float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1)))


class _Exact:
    """The robot's exact clearance along segments of ``world`` (shapely, float64): what
    decides whether a start or goal outside the outer space may be joined to it, and
    whether the straight segment between them is free."""

    def __init__(self, world: World):
        self.world, self.r = world, float(world.robot_radius)
        shapes = []
        for o in world.obstacles:
            if o.is_circle:
                c = cast(Circle, o.shape)
                shapes.append(Point(c.center).buffer(c.radius, quad_segs=1))  # its bounding box
            else:
                shapes.append(o.shape)
        self.shapes = shapes
        self.tree = shapely.STRtree(shapes)
        self.tol = 1e-12 * (1.0 + max(abs(float(v)) for v in world.bounds))

    def clear(self, a, b) -> bool:
        """Whether the robot fits everywhere along the segment ``a -> b`` (to rounding)."""
        r, tol, w = self.r, self.tol, self.world
        if w.workspace is not None:
            (cx, cy), R = w.workspace.center, w.workspace.radius
            if max(math.hypot(q[0] - cx, q[1] - cy) for q in (a, b)) > R - r + tol:
                return False
        else:
            xmin, ymin, xmax, ymax = w.bounds
            for q in (a, b):
                if min(q[0] - xmin, xmax - q[0], q[1] - ymin, ymax - q[1]) < r - tol:
                    return False
        seg = shapely.LineString([a, b]) if np.any(a != b) else Point(a)
        reach = r + tol
        near = self.tree.query(
            box(
                min(a[0], b[0]) - reach,
                min(a[1], b[1]) - reach,
                max(a[0], b[0]) + reach,
                max(a[1], b[1]) + reach,
            )
        )
        for i in near:
            o = w.obstacles[int(i)]
            if o.is_circle:
                c = cast(Circle, o.shape)
                d = seg.distance(Point(c.center)) - c.radius
            else:
                d = seg.distance(o.shape)
                # (a point robot may touch a wall, not pass through it)
                if d <= tol and r <= tol and shapely.relate_pattern(seg, o.shape, "T********"):
                    return False
            if d < r - tol:
                return False
        return True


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
        self.quad_segs = integer("VisibilityGraph", "quad_segs", quad_segs, 1, MAX_QUAD_SEGS)
        self._outer = _Graph(_space(self.world, self.quad_segs, True))
        self._inner = _Graph(_space(self.world, self.quad_segs, False))
        self._exact = _Exact(self.world)
        self._finer: dict[int, tuple[_Graph, _Graph] | None] = {}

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
        if self._exact.clear(s, g):  # in sight: the segment is the path, exactly
            d = math.dist(s, g)
            return ShortestPath(d, np.array([s, g]) if d > 0 else s[None], d, True)
        quad, outer, inner = self.quad_segs, self._outer, self._inner
        lower = self._lower(inner, s, g)
        if not np.isfinite(lower):  # not even the space round the true one joins them
            return ShortestPath(math.inf, np.zeros((0, 2)), math.inf, False)
        length, path = self._feasible(outer, s, g)
        while not (math.isfinite(length) and length - lower <= PINCH_GAP * length) and (
            quad < MAX_QUAD_SEGS
        ):
            # A pinch that the round parts' chords close in the outer space (or open in the
            # inner one): chords of a quarter the angle narrow the gap sixteenfold.
            quad = min(4 * quad, MAX_QUAD_SEGS)
            finer = self._finer_graphs(quad)
            if finer is None:  # too many corners at this resolution
                break
            outer, inner = finer
            lower = max(lower, self._lower(inner, s, g))
            if not np.isfinite(lower):
                return ShortestPath(math.inf, np.zeros((0, 2)), math.inf, False)
            finer_length, finer_path = self._feasible(outer, s, g)
            if finer_length < length:
                length, path = finer_length, finer_path
        return ShortestPath(length, path, min(lower, length), True)

    @staticmethod
    def _lower(inner: _Graph, s, g) -> float:
        """The length of ``inner`` (an inner space's graph), less the distances its ends
        moved to be covered by that space (by rounding only: it holds every free point)."""
        a, b = inner.nearest(s), inner.nearest(g)
        if a is None or b is None:
            return math.inf
        length, _ = inner.search(a, b)
        return max(0.0, length - math.dist(a, s) - math.dist(b, g))

    def _feasible(self, graph: _Graph, s, g):
        """The shortest path of ``graph`` (an outer space) from ``s`` to ``g``: each end
        that lies outside the space (in the sliver between it and the true one: the robot
        fits there) is joined to the space's nearest point, where the joining segment is
        free (exact); ``(inf, [])`` otherwise."""
        a, b = graph.nearest(s), graph.nearest(g)
        if a is None or b is None or not self._exact.clear(s, a) or not self._exact.clear(b, g):
            return math.inf, np.zeros((0, 2))
        length, path = graph.search(a, b)
        if not np.isfinite(length):
            return length, path
        path = np.vstack([s[None], path, g[None]])
        path = path[np.r_[True, np.any(np.diff(path, axis=0) != 0, axis=1)]]
        return _length(path), path

    def _finer_graphs(self, quad_segs: int):
        """The outer and inner graphs at ``quad_segs`` (built once), or None when either
        has too many corners."""
        if quad_segs not in self._finer:
            try:
                self._finer[quad_segs] = (
                    _Graph(_space(self.world, quad_segs, True)),
                    _Graph(_space(self.world, quad_segs, False)),
                )
            except ParameterError:
                self._finer[quad_segs] = None
        return self._finer[quad_segs]


def shortest_path(world, start=None, goal=None, *, quad_segs: int = QUAD_SEGS) -> ShortestPath:
    """The exact any-angle shortest path of ``world``'s disk robot from ``start`` to
    ``goal`` (default the world's), bracketed (see the module docstring).

    >>> from potnav import worlds
    >>> round(worlds.shortest_path("open").length, 6)  # a straight line across
    9.899495
    """
    return VisibilityGraph(world, quad_segs=quad_segs).shortest_path(start, goal)
