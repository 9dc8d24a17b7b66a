r"""Grid fields: the harmonic potential and the wavefront (NF1), solved once, interpolated.

Both are solved with SciPy when they are built, on a regular grid of nodes over the bounds
(spacing ``resolution`` metres; node ``(j, i)`` at ``origin + (i, j) * spacing``), and are a
pytree of arrays afterwards (:class:`Grid`). Planners read them through the field protocol
(:mod:`fields.protocol`): the potential is the bilinear interpolation of the node values
plus a small cone at the goal, and the clearance stays exact, from the world. A node is free
when the robot's clearance there is positive (exact, from :mod:`fields.distance`).

* **Harmonic** (Connolly, Burns and Weiss 1990; Kim and Khosla 1992): Laplace's equation
  :math:`\nabla^2 u = 0` on the free nodes (the 5-point stencil), :math:`u = 1` on obstacles
  and walls and :math:`u = 0` at the goal (its nearest free node that sees it: a point sink).
  A stencil edge links two free nodes only when its straight segment is free, tested exactly
  as the wavefront's edges are (:func:`_free_edges`): a neighbour across a wall thinner than
  the spacing is a boundary node (:math:`u = 1`), not a neighbour. The system is solved by
  SciPy's sparse direct solver in float64. Far from the goal :math:`1 - u` decays
  exponentially (in a corridor of width :math:`w` as :math:`e^{-\pi x / w}`), so the solve is
  for :math:`w = 1 - u` (1 at the goal, 0 on obstacles) and the field stores
  :math:`U = -\log w`, which is about linear in the distance along a corridor instead of a
  flat 1. A discrete harmonic function has no interior minimum (each node is the mean of its
  neighbours), so neither has :math:`U`. Nodes where :math:`w` is 0 (not connected to the
  goal: sealed off from it by walls, however thin) or not resolved (its relative residual
  exceeds ``1e-6``) are *flat*: ``grid.flat`` marks them and ``grid.n_flat`` counts them,
  instead of a planner silently stalling there; the world's start, where its node is cut
  off from the goal, is refused, as the wavefront refuses it, and any other start there is
  labelled ``CUT_OFF`` by the descent (``grid.cut``, :meth:`GridField.cut_off_xy`).
* **Wavefront / NF1** (Latombe 1991; LaValle, *Planning Algorithms* 8.4): the geodesic
  distance to the goal over the free nodes (here: clearance above :data:`MARGIN` = half a
  spacing, so that a geodesic, which hugs the obstacles, keeps the robot off them) by Dijkstra's algorithm (SciPy's
  ``csgraph.dijkstra``) on the 48-neighbour grid (every offset ``(di, dj)`` with
  ``max(|di|, |dj|) <= 4`` and coprime coordinates, whose straight segment must be free):
  the largest angle between neighbour directions is 14°, so a distance is at most 0.75%
  longer than Euclidean (a 4- or 8-neighbour grassfire is up to 41% or 8% long). The nodes
  near the goal start at their exact distance to it. The ring of nodes beside the free
  ones continues the distance gently (:func:`fields.grid_fill.rim`), so that descent
  slides along a wall instead of bouncing off it: round one disk of radius 2 m (robot 0.1 m) the descent's
  path is 1.5% above the exact tangent-arc-tangent length at the default resolution, and
  on the shipped benchmark maps within 1% of the exact any-angle length
  (:func:`worlds.shortest_path`); the excess grows with the spacing over the passages'
  width (3-4% in corridors one 1 m cell wide at 5 cm). Every free node but the goal's has a
  neighbour nearer the goal, so there is no spurious minimum.

The interpolant: bilinear in each cell (a bilinear function has no strict minimum inside a
cell), plus ``goal_slope * min(|q - q_goal|, 2 * spacing)``, so that the goal itself, not a
node beside it, is the minimum; blocked nodes (inside obstacles) are filled outwards from the
free ones, each ring above its neighbours, so that the gradient points out of every obstacle
and no blocked node is a minimum; outside the grid the value rises with the distance to it.
No NaN or inf anywhere.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import scipy.ndimage
import scipy.sparse
import scipy.sparse.csgraph
import scipy.sparse.linalg

from potnav.fields.buckets import bucket
from potnav.fields.compiled import CompiledWorld, compile_world
from potnav.fields.distance import clearance_jit, segment_clearance_jit
from potnav.fields.grid_fill import fill_unreached, rim
from potnav.fields.memory import check_memory
from potnav.fields.near import refine
from potnav.fields.params import DEFAULT_RESOLUTION, grid_shape
from potnav.fields.protocol import FieldBase
from potnav.worlds.checks import fail, positive

__all__ = [
    "Grid",
    "GridParams",
    "GridSpec",
    "GridField",
    "harmonic",
    "wavefront",
    "wavefront_offsets",
]

#: Relative residual of the harmonic solve above which a node counts as unresolved (flat).
FLAT_RESIDUAL = 1e-6
#: The wavefront's margin: its geodesics keep this many grid spacings from every obstacle.
MARGIN = 0.5


class Grid(NamedTuple):
    """A solved grid (a pytree): ``values`` ``[ny, nx]`` (the potential at the nodes),
    ``origin`` ``[2]`` (node (0, 0), metres), ``spacing`` ``[]`` (metres), ``flat``
    ``[ny, nx]`` (free nodes where the field is numerically flat or unreachable),
    ``cut`` ``[ny, nx]`` (the flat nodes that no path of the solve's graph joins to the
    goal: cut off from it), ``open`` ``[ny, nx]`` (the cells, by their lower left node,
    whose four corners are joined to the goal and each clear by more than the cell's
    diagonal: a point in one sees them all), ``free`` ``[ny, nx]``, ``build_seconds`` ``[]``, ``n_flat``
    ``[]`` and ``nodes`` ``[2]`` (``ny, nx``).

    The node arrays are padded to bucketed sizes (:func:`fields.buckets.bucket`), so that
    grids of nearby sizes share one compiled program: the nodes are
    ``values[:ny, :nx]``; beyond them ``values`` repeats the last row and column and
    ``flat``, ``cut``, ``open`` and ``free`` are False. Nothing reads the padding."""

    values: Any
    origin: Any
    spacing: Any
    flat: Any
    cut: Any
    open: Any
    free: Any
    build_seconds: Any
    n_flat: Any
    nodes: Any


class GridParams(NamedTuple):
    """The traced numbers of a grid field.

    Attributes:
      goal_slope: slope of the cone at the goal (potential units per metre), within two
        grid spacings of it.
    """

    goal_slope: Any = 1.0

    def validate(self, dtype=None) -> GridParams:
        v = self.goal_slope
        if not isinstance(v, jax.core.Tracer):
            positive("GridParams", "goal_slope", v, array=True)
        return self


@dataclasses.dataclass(frozen=True)
class GridSpec:
    """Static settings of a grid field: its kind, and the spacing it was built at (which
    is not part of the compiled program: it reads the grid's traced ``spacing``, so that
    grids of any spacing share one program)."""

    kind: str = "wavefront"
    resolution: float = dataclasses.field(default=DEFAULT_RESOLUTION, compare=False)


def bilinear(values, origin, spacing, qx, qy, nodes=None):
    """The bilinear interpolation of node ``values`` ``[ny, nx]`` at ``(qx, qy)``, clamped
    to the grid, plus the distance outside it (so the value rises away from the grid); a
    padded grid's nodes are ``values[:ny, :nx]`` with ``nodes = (ny, nx)``."""
    ny, nx = values.shape if nodes is None else (nodes[0], nodes[1])
    fx = (qx - origin[0]) / spacing
    fy = (qy - origin[1]) / spacing
    cx = jnp.clip(fx, 0.0, nx - 1.0)
    cy = jnp.clip(fy, 0.0, ny - 1.0)
    i0 = jnp.clip(jnp.floor(cx), 0, nx - 2).astype(jnp.int32)
    j0 = jnp.clip(jnp.floor(cy), 0, ny - 2).astype(jnp.int32)
    tx, ty = cx - i0, cy - j0
    v00, v01 = values[j0, i0], values[j0, i0 + 1]
    v10, v11 = values[j0 + 1, i0], values[j0 + 1, i0 + 1]
    v = (1 - ty) * ((1 - tx) * v00 + tx * v01) + ty * ((1 - tx) * v10 + tx * v11)
    return v + (jnp.abs(fx - cx) + jnp.abs(fy - cy)) * spacing


