"""Exact signed distances from points to polygons, circles and the bounds wall, and the
one clearance: the signed distance minus the robot's radius.

Points come as two coordinate arrays ``qx``, ``qy`` of any common shape ``B`` (the batch
lives in the arrays' last axes, where XLA vectorises it); a polygon distance is
``[P, *B]``, a circle distance ``[C, *B]``, the wall distance ``[*B]``. Distances are in
metres, positive in free space and negative inside an obstacle (or outside the bounds).

The polygon distance has a hand-written derivative (``jax.custom_jvp``): the gradient of a
signed distance is the unit vector from the nearest boundary point, so reverse mode never
walks back through the per-edge arithmetic. The derivative is taken with respect to the
point; the world's geometry is data here (its tangents are not propagated).

The clearance is written once, here, for points (:func:`clearance`) and for straight moves
(:func:`segment_clearance`, :func:`segment_obstacle_clearance`); every layer that asks how
far the robot is from touching something calls these. They take the points first and the
world last, and are traced (call them inside your own ``jit``); the ``*_jit`` twins are
the same functions jitted, for callers on the host (a grid's nodes, a sampling planner's
states). (The NumPy side, for the layers that load no JAX, is
:func:`worlds.clearances` and :func:`worlds.clear_of_obstacles`.)
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from potnav.fields.compiled import PAD_DISTANCE, CompiledWorld
from potnav.fields.forms import safe_norm
from potnav.fields.near import cell_of, gather, refine

__all__ = [
    "obstacle_sum",
    "polygon_distance",
    "circle_distance",
    "wall_distance",
    "disk_distance",
    "workspace_distance",
    "wall_clearances",
    "obstacle_distances",
    "expand",
    "signed_distance",
    "segment_polygon_distance",
    "segment_circle_distance",
    "segment_obstacle_distance",
    "clearance",
    "segment_clearance",
    "segment_obstacle_clearance",
    "clearance_jit",
    "segment_clearance_jit",
    "listed_polygon_distance",
    "listed_circle_distance",
    "near_distances",
    "Nearest",
    "nearest_polygons",
    "polygon_distance_from",
    "bounded_clearance",
    "near_clearance",
    "near_segment_obstacle_clearance",
    "capsule_offset",
    "capsule_distances",
    "ray_cast",
]


def expand(x, batch_ndim):
    """``x`` ``[K]`` as ``[K, 1, ...]`` with ``batch_ndim`` trailing axes, to meet a batch."""
    return x.reshape(x.shape + (1,) * batch_ndim)


#: Obstacle sums of at most this many terms are unrolled; longer ones run as a ``fori_loop``
#: (the same order of additions, so the same result).
UNROLL_TERMS = 64


def obstacle_sum(x, loop: bool = False):
    """The sum of ``x`` ``[K, *B]`` over its leading (obstacle) axis, term by term in the
    obstacles' order: the same bits for a point whatever else is evaluated with it.
    (``jnp.sum`` leaves the order of a reduction to XLA, which on a CPU picks it by the
    batch's width: a point's potential would then change in its last bit with the number
    of points evaluated beside it.) ``loop``: always the ``fori_loop``, whose terms are
    computed once (unrolled, XLA recomputes a gathered ``x`` for every term it slices)."""
    K = x.shape[0]
    if K == 0:
        return jnp.zeros(x.shape[1:], x.dtype)
    if K <= UNROLL_TERMS and not loop:
        total = x[0]
        for i in range(1, K):
            total = total + x[i]
        return total
    return jax.lax.fori_loop(1, K, lambda i, total: total + x[i], x[0])


#: Polygons with at most this many edges (after padding) have their edge loop unrolled;
#: longer ones run it as a ``fori_loop`` (same result, smaller program).
UNROLL_EDGES = 16


def _with_far(edge_a, edge_b, idx):
    """The edge arrays, with one far polygon appended when ``idx`` lists polygons (its
    index ``P`` stands for none: see :mod:`fields.near`)."""
    if idx is None:
        return edge_a, edge_b
    far = jnp.full((1,) + edge_a.shape[1:], PAD_DISTANCE, edge_a.dtype)
    return jnp.concatenate([edge_a, far]), jnp.concatenate([edge_b, far])


def _column(idx, nb):
    """Edge ``m`` of per-edge arrays ``[P, M]``, to meet a batch of ``nb`` axes: every
    polygon's (``[P, 1, ...]``), or, with lists ``idx`` ``[L, *B]``, each point's listed
    polygons' (``[L, *B]``, gathered)."""
    if idx is None:
        return lambda v, m: expand(v[..., m], nb)
    return lambda v, m: v[:, m][idx]


