r"""The JAX twin of :class:`envs.PotentialNavEnv`: the same robot, observations and rewards
as pure functions that jit and vmap over thousands of envs and over worlds.

gymnax's interface: ``twin.reset(key, params) -> (obs, state)`` and
``twin.step(key, state, action, params) -> (obs, state, reward, terminated, truncated,
info)``, with ``state`` a :class:`TwinState` and ``params`` a :class:`TwinParams` (pytrees:
the compiled world, the robot's numbers, the field's, the rewards'); the static choices
(observation layout, substeps, episode end) are the :class:`PointNavTwin`'s own. ``step``
does not reset; :class:`AutoReset` does, as gymnax's environments and Brax's wrappers do.

>>> import jax
>>> from potnav import envs
>>> twin, params = envs.make_twin("open")
>>> obs, state = twin.reset(jax.random.key(0), params)
>>> obs, state, reward, terminated, truncated, info = twin.step(
...     jax.random.key(1), state, jax.numpy.array([1.0, 1.0]), params)
>>> obs.shape, bool(info["contact"])
((6,), False)

The robot is the Pymunk env's (:mod:`envs.simulation`): a disk of the world's radius and
mass ``m`` driven by a force held for ``dt``, integrated in ``substeps`` steps of
:math:`h` in Chipmunk's order (the position with the previous velocity, then
:math:`v \leftarrow \gamma v + (F/m) h` with the same drag :math:`\gamma`), so that in free
space the two agree to rounding. Contacts are frictionless and inelastic, from the exact
distances: after every substep the overlap with the obstacles and walls is undone by the
least displacement, as the Pymunk env undoes it (over the two constraints, linearised at
the substep's position, that bind most: exact for a wedge of any angle), and the velocity
loses its part into them by the least change (none is left into either side of a wedge).
A substep moves the robot less than its radius (:class:`envs.RobotParams` refuses more),
so it cannot tunnel.

Contacts look only at the obstacles near the robot: the primitives (polygon edges, circles)
within reach of a cell of a grid laid over the world when the params are built, where
reach is the robot radius plus 1.5 times the longest move of one step plus 1 cm, so that
every primitive the robot can touch during a step starting in that cell is among them
(an exact bound, checked by the tests against shapely). The observation's gradient and the
info's clearance are :mod:`fields`' own, over the whole world.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from gymnasium import spaces

from potnav import fields
from potnav import worlds
from potnav.envs.env import MAX_RAYS, PotentialNavEnv, resolve_world
from potnav.envs.simulation import RobotParams
from potnav.worlds.checks import ParameterError, fail, finite, integer, positive

__all__ = ["TwinParams", "TwinState", "PointNavTwin", "AutoReset", "make_twin", "twin_params",
           "near_primitives", "capsules", "START_TABLE"]

#: Free points drawn when the params are built, from which random starts and goals are
#: picked (uniform over the free space, as the Pymunk env samples them).
START_TABLE = 4096
#: The contact grid's cell (m), or the world's extent over :data:`_MAX_CELLS` if larger.
CELL = 0.125
_MAX_CELLS = 128
#: A contact counts from this overlap on (a fraction of the radius): a robot resting
#: against a wall after its overlap was undone touches it.
TOUCH = 1e-4
_FAR = 1e6
#: The step counter is int32: an episode that is never truncated ends at its largest value.
_NEVER = 2**31 - 1


class TwinParams(NamedTuple):
    """The numbers of a twin (a pytree: stacked on a leading axis, worlds vmap).

    ``world`` is :mod:`fields`' compiled world (its goal the world's); ``field`` the
    :class:`fields.FieldParams` of the observation's gradient; ``cap_a``, ``cap_b``,
    ``cap_r`` the contact primitives as capsules (a polygon edge is a segment of radius
    0, a circle a point with its radius), ``cells`` ``[nx, ny, K]`` their indices near
    each grid cell (``cell_origin``, ``cell_size``, ``cell_shape``); ``starts`` free
    points for random starts and goals; then the robot's and the rewards' numbers, as the
    Pymunk env names them.
    """

    world: fields.CompiledWorld
    field: fields.FieldParams
    cap_a: Any
    cap_b: Any
    cap_r: Any
    cells: Any
    cell_origin: Any
    cell_size: Any
    cell_shape: Any
    starts: Any
    mass: Any
    max_force: Any
    max_speed: Any
    dt: Any
    goal_tolerance: Any
    progress_weight: Any
    success_bonus: Any
    collision_penalty: Any
    control_cost: Any
    max_episode_steps: Any


class TwinState(NamedTuple):
    """One env's state: ``position``, ``velocity`` (m, m/s), the episode's ``goal``, the
    ``distance`` to it after the last step, and the steps taken ``time``."""

    position: Any
    velocity: Any
    goal: Any
    distance: Any
    time: Any


# -- building the params (host side, NumPy) -----------------------------------------------
def capsules(world: worlds.World):
    """The world's obstacles as capsules: edges (radius 0), circles (a point and radius),
    and the bounds box's four sides (a disk workspace's circle is not a capsule: it is the
    one constraint every substep checks)."""
    a, b, r = [], [], []
    if world.workspace is None:
        xmin, ymin, xmax, ymax = (float(v) for v in world.bounds)
        corners = [(xmin, ymin), (xmax, ymin), (xmax, ymax), (xmin, ymax), (xmin, ymin)]
        for p, q in zip(corners[:-1], corners[1:]):
            a.append(p), b.append(q), r.append(0.0)
    for o in world.obstacles:
        if o.is_circle:
            c = tuple(map(float, o.shape.center))
            a.append(c), b.append(c), r.append(float(o.shape.radius))
            continue
        for ring in [o.shape.exterior, *o.shape.interiors]:
            xy = np.asarray(ring.coords, float)
            for p, q in zip(xy[:-1], xy[1:]):
                a.append(tuple(p)), b.append(tuple(q)), r.append(0.0)
    a.append((_FAR, _FAR)), b.append((_FAR, _FAR)), r.append(0.0)  # the pad, last
    return np.array(a), np.array(b), np.array(r)


def _capsule_distance_np(q, a, b, r):
    """Distances ``[len(q), len(a)]`` from points ``q`` ``[n, 2]`` to capsules."""
    d = b - a
    len2 = np.sum(d * d, axis=1)
    inv = np.where(len2 > 0, 1.0 / np.where(len2 > 0, len2, 1.0), 0.0)
    u = q[:, None, :] - a[None]
    t = np.clip(np.sum(u * d[None], axis=2) * inv, 0.0, 1.0)
    rr = u - t[..., None] * d[None]
    return np.hypot(rr[..., 0], rr[..., 1]) - r[None]


def reach(robot: RobotParams, robot_radius: float) -> float:
    """How far from a step's start the robot's surface can touch something during the step
    (m): its radius, 1.5 times the longest move of one step and 1 cm."""
    return robot_radius + 1.5 * math.sqrt(2.0) * robot.max_speed * robot.dt + 0.01


def near_primitives(world: worlds.World, robot: RobotParams = RobotParams()):
    """The contact grid of ``world``: ``(origin, cell, cells)`` with ``cells`` ``[nx, ny,
    K]`` the indices (into :func:`capsules`' arrays; the pad is the last) of every capsule
    within :func:`reach` of some point of each cell."""
    xmin, ymin, xmax, ymax = (float(v) for v in world.bounds)
    cell = max(CELL, max(xmax - xmin, ymax - ymin) / _MAX_CELLS)
    nx, ny = max(1, math.ceil((xmax - xmin) / cell)), max(1, math.ceil((ymax - ymin) / cell))
    a, b, r = capsules(world)
    cx = xmin + (np.arange(nx) + 0.5) * cell
    cy = ymin + (np.arange(ny) + 0.5) * cell
    centres = np.stack(np.meshgrid(cx, cy, indexing="ij"), axis=-1).reshape(-1, 2)
    d = _capsule_distance_np(centres, a[:-1], b[:-1], r[:-1])
    near = d <= reach(robot, world.robot_radius) + cell * math.sqrt(0.5) + 1e-9
    k = max(1, int(near.sum(axis=1).max(initial=0)))
    pad = len(a) - 1
    table = np.full((nx * ny, k), pad, np.int32)
    for i, row in enumerate(near):
        idx = np.flatnonzero(row)
        table[i, :len(idx)] = idx
    return (xmin, ymin), cell, table.reshape(nx, ny, k)


def _one_params(world: worlds.World, robot, field_params, rewards, max_steps, seed, dtype,
                sizes=None, grid=None):
    a, b, r = capsules(world)
    origin, cell, table = grid if grid is not None else near_primitives(world, robot)
    if sizes is not None:  # pad to the stack's sizes: capsules, grid, near set
        n_cap, gx, gy, gk = sizes
        pad_a = np.full((n_cap, 2), _FAR)
        pad_a[:len(a) - 1] = a[:-1]
        pad_b = np.full((n_cap, 2), _FAR)
        pad_b[:len(b) - 1] = b[:-1]
        pad_r = np.zeros(n_cap)
        pad_r[:len(r) - 1] = r[:-1]
        t = np.full((gx, gy, gk), n_cap - 1, np.int32)
        t[:table.shape[0], :table.shape[1], :table.shape[2]] = np.where(
            table == len(a) - 1, n_cap - 1, table)
        a, b, r, table_ = pad_a, pad_b, pad_r, t
        shape = table.shape[:2]
    else:
        table_, shape = table, table.shape[:2]
    starts = worlds.sample_free(world, START_TABLE, np.random.default_rng(seed),
                                margin=world.robot_radius)
    f = lambda v: jnp.asarray(v, dtype)  # noqa: E731
    return dict(field=fields.FieldParams(*(f(v) for v in field_params)),
                cap_a=f(a), cap_b=f(b), cap_r=f(r), cells=jnp.asarray(table_, jnp.int32),
                cell_origin=f(origin), cell_size=f(cell),
                cell_shape=jnp.asarray(shape, jnp.int32), starts=f(starts),
                mass=f(robot.mass), max_force=f(robot.max_force), max_speed=f(robot.max_speed),
                dt=f(robot.dt), max_episode_steps=jnp.asarray(max_steps, jnp.int32),
                **{k: f(v) for k, v in rewards.items()})


def twin_params(world, *, robot: RobotParams = RobotParams(),
                field_params: fields.FieldParams = fields.FieldParams(),
                goal_tolerance: float = 0.1, progress_weight: float = 1.0,
                success_bonus: float = 10.0, collision_penalty: float = 1.0,
                control_cost: float = 0.01, max_episode_steps: int = 1000,
                seed: int = 0, dtype=None) -> TwinParams:
    """:class:`TwinParams` for one world (a name, a path, a :class:`worlds.World` or
    ``"random:SEED"``), or for a list of them stacked on a leading axis (padded to common
    sizes, as :func:`fields.compile_worlds`; vmap the twin over it). The keywords are the
    Pymunk env's; ``seed`` draws the table of free starts; ``dtype`` defaults to JAX's
    float (float64 under ``jax_enable_x64``)."""
    many = isinstance(world, (list, tuple))
    loaded = [resolve_world(w) for w in (world if many else [world])]
    if not loaded:
        raise ParameterError("twin_params: no worlds given")
    if not isinstance(robot, RobotParams):
        fail("twin_params", "robot", "an envs.RobotParams", robot)
    for w in loaded:
        robot.validate(w.robot_radius)
    field_params = field_params.validate()
    try:
        field_params = fields.FieldParams(*(float(v) for v in field_params))
    except TypeError:
        fail("twin_params", "field_params", "scalars (one field per world)", field_params)
    me = "twin_params"
    rewards = dict(goal_tolerance=positive(me, "goal_tolerance", goal_tolerance),
                   progress_weight=finite(me, "progress_weight", progress_weight),
                   success_bonus=finite(me, "success_bonus", success_bonus),
                   collision_penalty=finite(me, "collision_penalty", collision_penalty),
                   control_cost=finite(me, "control_cost", control_cost))
    max_steps = integer(me, "max_episode_steps", max_episode_steps, 1, _NEVER)
    dtype = dtype or jnp.result_type(float)
    if not many:
        w = loaded[0]
        return TwinParams(world=fields.compile_world(w, dtype=dtype),
                          **_one_params(w, robot, field_params, rewards, max_steps, seed, dtype))
    grids = [near_primitives(w, robot) for w in loaded]
    sizes = (max(len(capsules(w)[0]) for w in loaded),
             *(max(g[2].shape[i] for g in grids) for i in range(3)))
    each = [_one_params(w, robot, field_params, rewards, max_steps, seed, dtype, sizes, g)
            for w, g in zip(loaded, grids)]
    stacked = {k: jax.tree.map(lambda *v: jnp.stack(v), *[e[k] for e in each]) for k in each[0]}
    return TwinParams(world=fields.compile_worlds(loaded, dtype=dtype), **stacked)


# -- the dynamics (pure JAX) ----------------------------------------------------------------
def _near_set(p, params: TwinParams):
    """The indices ``[K]`` of the capsules near ``p``: its grid cell's."""
    ij = jnp.floor((p - params.cell_origin) / params.cell_size).astype(jnp.int32)
    ij = jnp.clip(ij, 0, params.cell_shape - 1)
    return params.cells[ij[0], ij[1]]


def _gather(near, params: TwinParams):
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
    return (jnp.where(w.is_disk, w.disk[2] - rc, _FAR), -ox * inv, -oy * inv)


def _constraints(px, py, near, params: TwinParams):
    """Every constraint ``(distance, nx, ny)`` of the robot's centre: the near capsules
    (from :func:`_gather`, the box's sides among them) and a disk workspace's circle, each
    normal a unit vector away from it."""
    out = []
    for ax, ay, dx, dy, inv, r in near:
        ux, uy = px - ax, py - ay
        t = jnp.clip((ux * dx + uy * dy) * inv, 0.0, 1.0)
        ox, oy = ux - t * dx, uy - t * dy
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


def _resolve(px, py, vx, vy, near, params: TwinParams, radius):
    """Undo the overlap with every constraint by the least displacement, and remove the
    velocity into those touched by the least change (:func:`_least_norm`, on the
    constraints linearised at the substep's position: exact for straight edges, a wedge
    of any angle included; the velocity's lines all pass through a velocity of 0). Returns
    the new position and velocity and whether the robot touched something."""
    cons = _constraints(px, py, near, params)
    dx, dy = _least_norm([(nx, ny, radius - d) for d, nx, ny in cons], SLACK * radius)
    into = []
    touched = jnp.zeros(px.shape, bool)
    for d, nx, ny in cons:
        touch = d + nx * dx + ny * dy - radius < TOUCH * radius
        touched = touched | touch
        into.append((nx, ny, jnp.where(touch, -(vx * nx + vy * ny), -_FAR)))
    wx, wy = _least_norm(into, SLACK * params.max_speed, (-vx, -vy))
    return px + dx, py + dy, vx + wx, vy + wy, touched


def _overlap(px, py, near, params, radius):
    """The deepest overlap of the robot with a constraint (m; negative: clear)."""
    cons = _constraints(px, py, near, params)
    worst = radius - cons[0][0]
    for d, _, _ in cons[1:]:
        worst = jnp.maximum(worst, radius - d)
    return worst


class PointNavTwin:
    """The twin of a :class:`envs.PotentialNavEnv` (its static choices: observation
    layout, substeps, starts and goals, episode end). :func:`make_twin` builds one with its
    :class:`TwinParams`; :meth:`from_env` copies a Pymunk env's settings.

    The observation, reward, termination and info are the Pymunk env's (see its docstring),
    with the gradient of the additive field (:class:`fields.Field` with ``field_spec``)
    and the range scan from exact distances. With ``diagnostics``, ``info`` also has
    ``penetration``: the deepest overlap left at the end of a substep during the step (m;
    the near capsules and walls, measured once more after the contact step).
    """

    def __init__(self, *, substeps: int = 10, gradient_obs: bool = False,
                 gradient_cap: float = 10.0, n_rays: int = 0, scan_range: float = 2.0,
                 field_spec: fields.FieldSpec = fields.FieldSpec(),
                 random_start: bool = False, random_goal: bool = False,
                 terminate_on_collision: bool = False, min_goal_distance: float = 1.0,
                 diagnostics: bool = False):
        me = "PointNavTwin"
        self.diagnostics = bool(diagnostics)
        self.substeps = integer(me, "substeps", substeps, 1)
        self.gradient_obs = bool(gradient_obs)
        self.gradient_cap = positive(me, "gradient_cap", gradient_cap)
        self.n_rays = integer(me, "n_rays", n_rays, 0, MAX_RAYS)
        self.scan_range = positive(me, "scan_range", scan_range)
        if not isinstance(field_spec, fields.FieldSpec):
            fail(me, "field_spec", "a fields.FieldSpec", field_spec)
        self.field_spec = field_spec
        self.random_start, self.random_goal = bool(random_start), bool(random_goal)
        self.terminate_on_collision = bool(terminate_on_collision)
        self.min_goal_distance = positive(me, "min_goal_distance", min_goal_distance, zero=True)
        k = np.arange(self.n_rays)
        self._rays = np.stack([np.cos(2 * np.pi * k / max(self.n_rays, 1)),
                               np.sin(2 * np.pi * k / max(self.n_rays, 1))], axis=1)

    @classmethod
    def from_env(cls, env, *, seed: int = 0, dtype=None):
        """The twin of a Pymunk env (or a wrapper of one) and its params: the same world,
        robot, field, observation and rewards (the additive field only)."""
        u = env.unwrapped if hasattr(env, "unwrapped") else env
        if not isinstance(u, PotentialNavEnv):
            fail("PointNavTwin.from_env", "env", "a PotentialNavEnv", env)
        if u.field is not None:
            raise ParameterError("PointNavTwin.from_env: the twin observes the additive field's "
                                 f"gradient only, not the env's {type(u.field).__name__}")
        twin = cls(substeps=u.robot.params.substeps, gradient_obs=u.gradient_obs,
                   gradient_cap=u.gradient_cap, n_rays=u.n_rays, scan_range=u.scan_range,
                   field_spec=u.field_spec, random_start=u.random_start,
                   random_goal=u.random_goal, terminate_on_collision=u.terminate_on_collision)
        steps = u.max_episode_steps if u.max_episode_steps is not None else _NEVER
        params = twin_params(u.world, robot=u.robot.params, field_params=u.field_params,
                             goal_tolerance=u.goal_tolerance, progress_weight=u.progress_weight,
                             success_bonus=u.success_bonus, collision_penalty=u.collision_penalty,
                             control_cost=u.control_cost, max_episode_steps=steps, seed=seed,
                             dtype=dtype)
        return twin, params

    # -- spaces ---------------------------------------------------------------------------
    @property
    def observation_size(self) -> int:
        return 6 + 2 * self.gradient_obs + self.n_rays

    def observation_bounds(self, params: TwinParams):
        """``(low, high)`` of the observation, as the Pymunk env's box."""
        b = params.world.bounds
        w, h = b[..., 2] - b[..., 0], b[..., 3] - b[..., 1]
        vb = 1.5 * params.max_speed
        low = [b[..., 0], b[..., 1], -vb, -vb, -w, -h]
        high = [b[..., 2], b[..., 3], vb, vb, w, h]
        cap = jnp.full_like(w, self.gradient_cap)
        if self.gradient_obs:
            low += [-cap, -cap]
            high += [cap, cap]
        low += [jnp.zeros_like(w)] * self.n_rays
        high += [jnp.full_like(w, self.scan_range)] * self.n_rays
        return jnp.stack(low, axis=-1), jnp.stack(high, axis=-1)

    def observation_space(self, params: TwinParams) -> spaces.Box:
        low, high = (np.asarray(v, np.float32) for v in self.observation_bounds(params))
        return spaces.Box(low, high, dtype=np.float32)

    action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)

    # -- observation ----------------------------------------------------------------------
    def _scan(self, p, params: TwinParams):
        """Distance along each ray from the centre to the first capsule or wall."""
        u = jnp.asarray(self._rays, p.dtype)  # [R, 2]
        a, b, r = params.cap_a, params.cap_b, params.cap_r  # [N, ...]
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
        disc = proj ** 2 - (jnp.sum(ap * ap, axis=-1) - r * r)[None]
        root = proj - jnp.sqrt(jnp.maximum(disc, 0.0))
        circ = jnp.where((disc >= 0) & (r[None] > 0), jnp.where(root >= 0, root, big), big)
        hit = jnp.minimum(jnp.min(seg, axis=1), jnp.min(circ, axis=1))
        w = params.world
        # A box's sides are capsules; a disk workspace's wall is its circle, from inside.
        cp = p - w.disk[:2]
        pr = u @ cp
        s_disk = -pr + jnp.sqrt(jnp.maximum(pr * pr - (cp @ cp - w.disk[2] ** 2), 0.0))
        wall = jnp.where(w.is_disk, s_disk, big)
        return jnp.minimum(jnp.minimum(hit, wall), self.scan_range)

    def _observe(self, p, v, goal, params: TwinParams):
        parts = [p, v, goal - p]
        if self.gradient_obs:
            g = fields.gradient(p, params.world._replace(goal=goal), params.field, self.field_spec)
            n2 = jnp.sum(g * g)
            n = jnp.sqrt(jnp.where(n2 > 0, n2, 1.0))
            k = jnp.where(n > self.gradient_cap, -self.gradient_cap / n, -1.0)
            parts.append(k * g)
        if self.n_rays:
            parts.append(self._scan(p, params))
        low, high = self.observation_bounds(params)
        return jnp.clip(jnp.concatenate(parts), low, high)

    # -- gymnax API -----------------------------------------------------------------------
    def _pick(self, key, params: TwinParams, start):
        """A goal from the table at least ``min_goal_distance`` from ``start``: the first of
        16 candidates that is, else the farthest of them."""
        idx = jax.random.randint(key, (16,), 0, params.starts.shape[0])
        cand = params.starts[idx]
        dist = jnp.sqrt(jnp.sum((cand - start) ** 2, axis=-1))
        far = dist >= self.min_goal_distance
        return cand[jnp.where(jnp.any(far), jnp.argmax(far), jnp.argmax(dist))]

    def reset(self, key, params: TwinParams):
        """``(obs, state)``: the world's start (or a random free one), at rest."""
        # One draw per random choice, and none to spare: under vmap an auto-reset runs
        # this in every env at every step.
        k1, k2 = jax.random.split(key) if self.random_start and self.random_goal else (key, key)
        w = params.world
        start = (params.starts[jax.random.randint(k1, (), 0, params.starts.shape[0])]
                 if self.random_start else w.start)
        goal = self._pick(k2, params, start) if self.random_goal else w.goal
        zero = jnp.zeros_like(start)
        d = jnp.sqrt(jnp.sum((goal - start) ** 2))
        state = TwinState(start, zero, goal, d, jnp.zeros((), jnp.int32))
        return self._observe(start, zero, goal, params), state

    def step(self, key, state: TwinState, action, params: TwinParams):
        """One control period: ``(obs, state, reward, terminated, truncated, info)``. The
        action is clipped to [-1, 1]; ``key`` is unused (the dynamics are deterministic)."""
        del key
        a = jnp.clip(jnp.asarray(action, state.position.dtype), -1.0, 1.0)
        h = params.dt / self.substeps
        gamma = 1.0 - params.max_force * h / (params.mass * params.max_speed)
        acc = a * params.max_force / params.mass * h
        radius = params.world.robot_radius
        near = _gather(_near_set(state.position, params), params)

        def substep(carry, _):
            px, py, vx, vy, touched, deepest = carry
            # Chipmunk's order: the position with the previous velocity, then the velocity.
            px, py = px + vx * h, py + vy * h
            vx, vy = gamma * vx + acc[0], gamma * vy + acc[1]
            px, py, vx, vy, t = _resolve(px, py, vx, vy, near, params, radius)
            if self.diagnostics:  # the overlap left at the substep's end
                deepest = jnp.maximum(deepest, _overlap(px, py, near, params, radius))
            return (px, py, vx, vy, touched | t, deepest), None

        p0, v0 = state.position, state.velocity
        init = (p0[0], p0[1], v0[0], v0[1], jnp.zeros((), bool),
                jnp.asarray(-jnp.inf, p0.dtype))
        (px, py, vx, vy, contact, deepest), _ = jax.lax.scan(substep, init, None,
                                                             length=self.substeps)
        p, v = jnp.stack([px, py]), jnp.stack([vx, vy])
        goal = state.goal
        d = jnp.sqrt(jnp.sum((goal - p) ** 2))
        success = d <= params.goal_tolerance
        reward = (params.progress_weight * (state.distance - d) + params.success_bonus * success
                  - params.collision_penalty * contact - params.control_cost * jnp.sum(a * a))
        t = state.time + 1
        terminated = success | (self.terminate_on_collision & contact)
        truncated = t >= params.max_episode_steps
        new = TwinState(p, v, goal, d, t)
        info = {"position": p, "velocity": v, "distance_to_goal": d,
                "clearance": fields.clearance(p, params.world), "contact": contact,
                "is_success": success}
        if self.diagnostics:
            info["penetration"] = jnp.maximum(deepest, 0.0)
        return self._observe(p, v, goal, params), new, reward, terminated, truncated, info