@functools.partial(
    jax.tree_util.register_dataclass, data_fields=["world", "params", "grid"], meta_fields=["spec"]
)
@dataclasses.dataclass(frozen=True)
class GridField(FieldBase):
    """A harmonic or wavefront field (see the module docstring); build one with
    :func:`harmonic` or :func:`wavefront`.

    Examples:
      >>> from potnav import fields
      >>> wf = fields.wavefront("open", resolution=0.1)
      >>> round(float(wf.potential([8.5, 8.5])), 3)  # at the goal
      0.0
    """

    world: Any
    params: Any = GridParams()
    grid: Any = None
    spec: GridSpec = GridSpec()

    swept = None

    @property
    def kind(self) -> str:
        return self.spec.kind

    def value_xy(self, qx, qy, part="total"):
        g = self.grid
        v = bilinear(g.values, g.origin, g.spacing, qx, qy, g.nodes)
        dx, dy = qx - self.world.goal[0], qy - self.world.goal[1]
        d2 = dx * dx + dy * dy
        # Double where: the norm's derivative is infinite at the goal itself.
        ok = d2 > 0
        d = jnp.where(ok, jnp.sqrt(jnp.where(ok, d2, 1.0)), 0.0)
        return v + self.params.goal_slope * jnp.minimum(d, 2.0 * g.spacing)

    def with_goal(self, goal) -> GridField:
        """The field for another goal: the grid is solved again (a new goal is a new field)."""
        w = self.world
        g = np.asarray(goal, float)
        build = harmonic if self.kind == "harmonic" else wavefront
        return build(w, resolution=self.spec.resolution, goal=g, goal_slope=self.params.goal_slope)

    def cut_off_xy(self, qx, qy):
        """Whether the goal is cut off from each point ``(qx, qy)`` (traced, shape B) on
        this grid: among the nodes within one and a half spacings (the 4 x 4 nodes round
        its cell) that it sees along a free segment, some are cut off (``grid.cut``) and
        none is joined to the goal. A point that sees no free node is not judged (False).
        The descent labels a start that is cut off ``CUT_OFF`` instead of running it into
        the wall that the filled potential pushes it against. A point in an open cell
        (``grid.open``) sees its joined corners, and is not tested further (the segment
        tests run on the others alone: :func:`fields.near.refine`)."""
        g = self.grid
        shape = jnp.shape(qx)
        qx, qy = jnp.ravel(qx), jnp.ravel(qy)
        i0, j0 = self._cell(qx, qy)
        out = refine(~g.open[j0, i0], jnp.zeros(qx.shape, bool), self._sighted_cut, qx, qy)
        return out.reshape(shape)

    def _cell(self, qx, qy):
        """The lower left node ``(i, j)`` of the cell of each point ``[B]``."""
        g = self.grid
        ny, nx = g.nodes[0], g.nodes[1]
        i0 = jnp.clip(jnp.floor((qx - g.origin[0]) / g.spacing), 0, nx - 2).astype(jnp.int32)
        j0 = jnp.clip(jnp.floor((qy - g.origin[1]) / g.spacing), 0, ny - 2).astype(jnp.int32)
        return i0, j0

    def _sighted_cut(self, qx, qy):
        """:meth:`cut_off_xy` by the segment tests to the 4 x 4 nodes, for points ``[B]``."""
        g = self.grid
        ny, nx = g.nodes[0], g.nodes[1]
        i0, j0 = self._cell(qx, qy)
        near = jnp.arange(-1, 3, dtype=jnp.int32)
        di, dj = (a.ravel()[:, None] for a in jnp.meshgrid(near, near))  # [16, 1]
        i = jnp.clip(i0[None] + di, 0, nx - 1)
        j = jnp.clip(j0[None] + dj, 0, ny - 1)
        bx = g.origin[0] + i * g.spacing
        by = g.origin[1] + j * g.spacing
        ax, ay = (jnp.broadcast_to(a[None], bx.shape).ravel() for a in (qx, qy))
        clear = self.segment_clearance(ax, ay, bx.ravel(), by.ravel()).reshape(bx.shape)
        sees = g.free[j, i] & (clear > 0)
        cut = jnp.any(sees & g.cut[j, i], axis=0)
        joined = jnp.any(sees & ~g.cut[j, i], axis=0)
        return cut & ~joined

    @property
    def build_seconds(self) -> float:
        return float(self.grid.build_seconds)

    @property
    def n_flat(self) -> int:
        return int(self.grid.n_flat)