def _nearest(qx, qy, edge_a, edge_b, idx=None):
    """Per polygon (``[P, *B]`` each, or ``[L, *B]`` for the polygons ``idx`` lists): the
    squared distance to the boundary, the offset ``(ox, oy)`` from the nearest boundary
    point to q, and whether q is inside (crossing-number parity over all rings, so holes
    count). Every polygon's by one reduction over the edges (:func:`_reduced_nearest`),
    listed ones by a visit of the edges (:func:`_visited_nearest`): the same numbers."""
    if idx is None:
        return _reduced_nearest(qx, qy, edge_a, edge_b)
    return _visited_nearest(qx, qy, edge_a, edge_b, idx)


@jax.custom_jvp
def _reduced_nearest(qx, qy, edge_a, edge_b):
    """:func:`_nearest` to every polygon by one variadic reduction over the edges
    (:func:`_nearest_edge`), whose four results come out of one loop. (XLA:CPU makes no
    multi-output fusions: the four as the outputs of an elementwise chain over the edges
    were each a fusion of its own that ran the whole chain again, and so did each obstacle
    term sliced from them.) Its operands ``[M, P, *B]`` are computed inside that loop,
    never materialised. Differentiated (which only a second derivative of a distance does),
    it is :func:`_visited_nearest`'s: JAX has no derivative of a general reduction."""
    nb = qx.ndim
    ax, ay = edge_a[..., 0], edge_a[..., 1]
    bx, by = edge_b[..., 0], edge_b[..., 1]
    dx, dy = bx - ax, by - ay
    # Padding edges are degenerate (|d|² = 0): t = 0, their nearest point is a vertex.
    inv = _inv_len2(dx, dy)
    M = ax.shape[-1]
    # Edges first: [M, P, 1, ...] against the batch.
    lead = lambda v: jnp.moveaxis(v, -1, 0).reshape((M,) + v.shape[:-1] + (1,) * nb)  # noqa: E731
    eax, eay, edx, edy, einv, eby = (lead(v) for v in (ax, ay, dx, dy, inv, by))
    d2, rx, ry, hit = _edge_offset(qx, qy, eax, eay, edx, edy, einv, eby)
    shape = d2.shape
    m = jax.lax.broadcasted_iota(jnp.int32, shape, 0)
    rx, ry, hit = (jnp.broadcast_to(v, shape) for v in (rx, ry, hit))
    zero = jnp.zeros((), d2.dtype)
    init = (jnp.asarray(jnp.inf, d2.dtype), jnp.int32(M), zero, zero, jnp.asarray(False))
    best, _, ox, oy, inside = jax.lax.reduce((d2, m, rx, ry, hit), init, _nearest_edge, (0,))
    return best, ox, oy, inside


@_reduced_nearest.defjvp
def _reduced_nearest_jvp(primals, tangents):
    return jax.jvp(_visited_nearest, primals, tangents)


def _nearest_edge(a, b):
    """The reduction of :func:`_reduced_nearest`: of two edges' ``(d², index, ox, oy,
    hit)``, the nearer (ties: the lower index, the first edge, whatever the order of
    reduction, as :func:`_visited_nearest` keeps the first), and the crossings' parity."""
    (da, ma, xa, ya, ha), (db, mb, xb, yb, hb) = a, b
    first = (da < db) | ((da == db) & (ma < mb))
    pick = lambda u, v: jnp.where(first, u, v)  # noqa: E731
    return pick(da, db), pick(ma, mb), pick(xa, xb), pick(ya, yb), ha != hb


