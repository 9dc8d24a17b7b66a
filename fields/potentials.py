r"""Attractive, repulsive and total potentials over a compiled world.

Notation: ``q`` a point (metres), ``q_goal`` the goal, :math:`d = \|q - q_{goal}\|`;
:math:`\rho_i(q)` the clearance of obstacle *i* (signed distance minus the robot radius,
so the robot's centre moves in configuration space); :math:`\rho_0` the influence distance
(Q* in the lectures). Public functions take points ``q`` of shape ``[..., 2]`` and return
``[...]`` (potential) or ``[..., 2]`` (gradient); one code path serves a point and a batch.

Attractive (Choset et al., *Principles of Robot Motion*, ch. 4):

.. math::

   U_{att}(q) = \begin{cases} \tfrac12 \zeta d^2 & \text{quadratic, or combined with } d \le d^* \\
   \zeta d^* d - \tfrac12 \zeta {d^*}^2 & \text{combined with } d > d^* \\
   \zeta d & \text{conic} \end{cases}

Repulsive (Khatib 1986), summed over obstacles, each with its own :math:`\rho_i`:

.. math::

   U_{rep}(q) = \sum_i k(\rho_i), \qquad
   k(\rho) = \begin{cases} \tfrac12 \eta \left(\tfrac1\rho - \tfrac1{\rho_0}\right)^2 & \rho \le \rho_0 \\
   0 & \rho > \rho_0 \end{cases}

Below :math:`\rho_{min}` (touching or inside an obstacle) :math:`k` continues along its
tangent at :math:`\rho_{min}`, so it stays finite and its negative gradient keeps pointing
out of the obstacle. The goal-aware variant of Ge and Cui (2000), ``"gnron"``, multiplies
each term by :math:`d^n` so that the goal stays the global minimum even when it lies
within :math:`\rho_0` of an obstacle. The bounds are four walls (``FieldSpec.walls``), each
its own term of the sum like an obstacle, with :math:`\rho` its distance minus the robot
radius: near a corner both walls repel and the field stays smooth.
"""

from __future__ import annotations

import dataclasses
import functools
import os
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax.custom_derivatives import SymbolicZero

from potnav import worlds
from potnav.fields.compiled import CompiledWorld, compile_world
from potnav.fields.distance import (
    bounded_clearance,
    expand,
    near_distances,
    nearest_polygons,
    obstacle_distances,
    obstacle_sum,
    wall_clearances,
    workspace_distance,
)
from potnav.fields.distance import clearance as distance_clearance
from potnav.fields.forms import ATTRACTIVE_FORMS, REPULSIVE_FORMS
from potnav.fields.near import with_reach
from potnav.fields.params import PARTS, FieldParams, FieldSpec
from potnav.fields.protocol import FieldBase, forward_gradient
from potnav.worlds.checks import ParameterError, one_of

__all__ = [
    "Field",
    "attractive",
    "repulsive",
    "potential",
    "gradient",
    "clearance",
    "evaluate_xy",
    "potential_xy",
    "gradient_xy",
    "value_and_gradient_xy",
    "value_xy",
]


def _attractive_t(qx, qy, world, params, spec):
    return ATTRACTIVE_FORMS[spec.attractive](qx - world.goal[0], qy - world.goal[1], params, jnp)[0]


@functools.partial(jax.custom_jvp, nondiff_argnums=(0,))
def _kernel_value(kernel, rho, params):
    """A repulsive form's ``kernel`` value at ``rho``, differentiated by its own slope.

    Autodiff of the value's expression would run its divisions again for each tangent
    (forward mode: one per axis), on every obstacle of every point; the form returns the
    slope with the value (and ``tests/test_fields.py`` checks it against autodiff). The
    derivative in ``params`` is autodiff's, and costs nothing when nothing asks for it."""
    return kernel(rho, params, jnp)[0]