# -- building ----------------------------------------------------------------------------


def _nodes(cw: CompiledWorld, resolution):
    xmin, ymin = (float(v) for v in np.asarray(cw.bounds)[:2])
    nx, ny = grid_shape(cw.bounds, resolution)
    return np.array([xmin, ymin]), nx, ny


def _prepare(world, resolution, goal, who, per_node_bytes):
    cw = world if isinstance(world, CompiledWorld) else compile_world(world)
    resolution = positive(who, "resolution", resolution)
    xmin, ymin, xmax, ymax = (float(v) for v in np.asarray(cw.bounds))
    span = min(xmax - xmin, ymax - ymin)
    r = float(cw.robot_radius)
    coarsest = min(span / 8.0, max(r, span / 64.0))
    if resolution > coarsest:
        fail(
            who,
            "resolution",
            f"at most {coarsest:g} m to resolve the robot's passages (the "
            f"robot radius {r:g} m, and 8 cells across the world)",
            resolution,
        )
    origin, nx, ny = _nodes(cw, resolution)
    check_memory(
        per_node_bytes * nx * ny,
        f"{who}: a grid of {nx} x {ny} nodes (resolution = {resolution:g} m)",
    )
    goal = np.asarray(cw.goal if goal is None else goal, float)
    if goal.shape != (2,) or not np.all(np.isfinite(goal)):
        fail(who, "goal", "a finite point (x, y)", goal)
    if not (xmin <= goal[0] <= xmax and ymin <= goal[1] <= ymax):
        fail(who, "goal", f"on the grid over the bounds {[xmin, ymin, xmax, ymax]}", goal)
    cw = cw._replace(goal=jnp.asarray(goal, cw.goal.dtype))
    xs = origin[0] + resolution * np.arange(nx)
    ys = origin[1] + resolution * np.arange(ny)
    X, Y = np.meshgrid(xs, ys)
    dt = cw.bounds.dtype
    clear = _node_clearances(cw, X.ravel(), Y.ravel()).reshape(X.shape)
    goal_clear = float(clearance_jit(jnp.asarray(goal[0], dt), jnp.asarray(goal[1], dt), cw))
    if goal_clear <= 0:
        fail(who, "goal", "in free space (the robot would overlap an obstacle or wall there)", goal)
    return cw, resolution, origin, nx, ny, X, Y, clear, goal