def _edge_offset(qx, qy, ax, ay, dx, dy, inv, by):
    """Of an edge from ``(ax, ay)`` along ``(dx, dy)`` (``inv`` = 1/|d|², or 0 for a
    degenerate padding edge) to ``(ax + dx, by)``: the squared distance from q, the offset
    from its nearest point to q, and whether a ray from q towards +x crosses it."""
    px, py = qx - ax, qy - ay
    t = jnp.clip((px * dx + py * dy) * inv, 0.0, 1.0)
    rx, ry = px - t * dx, py - t * dy
    # The ray crosses the edge if the edge straddles y = qy and the crossing lies right of
    # q: (x_cross - qx) has the sign of cross / dy.
    straddle = (ay > qy) != (by > qy)
    hit = straddle & (((dx * py - dy * px) > 0) == (dy > 0))
    return rx * rx + ry * ry, rx, ry, hit


def _visited_nearest(qx, qy, edge_a, edge_b, idx=None):
    """:func:`_nearest` by a visit of the edges, one at a time, with running accumulators:
    nothing of shape ``[P, M, *B]`` is ever materialised. With lists ``idx``, each edge's
    four coordinates are gathered and the rest computed in place by the same arithmetic
    (a gather costs more than a division; :func:`_reduced_nearest`'s reduction over
    gathered ``[M, L, *B]`` operands measured 2.6 times slower on ``large_world``)."""
    nb = qx.ndim
    edge_a, edge_b = _with_far(edge_a, edge_b, idx)
    col = _column(idx, nb)
    ax, ay = edge_a[..., 0], edge_a[..., 1]
    bx, by = edge_b[..., 0], edge_b[..., 1]
    dx, dy = bx - ax, by - ay
    numbers = (ax, ay, dx, dy, _inv_len2(dx, dy), by)

    def edge(m):
        if idx is None:
            return _edge_offset(qx, qy, *(col(v, m) for v in numbers))
        eax, eay, ebx, eby = (col(v, m) for v in (ax, ay, bx, by))
        edx, edy = ebx - eax, eby - eay
        return _edge_offset(qx, qy, eax, eay, edx, edy, _inv_len2(edx, edy), eby)

    def step(m, carry):
        best, ox, oy, inside = carry
        d2, rx, ry, hit = edge(m)
        closer = d2 < best  # ties keep the first: in a vertex region they share the offset
        return (
            jnp.where(closer, d2, best),
            jnp.where(closer, rx, ox),
            jnp.where(closer, ry, oy),
            inside != hit,
        )

    n_edges = edge_a.shape[-2]
    carry = edge(0)
    if n_edges <= UNROLL_EDGES:
        for m in range(1, n_edges):
            carry = step(m, carry)
    else:
        carry = jax.lax.fori_loop(1, n_edges, step, carry, unroll=8)
    return carry


@jax.custom_jvp
def polygon_distance(qx, qy, edge_a, edge_b):
    """Signed distance from points ``(qx, qy)`` (shape B) to each polygon: ``[P, *B]``."""
    d2min, _, _, inside = _nearest(qx, qy, edge_a, edge_b)
    d = jnp.sqrt(d2min)
    return jnp.where(inside, -d, d)


@jax.custom_jvp
def listed_polygon_distance(qx, qy, edge_a, edge_b, idx):
    """:func:`polygon_distance` to the polygons ``idx`` ``[L, *B]`` lists for each point
    (a near-obstacle grid's lists; index ``P``: none, far away): ``[L, *B]``."""
    d2min, _, _, inside = _nearest(qx, qy, edge_a, edge_b, idx)
    d = jnp.sqrt(d2min)
    return jnp.where(inside, -d, d)


@polygon_distance.defjvp
def _polygon_distance_jvp(primals, tangents):
    return _signed_distance_jvp(primals, tangents)


@listed_polygon_distance.defjvp
def _listed_polygon_distance_jvp(primals, tangents):
    return _signed_distance_jvp(primals, tangents)


def _signed_distance_jvp(primals, tangents):
    qx, qy, edge_a, edge_b = primals[:4]
    idx = primals[4] if len(primals) > 4 else None
    return _signed_and_tangent(*_nearest(qx, qy, edge_a, edge_b, idx), tangents[0], tangents[1])