def _kernel_value_jvp(kernel, primals, tangents):
    rho, params = primals
    t_rho, t_params = tangents
    value, slope = kernel(rho, params, jnp)
    tangent = jnp.zeros_like(value) if isinstance(t_rho, SymbolicZero) else slope * t_rho
    leaves = jax.tree_util.tree_leaves(t_params, is_leaf=lambda t: isinstance(t, SymbolicZero))
    if not all(isinstance(t, SymbolicZero) for t in leaves):
        t_params = jax.tree_util.tree_map(
            lambda t: jnp.zeros(t.shape, t.dtype) if isinstance(t, SymbolicZero) else t,
            t_params,
            is_leaf=lambda t: isinstance(t, SymbolicZero),
        )
        _, t_value = jax.jvp(lambda p: kernel(rho, p, jnp)[0], (params,), (t_params,))
        tangent = tangent + t_value
    return value, tangent


_kernel_value.defjvp(_kernel_value_jvp, symbolic_zeros=True)


def _kernels(rp, rc, qx, qy, world, params, spec, masked):
    """The repulsion from the obstacles' signed distances ``rp`` ``[P or L, *B]`` and ``rc``
    ``[C or Lc, *B]`` (masked by the world's masks over all obstacles; a near-obstacle
    grid's lists need no mask), the walls' terms and Ge and Cui's goal factor."""
    nb = qx.ndim
    r = world.robot_radius
    form = REPULSIVE_FORMS[spec.repulsive]

    def kern(rho):
        return _kernel_value(form.kernel, rho, params)

    if masked:
        pmask, cmask = expand(world.poly_mask, nb), expand(world.circle_mask, nb)
        kp, kc = jnp.where(pmask, kern(rp - r), 0.0), jnp.where(cmask, kern(rc - r), 0.0)
    else:
        kp, kc = kern(rp - r), kern(rc - r)
    total = obstacle_sum(kp, loop=not masked) + obstacle_sum(kc, loop=not masked)
    if spec.walls:
        # Each wall is its own term, as each obstacle is: the box's distance (the least of
        # the four) has a gradient that jumps across a corner's diagonal.
        for rho in wall_clearances(qx, qy, world):
            total = total + kern(rho - r)
    if form.factor is not None:
        total = total * form.factor(qx - world.goal[0], qy - world.goal[1], params, jnp)[0]
    return total


def _all_edges_t(qx, qy, world, params, spec, nearest=None):
    """The repulsion and the exact clearance from every edge: ``(U_rep, clearance)``
    (``nearest``: the polygons' numbers at ``(qx, qy)``, computed already)."""
    nb = qx.ndim
    rp, rc = obstacle_distances(qx, qy, world, nearest)
    total = _kernels(rp, rc, qx, qy, world, params, spec, masked=True)
    pmask, cmask = expand(world.poly_mask, nb), expand(world.circle_mask, nb)
    big = jnp.asarray(jnp.inf, rp.dtype)
    nearest = jnp.minimum(
        jnp.min(jnp.where(pmask, rp, big), axis=0), jnp.min(jnp.where(cmask, rc, big), axis=0)
    )
    clearance = jnp.minimum(nearest, workspace_distance(qx, qy, world)) - world.robot_radius
    return total, clearance


def _near_t(qx, qy, world, params, spec):
    """The repulsion from the obstacles the near-obstacle grid lists at each point (the
    others' terms are exactly zero: ``rho0 + robot_radius`` is within the grid's reach),
    and the clearance over them, exact up to the reach and a lower bound beyond
    (:func:`fields.distance.bounded_clearance`): ``(U_rep, clearance)``."""
    rp, rc, floor = near_distances(qx, qy, world)
    total = _kernels(rp, rc, qx, qy, world, params, spec, masked=False)
    return total, bounded_clearance(rp, rc, floor, workspace_distance(qx, qy, world), world)


def _within_reach(world, params):
    """Whether every ``rho0`` (scalar or per point) is within the world's grid's reach."""
    return jnp.all(params.rho0 + world.robot_radius <= world.near.reach)


def _repulsive_and_clearance_t(qx, qy, world, params, spec, near="off", nearest=None):
    """The repulsive potential and the clearance, from one evaluation of the distances:
    ``(U_rep, clearance)``. ``near`` (static): ``"off"`` visits every edge;
    ``"on"`` the near-obstacle grid's lists (the caller vouches that ``rho0`` is within its
    reach); ``"guarded"`` (a field's) the lists where every ``rho0`` is within the reach, else
    every edge (a ``cond``). ``nearest``: every polygon's nearest-edge numbers at
    ``(qx, qy)``, computed already (with ``near="off"`` alone)."""
    if near == "off" or getattr(world, "near", None) is None:
        return _all_edges_t(qx, qy, world, params, spec, nearest)
    if near == "on":
        return _near_t(qx, qy, world, params, spec)
    return jax.lax.cond(
        _within_reach(world, params),
        lambda x, y: _near_t(x, y, world, params, spec),
        lambda x, y: _all_edges_t(x, y, world, params, spec),
        qx,
        qy,
    )