def _node_clearances(cw, xs, ys):
    """The robot's clearance at every node, in chunks of :data:`SEGMENT_CHUNK` (one
    compiled shape; all the nodes at once held every obstacle's intermediate numbers for
    each of them: 36 GB for a million nodes of a 256 x 256 map)."""
    out = np.empty(len(xs))
    dt = cw.bounds.dtype
    for lo in range(0, len(xs), SEGMENT_CHUNK):
        sl = np.arange(lo, lo + SEGMENT_CHUNK) % len(xs)
        c = clearance_jit(jnp.asarray(xs[sl], dt), jnp.asarray(ys[sl], dt), cw)
        n = min(SEGMENT_CHUNK, len(xs) - lo)
        out[lo : lo + n] = np.asarray(c, float)[:n]
    return out


def _goal_nodes(X, Y, free, goal, spacing, radius_cells):
    """Free nodes within ``radius_cells`` spacings of the goal, and their distances."""
    d = np.hypot(X - goal[0], Y - goal[1])
    near = free & (d <= radius_cells * spacing)
    return np.flatnonzero(near.ravel()), d.ravel()[np.flatnonzero(near.ravel())]


#: Segments tested per compiled call (one shape: one compilation per world).
SEGMENT_CHUNK = 1 << 15


def _clear_segments(cw, xs, ys, a, b):
    """Whether each straight segment from node ``a`` to node ``b`` is free (exact)."""
    out = np.empty(len(a), bool)
    dt = cw.bounds.dtype
    for lo in range(0, len(a), SEGMENT_CHUNK):
        sl = np.arange(lo, lo + SEGMENT_CHUNK) % len(a)
        c = segment_clearance_jit(
            jnp.asarray(xs[a[sl]], dt),
            jnp.asarray(ys[a[sl]], dt),
            jnp.asarray(xs[b[sl]], dt),
            jnp.asarray(ys[b[sl]], dt),
            cw,
        )
        n = min(SEGMENT_CHUNK, len(a) - lo)
        out[lo : lo + n] = np.asarray(c)[:n] > 0
    return out


