"""The minima atlas: every critical point that descent finds, and its basin of attraction.

From a regular grid of starts over the bounds, descend (one batch). The runs that reached
the goal form its basin. The end points of the runs that came to rest elsewhere (at a
critical point) are clustered, each cluster's point refined by Newton's method on the
gradient and classified by the eigenvalues of the Hessian (``jax.hessian``): ``goal`` (within
the goal tolerance of the goal: its basin joins the goal's), ``local_minimum`` (both
positive; also a minimum that the repulsion has moved a little off the goal), ``saddle``
(one negative), ``maximum`` (both negative). Each start gets the
label of the cluster it ended in, or -1 when its run collided, oscillated, diverged or ran out
of steps (no basin), so that a plot can colour the basins and mark every spurious minimum.

A critical point has a vanishing gradient, relative to the field's scale: the atlas's
``gradient_scale`` is the median gradient norm over the grid's free starts, and a gradient
norm of at most ``max(gradient_tolerance, STALL_RELATIVE * gradient_scale)`` vanishes
(``STALL_RELATIVE`` = 1e-3; where Newton's method ends, or else where the descent stopped). A
cluster where descents stopped without one is a ``stall``, at the descent's own end point:
a descent pressed against something (``against``: ``"obstacle"``, ``"wall"`` or, for an
arm, ``"joint_stop"``: its clearance there is at most ``stall_tolerance``; the safeguard
shortens each step to a fraction of the clearance, so a descent that the gradient pushes
into an obstacle creeps towards it and stops), or one stopped in free space on a kink of a
non-smooth field (``against`` is ``""``). Its Hessian's signature means nothing there.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from scipy.cluster.hierarchy import fcluster, linkage

from potnav.fields.distance import workspace_distance
from potnav.fields.memory import check_memory
from potnav.navigation.planning.descent import DescentConfig, DescentParams, Status, descend_batch
from potnav.worlds.checks import fail, integer, positive

__all__ = ["CriticalPoint", "MinimaAtlas", "find_minima", "CRITICAL_KINDS", "STALL_RELATIVE"]

#: The kinds of :class:`CriticalPoint`: the critical points by the Hessian, and ``stall``.
CRITICAL_KINDS = ("goal", "local_minimum", "saddle", "maximum", "stall")
#: A gradient at most this fraction of the field's scale (``MinimaAtlas.gradient_scale``)
#: vanishes (or at most the descent's own ``gradient_tolerance``).
STALL_RELATIVE = 1e-3


class CriticalPoint(NamedTuple):
    """A critical point of the potential and its basin.

    Attributes:
      position: ``[2]``, metres.
      kind: ``"goal"``, ``"local_minimum"``, ``"saddle"``, ``"maximum"`` or ``"stall"``
        (not a critical point: where descents stopped with a gradient that does not vanish;
        see the module docstring).
      potential: U at ``position``.
      basin_fraction: the share of the grid's free starts that end here.
      eigenvalues: ``[2]`` of the Hessian at ``position``, ascending.
      n_starts: how many grid starts end here.
      gradient_norm: the gradient norm at ``position``.
      against: for a ``stall``, what the descents are pressed against: ``"obstacle"``,
        ``"wall"``, ``"joint_stop"`` (an arm's joint limit) or ``""`` (nothing: a kink in
        free space); ``""`` for every other kind.
    """

    position: np.ndarray
    kind: str
    potential: float
    basin_fraction: float
    eigenvalues: np.ndarray
    n_starts: int
    gradient_norm: float = 0.0
    against: str = ""


@dataclasses.dataclass(frozen=True)
class MinimaAtlas:
    """Attributes:
    points: tuple of :class:`CriticalPoint`, by potential (lowest first).
    labels: ``[ny, nx]`` index into ``points`` of each start's end, -1 for no basin.
    grid: ``(x [nx], y [ny])`` the starts, metres.
    status: ``[ny, nx]`` each start's :class:`Status`.
    free: ``[ny, nx]`` whether the start was in free space.
    gradient_scale: the median gradient norm over the free starts: the field's
      scale, against which a gradient vanishes (see the module docstring).
    """

    points: tuple
    labels: np.ndarray
    grid: tuple
    status: np.ndarray
    free: np.ndarray
    gradient_scale: float = float("nan")

    def of_kind(self, kind: str) -> tuple:
        return tuple(p for p in self.points if p.kind == kind)


def _value(field):
    return lambda q: field.value_xy(q[0], q[1], "total")  # noqa: E731  [2] -> []


@jax.jit
def _newton(q, field):
    grad = jax.grad(_value(field))
    hess = jax.hessian(_value(field))

    def step(q, _):
        h, g = hess(q), grad(q)
        dq = jnp.linalg.solve(h + 1e-12 * jnp.eye(2, dtype=q.dtype), g)
        ok = jnp.all(jnp.isfinite(dq)) & (jnp.linalg.norm(dq) < 0.5)
        return jnp.where(ok, q - dq, q), None

    q, _ = jax.lax.scan(step, q, None, length=20)
    return q, jnp.linalg.eigvalsh(hess(q)), _value(field)(q), grad(q)


@jax.jit
def _newton_at(q, field):
    """The Hessian's eigenvalues and the potential at ``q`` itself (no Newton steps)."""
    u = _value(field)
    return q, jnp.linalg.eigvalsh(jax.hessian(u)(q)), u(q), jax.grad(u)(q)