class AutoReset:
    """A twin that resets an env whose episode ended within ``step``: the observation and
    state returned are the new episode's, ``info["final_observation"]`` the last of the old
    (for bootstrapping a truncated episode); reward and flags are the ended step's."""

    def __init__(self, twin: PointNavTwin):
        self.twin = twin

    def __getattr__(self, name):
        return getattr(self.twin, name)

    def reset(self, key, params):
        return self.twin.reset(key, params)

    def step(self, key, state, action, params):
        # The twin's step draws nothing from its key, so the reset may have it whole (a
        # split per env and step is a noticeable share of the step under vmap).
        obs, state, reward, terminated, truncated, info = self.twin.step(key, state, action, params)
        obs_r, state_r = self.twin.reset(key, params)
        done = terminated | truncated
        state = jax.tree.map(lambda r, s: jnp.where(done, r, s), state_r, state)
        info = dict(info, final_observation=obs)
        return jnp.where(done, obs_r, obs), state, reward, terminated, truncated, info


def make_twin(world="open", *, robot: RobotParams = RobotParams(),
              field_params: fields.FieldParams = fields.FieldParams(), seed: int = 0,
              dtype=None, auto_reset: bool = False, **options):
    """``(twin, params)`` for ``world`` (or a list of worlds, stacked): ``options`` are
    :class:`PointNavTwin`'s (observation, starts, episode end) and :func:`twin_params`'
    reward and episode keywords, named as the Pymunk env names them."""
    reward_keys = {"goal_tolerance", "progress_weight", "success_bonus", "collision_penalty",
                   "control_cost", "max_episode_steps"}
    rewards = {k: options.pop(k) for k in list(options) if k in reward_keys}
    twin = PointNavTwin(substeps=robot.substeps, **options)
    params = twin_params(world, robot=robot, field_params=field_params, seed=seed, dtype=dtype,
                         **rewards)
    return (AutoReset(twin) if auto_reset else twin), params