def _free_edges(cw, xs, ys, a, b, cl, length):
    """Whether each grid edge from node ``a`` to node ``b`` (``length`` metres) is a free
    straight segment. ``cl`` is every node's clearance: two free disks that cover the
    segment prove it free; the rest are tested exactly."""
    doubt = np.flatnonzero(cl[a] + cl[b] <= length)
    good = np.ones(len(a), bool)
    if len(doubt):
        good[doubt] = _clear_segments(cw, xs, ys, a[doubt], b[doubt])
    return good


def _visible(cw, X, Y, idx, goal):
    """Which nodes ``idx`` see the goal along a free straight segment."""
    if len(idx) == 0:
        return np.zeros(0, bool)
    xs = np.append(X.ravel(), goal[0])
    ys = np.append(Y.ravel(), goal[1])
    return _clear_segments(cw, xs, ys, idx, np.full(len(idx), len(xs) - 1))


def _check_connected(who, resolution, reach, X, Y, start, free):
    d = np.hypot(X - start[0], Y - start[1])
    d = np.where(free, d, np.inf)
    k = np.unravel_index(np.argmin(d), d.shape)
    if not np.isfinite(d[k]) or not reach[k]:
        fail(
            who,
            "resolution",
            "fine enough that the start's free grid node connects to the "
            "goal's (no free grid path between them at this spacing: a passage narrower "
            "than the grid resolves, or none)",
            resolution,
        )


def _open_cells(free, cut, clear, spacing):
    """``[ny, nx]``: the cells (by their lower left node) whose four corners are free,
    joined to the goal and clear by more than the cell's diagonal (the last row and column
    are no cell's corner, and False)."""
    sure = free & ~cut & (clear > math.sqrt(2.0) * spacing)
    out = np.zeros_like(sure)
    out[:-1, :-1] = sure[:-1, :-1] & sure[1:, :-1] & sure[:-1, 1:] & sure[1:, 1:]
    return out


def _finish(cw, spec, params, values, origin, resolution, flat, cut, free, clear, t0):
    n_flat = int(np.sum(flat))
    dt = cw.bounds.dtype
    ny, nx = values.shape
    pad = ((0, bucket(ny) - ny), (0, bucket(nx) - nx))
    grid = Grid(
        values=jnp.asarray(np.pad(np.asarray(values), pad, mode="edge"), dt),
        origin=jnp.asarray(origin, dt),
        spacing=jnp.asarray(resolution, dt),
        flat=jnp.asarray(np.pad(np.asarray(flat), pad)),
        cut=jnp.asarray(np.pad(np.asarray(cut), pad)),
        open=jnp.asarray(np.pad(_open_cells(free, cut, clear, resolution), pad)),
        free=jnp.asarray(np.pad(np.asarray(free), pad)),
        build_seconds=jnp.asarray(time.perf_counter() - t0, dt),
        n_flat=jnp.asarray(n_flat, jnp.int32),
        nodes=jnp.asarray([ny, nx], jnp.int32),
    )
    return GridField(cw, params, grid, spec)