def find_minima(
    field,
    resolution: int = 41,
    params: DescentParams = DescentParams(),
    config: DescentConfig = DescentConfig(max_steps=2000, record_path=False),
    cluster_radius: float = 0.15,
    *,
    devices=None,
    progress: Callable[[int, int], None] | None = None,
) -> MinimaAtlas:
    """Maps the critical points that descent reaches, and their basins.

    Args:
      field: a field of any kind (:data:`fields.KINDS`).
      resolution: starts per side of the grid (odd, so the centre lines are included).
      params, config: the descent (no escapes: a basin is where plain descent goes).
      cluster_radius: end points closer than this (single linkage) are one point, metres.
      devices: where the descents run (see :func:`navigation.descend_batch`).
      progress: called as ``progress(done, total)`` as the grid's descents finish.

    Returns:
      A :class:`MinimaAtlas`.

    Examples:
      >>> from potnav import fields, navigation
      >>> atlas = navigation.find_minima(fields.Field("u_trap"), resolution=21)
      >>> sorted({p.kind for p in atlas.points}) == ["goal", "local_minimum"]
      True
    """
    resolution = integer("find_minima", "resolution", resolution, 3)
    cluster_radius = positive("find_minima", "cluster_radius", cluster_radius)
    if config.escapes:
        fail(
            "find_minima",
            "config.escapes",
            "0 (a basin is where plain descent goes)",
            config.escapes,
        )
    check_memory(
        512 * resolution**2,
        f"find_minima: a grid of {resolution} x {resolution} starts (resolution)",
    )
    cw = field.world
    x, y, starts = _grid_starts(cw, resolution)
    free = np.asarray(field.clearance(jnp.asarray(starts, cw.bounds.dtype))) > 0
    scale = _gradient_scale(field, starts[free])
    points_of = _Classifier(
        field,
        params,
        cluster_radius,
        vanishing=max(float(np.max(np.asarray(params.gradient_tolerance))), STALL_RELATIVE * scale),
    )
    run = descend_batch(field, starts, params, config, devices=devices, progress=progress)
    status = np.asarray(run.status)
    labels = np.full(len(starts), -1)
    found = points_of(
        free & (status == Status.REACHED),
        free & (status == Status.LOCAL_MINIMUM),
        np.asarray(run.final_position, float),
        np.asarray(run.final_potential, float),
    )
    found.sort(key=lambda f: f[0])
    n_free = max(int(free.sum()), 1)
    points = []
    for k, (u, q, kind, eig, members, gn, by) in enumerate(found):
        labels[members] = k
        points.append(
            CriticalPoint(
                position=q,
                kind=kind,
                potential=u,
                basin_fraction=len(members) / n_free,
                eigenvalues=eig,
                n_starts=len(members),
                gradient_norm=gn,
                against=by,
            )
        )
    shape = (resolution, resolution)
    return MinimaAtlas(
        points=tuple(points),
        labels=labels.reshape(shape),
        grid=(x, y),
        status=status.reshape(shape),
        free=free.reshape(shape),
        gradient_scale=scale,
    )


def _grid_starts(cw, resolution):
    """The atlas's grid of starts, inset from the bounds by the robot radius (and a hair):
    ``x`` ``[n]``, ``y`` ``[n]`` and the starts ``[n * n, 2]``."""
    xmin, ymin, xmax, ymax = (float(v) for v in np.asarray(cw.bounds))
    inset = float(cw.robot_radius) + 1e-3 * max(xmax - xmin, ymax - ymin)
    x = np.linspace(xmin + inset, xmax - inset, resolution)
    y = np.linspace(ymin + inset, ymax - inset, resolution)
    xx, yy = np.meshgrid(x, y)
    return x, y, np.stack([xx.ravel(), yy.ravel()], -1)


