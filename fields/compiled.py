"""Compiling a :class:`worlds.World` into padded arrays, once.

Notation and shapes (P polygons, M edges per polygon after padding, C circles):

* ``edge_a``, ``edge_b``: ``[P, M, 2]`` start and end of every edge of every ring (shell and
  holes) of each polygon. Shorter polygons are padded with degenerate edges that repeat one
  of their own vertices: such an edge is never nearer than the real boundary and never
  crosses a ray, so padding contributes exactly nothing, with no mask in the inner loop.
  P, M and C are rounded up to buckets (:func:`fields.buckets.bucket`; M at least
  :data:`EDGES_MIN`), so that worlds of nearby sizes share one compiled program.
* ``poly_mask``: ``[P]``, False for padded polygons (whose edges sit far away).
* ``circle_center`` ``[C, 2]``, ``circle_radius`` ``[C]``, ``circle_mask`` ``[C]``.
* ``bounds`` ``[4]`` (xmin, ymin, xmax, ymax), ``start``, ``goal`` ``[2]``, ``robot_radius``
  ``[]``; all in metres.
* ``disk`` ``[3]`` (centre x, centre y, radius) of a disk workspace and ``is_disk`` ``[]``:
  when True the wall is that circle, not the bounds (whose box then encloses the disk).
* ``near``: the near-obstacle grid (:class:`fields.near.NearGrid`), a spatial index that
  lets a point visit the obstacles near it only; ``None`` for a world of few obstacles
  (and for stacked worlds).

There is always at least one polygon slot and one circle slot (masked when unused), so that
every reduction has something to reduce.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from potnav import worlds
from potnav.fields.buckets import bucket
from potnav.fields.near import build_near, stack_near
from potnav.fields.params import FieldParams
from potnav.worlds.checks import ParameterError

__all__ = [
    "CompiledWorld",
    "compile_world",
    "compile_worlds",
    "default_reach",
    "PAD_DISTANCE",
    "EDGES_MIN",
]

#: The fewest edge slots per polygon: a box's four.
EDGES_MIN = 4

#: Where padded polygons and circles sit, metres from the origin: far beyond any influence
#: distance, yet small enough that squares of it stay finite in float32.
PAD_DISTANCE = 1.0e7


class CompiledWorld(NamedTuple):
    """A world as padded arrays (a pytree; see the module docstring for shapes)."""

    edge_a: jax.Array
    edge_b: jax.Array
    poly_mask: jax.Array
    circle_center: jax.Array
    circle_radius: jax.Array
    circle_mask: jax.Array
    bounds: jax.Array
    start: jax.Array
    goal: jax.Array
    robot_radius: jax.Array
    disk: jax.Array
    is_disk: jax.Array
    near: Any = None

    @property
    def n_polygons(self) -> int:
        return self.edge_a.shape[-3]

    @property
    def n_circles(self) -> int:
        return self.circle_radius.shape[-1]


def _sizes(world: worlds.World) -> tuple[int, int, int]:
    polys = [o.shape for o in world.obstacles if not o.is_circle]
    edges = [sum(len(r.coords) - 1 for r in [p.exterior, *p.interiors]) for p in polys]
    return len(polys), max(edges, default=1), len(world.obstacles) - len(polys)


def _as_numpy(world: worlds.World, n_polygons: int, n_edges: int, n_circles: int):
    polys = [o.shape for o in world.obstacles if not o.is_circle]
    circles = [o.shape for o in world.obstacles if o.is_circle]
    P, M, C = bucket(n_polygons), bucket(n_edges, EDGES_MIN), bucket(n_circles)
    # Padded polygons: one degenerate edge far away, repeated.
    a = np.full((P, M, 2), PAD_DISTANCE)
    b = np.full((P, M, 2), PAD_DISTANCE)
    for i, p in enumerate(polys):
        starts, ends = [], []
        for ring in [p.exterior, *p.interiors]:
            c = np.asarray(ring.coords)[:, :2]
            starts.append(c[:-1])
            ends.append(c[1:])
        s, e = np.concatenate(starts), np.concatenate(ends)
        a[i, : len(s)], b[i, : len(s)] = s, e
        a[i, len(s) :] = s[0]
        b[i, len(s) :] = s[0]
    center = np.full((C, 2), PAD_DISTANCE)
    radius = np.ones(C)
    for i, c in enumerate(circles):
        center[i], radius[i] = c.center, c.radius
    return dict(
        edge_a=a,
        edge_b=b,
        poly_mask=np.arange(P) < len(polys),
        circle_center=center,
        circle_radius=radius,
        circle_mask=np.arange(C) < len(circles),
        bounds=np.asarray(world.bounds, float),
        start=np.asarray(world.start, float),
        goal=np.asarray(world.goal, float),
        robot_radius=np.asarray(world.robot_radius, float),
        disk=(
            np.asarray([*world.workspace.center, world.workspace.radius], float)
            if world.workspace is not None
            else np.zeros(3)
        ),
        is_disk=np.asarray(world.workspace is not None),
    )


def _to_jax(arrays: dict, dtype) -> CompiledWorld:
    dtype = dtype or jnp.result_type(float)
    return CompiledWorld(
        **{
            k: jax.device_put(v if v.dtype == bool else np.asarray(v, dtype))  # (no compile)
            for k, v in arrays.items()
        }
    )


def default_reach(robot_radius: float) -> float:
    """The reach of a world's near-obstacle grid when nothing asks for more: the default
    influence distance plus the robot's radius (a field of a larger ``rho0`` builds its
    own: :meth:`fields.Field.with_reach`)."""
    return float(FieldParams().rho0) + float(robot_radius)


def compile_world(
    world,
    *,
    n_polygons: int | None = None,
    n_edges: int | None = None,
    n_circles: int | None = None,
    dtype=None,
    near: bool = True,
) -> CompiledWorld:
    """Compiles a world into padded arrays.

    Args:
      world: a :class:`worlds.World`, or anything :func:`worlds.load` takes (a name, a path).
        A :class:`CompiledWorld` is returned as it is.
      n_polygons, n_edges, n_circles: pad to at least these sizes (to stack worlds); the
        sizes are then rounded up to their buckets.
      dtype: float dtype of the arrays; default float32, or float64 under ``jax_enable_x64``.
      near: build the near-obstacle grid (:mod:`fields.near`; worlds of few obstacles get
        none), complete up to :func:`default_reach`.

    Returns:
      A :class:`CompiledWorld`.

    Examples:
      >>> from potnav import fields
      >>> cw = fields.compile_world("u_trap")
      >>> cw.edge_a.shape
      (1, 8, 2)
    """
    if isinstance(world, CompiledWorld):
        return world
    if not isinstance(world, worlds.World):
        world = worlds.load(world)
    P, M, C = _sizes(world)
    for name, want, have in (
        ("n_polygons", n_polygons, P),
        ("n_edges", n_edges, M),
        ("n_circles", n_circles, C),
    ):
        if want is not None and want < have:
            raise ParameterError(
                f"compile_world: {name}={want} is smaller than the world needs ({have})"
            )
    arrays = _as_numpy(world, max(P, n_polygons or 0), max(M, n_edges or 0), max(C, n_circles or 0))
    cw = _to_jax(arrays, dtype)
    return cw._replace(near=build_near(cw, default_reach(world.robot_radius))) if near else cw


def compile_worlds(worlds_: Sequence, *, dtype=None, near: float | None = None) -> CompiledWorld:
    """Compiles several worlds, padded to common sizes and stacked on a leading axis.

    The result vmaps: ``jax.vmap(potential, in_axes=(0, 0, None, None))``. ``near``: a
    reach (metres) for which every world gets a near-obstacle grid (:mod:`fields.near`),
    built whatever its size and stacked with the others (default: none).
    """
    loaded = [w if isinstance(w, worlds.World) else worlds.load(w) for w in worlds_]
    if not loaded:
        raise ParameterError("compile_worlds: no worlds given")
    sizes = np.max([_sizes(w) for w in loaded], axis=0)
    stacked = [_as_numpy(w, *sizes) for w in loaded]
    cw = _to_jax({k: np.stack([s[k] for s in stacked]) for k in stacked[0]}, dtype)
    if near is None:
        return cw
    one = [jax.tree_util.tree_map(lambda a, i=i: a[i], cw) for i in range(len(loaded))]
    grids = [build_near(w, near, min_obstacles=0, gain=0) for w in one]
    return cw._replace(near=stack_near(grids, cw.n_polygons, cw.n_circles))
