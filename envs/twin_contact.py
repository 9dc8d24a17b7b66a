"""The twin's contacts (pure JAX): the capsules near the robot, the constraints they and a
disk workspace's wall put on its centre, and the least displacement and velocity change that
satisfy them (see :mod:`envs.twin`)."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from potnav.envs.twin_build import FAR, TOUCH, TwinParams
from potnav.fields.distance import capsule_offset

__all__ = ["near_set", "gather", "constraints", "resolve", "overlap", "SLACK"]


def near_set(p, params: TwinParams):
    """The indices ``[K]`` of the capsules near ``p``: its grid cell's."""
    ij = jnp.floor((p - params.cell_origin) / params.cell_size).astype(jnp.int32)
    ij = jnp.clip(ij, 0, params.cell_shape - 1)
    return params.cells[ij[0], ij[1]]


def gather(near, params: TwinParams):
    """The near capsules as scalars, one tuple ``(ax, ay, dx, dy, 1/|d|^2, r)`` per
    capsule (``d = b - a``), gathered once per step. Scalars, not ``[K]`` arrays: under
    vmap each becomes one ``[N]`` vector, which is what XLA vectorises on a CPU."""
    a, b, r = params.cap_a[near], params.cap_b[near], params.cap_r[near]
    out = []
    for k in range(near.shape[-1]):
        dx, dy = b[k, 0] - a[k, 0], b[k, 1] - a[k, 1]
        len2 = dx * dx + dy * dy
        inv = jnp.where(len2 > 0, 1.0 / jnp.where(len2 > 0, len2, 1.0), 0.0)
        out.append((a[k, 0], a[k, 1], dx, dy, inv, r[k]))
    return tuple(out)


def _disk_wall(px, py, params: TwinParams):
    """The constraint ``(distance, nx, ny)`` of a disk workspace's circle (far away in a
    box world, whose sides are capsules)."""
    w = params.world
    ox, oy = px - w.disk[0], py - w.disk[1]
    r2 = ox * ox + oy * oy
    ok = r2 > 0
    rc = jnp.where(ok, jnp.sqrt(jnp.where(ok, r2, 1.0)), 0.0)
    inv = jnp.where(ok, 1.0 / jnp.where(ok, rc, 1.0), 0.0)
    return (jnp.where(w.is_disk, w.disk[2] - rc, FAR), -ox * inv, -oy * inv)


def constraints(px, py, near, params: TwinParams):
    """Every constraint ``(distance, nx, ny)`` of the robot's centre: the near capsules
    (from :func:`gather`, the box's sides among them) and a disk workspace's circle, each
    normal a unit vector away from it."""
    out = []
    for ax, ay, dx, dy, inv, r in near:
        ox, oy = capsule_offset(px, py, ax, ay, dx, dy, inv)
        # The centre is never on a capsule's core (an overlap is under one substep's move,
        # less than the radius): n2 > 0, and the floor only keeps a pad's arithmetic finite.
        n2 = jnp.maximum(ox * ox + oy * oy, 1e-30)
        k = jax.lax.rsqrt(n2)
        out.append((n2 * k - r, ox * k, oy * k))
    return out + [_disk_wall(px, py, params)]


#: The slack of a feasibility check in :func:`_least_norm` (a fraction of the radius for a
#: displacement, of ``max_speed`` for a velocity): rounding, not an overlap let through.
SLACK = 1e-5
#: Two constraints whose normals are closer to parallel than this (the sine of the angle
#: between them, that of a wedge's opening) are not intersected: their offset lines meet
#: far away, or nowhere.
_PARALLEL = 1e-4


def _most_violated(cons, dx=None, dy=None):
    """The constraint ``(nx, ny, b)`` of ``cons`` that the displacement ``(dx, dy)`` (none:
    0) violates most, and by how much (``b - n . delta``; negative: none)."""
    cx, cy, cb = cons[0]
    worst = cb if dx is None else cb - (cx * dx + cy * dy)
    for nx, ny, b in cons[1:]:
        v = b if dx is None else b - (nx * dx + ny * dy)
        more = v > worst
        worst = jnp.where(more, v, worst)
        cx, cy, cb = jnp.where(more, nx, cx), jnp.where(more, ny, cy), jnp.where(more, b, cb)
    return cx, cy, cb, worst


def _least_norm(cons, tol, apex=None):
    r"""The least displacement :math:`\delta` with :math:`n_i \cdot \delta \ge b_i` for the
    constraints ``(nx, ny, b)`` of ``cons`` (unit normals; a ``b`` far below zero never
    binds): two iterations of the dual active-set method in two unknowns. The first
    projects onto the most violated constraint A; the second takes the one C most
    violated after that, and the least displacement that satisfies both: C's projection
    if that satisfies A (to ``tol``), else the intersection of their offset lines
    (``apex`` if every line passes through it), else (parallel or opposed normals:
    enclosed) the first's. Exact when what binds is A and C (a wedge of any angle, a
    corner, a gap narrower than the robot), or A alone; anything left is undone at the
    next substep. Gauss-Seidel instead converges as :math:`\cos^2` of a wedge's angle per
    sweep: hundreds of sweeps in a 5° pocket, thousands in a 2° one. Returns
    ``(dx, dy)``."""
    ax, ay, ab, _ = _most_violated(cons)
    k = jnp.maximum(ab, 0.0)  # (nothing violated: no displacement)
    dx, dy = k * ax, k * ay
    cx, cy, cb, worst = _most_violated(cons, dx, dy)
    k = jnp.maximum(cb, 0.0)
    ex, ey = k * cx, k * cy
    alone = ax * ex + ay * ey >= ab - tol
    det = ax * cy - ay * cx
    meet = jnp.abs(det) > _PARALLEL
    if apex is None:
        inv = 1.0 / jnp.where(meet, det, 1.0)
        qx, qy = (ab * cy - cb * ay) * inv, (ax * cb - cx * ab) * inv
    else:
        qx, qy = apex
    go = worst > 0
    dx = jnp.where(go & alone, ex, jnp.where(go & meet, qx, dx))
    dy = jnp.where(go & alone, ey, jnp.where(go & meet, qy, dy))
    return dx, dy


def resolve(px, py, vx, vy, near, params: TwinParams, radius):
    """Undo the overlap with every constraint by the least displacement, and remove the
    velocity into those touched by the least change (:func:`_least_norm`, on the
    constraints linearised at the substep's position: exact for straight edges, a wedge
    of any angle included; the velocity's lines all pass through a velocity of 0). Returns
    the new position and velocity and whether the robot touched something."""
    cons = constraints(px, py, near, params)
    dx, dy = _least_norm([(nx, ny, radius - d) for d, nx, ny in cons], SLACK * radius)
    into = []
    touched = jnp.zeros(px.shape, bool)
    for d, nx, ny in cons:
        touch = d + nx * dx + ny * dy - radius < TOUCH * radius
        touched = touched | touch
        into.append((nx, ny, jnp.where(touch, -(vx * nx + vy * ny), -FAR)))
    wx, wy = _least_norm(into, SLACK * params.max_speed, (-vx, -vy))
    return px + dx, py + dy, vx + wx, vy + wy, touched


def overlap(px, py, near, params, radius):
    """The deepest overlap of the robot with a constraint (m; negative: clear)."""
    cons = constraints(px, py, near, params)
    worst = radius - cons[0][0]
    for d, _, _ in cons[1:]:
        worst = jnp.maximum(worst, radius - d)
    return worst