def _signed_and_tangent(d2min, ox, oy, inside, tqx, tqy):
    """The signed distance from the nearest-edge numbers, and its derivative along
    ``(tqx, tqy)``."""
    # Double where: sqrt has an infinite derivative at 0 (a point on the boundary).
    pos = d2min > 0
    d = jnp.where(pos, jnp.sqrt(jnp.where(pos, d2min, 1.0)), 0.0)
    inv_d = jnp.where(pos, 1.0 / jnp.where(pos, d, 1.0), 0.0)
    # The gradient of a signed distance: the unit vector from the nearest boundary point.
    sign = jnp.where(inside, -1.0, 1.0)
    nx, ny = sign * ox * inv_d, sign * oy * inv_d
    return jnp.where(inside, -d, d), nx * tqx + ny * tqy


class Nearest(NamedTuple):
    """Each point's nearest-edge numbers per polygon (:func:`nearest_polygons`), computed
    once for a value and the derivatives along both axes (:func:`polygon_distance_from`).
    """

    d2: Any  # [P, *B] squared distance to the boundary
    ox: Any  # ... the offset from the nearest boundary point
    oy: Any
    inside: Any  # ... whether the point is inside


def nearest_polygons(qx, qy, world: CompiledWorld) -> Nearest:
    """The nearest-edge numbers of every polygon at ``(qx, qy)``.

    Forward-mode differentiation evaluates a function once per tangent: with two (the
    gradient's axes), a distance computed inside the function runs twice (XLA:CPU does not
    merge the two reductions). Computed once here, outside, and passed in
    (:func:`polygon_distance_from`), it runs once."""
    return Nearest(*_nearest(qx, qy, world.edge_a, world.edge_b))


@jax.custom_jvp
def polygon_distance_from(qx, qy, d2, ox, oy, inside):
    """:func:`polygon_distance` at ``(qx, qy)`` from the nearest-edge numbers computed
    there (:func:`nearest_polygons`): the same value, and
    the same derivative in ``q``. The numbers are functions of ``q`` that the derivative
    already accounts for: their own tangents are not added (differentiated again, the
    derivative's dependence on them is)."""
    d = jnp.sqrt(d2)
    return jnp.where(inside, -d, d)


@polygon_distance_from.defjvp
def _polygon_distance_from_jvp(primals, tangents):
    _, _, d2, ox, oy, inside = primals
    return _signed_and_tangent(d2, ox, oy, inside, tangents[0], tangents[1])


def circle_distance(qx, qy, center, radius):
    """Signed distance to each circle: ``[C, *B]``."""
    nb = qx.ndim
    cx, cy = expand(center[..., 0], nb), expand(center[..., 1], nb)
    return safe_norm(qx - cx, qy - cy, jnp) - expand(radius, nb)


def _listed_circles(center, radius, idx):
    """The circles ``idx`` ``[Lc, *B]`` lists (index ``C``: none, far away): centres
    ``(cx, cy)`` and radii, ``[Lc, *B]`` each."""
    far = jnp.full((1, 2), PAD_DISTANCE, center.dtype)
    center = jnp.concatenate([center, far])
    radius = jnp.concatenate([radius, jnp.ones((1,), radius.dtype)])
    return center[:, 0][idx], center[:, 1][idx], radius[idx]


def listed_circle_distance(qx, qy, center, radius, idx):
    """:func:`circle_distance` to the circles ``idx`` ``[Lc, *B]`` lists: ``[Lc, *B]``."""
    cx, cy, r = _listed_circles(center, radius, idx)
    return safe_norm(qx - cx, qy - cy, jnp) - r


def wall_distance(qx, qy, bounds):
    """Signed distance to the bounds wall: positive inside the box, negative outside."""
    xmin, ymin, xmax, ymax = bounds[0], bounds[1], bounds[2], bounds[3]
    hx, hy = 0.5 * (xmax - xmin), 0.5 * (ymax - ymin)
    ux = jnp.abs(qx - 0.5 * (xmin + xmax)) - hx
    uy = jnp.abs(qy - 0.5 * (ymin + ymax)) - hy
    outside = safe_norm(jnp.maximum(ux, 0.0), jnp.maximum(uy, 0.0), jnp)
    return -(outside + jnp.minimum(jnp.maximum(ux, uy), 0.0))


def disk_distance(qx, qy, disk):
    """Signed distance to the circle of a disk workspace ``disk`` = (cx, cy, R): positive
    inside the disk."""
    return disk[2] - safe_norm(qx - disk[0], qy - disk[1], jnp)


