r"""The field protocol: what planners, the atlas, the plots and the env use of a field.

A field is a pytree (a frozen dataclass registered with JAX) with

* ``world``: its :class:`fields.CompiledWorld` (the exact clearance, the goal);
* ``params``: a ``NamedTuple`` of traced numbers, each a scalar or one value per batch
  member (a descent batch or a sweep gathers them per member);
* ``spec``: static, hashable settings (changing them recompiles);

and implements, on points laid out coordinates first (two arrays ``qx``, ``qy`` of one
shape ``B``, traced, inside the caller's jit):

* ``evaluate_xy(qx, qy) -> (u, gx, gy, clearance)``: the potential, its gradient and the
  clearance, ``[*B]`` each;
* ``value_xy(qx, qy, part="total") -> u``;

plus ``kind`` (its name in :data:`fields.KINDS`), ``parts`` (what ``part`` may name),
``swept`` (the entry of ``params`` that a sweep's second axis varies, or ``None``),
``with_params(params)``, ``with_goal(goal)`` (a grid field rebuilds),
``validate_params(dtype)``, ``segment_clearance(ax, ay, bx, by)`` (the descent's test of a
step's segment; a field whose points are not the world's, such as an arm's configuration
space, answers it itself) and ``cut_off_xy(qx, qy)`` (the starts the field knows to be cut
off from the goal, or None). :class:`FieldBase` turns those into the user-level calls on
``[..., 2]`` points: ``potential``, ``gradient``, ``clearance``, ``potential_xy``,
``gradient_xy``, ``value_and_gradient_xy``, each compiled once per field shape.
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np

from potnav.fields.buckets import MEMBERS_MIN, bucket
from potnav.fields.distance import clearance, near_clearance, near_segment_obstacle_clearance
from potnav.worlds.checks import ParameterError, one_of, show

__all__ = ["FieldBase", "is_field"]


def _points(q):
    """``q`` as floats: a NumPy array on the host (nothing compiles), traced as it is."""
    if isinstance(q, jax.core.Tracer):
        return q if jnp.issubdtype(q.dtype, jnp.floating) else q.astype(jnp.result_type(float))
    q = np.asarray(q)
    return q if np.issubdtype(q.dtype, np.floating) else q.astype(jnp.result_type(float))


def _split(q):
    q = _points(q)
    if q.shape[-1:] != (2,):
        raise ParameterError(f"q must have shape [..., 2], got {q.shape}")
    return q, q[..., 0], q[..., 1]


def _points_xy(qxy):
    qxy = _points(qxy)
    if qxy.shape[:1] != (2,):
        raise ParameterError(f"qxy must have shape [2, ...], got {qxy.shape}")
    return qxy


def _bucketed(call, q, axis: int):
    """``call(points)`` at a canonical size: the points of ``q`` (coordinates on ``axis``,
    0 or -1) flattened and padded to a bucket (:func:`fields.buckets.bucket`), so that
    nearby sizes share one program; the results are cut back and reshaped (each point's
    result does not depend on the points evaluated beside it). Traced points are passed
    through; results traced by an enclosing transformation (a vmap over the field's
    params) are cut as they are."""
    if isinstance(q, jax.core.Tracer):
        return call(q)
    a = np.asarray(q)
    a = np.moveaxis(a, axis, -1)
    shape = a.shape[:-1]
    flat = a.reshape(-1, 2)
    n = len(flat)
    nb = bucket(n, MEMBERS_MIN)
    padded = np.concatenate([flat, np.zeros((nb - n, 2), flat.dtype)]) if nb > n else flat
    if axis == 0:
        padded = padded.T
    out = call(padded)

    def cut(o):
        traced = isinstance(o, jax.core.Tracer)
        o = o if traced else np.asarray(o)
        if axis == 0:  # points last: [nb] or [2, nb]
            o = o[..., :n].reshape(o.shape[:-1] + shape)
        else:
            o = o[:n].reshape(shape + o.shape[1:])
        return o if traced else jax.device_put(o)  # (a transfer: nothing compiles)

    return jax.tree_util.tree_map(cut, out)


@functools.partial(jax.jit, static_argnames=("part",))
def _value(field, q, part):
    return field.value_xy(q[..., 0], q[..., 1], part)


def forward_gradient(fn, qx, qy):
    """``fn(qx, qy) -> (u, aux)`` at points ``(qx, qy)`` of any common shape, with the
    gradient of ``u`` at every point by forward mode: ``(u, gx, gy, aux)``.

    One tangent per coordinate, carried point by point: the gradient involves no sum over
    the batch. (Reverse mode would transpose each broadcast of the point against the
    obstacles into a sum over them, in an order XLA picks by the batch's width, so a point's
    gradient would change in its last bit with the number of points evaluated beside it.)
    """
    one, zero = jnp.ones_like(qx), jnp.zeros_like(qx)
    u, gx, aux = jax.jvp(fn, (qx, qy), (one, zero), has_aux=True)
    _, gy, _ = jax.jvp(fn, (qx, qy), (zero, one), has_aux=True)
    return u, gx, gy, aux


def _with_nothing(value):
    return lambda qx, qy: (value(qx, qy), ())


@functools.partial(jax.jit, static_argnames=("part",))
def _gradient(field, q, part):
    _, gx, gy = field.value_and_gradient_t(q[..., 0], q[..., 1], part)
    return jnp.stack([gx, gy], -1)


@functools.partial(jax.jit, static_argnames=("part",))
def _value_and_gradient_xy(field, qxy, part):
    u, gx, gy = field.value_and_gradient_t(qxy[0], qxy[1], part)
    return u, jnp.stack([gx, gy])


@jax.jit
def _clearance(world, q):
    return clearance(q[..., 0], q[..., 1], world)


def is_field(obj) -> bool:
    """Whether ``obj`` implements the field protocol."""
    return isinstance(obj, FieldBase)


class FieldBase:
    """The user-level calls of every field kind, from its ``value_xy`` (see the module
    docstring). Subclasses are frozen dataclasses registered as pytrees."""

    #: The parts ``value_xy`` can evaluate alone.
    parts = ("total",)
    #: The entry of ``params`` a sweep varies along its second axis (None: no such axis).
    swept = None

    def _part(self, part):
        return one_of(type(self).__name__, "part", part, self.parts)

    def with_params(self, params):
        """The same field with other ``params`` (traced: no recompilation)."""
        return dataclasses.replace(self, params=params)

    def checked_goal(self, goal, who: str | None = None):
        """``goal`` as an array of the world's dtype, checked as a world checks its own: a
        finite point ``(x, y)`` with a positive clearance (inside the workspace, the robot
        clear of every obstacle and wall; for an arm, within the joint limits with the links
        clear). Raises :class:`worlds.ParameterError` otherwise. A traced goal (inside the
        caller's jit or vmap) cannot be looked at and is passed through: check it before."""
        who = who or f"{type(self).__name__}.with_goal"
        if isinstance(goal, jax.core.Tracer):
            return goal
        try:
            g = np.asarray(goal, dtype=float)
        except (TypeError, ValueError) as e:
            raise ParameterError(
                f"{who}: goal must be a finite point (x, y), got {show(goal)}"
            ) from e
        if g.shape != (2,) or not np.all(np.isfinite(g)):
            raise ParameterError(f"{who}: goal must be a finite point (x, y), got {show(goal)}")
        g = jnp.asarray(g, self.world.goal.dtype)
        clear = float(self.clearance(g))
        if not clear > 0:
            raise ParameterError(
                f"{who}: goal {show(g.tolist())} is not in free space (its "
                f"clearance is {clear:.3g}: outside the workspace, or the robot "
                "would overlap an obstacle or wall there)"
            )
        return g

    def validate_params(self, dtype=None):
        """Raises :class:`worlds.ParameterError` naming a parameter out of its range."""
        validate = getattr(self.params, "validate", None)
        if validate is not None:
            validate(dtype)
        return self

    def value_and_gradient_t(self, qx, qy, part: str = "total"):
        """The potential of ``part`` and its gradient ``(gx, gy)`` at ``(qx, qy)`` (traced
        arrays of one shape), by forward mode. Not jitted: call it inside your own jit."""
        u, gx, gy, _ = forward_gradient(
            _with_nothing(lambda x, y: self.value_xy(x, y, part)), qx, qy
        )
        return u, gx, gy

    def evaluate_xy(self, qx, qy):
        """Potential, gradient ``(gx, gy)`` and clearance at ``(qx, qy)`` (traced arrays
        of one shape): the planners' inner step. Not jitted: call it inside your own jit."""
        u, gx, gy, _ = forward_gradient(
            _with_nothing(lambda x, y: self.value_xy(x, y, "total")), qx, qy
        )
        clr = near_clearance(qx, qy, self.world)
        return u, gx, gy, jax.lax.stop_gradient(clr)

    def cut_off_xy(self, qx, qy):
        """Whether the field has no way from each point ``(qx, qy)`` to the goal (a bool
        array of shape B: a grid field whose grid does not join the point's region to the
        goal), or None when it never says: here. A grid field knows
        its solve's components (:meth:`fields.GridField.cut_off_xy`); the descent labels
        such a start ``CUT_OFF``."""
        return None

    def segment_clearance(self, ax, ay, bx, by):
        """The least clearance along the straight segments ``a -> b`` (shape B), leaving out
        the endpoints' own clearances, which the caller has: what the descent's segment test
        asks of a step that its end disks do not cover. Here: the exact distance from the
        segment to the world's obstacles minus the robot radius (walls excluded)."""
        return near_segment_obstacle_clearance(ax, ay, bx, by, self.world)

    # -- user-level calls on [..., 2] points ----------------------------------------------
    def potential(self, q, part: str = "total"):
        """The potential at ``q`` (``[..., 2]`` → ``[...]``)."""
        q, _, _ = _split(q)
        part = self._part(part)
        return _bucketed(lambda p: _value(self, p, part), q, -1)

    def gradient(self, q, part: str = "total"):
        """:math:`\\nabla U(q)` by forward-mode differentiation (``[..., 2]`` → ``[..., 2]``)."""
        q, _, _ = _split(q)
        part = self._part(part)
        return _bucketed(lambda p: _gradient(self, p, part), q, -1)

    def clearance(self, q):
        """Signed distance from ``q`` to the nearest obstacle or wall minus the robot radius,
        metres (``[..., 2]`` → ``[...]``): exact, from the world, for every kind."""
        q, _, _ = _split(q)
        return _bucketed(lambda p: _clearance(self.world, p), q, -1)

    def potential_xy(self, qxy, part: str = "total"):
        """:meth:`potential` for points laid out coordinates first: ``[2, ...]`` → ``[...]``
        (the fast layout for large batches)."""
        return self.value_and_gradient_xy(qxy, part)[0]

    def gradient_xy(self, qxy, part: str = "total"):
        """:meth:`gradient` for points laid out coordinates first: ``[2, ...]`` → ``[2, ...]``."""
        return self.value_and_gradient_xy(qxy, part)[1]

    def value_and_gradient_xy(self, qxy, part: str = "total"):
        """The potential ``[...]`` and its gradient ``[2, ...]`` at ``qxy`` ``[2, ...]``."""
        part = self._part(part)
        return _bucketed(lambda p: _value_and_gradient_xy(self, p, part), _points_xy(qxy), 0)

    @property
    def goal(self):
        return self.world.goal
