"""The twin's params, built on the host (NumPy): the world's obstacles as capsules, the
contact grid of the capsules near each cell, the table of free starts, the robot's, the
field's and the rewards' numbers; one world, or many stacked (see :mod:`envs.twin`)."""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from potnav import fields, worlds
from potnav.envs.simulation import RobotParams
from potnav.fields.buckets import bucket
from potnav.fields.distance import capsule_distances
from potnav.worlds.checks import ParameterError, fail, finite, integer, positive

__all__ = [
    "TwinParams",
    "TwinState",
    "twin_params",
    "capsules",
    "reach",
    "near_primitives",
    "START_TABLE",
    "CELL",
    "TOUCH",
    "FAR",
    "NEVER",
]

#: Free points drawn when the params are built, from which random starts and goals are
#: picked (uniform over the free space, as the Pymunk env samples them).
START_TABLE = 4096
#: The contact grid's cell (m), or the world's extent over :data:`_MAX_CELLS` if larger.
CELL = 0.125
_MAX_CELLS = 128
#: A contact counts from this overlap on (a fraction of the radius): a robot resting
#: against a wall after its overlap was undone touches it.
TOUCH = 1e-4
FAR = 1e6
#: The step counter is int32: an episode that is never truncated ends at its largest value.
NEVER = 2**31 - 1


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
    a.append((FAR, FAR)), b.append((FAR, FAR)), r.append(0.0)  # the pad, last
    return np.array(a), np.array(b), np.array(r)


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
    d = capsule_distances(centres, a[:-1], b[:-1], r[:-1])
    near = d <= reach(robot, world.robot_radius) + cell * math.sqrt(0.5) + 1e-9
    k = max(1, int(near.sum(axis=1).max(initial=0)))
    pad = len(a) - 1
    table = np.full((nx * ny, k), pad, np.int32)
    for i, row in enumerate(near):
        idx = np.flatnonzero(row)
        table[i, : len(idx)] = idx
    return (xmin, ymin), cell, table.reshape(nx, ny, k)


def _one_params(
    world: worlds.World, robot, field_params, rewards, max_steps, seed, dtype, sizes=None, grid=None
):
    a, b, r = capsules(world)
    origin, cell, table = grid if grid is not None else near_primitives(world, robot)
    if sizes is not None:  # pad to the stack's sizes: capsules, grid, near set
        n_cap, gx, gy, gk = sizes
        pad_a = np.full((n_cap, 2), FAR)
        pad_a[: len(a) - 1] = a[:-1]
        pad_b = np.full((n_cap, 2), FAR)
        pad_b[: len(b) - 1] = b[:-1]
        pad_r = np.zeros(n_cap)
        pad_r[: len(r) - 1] = r[:-1]
        t = np.full((gx, gy, gk), n_cap - 1, np.int32)
        t[: table.shape[0], : table.shape[1], : table.shape[2]] = np.where(
            table == len(a) - 1, n_cap - 1, table
        )
        a, b, r, table_ = pad_a, pad_b, pad_r, t
        shape = table.shape[:2]
    else:
        table_, shape = table, table.shape[:2]
    starts = worlds.sample_free(
        world, START_TABLE, np.random.default_rng(seed), margin=world.robot_radius
    )
    f = lambda v: jnp.asarray(v, dtype)  # noqa: E731
    return dict(
        field=fields.FieldParams(*(f(v) for v in field_params)),
        cap_a=f(a),
        cap_b=f(b),
        cap_r=f(r),
        cells=jnp.asarray(table_, jnp.int32),
        cell_origin=f(origin),
        cell_size=f(cell),
        cell_shape=jnp.asarray(shape, jnp.int32),
        starts=f(starts),
        mass=f(robot.mass),
        max_force=f(robot.max_force),
        max_speed=f(robot.max_speed),
        dt=f(robot.dt),
        max_episode_steps=jnp.asarray(max_steps, jnp.int32),
        **{k: f(v) for k, v in rewards.items()},
    )


def twin_params(
    world,
    *,
    robot: RobotParams = RobotParams(),
    field_params: fields.FieldParams = fields.FieldParams(),
    goal_tolerance: float = 0.1,
    progress_weight: float = 1.0,
    success_bonus: float = 10.0,
    collision_penalty: float = 1.0,
    control_cost: float = 0.01,
    max_episode_steps: int = 1000,
    seed: int = 0,
    dtype=None,
) -> TwinParams:
    """:class:`TwinParams` for one world (a name, a path, a :class:`worlds.World` or
    ``"random:SEED"``), or for a list of them stacked on a leading axis (padded to common
    sizes, as :func:`fields.compile_worlds`; vmap the twin over it). The keywords are the
    Pymunk env's; ``seed`` draws the table of free starts; ``dtype`` defaults to JAX's
    float (float64 under ``jax_enable_x64``)."""
    many = isinstance(world, (list, tuple))
    loaded = [worlds.resolve(w) for w in (world if many else [world])]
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
    rewards = dict(
        goal_tolerance=positive(me, "goal_tolerance", goal_tolerance),
        progress_weight=finite(me, "progress_weight", progress_weight),
        success_bonus=finite(me, "success_bonus", success_bonus),
        collision_penalty=finite(me, "collision_penalty", collision_penalty),
        control_cost=finite(me, "control_cost", control_cost),
    )
    max_steps = integer(me, "max_episode_steps", max_episode_steps, 1, NEVER)
    dtype = dtype or jnp.result_type(float)
    # Capsules, grid cells and near sets padded to their buckets (fields.buckets): worlds of
    # nearby sizes share one compiled step.
    grids = [near_primitives(w, robot) for w in loaded]
    sizes = tuple(
        bucket(n)
        for n in (
            max(len(capsules(w)[0]) for w in loaded),
            *(max(g[2].shape[i] for g in grids) for i in range(3)),
        )
    )
    if not many:
        w = loaded[0]
        return TwinParams(
            world=fields.compile_world(w, dtype=dtype),
            **_one_params(w, robot, field_params, rewards, max_steps, seed, dtype, sizes, grids[0]),
        )
    each = [
        _one_params(w, robot, field_params, rewards, max_steps, seed, dtype, sizes, g)
        for w, g in zip(loaded, grids)
    ]
    stacked = {k: jax.tree.map(lambda *v: jnp.stack(v), *[e[k] for e in each]) for k in each[0]}
    return TwinParams(world=fields.compile_worlds(loaded, dtype=dtype), **stacked)