def harmonic(
    world, resolution: float = DEFAULT_RESOLUTION, *, goal=None, goal_slope: float = 1.0
) -> GridField:
    """The harmonic potential of ``world`` (see the module docstring), built once.

    Args:
      world: a :class:`worlds.World`, a name, a path or a :class:`CompiledWorld`.
      resolution: grid spacing, metres (at most the robot radius, and 8 cells across).
      goal: the goal (default the world's); a new goal is a new field.
      goal_slope: the cone at the goal (:class:`GridParams`).

    Returns:
      A :class:`GridField`; ``field.build_seconds`` and ``field.n_flat`` report the build.

    Raises:
      worlds.ParameterError: a resolution too coarse or too fine for memory, a goal off the
        grid or inside an obstacle, a start not connected to the goal on the grid.
    """
    t0 = time.perf_counter()
    # Per node: the matrix (5 entries), its LU factors (fill-in, generously), the vectors.
    cw, h, origin, nx, ny, X, Y, clear, goal = _prepare(world, resolution, goal, "harmonic", 600)
    params = GridParams(goal_slope).validate()
    free = clear > 0
    n = nx * ny
    # The sink: the nearest free node that sees the goal (within one spacing, else two).
    for radius in (1.0, 2.0):
        idx, _ = _goal_nodes(X, Y, free, goal, h, radius)
        idx = idx[_visible(cw, X, Y, idx, goal)]
        if len(idx):
            break
    else:
        fail(
            "harmonic",
            "resolution",
            "fine enough that a free grid node within two spacings of the goal sees it",
            h,
        )
    d_goal = np.hypot(X.ravel()[idx] - goal[0], Y.ravel()[idx] - goal[1])
    sink = idx[np.argmin(d_goal)]
    flat_free = free.ravel()
    unknown = flat_free.copy()
    unknown[sink] = False
    number = -np.ones(n, np.int64)
    number[unknown] = np.arange(int(unknown.sum()))
    # The stencil's edges between free nodes (each once), kept where the segment is free: a
    # neighbour across a wall is a boundary node (w = 0), so the diagonal stays 4.
    jj, ii = np.divmod(np.arange(n), nx)
    ea, eb = [], []
    for dj, di in ((0, 1), (1, 0)):
        j2, i2 = jj + dj, ii + di
        a = np.flatnonzero((j2 < ny) & (i2 < nx) & flat_free)
        b = j2[a] * nx + i2[a]
        keep = flat_free[b]
        ea.append(a[keep])
        eb.append(b[keep])
    a, b = np.concatenate(ea), np.concatenate(eb)
    good = _free_edges(cw, X.ravel(), Y.ravel(), a, b, clear.ravel(), np.full(len(a), h))
    a, b = np.concatenate([a[good], b[good]]), np.concatenate([b[good], a[good]])  # both ways
    src = unknown[a]
    to_unknown = src & unknown[b]
    r, c = number[a[to_unknown]], number[b[to_unknown]]
    m = int(unknown.sum())
    rhs = np.bincount(number[a[src & (b == sink)]], minlength=m).astype(float)
    diag = np.full(m, 4.0)
    A = scipy.sparse.csc_matrix(
        (
            np.concatenate([diag, -np.ones(len(r))]),
            (np.concatenate([np.arange(m), r]), np.concatenate([np.arange(m), c])),
        ),
        shape=(m, m),
    )
    w_unknown = scipy.sparse.linalg.spsolve(A, rhs) if m else np.zeros(0)
    w = np.zeros(n)
    w[unknown] = w_unknown
    w[sink] = 1.0
    # The relative residual of each unknown's equation: where it is large, w is noise.
    res = np.zeros(n)
    if m:
        res[unknown] = np.abs(A @ w_unknown - rhs) / np.maximum(4.0 * np.abs(w_unknown), 1e-300)
    w = w.reshape(ny, nx)
    res = res.reshape(ny, nx)
    reach = free & (w > 0) & (res <= FLAT_RESIDUAL)
    flat = free & ~reach
    # Cut off: the free nodes of the stencil graph's components that the sink is not in
    # (w is 0 there; an unresolved node joined to the sink is flat, not cut off).
    _, comp = scipy.sparse.csgraph.connected_components(
        scipy.sparse.csr_matrix((np.ones(len(a)), (a, b)), shape=(n, n)), directed=False
    )
    cut = free & (comp != comp[sink]).reshape(ny, nx)
    values = np.where(reach, -np.log(np.where(reach, w, 1.0)), 0.0)
    _check_connected("harmonic", h, reach, X, Y, np.asarray(cw.start, float), free)
    values = fill_unreached(values, reach, h)
    return _finish(
        cw, GridSpec("harmonic", h), params, values, origin, h, flat, cut, free, clear, t0
    )


