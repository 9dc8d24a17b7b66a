"""The minima atlas: every critical point that descent finds, and its basin of attraction.

From a regular grid of starts over the bounds, descend (one batch); cluster the end points
of the runs that came to rest (reached the goal or stopped at a critical point); refine each
cluster's point by Newton's method on the gradient; classify it by the eigenvalues of the
Hessian (``jax.hessian``): ``goal`` (a minimum within the goal tolerance), ``local_minimum``
(both positive), ``saddle`` (one negative), ``maximum`` (both negative). Each start gets the
label of the cluster it ended in, or -1 when its run collided, oscillated, diverged or ran out
of steps (no basin), so that a plot can colour the basins and mark every spurious minimum.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from scipy.cluster.hierarchy import fcluster, linkage

import fields
from navigation.planning.descent import DescentConfig, DescentParams, Status, descend_batch

__all__ = ["CriticalPoint", "MinimaAtlas", "find_minima"]


class CriticalPoint(NamedTuple):
    """A critical point of the potential and its basin.

    Attributes:
      position: ``[2]``, metres.
      kind: ``"goal"``, ``"local_minimum"``, ``"saddle"`` or ``"maximum"``.
      potential: U at ``position``.
      basin_fraction: the share of the grid's free starts that end here.
      eigenvalues: ``[2]`` of the Hessian at ``position``, ascending.
      n_starts: how many grid starts end here.
    """

    position: np.ndarray
    kind: str
    potential: float
    basin_fraction: float
    eigenvalues: np.ndarray
    n_starts: int


@dataclasses.dataclass(frozen=True)
class MinimaAtlas:
    """Attributes:
      points: tuple of :class:`CriticalPoint`, by potential (lowest first).
      labels: ``[ny, nx]`` index into ``points`` of each start's end, -1 for no basin.
      grid: ``(x [nx], y [ny])`` the starts, metres.
      status: ``[ny, nx]`` each start's :class:`Status`.
      free: ``[ny, nx]`` whether the start was in free space.
    """

    points: tuple
    labels: np.ndarray
    grid: tuple
    status: np.ndarray
    free: np.ndarray

    def of_kind(self, kind: str) -> tuple:
        return tuple(p for p in self.points if p.kind == kind)


@functools.partial(jax.jit, static_argnames=("spec",))
def _newton(q, world, params, spec):
    grad = lambda q: jax.grad(lambda q: fields.potential(q, world, params, spec))(q)  # noqa: E731
    hess = jax.hessian(lambda q: fields.potential(q, world, params, spec))

    def step(q, _):
        h, g = hess(q), grad(q)
        dq = jnp.linalg.solve(h + 1e-12 * jnp.eye(2, dtype=q.dtype), g)
        ok = jnp.all(jnp.isfinite(dq)) & (jnp.linalg.norm(dq) < 0.5)
        return jnp.where(ok, q - dq, q), None

    q, _ = jax.lax.scan(step, q, None, length=20)
    return q, jnp.linalg.eigvalsh(hess(q)), fields.potential(q, world, params, spec), grad(q)


def find_minima(field: fields.Field, resolution: int = 41,
                params: DescentParams = DescentParams(),
                config: DescentConfig = DescentConfig(max_steps=2000, record_path=False),
                cluster_radius: float = 0.15) -> MinimaAtlas:
    """Maps the critical points that descent reaches, and their basins.

    Args:
      field: the field.
      resolution: starts per side of the grid (odd, so the centre lines are included).
      params, config: the descent (no escapes: a basin is where plain descent goes).
      cluster_radius: end points closer than this (single linkage) are one point, metres.

    Returns:
      A :class:`MinimaAtlas`.

    Examples:
      >>> import fields, navigation
      >>> atlas = navigation.find_minima(fields.Field("u_trap"), resolution=21)
      >>> sorted({p.kind for p in atlas.points}) == ["goal", "local_minimum"]
      True
    """
    if isinstance(resolution, bool) or not isinstance(resolution, (int, np.integer)) or resolution < 3:
        raise ValueError(f"find_minima: resolution must be an integer >= 3, got {resolution!r}")
    if not (np.isfinite(cluster_radius) and cluster_radius > 0):
        raise ValueError(f"find_minima: cluster_radius must be positive and finite, got {cluster_radius!r}")
    if config.escapes:
        raise ValueError("find_minima: config.escapes must be 0 (a basin is where plain descent goes)")
    cw = field.world
    xmin, ymin, xmax, ymax = (float(v) for v in np.asarray(cw.bounds))
    inset = float(cw.robot_radius) + 1e-3 * max(xmax - xmin, ymax - ymin)
    x = np.linspace(xmin + inset, xmax - inset, resolution)
    y = np.linspace(ymin + inset, ymax - inset, resolution)
    xx, yy = np.meshgrid(x, y)
    starts = np.stack([xx.ravel(), yy.ravel()], -1)
    free = np.asarray(fields.clearance(jnp.asarray(starts, cw.bounds.dtype), cw)) > 0
    run = descend_batch(field, starts, params, config)
    status = np.asarray(run.status)
    ends = np.asarray(run.final_position, float)
    rested = free & ((status == Status.REACHED) | (status == Status.LOCAL_MINIMUM))
    labels = np.full(len(starts), -1)
    points = []
    if rested.any():
        idx = np.flatnonzero(rested)
        groups = (fcluster(linkage(ends[idx], "single"), t=cluster_radius, criterion="distance")
                  if len(idx) > 1 else np.ones(1, int))
        potentials = np.asarray(run.final_potential, float)
        goal = np.asarray(cw.goal, float)
        tol = float(np.max(np.asarray(params.goal_tolerance)))
        found = []
        for gid in np.unique(groups):
            members = idx[groups == gid]
            seed = ends[members[np.argmin(potentials[members])]]
            q, eig, u, g = _newton(jnp.asarray(seed, cw.bounds.dtype), cw, field.params, field.spec)
            q, eig = np.asarray(q, float), np.sort(np.asarray(eig, float))
            if not np.all(np.isfinite(q)) or np.linalg.norm(q - seed) > cluster_radius:
                q = seed  # Newton left the cluster (a kink): keep where descent stopped.
            reached = np.any(status[members] == Status.REACHED) or np.linalg.norm(q - goal) <= tol
            if reached:
                kind = "goal"
            elif eig[0] > 0:
                kind = "local_minimum"
            elif eig[1] < 0:
                kind = "maximum"
            else:
                kind = "saddle"
            found.append((float(u), q, kind, eig, members))
        found.sort(key=lambda f: f[0])
        n_free = max(int(free.sum()), 1)
        for k, (u, q, kind, eig, members) in enumerate(found):
            labels[members] = k
            points.append(CriticalPoint(position=q, kind=kind, potential=u,
                                        basin_fraction=len(members) / n_free, eigenvalues=eig,
                                        n_starts=len(members)))
    shape = (resolution, resolution)
    return MinimaAtlas(points=tuple(points), labels=labels.reshape(shape), grid=(x, y),
                       status=status.reshape(shape), free=free.reshape(shape))