def _repulsive_t(qx, qy, world, params, spec, near="off"):
    return _repulsive_and_clearance_t(qx, qy, world, params, spec, near)[0]


def evaluate_xy(qx, qy, world, params, spec, near="guarded"):
    """Potential ``[B]``, gradient ``(gx, gy)`` and clearance ``[B]`` at points ``(qx, qy)``
    ``[B]``, sharing one evaluation of the distances: the planners' inner step.

    Every entry of ``params`` may be a scalar or an array ``[B]`` (one setting per point),
    which is how a sweep runs as one flat batch. With a near-obstacle grid in ``world``,
    the points visit their cells' obstacles (see :func:`_repulsive_and_clearance_t` for
    ``near``): the potential and gradient are the all-edges field's, and the clearance is
    exact up to the grid's reach and a lower bound beyond
    (:func:`fields.distance.near_clearance`). Not jitted: call it inside your own jit.
    """
    u, gx, gy, clr = _differentiated(
        qx, qy, world, params, spec, near, "total", with_clearance=True
    )
    return u, gx, gy, jax.lax.stop_gradient(clr)


def _differentiated(qx, qy, world, params, spec, near, part, with_clearance):
    """``(U, dU/dx, dU/dy, clearance or None)`` of ``part`` at ``(qx, qy)`` by forward
    mode; ``near`` as in :func:`_repulsive_and_clearance_t`. Over every edge, the polygons'
    nearest-edge numbers are computed once, outside, for the value and both tangents
    (:func:`fields.distance.nearest_polygons`). Through a near-obstacle grid they are
    computed inside each tangent, the guard's ``cond`` with them: taken outside, the
    ``cond`` made the gradient 2.5 times slower on ``large_world``, and the listed
    distances computed once gained nothing. Without ``with_clearance`` none is returned."""
    if part == "attractive":
        return forward_gradient(
            lambda x, y: (_attractive_t(x, y, world, params, spec), ()), qx, qy
        )[:3] + (None,)
    nearest = None
    if near == "off" or getattr(world, "near", None) is None:
        near, nearest = "off", nearest_polygons(qx, qy, world)

    def total(x, y):
        rep, clr = _repulsive_and_clearance_t(x, y, world, params, spec, near, nearest)
        if part != "repulsive":
            rep = _attractive_t(x, y, world, params, spec) + rep
        return rep, (clr if with_clearance else None)

    return forward_gradient(total, qx, qy)


def value_and_gradient_t(qx, qy, world, params, spec, part="total", near="guarded"):
    """The potential of ``part`` and its gradient ``(gx, gy)`` at ``(qx, qy)``, traced:
    for use inside your own jit (``near`` as in :func:`evaluate_xy`)."""
    return _differentiated(qx, qy, world, params, spec, near, part, with_clearance=False)[:3]


def _split(q):
    q = jnp.asarray(q)
    if q.shape[-1:] != (2,):
        raise ParameterError(f"q must have shape [..., 2], got {q.shape}")
    if not jnp.issubdtype(q.dtype, jnp.floating):
        q = q.astype(jnp.result_type(float))
    return q[..., 0], q[..., 1]


def _points(q):
    q = jnp.asarray(q)
    return q if jnp.issubdtype(q.dtype, jnp.floating) else q.astype(jnp.result_type(float))


def _world(world) -> CompiledWorld:
    return world if isinstance(world, CompiledWorld) else compile_world(world)


def value_xy(qx, qy, world, params, spec, part="total", near="guarded"):
    """The potential (``part``: ``"total"``, ``"attractive"`` or ``"repulsive"``) at points
    ``(qx, qy)`` of any common shape, as traced arrays: for use inside your own jit
    (``near`` as in :func:`evaluate_xy`)."""
    if part == "attractive":
        return _attractive_t(qx, qy, world, params, spec)
    if part == "repulsive":
        return _repulsive_t(qx, qy, world, params, spec, near)
    return _attractive_t(qx, qy, world, params, spec) + _repulsive_t(
        qx, qy, world, params, spec, near
    )