def workspace_distance(qx, qy, world: CompiledWorld):
    """Signed distance to the world's wall (the bounds box, or the disk workspace's circle):
    positive in the free space."""
    return jnp.where(
        world.is_disk, disk_distance(qx, qy, world.disk), wall_distance(qx, qy, world.bounds)
    )


def wall_clearances(qx, qy, world: CompiledWorld):
    """The distances to each wall: the four sides of the box (left, right, bottom, top),
    positive inside it; with a disk workspace the circle is the first and the other three
    are far away (``PAD_DISTANCE``). The repulsion gives each wall its own term."""
    xmin, ymin, xmax, ymax = (world.bounds[i] for i in range(4))
    box = (qx - xmin, xmax - qx, qy - ymin, ymax - qy)
    far = jnp.asarray(PAD_DISTANCE, qx.dtype)
    disk = (disk_distance(qx, qy, world.disk), far, far, far)
    return tuple(jnp.where(world.is_disk, d, b) for d, b in zip(disk, box))


def obstacle_distances(qx, qy, world: CompiledWorld, nearest: Nearest | None = None):
    """Signed distances to every polygon and circle, ``([P, *B], [C, *B])``; padded
    obstacles are at +``PAD_DISTANCE``-scale distances. ``nearest``: the polygons'
    numbers, computed at ``(qx, qy)`` already (:func:`nearest_polygons`)."""
    if nearest is None:
        rp = polygon_distance(qx, qy, world.edge_a, world.edge_b)
    else:
        rp = polygon_distance_from(qx, qy, *nearest)
    return rp, circle_distance(qx, qy, world.circle_center, world.circle_radius)


def signed_distance(qx, qy, world: CompiledWorld, walls: bool = True):
    """Signed distance to the nearest obstacle (or wall), metres, shape B."""
    rp, rc = obstacle_distances(qx, qy, world)
    nb = qx.ndim
    big = jnp.asarray(jnp.inf, rp.dtype)
    d = jnp.minimum(
        jnp.min(jnp.where(expand(world.poly_mask, nb), rp, big), axis=0),
        jnp.min(jnp.where(expand(world.circle_mask, nb), rc, big), axis=0),
    )
    return jnp.minimum(d, workspace_distance(qx, qy, world)) if walls else d


def capsule_offset(px, py, ax, ay, dx, dy, inv):
    """The offset ``(ox, oy)`` of the points ``p`` from the nearest point of the segments
    ``a + t d``, ``t`` in [0, 1] (``inv`` = 1/|d|², 0 where ``d`` = 0: a point): the core of
    a capsule, whose distance is ``hypot(ox, oy) - r``. NumPy or JAX arrays (or traced
    scalars) alike, broadcast together."""
    ux, uy = px - ax, py - ay
    t = ((ux * dx + uy * dy) * inv).clip(0.0, 1.0)
    return ux - t * dx, uy - t * dy


def capsule_distances(q, a, b, r):
    """Distances ``[n, K]`` from the points ``q`` ``[n, 2]`` to the capsules ``a -> b``
    of radius ``r`` (``[K, 2]``, ``[K, 2]``, ``[K]``; ``a = b`` a disk), NumPy, on the
    host: for tables built once (the twin's contact grid)."""
    import numpy as np

    d = b - a
    len2 = np.sum(d * d, axis=1)
    inv = np.where(len2 > 0, 1.0 / np.where(len2 > 0, len2, 1.0), 0.0)
    ox, oy = capsule_offset(
        q[:, None, 0],
        q[:, None, 1],
        a[None, :, 0],
        a[None, :, 1],
        d[None, :, 0],
        d[None, :, 1],
        inv[None],
    )
    return np.hypot(ox, oy) - r[None]