def _gradient_scale(field, free_starts) -> float:
    """The field's scale: the median gradient norm over the free starts (0 if none)."""
    g_free = np.asarray(field.gradient(jnp.asarray(free_starts, field.world.bounds.dtype)), float)
    g_norm = np.linalg.norm(g_free, axis=-1)
    return float(np.median(g_norm[np.isfinite(g_norm)])) if np.isfinite(g_norm).any() else 0.0


class _Classifier:
    """Where the descents ended, as critical points: clustered, refined by Newton's method
    where the gradient vanishes, classified by the Hessian, or labelled stalls."""

    def __init__(self, field, params, cluster_radius, vanishing):
        self.field, self.cw = field, field.world
        self.cluster_radius, self.vanishing = cluster_radius, vanishing
        self.pressed = float(np.max(np.asarray(params.stall_tolerance)))
        self.tol = float(np.max(np.asarray(params.goal_tolerance)))

    def hessian_at(self, q):
        _, eig, u, g = _newton_at(jnp.asarray(q, self.cw.bounds.dtype), self.field)
        return np.sort(np.asarray(eig, float)), float(u), float(np.linalg.norm(np.asarray(g)))

    def refine(self, seed):
        """Newton's point from ``seed`` if its gradient vanishes (within the cluster), else
        ``seed`` itself: ``(q, eigenvalues, U, |grad U|)``."""
        q, eig, u, g = _newton(jnp.asarray(seed, self.cw.bounds.dtype), self.field)
        q, gn = np.asarray(q, float), float(np.linalg.norm(np.asarray(g)))
        if (
            np.all(np.isfinite(q))
            and np.linalg.norm(q - seed) <= self.cluster_radius
            and gn <= self.vanishing
        ):
            return q, np.sort(np.asarray(eig, float)), float(u), gn
        # Newton left the cluster (a kink) or found no critical point: where descent stopped.
        return (np.asarray(seed, float), *self.hessian_at(seed))

    def against(self, q):
        """What a stall at ``q`` is pressed against (see :class:`CriticalPoint`)."""
        cw, pressed = self.cw, self.pressed
        qd = jnp.asarray(q, cw.bounds.dtype)
        c = float(self.field.clearance(qd))
        if not c <= pressed:
            return ""
        wall = float(workspace_distance(qd[0], qd[1], cw) - cw.robot_radius)
        if wall <= c + pressed:
            return "joint_stop" if getattr(self.field, "kind", "") == "arm" else "wall"
        return "obstacle"

    def __call__(self, reached, rested, ends, potentials) -> list:
        """``(U, q, kind, eigenvalues, members, |grad U|, against)`` of every point found."""
        goal = np.asarray(self.cw.goal, float)
        tol, vanishing = self.tol, self.vanishing
        # The goal's basin: the runs that reached it, and any minimum found within the goal
        # tolerance of it. A minimum farther off is a local minimum, however near the goal:
        # the runs that reached the goal stopped there and are never clustered with those
        # that came to rest elsewhere.
        goal_members = [np.flatnonzero(reached)]
        found = []
        if rested.any():
            idx = np.flatnonzero(rested)
            groups = (
                fcluster(linkage(ends[idx], "single"), t=self.cluster_radius, criterion="distance")
                if len(idx) > 1
                else np.ones(1, int)
            )
            for gid in np.unique(groups):
                members = idx[groups == gid]
                q, eig, u, gn = self.refine(ends[members[np.argmin(potentials[members])]])
                if np.linalg.norm(q - goal) <= tol:
                    goal_members.append(members)
                    continue
                if gn > vanishing:  # no critical point: the descents stalled here
                    found.append((u, q, "stall", eig, members, gn, self.against(q)))
                    continue
                kind = "local_minimum" if eig[0] > 0 else "maximum" if eig[1] < 0 else "saddle"
                found.append((u, q, kind, eig, members, gn, ""))
        goal_members = np.concatenate(goal_members)
        if len(goal_members):
            q, eig, u, gn = self.refine(goal)
            if np.linalg.norm(q - goal) > tol:  # the field's minimum is off the goal
                q, (eig, u, gn) = goal, self.hessian_at(goal)
            found.append((u, q, "goal", eig, goal_members, gn, ""))
        return found