def _field(world, params, spec) -> Field:
    # The module's functions are the additive field's protocol calls (fields.protocol).
    return Field(_world(world), params, spec)


def potential_xy(qxy, world, params: FieldParams = FieldParams(), spec: FieldSpec = FieldSpec()):
    """:func:`potential` for points laid out coordinates first: ``[2, ...]`` → ``[...]``.

    The fast layout for large batches: the batch sits in the arrays' last axis, where XLA
    vectorises it (about twice the speed of ``[..., 2]`` on a CPU).
    """
    return _field(world, params, spec).potential_xy(qxy)


def gradient_xy(qxy, world, params: FieldParams = FieldParams(), spec: FieldSpec = FieldSpec()):
    """:func:`gradient` for points laid out coordinates first: ``[2, ...]`` → ``[2, ...]``."""
    return _field(world, params, spec).gradient_xy(qxy)


def value_and_gradient_xy(
    qxy, world, params: FieldParams = FieldParams(), spec: FieldSpec = FieldSpec()
):
    """The potential ``[...]`` and its gradient ``[2, ...]`` at ``qxy`` ``[2, ...]``, in one
    pass (what a descent step with a line search wants)."""
    return _field(world, params, spec).value_and_gradient_xy(qxy)


def potential(q, world, params: FieldParams = FieldParams(), spec: FieldSpec = FieldSpec()):
    """The total potential :math:`U_{att} + U_{rep}` at ``q`` (``[..., 2]`` → ``[...]``).

    Examples:
      >>> from potnav import fields
      >>> float(fields.potential([8.5, 5.0], fields.compile_world("u_trap")))  # the goal
      0.0
    """
    return _field(world, params, spec).potential(q)


def attractive(q, world, params: FieldParams = FieldParams(), spec: FieldSpec = FieldSpec()):
    """The attractive potential alone at ``q`` (``[..., 2]`` → ``[...]``)."""
    return _field(world, params, spec).potential(q, "attractive")


def repulsive(q, world, params: FieldParams = FieldParams(), spec: FieldSpec = FieldSpec()):
    """The repulsive potential alone at ``q`` (``[..., 2]`` → ``[...]``)."""
    return _field(world, params, spec).potential(q, "repulsive")


def gradient(
    q,
    world,
    params: FieldParams = FieldParams(),
    spec: FieldSpec = FieldSpec(),
    part: str = "total",
):
    """:math:`\\nabla U(q)` by forward-mode differentiation (``[..., 2]`` → ``[..., 2]``); ``part``:
    ``"total"``, ``"attractive"`` or ``"repulsive"``.

    Examples:
      >>> from potnav import fields
      >>> cw = fields.compile_world("open")
      >>> [round(float(g), 6) for g in fields.gradient([7.5, 8.5], cw)]  # zeta (q - q_goal)
      [-1.0, 0.0]
    """
    return _field(world, params, spec).gradient(q, one_of("gradient", "part", part, PARTS))


@functools.partial(jax.jit, static_argnames=("walls",))
def _clearance(q, world, walls):
    qx, qy = _split(q)
    return distance_clearance(qx, qy, world, walls)


def clearance(q, world, walls: bool = True):
    """Signed distance from ``q`` to the nearest obstacle or wall minus the robot radius,
    metres (``[..., 2]`` → ``[...]``): negative means the robot overlaps something."""
    return _clearance(q, _world(world), walls)