def ray_cast(p, directions, a, b, r, world: CompiledWorld):
    """The distance along each ray from ``p`` ``[2]`` in ``directions`` ``[R, 2]`` (unit
    vectors) to the first of the capsules ``a -> b`` (``[N, 2]`` each; segments of radius
    ``r`` = 0, or disks with ``a = b`` and ``r`` > 0) or to a disk workspace's circle (from
    inside), ``[R]``; ``inf`` where a ray meets nothing. Traced."""
    u = jnp.asarray(directions, p.dtype)
    big = jnp.asarray(jnp.inf, p.dtype)
    e = b - a
    # Segments (r = 0): p + s u = a + t e with s >= 0, 0 <= t <= 1.
    ap = a - p
    den = u[:, None, 0] * e[None, :, 1] - u[:, None, 1] * e[None, :, 0]  # [R, N]
    ok = jnp.abs(den) > 1e-12
    sden = jnp.where(ok, den, 1.0)
    s = (ap[None, :, 0] * e[None, :, 1] - ap[None, :, 1] * e[None, :, 0]) / sden
    t = (ap[None, :, 0] * u[:, None, 1] - ap[None, :, 1] * u[:, None, 0]) / sden
    seg = jnp.where(ok & (s >= 0) & (t >= 0) & (t <= 1) & (r[None] == 0), s, big)
    # Circles (a = b, r > 0): |p + s u - a|^2 = r^2, the first root s >= 0.
    proj = jnp.sum(ap[None] * u[:, None], axis=-1)  # [R, N]
    disc = proj**2 - (jnp.sum(ap * ap, axis=-1) - r * r)[None]
    root = proj - jnp.sqrt(jnp.maximum(disc, 0.0))
    circ = jnp.where((disc >= 0) & (r[None] > 0), jnp.where(root >= 0, root, big), big)
    hit = jnp.minimum(jnp.min(seg, axis=1), jnp.min(circ, axis=1))
    # A disk workspace's wall is its circle, seen from inside.
    cp = p - world.disk[:2]
    pr = u @ cp
    s_disk = -pr + jnp.sqrt(jnp.maximum(pr * pr - (cp @ cp - world.disk[2] ** 2), 0.0))
    return jnp.minimum(hit, jnp.where(world.is_disk, s_disk, big))


def _point_segment_d2(px, py, ax, ay, dx, dy, inv):
    """Squared distance from points p to segments a + t d (``inv`` = 1/|d|², 0 if |d| = 0)."""
    rx, ry = capsule_offset(px, py, ax, ay, dx, dy, inv)
    return rx * rx + ry * ry


def _inv_len2(dx, dy):
    len2 = dx * dx + dy * dy
    return jnp.where(len2 > 0, 1.0 / jnp.where(len2 > 0, len2, 1.0), 0.0)


def segment_polygon_distance(ax, ay, bx, by, edge_a, edge_b, idx=None):
    """Unsigned distance from the segments ``a -> b`` (each coordinate shape B) to each
    polygon's boundary, ``[P, *B]`` (or ``[L, *B]`` to the polygons ``idx`` lists for each
    segment): 0 where a segment crosses or touches an edge.

    With the endpoints' signed distances this decides whether a straight move between them
    passes through an obstacle (a step that tunnels through a thin wall crosses two edges).
    """
    nb = ax.ndim
    edge_a, edge_b = _with_far(edge_a, edge_b, idx)
    col = _column(idx, nb)
    sdx, sdy = bx - ax, by - ay
    sinv = _inv_len2(sdx, sdy)
    e0x, e0y = edge_a[..., 0], edge_a[..., 1]
    edx, edy = edge_b[..., 0] - e0x, edge_b[..., 1] - e0y
    einv = _inv_len2(edx, edy)

    def edge(m):
        x0, y0, dx, dy, inv = (col(v, m) for v in (e0x, e0y, edx, edy, einv))
        d2 = jnp.minimum(
            jnp.minimum(
                _point_segment_d2(ax, ay, x0, y0, dx, dy, inv),
                _point_segment_d2(bx, by, x0, y0, dx, dy, inv),
            ),
            jnp.minimum(
                _point_segment_d2(x0, y0, ax, ay, sdx, sdy, sinv),
                _point_segment_d2(x0 + dx, y0 + dy, ax, ay, sdx, sdy, sinv),
            ),
        )
        # Proper crossing: each segment's ends lie strictly on both sides of the other.
        o1 = sdx * (y0 - ay) - sdy * (x0 - ax)
        o2 = sdx * (y0 + dy - ay) - sdy * (x0 + dx - ax)
        o3 = dx * (ay - y0) - dy * (ax - x0)
        o4 = dx * (by - y0) - dy * (bx - x0)
        cross = (
            ((o1 > 0) != (o2 > 0))
            & ((o3 > 0) != (o4 > 0))
            & (o1 != 0)
            & (o2 != 0)
            & (o3 != 0)
            & (o4 != 0)
        )
        return jnp.where(cross, 0.0, d2)

    n_edges = edge_a.shape[-2]
    best = edge(0)
    if n_edges <= UNROLL_EDGES:
        for m in range(1, n_edges):
            best = jnp.minimum(best, edge(m))
    else:
        best = jax.lax.fori_loop(1, n_edges, lambda m, b: jnp.minimum(b, edge(m)), best, unroll=8)
    # Double where: 0 (a crossing, a touch) with a finite, zero derivative there.
    pos = best > 0
    return jnp.where(pos, jnp.sqrt(jnp.where(pos, best, 1.0)), 0.0)