def wavefront_offsets(reach: int = 4) -> np.ndarray:
    """The neighbour offsets ``(di, dj)`` of the wavefront's grid: every one with
    ``max(|di|, |dj|) <= reach`` and coprime coordinates (48 for ``reach = 4``)."""
    out = [
        (di, dj)
        for di in range(-reach, reach + 1)
        for dj in range(-reach, reach + 1)
        if (di or dj) and math.gcd(di, dj) == 1
    ]
    return np.asarray(out)


def wavefront(
    world, resolution: float = DEFAULT_RESOLUTION, *, goal=None, goal_slope: float = 1.0
) -> GridField:
    """The wavefront (NF1) potential of ``world``: the geodesic distance to the goal, metres
    (see the module docstring), built once. Arguments and errors as :func:`harmonic`.
    """
    t0 = time.perf_counter()
    offsets = wavefront_offsets()
    # Per node: every edge's ends, length and test (both directions), the graph.
    cw, h, origin, nx, ny, X, Y, clear, goal = _prepare(
        world, resolution, goal, "wavefront", len(offsets) * 80
    )
    params = GridParams(goal_slope).validate()
    # The wavefront's free space keeps a margin (half a spacing) from every obstacle: a
    # geodesic hugs the boundary, and descent along it would press the robot against the
    # obstacle there. The margin costs its width per radian the path turns round a corner.
    free = clear > MARGIN * h
    n = nx * ny
    jj, ii = np.divmod(np.arange(n), nx)
    fr, cl = free.ravel(), clear.ravel()
    xs, ys = X.ravel(), Y.ravel()
    rows, cols, weights = [], [], []
    for di, dj in offsets:
        if (dj, di) < (0, 0):  # each undirected edge once
            continue
        j2, i2 = jj + dj, ii + di
        ok = (j2 >= 0) & (j2 < ny) & (i2 >= 0) & (i2 < nx)
        a = np.flatnonzero(ok & fr)
        b = j2[a] * nx + i2[a]
        keep = fr[b]
        rows.append(a[keep])
        cols.append(b[keep])
        weights.append(np.full(int(keep.sum()), h * math.hypot(di, dj)))
    a, b, length = np.concatenate(rows), np.concatenate(cols), np.concatenate(weights)
    good = _free_edges(cw, xs, ys, a, b, cl, length)
    rows, cols, weights = [a[good]], [b[good]], [length[good]]
    # A virtual source (node n) joined to the free nodes near the goal that see it.
    idx, d = _goal_nodes(X, Y, free, goal, h, 3.0)
    seen = _visible(cw, X, Y, idx, goal)
    idx, d = idx[seen], d[seen]
    if len(idx) == 0:
        fail(
            "wavefront",
            "resolution",
            "fine enough that a free grid node within three spacings of the goal sees it",
            h,
        )
    rows.append(np.full(len(idx), n))
    cols.append(idx)
    # csgraph drops explicit zeros: a node on the goal gets a tiny positive weight.
    weights.append(np.maximum(d, 1e-12))
    graph = scipy.sparse.csr_matrix(
        (np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))),
        shape=(n + 1, n + 1),
    )
    dist = scipy.sparse.csgraph.dijkstra(graph, directed=False, indices=n)[:n]
    dist = dist.reshape(ny, nx)
    reach = free & np.isfinite(dist)
    flat = free & ~reach
    _check_connected("wavefront", h, reach, X, Y, np.asarray(cw.start, float), free)

    def joined(di, dj, at):
        """Whether the segment from each node of ``at`` to its ``(di, dj)`` neighbour is
        free (exact; ``False`` elsewhere)."""
        j, i = np.nonzero(at)
        ok = np.zeros((ny, nx), bool)
        if len(j):
            a, b = j * nx + i, (j + dj) * nx + (i + di)
            ok[j, i] = _free_edges(cw, xs, ys, a, b, cl, np.full(len(a), h * math.hypot(di, dj)))
        return ok

    values, valued = rim(np.where(reach, dist, np.inf), reach, h, clear <= 0, joined)
    values = fill_unreached(values, valued, h)
    # Every flat node of the wavefront is one its Dijkstra did not reach: cut off.
    return _finish(
        cw, GridSpec("wavefront", h), params, values, origin, h, flat, flat, free, clear, t0
    )
