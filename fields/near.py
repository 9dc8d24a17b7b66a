"""The near-obstacle grid of a compiled world: a spatial index, so that a point's repulsion,
clearance and segment test visit the obstacles near it, not the whole world.

The grid covers the box of the bounds and the obstacles with square cells of side ``h``.
Each cell lists every polygon and circle whose signed distance from the cell's centre is
at most ``reach + h / sqrt(2)`` (those that contain the centre included), so that:

* **Completeness.** An obstacle a cell does not list is farther than ``reach`` from every
  point of the cell (the distance is 1-Lipschitz). A point outside the grid's box is
  looked up in the border cell nearest it, and the same holds (the projection onto a box
  does not lengthen a distance to a point inside it).
* **The field.** Khatib's repulsion and Ge and Cui's are exactly zero where the clearance
  exceeds ``rho0``, so a field whose ``rho0 + robot_radius <= reach`` equals the all-edges
  field when it sums the cell's list only (:class:`fields.Field` checks it, and
  evaluates every edge where it cannot: a traced ``rho0`` beyond the reach).
* **The clearance.** Over the cell's list, the clearance is exact up to ``reach``; beyond
  it the list gives ``min(nearest listed, wall, floor)``, a lower bound (the cell's
  ``floor``: ``reach`` where some obstacle is unlisted, ``inf`` where none is), which is
  all a safeguard (a step capped at a share of the clearance) and a collision test need
  (:func:`fields.distance.near_clearance`). The exact clearance everywhere is
  :func:`fields.distance.clearance`, which visits every edge.

The lists are padded to a bucketed length with the index one past the last polygon (or
circle), which stands for an obstacle far away (:data:`fields.compiled.PAD_DISTANCE`):
its terms are exactly zero and it is never the nearest. A list is in increasing index
order, so a sum over it adds the nonzero terms in the same order as the all-edges sum.

The grid is built on the host, in NumPy, from the compiled arrays alone (no shapely).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from potnav.fields.buckets import bucket
from potnav.fields.memory import check_memory, format_bytes
from potnav.worlds.checks import ParameterError

__all__ = [
    "NearGrid",
    "build_near",
    "stack_near",
    "with_reach",
    "NEAR_MIN_OBSTACLES",
    "NEAR_GAIN",
    "MAX_CELLS",
    "CELLS_PER_REACH",
    "cell_of",
    "gather",
    "describe",
    "refine",
    "STEP_SHARE",
]

#: Worlds of fewer obstacles get no grid: their all-edges loop is as short as a cell's list.
NEAR_MIN_OBSTACLES = 8
#: A grid is built only where it saves this factor in obstacles visited: a listed obstacle
#: costs about eight times an obstacle of the all-edges loop on a CPU (its edges are
#: gathered point by point, where the loop broadcasts them; measured on ``cluttered``, whose
#: cells list 6 of its 24 polygon slots and whose gradients then took twice as long).
NEAR_GAIN = 8
#: The most cells a grid has: beyond, the cells grow.
MAX_CELLS = 1 << 18
#: Cells per reach: the cell side is ``reach / CELLS_PER_REACH`` (smaller cells list fewer
#: obstacles, more cells cost memory and build time).
CELLS_PER_REACH = 4


class NearGrid(NamedTuple):
    """The near-obstacle grid (a pytree of arrays; shapes in the module docstring)."""

    origin: Any  # [2] lower-left corner of the grid's box
    inv_cell: Any  # [] 1 / cell side
    dims: Any  # [2] int32 (nx, ny)
    polygons: Any  # [K, L] int32: each cell's polygons, padded with P (none)
    circles: Any  # [K, Lc] int32: each cell's circles, padded with C (none)
    floor: Any  # [K] a lower bound of every unlisted obstacle's distance (inf: none is)
    reach: Any  # [] the distance up to which every cell's list is complete
    step: Any  # [] the longest segment whose test the lists settle (see near_segment_...)

    @property
    def n_cells(self) -> int:
        return self.polygons.shape[-2]


def _np_polygon_signed(px, py, a, b):
    """Signed distances ``[n]`` from points to one polygon's rings (edges ``a -> b``
    ``[M, 2]``), NumPy: the host twin of :func:`fields.distance.polygon_distance`."""
    ax, ay = a[:, 0][None], a[:, 1][None]
    dx, dy = (b[:, 0] - a[:, 0])[None], (b[:, 1] - a[:, 1])[None]
    len2 = dx * dx + dy * dy
    inv = np.where(len2 > 0, 1.0 / np.where(len2 > 0, len2, 1.0), 0.0)
    ux, uy = px[:, None] - ax, py[:, None] - ay
    t = np.clip((ux * dx + uy * dy) * inv, 0.0, 1.0)
    d = np.sqrt(np.min((ux - t * dx) ** 2 + (uy - t * dy) ** 2, axis=1))
    straddle = (ay > py[:, None]) != ((ay + dy) > py[:, None])
    hit = straddle & (((dx * uy - dy * ux) > 0) == (dy > 0))
    inside = np.sum(hit, axis=1) % 2 == 1
    return np.where(inside, -d, d)


def _cell_size(extent, reach) -> float:
    w, h = max(extent[0], 1e-9), max(extent[1], 1e-9)
    side = reach / CELLS_PER_REACH
    # Cells large enough that there are at most MAX_CELLS of them.
    return max(side, float(np.sqrt(w * h / MAX_CELLS)), max(w, h) / (MAX_CELLS // 2))


#: The lists reach this share further than asked: a segment that long or shorter is tested
#: over its start's list (see :func:`fields.distance.near_segment_obstacle_clearance`).
STEP_SHARE = 0.25


def build_near(
    world,
    reach: float,
    *,
    step: float | None = None,
    min_polygons: int = 1,
    min_circles: int = 1,
    min_obstacles: int = NEAR_MIN_OBSTACLES,
    gain: float = NEAR_GAIN,
):
    """The near-obstacle grid of a :class:`fields.CompiledWorld` complete up to ``reach``
    metres (of distance: an influence ``rho0`` needs ``rho0 + robot_radius``), or ``None``
    for a world of fewer than :data:`NEAR_MIN_OBSTACLES` obstacles, or when the cells'
    lists would not be :data:`NEAR_GAIN` times shorter than the world's obstacles (the
    grid would save nothing).

    ``step`` (default :data:`STEP_SHARE` times ``reach``): the lists reach that much
    further, so that a segment of up to that length is tested over its start's list.
    ``min_polygons``, ``min_circles``: pad the lists to at least these lengths (to stack
    grids); ``min_obstacles`` and ``gain``: when a grid is worth building (0 and 0: always,
    as tests and :func:`stack_near` do). Raises :class:`worlds.ParameterError` when the grid would not fit in memory
    (:func:`fields.memory.check_memory`)."""
    reach = float(reach)
    if not (np.isfinite(reach) and reach > 0):
        raise ParameterError(f"build_near: reach must be a positive distance, got {reach!r}")
    step = STEP_SHARE * reach if step is None else float(step)
    if not (np.isfinite(step) and step >= 0):
        raise ParameterError(f"build_near: step must be a distance >= 0, got {step!r}")
    reach = reach + step
    ea = np.asarray(world.edge_a, np.float64)
    eb = np.asarray(world.edge_b, np.float64)
    polys = np.flatnonzero(np.asarray(world.poly_mask))
    circles = np.flatnonzero(np.asarray(world.circle_mask))
    cc = np.asarray(world.circle_center, np.float64)
    cr = np.asarray(world.circle_radius, np.float64)
    if ea.ndim != 3:
        raise ParameterError("build_near: one world at a time (not a stack of worlds)")
    n_obstacles = len(polys) + len(circles)
    if n_obstacles < min_obstacles:
        return None
    bounds = np.asarray(world.bounds, np.float64)
    lo = bounds[:2].copy()
    hi = bounds[2:].copy()
    for i in polys:
        lo = np.minimum(lo, ea[i].min(0))
        hi = np.maximum(hi, ea[i].max(0))
    for i in circles:
        lo = np.minimum(lo, cc[i] - cr[i])
        hi = np.maximum(hi, cc[i] + cr[i])
    extent = hi - lo
    side = _cell_size(extent, reach)
    nx, ny = (max(1, int(np.ceil(e / side))) for e in extent)
    K = bucket(nx * ny)
    # A margin of a thousandth of a cell: a point that rounding puts in the cell next to
    # its own is still covered.
    scale = float(np.max(np.abs(np.concatenate([lo, hi])))) + float(np.max(extent)) + 1.0
    margin = 1e-3 * side + 16 * float(np.finfo(world.bounds.dtype).eps) * scale
    listing = reach + side * np.sqrt(0.5) + margin
    pairs_p, pairs_c = [], []
    for i in polys:
        pairs_p.append(_listed(i, ea[i], eb[i], lo, side, nx, ny, listing, None))
    for i in circles:
        pairs_c.append(_listed(i, cc[i], cr[i], lo, side, nx, ny, listing, "circle"))
    P, C = ea.shape[0], cc.shape[0]
    cell_p, list_p = _lists(pairs_p, nx * ny)
    cell_c, list_c = _lists(pairs_c, nx * ny)
    L = bucket(max(int(np.max(np.bincount(cell_p, minlength=1), initial=0)), min_polygons))
    Lc = bucket(max(int(np.max(np.bincount(cell_c, minlength=1), initial=0)), min_circles))
    if L * gain > P and Lc * gain > C:
        return None
    nbytes = K * (L + Lc + 2) * 4 + 8 * (len(cell_p) + len(cell_c))
    check_memory(
        nbytes,
        f"the near-obstacle grid of {nx} x {ny} cells of {side:.3g} m with lists of "
        f"{L} polygons and {Lc} circles (reach {reach:.3g} m: rho0 + robot radius)",
    )
    poly_table = _table(cell_p, list_p, K, L, P)
    circle_table = _table(cell_c, list_c, K, Lc, C)
    n_p = np.bincount(cell_p, minlength=K)
    n_c = np.bincount(cell_c, minlength=K)
    complete = (n_p >= len(polys)) & (n_c >= len(circles))
    dtype = world.bounds.dtype
    return NearGrid(
        origin=jax.device_put(np.asarray(lo, dtype)),
        inv_cell=jax.device_put(np.asarray(1.0 / side, dtype)),
        dims=jax.device_put(np.asarray([nx, ny], np.int32)),
        polygons=jax.device_put(poly_table),
        circles=jax.device_put(circle_table),
        floor=jax.device_put(np.where(complete, np.inf, reach).astype(dtype)),
        reach=jax.device_put(np.asarray(reach, dtype)),
        step=jax.device_put(np.asarray(step, dtype)),
    )


def _listed(i, a, b, lo, side, nx, ny, listing, kind):
    """The cells ``[n]`` whose centre is within ``listing`` of obstacle ``i`` (a polygon's
    edges ``a -> b``, or a circle's centre ``a`` and radius ``b``), and ``i`` for each."""
    if kind == "circle":
        box_lo, box_hi = a - b, a + b
    else:
        box_lo, box_hi = np.minimum(a.min(0), b.min(0)), np.maximum(a.max(0), b.max(0))
    i0 = np.clip(np.floor((box_lo - listing - lo) / side).astype(int), 0, [nx - 1, ny - 1])
    i1 = np.clip(np.floor((box_hi + listing - lo) / side).astype(int), 0, [nx - 1, ny - 1])
    ix, iy = np.meshgrid(np.arange(i0[0], i1[0] + 1), np.arange(i0[1], i1[1] + 1))
    ix, iy = ix.ravel(), iy.ravel()
    px, py = lo[0] + (ix + 0.5) * side, lo[1] + (iy + 0.5) * side
    if kind == "circle":
        d = np.hypot(px - a[0], py - a[1]) - b
    else:
        d = _np_polygon_signed(px, py, a, b)
    near = d <= listing
    cells = iy[near] * nx + ix[near]
    return cells, np.full(len(cells), i)


def _lists(pairs, n_cells):
    if not pairs:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    cells = np.concatenate([p[0] for p in pairs])
    ids = np.concatenate([p[1] for p in pairs])
    order = np.lexsort((ids, cells))  # by cell, then by obstacle: increasing index
    return cells[order], ids[order]


def _table(cells, ids, K, L, none):
    table = np.full((K, L), none, np.int32)
    if len(cells):
        start = np.searchsorted(cells, np.arange(K))
        rank = np.arange(len(cells)) - start[cells]
        table[cells, rank] = ids
    return table


def stack_near(grids, n_polygons: int, n_circles: int) -> NearGrid:
    """The grids of worlds compiled to common sizes (``n_polygons`` and ``n_circles``
    slots, :func:`fields.compile_worlds`) padded to common cell counts and list lengths and
    stacked on a leading axis (to ``vmap``): padded entries are the far obstacle, and
    padded cells are never looked up (each grid keeps its own ``dims``)."""
    K = max(g.polygons.shape[0] for g in grids)
    L = max(g.polygons.shape[1] for g in grids)
    Lc = max(g.circles.shape[1] for g in grids)

    def pad(table, cols, none):
        t = np.asarray(table)
        out = np.full((K, cols), none, np.int32)
        out[: t.shape[0], : t.shape[1]] = t
        return out

    def floor(g):
        f = np.asarray(g.floor)
        return np.concatenate([f, np.full(K - len(f), np.inf, f.dtype)])

    return NearGrid(
        origin=jnp.stack([g.origin for g in grids]),
        inv_cell=jnp.stack([g.inv_cell for g in grids]),
        dims=jnp.stack([g.dims for g in grids]),
        polygons=jax.device_put(np.stack([pad(g.polygons, L, n_polygons) for g in grids])),
        circles=jax.device_put(np.stack([pad(g.circles, Lc, n_circles) for g in grids])),
        floor=jax.device_put(np.stack([floor(g) for g in grids])),
        reach=jnp.stack([g.reach for g in grids]),
        step=jnp.stack([g.step for g in grids]),
    )


def with_reach(world, reach: float):
    """``world`` (a :class:`fields.CompiledWorld`) with a near-obstacle grid complete up to
    ``reach`` metres of distance (its lists, :data:`STEP_SHARE` beyond what was asked for,
    included): its own when that reaches far enough, else a new one (or none, where a grid
    would save nothing)."""
    near = getattr(world, "near", None)
    if near is not None and float(near.reach) >= reach * (1.0 - 1e-6):
        return world
    return world._replace(near=build_near(world, reach / (1.0 + STEP_SHARE)))


def describe(near: NearGrid | None) -> str:
    """One line about a grid (for reports and benchmarks)."""
    if near is None:
        return "no near-obstacle grid"
    nx, ny = (int(v) for v in np.asarray(near.dims))
    nbytes = sum(np.asarray(a).nbytes for a in near)
    return (
        f"{nx} x {ny} cells of {1 / float(near.inv_cell):.3g} m, lists of "
        f"{near.polygons.shape[-1]} polygons and {near.circles.shape[-1]} circles, reach "
        f"{float(near.reach):.3g} m, {format_bytes(nbytes)}"
    )


# -- traced ----------------------------------------------------------------------------


def cell_of(qx, qy, near: NearGrid):
    """The cell ``[*B]`` (int32) of each point; points outside the grid's box take the
    border cell nearest them, points that are not finite the first."""
    nx, ny = near.dims[0], near.dims[1]

    def index(v, o, n):
        f = jnp.floor((v - o) * near.inv_cell)
        f = jnp.where(jnp.isfinite(f), f, 0.0)
        return jnp.clip(f, 0, n - 1).astype(jnp.int32)

    return index(qy, near.origin[1], ny) * nx + index(qx, near.origin[0], nx)


def gather(table, cell):
    """Each point's list ``[L, *B]`` from a cell table ``[K, L]`` and cells ``[*B]``."""
    return jnp.moveaxis(table[cell], -1, 0)


#: Exact evaluations that a cheaper one cannot settle run on those members alone, gathered
#: into the smallest sub-batch of one in 16 or one in 4 of them that holds them (else on
#: every member; batches of fewer than REFINE_GATHER_MIN, on every member): :func:`refine`.
REFINE_SHARES = (16, 4)
REFINE_GATHER_MIN = 256


def refine(mask, approx, exact, *args, shares=REFINE_SHARES, gather_min=REFINE_GATHER_MIN):
    """``approx`` (a pytree of arrays ``[n, ...]``) with ``exact(*args)`` where ``mask``
    ``[n]`` (each of ``args`` a pytree of arrays ``[n, ...]``): on the masked members
    alone, gathered into the smallest of the sub-batches of one in each of ``shares`` of
    them that holds them, when few; on every member when many; not at all when none; on
    every member, in place, when they are fewer than ``gather_min``. Each sub-batch is a
    branch to compile. Under ``vmap`` every branch runs. (The grid's long segments, the
    twin's contacts, the descent's segment test.)"""
    n = mask.shape[0]

    def pick(e, a):
        return jnp.where(mask.reshape((n,) + (1,) * (a.ndim - 1)), e, a)

    def every():
        return jax.tree.map(pick, exact(*args), approx)

    if n < gather_min:
        return jax.lax.cond(jnp.any(mask), every, lambda: approx)
    sizes = sorted({max(1, n // share) for share in shares})

    def gathered(size):
        def run():
            idx = jnp.nonzero(mask, size=size, fill_value=n)[0]
            j = jnp.minimum(idx, n - 1)
            sub = exact(*jax.tree.map(lambda a: a[j], args))
            return jax.tree.map(lambda f, c: f.at[idx].set(c, mode="drop"), approx, sub)

        return run

    count = jnp.sum(mask, dtype=jnp.int32)
    branch = jnp.where(count == 0, 0, 1 + jnp.sum(count > jnp.asarray(sizes)))
    return jax.lax.switch(branch, (lambda: approx, *(gathered(k) for k in sizes), every))