def segment_circle_distance(ax, ay, bx, by, center, radius, idx=None):
    """Signed distance from the segments ``a -> b`` to each circle, ``[C, *B]`` (or
    ``[Lc, *B]`` to the circles ``idx`` lists for each segment)."""
    nb = ax.ndim
    sdx, sdy = bx - ax, by - ay
    if idx is None:
        cx, cy = expand(center[..., 0], nb), expand(center[..., 1], nb)
        r = expand(radius, nb)
    else:
        cx, cy, r = _listed_circles(center, radius, idx)
    d2 = _point_segment_d2(cx, cy, ax, ay, sdx, sdy, _inv_len2(sdx, sdy))
    return safe_norm(jnp.sqrt(d2), jnp.zeros_like(d2), jnp) - r


def segment_obstacle_distance(ax, ay, bx, by, world: CompiledWorld):
    """The least distance from the segments ``a -> b`` to any obstacle's boundary (0 where
    one crosses it), walls excluded, shape B: :func:`segment_clearance` without its
    endpoints' terms, for a caller that knows the endpoints' clearances already."""
    nb = ax.ndim
    big = jnp.asarray(jnp.inf, world.edge_a.dtype)
    dp = segment_polygon_distance(ax, ay, bx, by, world.edge_a, world.edge_b)
    dc = segment_circle_distance(ax, ay, bx, by, world.circle_center, world.circle_radius)
    return jnp.minimum(
        jnp.min(jnp.where(expand(world.poly_mask, nb), dp, big), axis=0),
        jnp.min(jnp.where(expand(world.circle_mask, nb), dc, big), axis=0),
    )


def segment_clearance(ax, ay, bx, by, world: CompiledWorld):
    """The clearance of the straight move ``a -> b``: the least clearance (distance minus
    the robot radius) of any point on the segment, exact up to the sign inside obstacles;
    ``<= 0`` means the move hits something. Shape B.

    It is ``min(segment_obstacle_distance - r, clearance(a), clearance(b))``: the walls
    and the endpoints (a segment that starts or ends inside an obstacle) enter through the
    endpoints' clearances."""
    d = segment_obstacle_distance(ax, ay, bx, by, world)
    # The free space's wall is convex (box or disk): a segment between two points inside
    # stays inside.
    wall = jnp.minimum(workspace_distance(ax, ay, world), workspace_distance(bx, by, world))
    # A segment that starts or ends inside a polygon: its signed endpoint distance is < 0.
    ends = jnp.minimum(
        signed_distance(ax, ay, world, walls=False), signed_distance(bx, by, world, walls=False)
    )
    return jnp.minimum(jnp.minimum(d, wall), ends) - world.robot_radius


def clearance(qx, qy, world: CompiledWorld, walls: bool = True):
    """The clearance at ``(qx, qy)``: the signed distance to the nearest obstacle (and
    wall) minus the robot radius, metres, shape B; ``<= 0`` is a collision. Traced."""
    return signed_distance(qx, qy, world, walls) - world.robot_radius


def segment_obstacle_clearance(ax, ay, bx, by, world: CompiledWorld):
    """The clearance of the straight moves ``a -> b`` from the obstacles alone, walls and
    endpoints' own terms left out (:func:`segment_obstacle_distance` minus the robot
    radius): for a caller that knows the endpoints' clearances already. Traced."""
    return segment_obstacle_distance(ax, ay, bx, by, world) - world.robot_radius