@functools.partial(
    jax.tree_util.register_dataclass, data_fields=["world", "params"], meta_fields=["spec"]
)
@dataclasses.dataclass(frozen=True)
class Field(FieldBase):
    """The additive field: attraction plus repulsion (Khatib's, or Ge and Cui's goal-aware
    ``"gnron"``), one implementation of the field protocol (:mod:`fields.protocol`).

    ``world`` may be given as a :class:`worlds.World` or a name; it is compiled once. A sweep
    over the influence distance is a ``vmap`` over ``field.params.rho0``.

    A world of many obstacles has a near-obstacle grid (:mod:`fields.near`): each point's
    repulsion visits the obstacles near it, which is exact because the repulsion is zero
    beyond ``rho0``. A field whose ``rho0`` is known builds a wider grid when it needs one,
    and where it is evaluated every ``rho0`` is checked against the grid's reach (a
    ``cond``): beyond it, every edge is visited, so a ``rho0`` traced by the caller's own
    jit or vmap is never evaluated through a grid too short for it.

    Examples:
      >>> from potnav import fields
      >>> f = fields.Field("u_trap", fields.FieldParams(rho0=0.5))
      >>> f.potential([[9.0, 5.0]]).shape
      (1,)
    """

    world: Any
    params: Any = FieldParams()
    spec: FieldSpec = FieldSpec()

    parts = PARTS
    swept = "rho0"

    def __post_init__(self):
        # Unflattening inside JAX transformations passes arrays, tracers or placeholders:
        # only user input (a World or a name) is compiled and checked.
        if isinstance(self.world, (str, os.PathLike, worlds.World)):
            object.__setattr__(self, "world", compile_world(self.world))
            if isinstance(self.params, FieldParams):
                self.params.validate(self.world.bounds.dtype)
        if isinstance(self.world, CompiledWorld) and self.world.near is not None:
            need = _reach_needed(self.world, self.params)
            if need is not None:
                object.__setattr__(self, "world", with_reach(self.world, need))

    @property
    def kind(self) -> str:
        """The repulsive form's name (``"khatib"`` or ``"gnron"``): the CLI's ``--field``."""
        return self.spec.repulsive

    def evaluate_xy(self, qx, qy):
        # One evaluation of the distances serves the potential and the clearance.
        return evaluate_xy(qx, qy, self.world, self.params, self.spec)

    def value_xy(self, qx, qy, part="total"):
        return value_xy(qx, qy, self.world, self.params, self.spec, part)

    def value_and_gradient_t(self, qx, qy, part="total"):
        # The distances computed once for the value and both tangents.
        return value_and_gradient_t(qx, qy, self.world, self.params, self.spec, part)

    def with_reach(self, rho0) -> Field:
        """The same field with a near-obstacle grid that reaches influence distances up to
        ``rho0`` (the largest of a sweep's), so that every ``rho0`` up to it is evaluated
        through the grid and none needs another."""
        need = float(np.max(np.asarray(rho0, float))) + float(np.max(self.world.robot_radius))
        if getattr(self.world, "near", None) is None or np.ndim(self.world.near.reach) != 0:
            return self
        return dataclasses.replace(self, world=with_reach(self.world, need))

    def with_goal(self, goal) -> Field:
        """The same field aiming at ``goal`` (traced: no rebuild, no recompilation)."""
        return dataclasses.replace(self, world=self.world._replace(goal=self.checked_goal(goal)))

    def validate_params(self, dtype=None):
        if isinstance(self.params, FieldParams):
            self.params.validate(dtype)
        return self

    def attractive(self, q):
        return self.potential(q, "attractive")

    def repulsive(self, q):
        return self.potential(q, "repulsive")


def _concrete(tree) -> bool:
    leaves = jax.tree_util.tree_leaves(tree)
    return all(
        isinstance(v, (np.ndarray, np.generic, int, float, jax.Array))
        and not isinstance(v, jax.core.Tracer)
        for v in leaves
    )


def _reach_needed(world, params):
    """The distance ``max(rho0) + robot_radius`` that the grid must reach, or ``None``
    when the numbers are not known here (traced, placeholders), for a stack of worlds
    (their grids are built together: :func:`fields.compile_worlds`), or when the grid
    reaches it already (within rounding: the listing has a margin)."""
    if not isinstance(params, FieldParams) or not _concrete((params.rho0, world.robot_radius)):
        return None
    if not _concrete(world.near.reach) or np.ndim(world.near.reach) != 0:
        return None
    rho0 = np.asarray(params.rho0, float)
    if rho0.size == 0 or not np.all(np.isfinite(rho0)):
        return None
    need = float(np.max(rho0)) + float(np.max(np.asarray(world.robot_radius, float)))
    return None if need <= float(world.near.reach) * (1.0 + 1e-6) else need