@jax.jit
def clearance_jit(qx, qy, world: CompiledWorld):
    """:func:`clearance` jitted (walls included): for callers on the host."""
    return clearance(qx, qy, world)


@jax.jit
def segment_clearance_jit(ax, ay, bx, by, world: CompiledWorld):
    """:func:`segment_clearance` jitted: for callers on the host."""
    return segment_clearance(ax, ay, bx, by, world)


# -- through the near-obstacle grid (fields.near) ---------------------------------------


def near_distances(qx, qy, world: CompiledWorld):
    """Signed distances to the obstacles the world's near-obstacle grid lists at each point,
    ``([L, *B], [Lc, *B])``, and the cell's ``floor`` ``[*B]``: every obstacle left out is
    at least that far (see :mod:`fields.near`)."""
    near = world.near
    cell = cell_of(qx, qy, near)
    rp = listed_polygon_distance(qx, qy, world.edge_a, world.edge_b, gather(near.polygons, cell))
    rc = listed_circle_distance(
        qx, qy, world.circle_center, world.circle_radius, gather(near.circles, cell)
    )
    return rp, rc, near.floor[cell]


def bounded_clearance(rp, rc, floor, wall, world: CompiledWorld):
    """From :func:`near_distances` and the wall's distance (or ``inf``): the clearance
    where the listed obstacles or the wall settle it (it is below the cell's floor), else
    the lower bound ``floor - radius``, ``[*B]``."""
    nearest = jnp.minimum(jnp.min(rp, axis=0), jnp.min(rc, axis=0))
    return jnp.minimum(jnp.minimum(nearest, wall), floor) - world.robot_radius


def near_clearance(qx, qy, world: CompiledWorld, walls: bool = True):
    """:func:`clearance`, through the world's near-obstacle grid when it has one: each
    point visits its cell's obstacles only, so the result is exact up to the grid's reach
    and the reach (less the robot radius) beyond it, a lower bound: all a safeguard, a
    collision test or a least clearance below the reach needs (see :mod:`fields.near`).
    Exact everywhere for a world without a grid. Traced."""
    if getattr(world, "near", None) is None:
        return clearance(qx, qy, world, walls)
    rp, rc, floor = near_distances(qx, qy, world)
    wall = workspace_distance(qx, qy, world) if walls else jnp.inf
    return bounded_clearance(rp, rc, floor, wall, world)


def near_segment_obstacle_clearance(ax, ay, bx, by, world: CompiledWorld):
    """:func:`segment_obstacle_clearance`, through the world's near-obstacle grid when it
    has one: a segment visits the obstacles listed at its start. An obstacle left out is
    farther than the cell's floor less the segment's length from every point of it, so a
    segment no longer than the grid's ``step`` gets ``min(exact, floor - step - radius)``
    (exact below that level: the field's ``rho0`` for the grid it built); a longer one
    whose list does not settle it is tested over every edge (gathered:
    :func:`fields.near.refine`), and gets the same. It never reports a collision that the
    exact test would not. Traced."""
    if getattr(world, "near", None) is None:
        return segment_obstacle_clearance(ax, ay, bx, by, world)
    near = world.near
    cell = cell_of(ax, ay, near)
    dp = segment_polygon_distance(
        ax, ay, bx, by, world.edge_a, world.edge_b, gather(near.polygons, cell)
    )
    dc = segment_circle_distance(
        ax, ay, bx, by, world.circle_center, world.circle_radius, gather(near.circles, cell)
    )
    d = jnp.minimum(jnp.min(dp, axis=0), jnp.min(dc, axis=0))
    floor = near.floor[cell]
    length = safe_norm(bx - ax, by - ay, jnp)
    level = floor - near.step - world.robot_radius
    value = jnp.minimum(jnp.minimum(d, floor - length) - world.robot_radius, level)
    unsettled = (d > floor - length) & (length > near.step)

    def exact(ax, ay, bx, by, level):
        return jnp.minimum(segment_obstacle_clearance(ax, ay, bx, by, world), level)

    flat = [jnp.ravel(x) for x in (ax, ay, bx, by, level)]
    return refine(jnp.ravel(unsettled), jnp.ravel(value), exact, *flat).reshape(value.shape)
