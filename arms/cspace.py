r"""Potential fields in a planar arm's configuration space (Khatib 1986: repulsion at points
on the links, pulled back to the joints).

For a planar two-joint arm in a polygon world, with control points :math:`p_k(\theta)` spread
along each link (the elbow and the hand among them):

.. math:: U(\theta) = U_{att}(p_{hand}(\theta)) + \sum_k U_{rep}(p_k(\theta)),

with the attractive and repulsive potentials of the additive :class:`fields.Field` on the
world (its ``params`` and ``spec``; the world's goal is the hand's target). Its gradient by
``jax`` is :math:`\sum_k J_k^\top \nabla U(p_k)`, each :math:`J_k` the Jacobian of a control
point.

The configuration space is 2-D, so :class:`ArmField` implements the field protocol of
:mod:`fields.protocol` on points ``(θ1, θ2)``, radians: the planners, sweeps, the minima
atlas and the plots take it unchanged. Its ``world`` is the C-space as a compiled world: the
joint limits as bounds (and walls), the goal configuration as goal, no obstacles (they are
in the clearance). The clearance is provable:

* the arm's workspace clearance :math:`c_w(\theta)`, exact: the least distance from the link
  segments to the obstacles minus the link radius (negative when a link overlaps one);
* a joint step :math:`\Delta\theta` moves no point of the arm more than
  :math:`K\,|\Delta\theta|` with :math:`K = \sqrt{(l_1 + l_2)^2 + l_2^2}`, so
  :math:`c_w / K` is 1-Lipschitz and never more than the C-space distance to a collision;
* the clearance is the least of :math:`c_w / K` and the distance to the joint limits (rad).

The safeguarded descent caps each step by it, so no link can touch an obstacle along the
way. A step's segment that the two end disks do not cover is tested at 17 points, with the
Lipschitz bound between them (a collision is then reported if some link comes within 1/32
of the step times K of touching).

The goal configuration is the one inside the joint limits, with the links clear of the
obstacles, that puts the hand on the target; a target with two such (both elbows within the
limits and clear) is refused: the field would have two global minima and a descent reaching
the other would not count as reached.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from potnav import worlds
from potnav.arms.chain import Arm, check_q, planar_2r
from potnav.arms.ik import IKStatus, inverse_kinematics
from potnav.arms.names import ARM_WORLDS
from potnav.fields.compiled import compile_world
from potnav.fields.distance import segment_obstacle_distance, signed_distance
from potnav.fields.params import FieldParams, FieldSpec
from potnav.fields.potentials import value_xy as workspace_value
from potnav.fields.protocol import FieldBase, forward_gradient
from potnav.worlds.checks import ParameterError, fail, integer, positive

__all__ = [
    "ArmSpec",
    "ArmField",
    "arm_field",
    "arm_world",
    "cspace_grid",
    "SEGMENT_SAMPLES",
]

#: Points at which a step's segment is tested when its end disks do not cover it.
SEGMENT_SAMPLES = 17


@dataclasses.dataclass(frozen=True)
class ArmSpec:
    """Static settings: the ``arm`` (planar, two joints), the workspace field's ``field``
    spec, ``points`` control points per link (evenly spaced, the link's far end included) and
    the links' ``radius`` (metres)."""

    arm: Arm
    field: FieldSpec = FieldSpec(walls=False)
    points: int = 8
    radius: float = 0.05


def _planar(arm: Arm, q1, q2):
    """The skeleton ``[(x, y)] * 3`` (base, elbow, hand) of a planar 2-joint DH arm at
    ``(q1, q2)`` of any common shape: its FK, written for arrays of points."""
    B = np.asarray(arm.base)
    c, s = B[0, 0], B[1, 0]
    out = [(jnp.full_like(q1, B[0, 3]), jnp.full_like(q1, B[1, 3]))]
    phi = 0.0
    for ln, q in zip(arm.links, (q1, q2)):
        phi = phi + ln.offset + (-q if ln.flip else q)
        dx, dy = ln.a * jnp.cos(phi), ln.a * jnp.sin(phi)
        x, y = out[-1]
        out.append((x + c * dx - s * dy, y + s * dx + c * dy))
    return out


@functools.partial(
    jax.tree_util.register_dataclass,
    data_fields=["world", "params", "workspace"],
    meta_fields=["spec"],
)
@dataclasses.dataclass(frozen=True)
class ArmField(FieldBase):
    """The C-space potential of a planar 2-joint arm (see the module docstring); build one
    with :func:`arm_field`. Points are ``(θ1, θ2)`` in radians."""

    world: Any  # the C-space, compiled: bounds = joint limits, goal = goal configuration
    params: Any  # fields.FieldParams of the workspace field (traced)
    workspace: Any  # the polygon world, compiled: goal = the hand's target
    spec: ArmSpec = None

    parts = ("total", "attractive", "repulsive")
    swept = "rho0"
    kind = "arm"

    @property
    def lipschitz(self) -> float:
        """K: no point of the arm moves more than K |Δθ| for a joint step Δθ, metres/rad."""
        l1, l2 = (abs(ln.a) for ln in self.spec.arm.links)
        return math.hypot(l1 + l2, l2)

    def skeleton(self, qx, qy):
        return _planar(self.spec.arm, qx, qy)

    def control_points(self, qx, qy):
        """``(x, y)``, each ``[2 * points, *B]``: every control point, link by link."""
        (x0, y0), (x1, y1), (x2, y2) = self.skeleton(qx, qy)
        t = (jnp.arange(1, self.spec.points + 1, dtype=qx.dtype) / self.spec.points).reshape(
            (-1,) + (1,) * qx.ndim
        )
        xs = jnp.concatenate([x0 + t * (x1 - x0), x1 + t * (x2 - x1)])
        ys = jnp.concatenate([y0 + t * (y1 - y0), y1 + t * (y2 - y1)])
        return xs, ys

    def value_xy(self, qx, qy, part="total"):
        ws, p, sp = self.workspace, self.params, self.spec.field
        u = jnp.zeros_like(qx)
        if part in ("total", "attractive"):
            hx, hy = self.skeleton(qx, qy)[-1]
            u = u + workspace_value(hx, hy, ws, p, sp, "attractive")
        if part in ("total", "repulsive"):
            xs, ys = self.control_points(qx, qy)
            u = u + jnp.sum(workspace_value(xs, ys, ws, p, sp, "repulsive"), axis=0)
        return u

    def arm_clearance_xy(self, qx, qy):
        """The arm's workspace clearance, metres: the least distance from a link segment to
        an obstacle minus the link radius; negative when a link overlaps one (an end inside:
        its depth; a link across a boundary: minus the radius)."""
        (x0, y0), (x1, y1), (x2, y2) = self.skeleton(qx, qy)
        ws = self.workspace
        ax, ay = jnp.stack([x0, x1]), jnp.stack([y0, y1])
        bx, by = jnp.stack([x1, x2]), jnp.stack([y1, y2])
        d = segment_obstacle_distance(ax, ay, bx, by, ws)  # [2, *B]
        ends = signed_distance(jnp.stack([x0, x1, x2]), jnp.stack([y0, y1, y2]), ws, False)
        end = jnp.minimum(ends[:-1], ends[1:])
        return jnp.min(jnp.where(end < 0, end, d), axis=0) - self.spec.radius

    def clearance_xy(self, qx, qy):
        """The C-space clearance, rad: ``min(c_w / K, distance to the joint limits)``."""
        lo1, lo2, hi1, hi2 = (self.world.bounds[i] for i in range(4))
        lim = jnp.minimum(jnp.minimum(qx - lo1, hi1 - qx), jnp.minimum(qy - lo2, hi2 - qy))
        return jnp.minimum(self.arm_clearance_xy(qx, qy) / self.lipschitz, lim)

    def evaluate_xy(self, qx, qy):
        u, gx, gy, _ = forward_gradient(lambda x, y: (self.value_xy(x, y, "total"), ()), qx, qy)
        return u, gx, gy, jax.lax.stop_gradient(self.clearance_xy(qx, qy))

    def segment_clearance(self, ax, ay, bx, by):
        """A lower bound of the clearance along the C-space segments ``a -> b``: the
        clearance at :data:`SEGMENT_SAMPLES` points and the 1-Lipschitz bound between."""
        t = jnp.linspace(0.0, 1.0, SEGMENT_SAMPLES).reshape((-1,) + (1,) * ax.ndim)
        c = self.clearance_xy(ax + t * (bx - ax), ay + t * (by - ay))
        h = jnp.hypot(bx - ax, by - ay) / (SEGMENT_SAMPLES - 1)
        return jnp.min(0.5 * (c[:-1] + c[1:] - h), axis=0)

    def clearance(self, q):
        """The C-space clearance at ``q`` ``[..., 2]`` (rad; see :meth:`clearance_xy`)."""
        q = jnp.asarray(q, self.world.bounds.dtype)
        if q.shape[-1:] != (2,):
            raise ParameterError(f"q must have shape [..., 2], got {q.shape}")
        return _clearance(self, q)

    def arm_clearance(self, q):
        """The arm's workspace clearance at ``q`` ``[..., 2]``, metres."""
        q = jnp.asarray(q, self.world.bounds.dtype)
        if q.shape[-1:] != (2,):
            raise ParameterError(f"q must have shape [..., 2], got {q.shape}")
        return _arm_clearance(self, q)

    @property
    def cspace_world(self) -> worlds.World:
        """The C-space as a :class:`worlds.World` (the joint limits as bounds, the start and
        goal configurations, no obstacles: they are in the clearance), for the plots that draw
        a field over its world (``potnav.figures``)."""
        b = [float(v) for v in np.asarray(self.world.bounds)]
        return worlds.World(
            name=f"{self.spec.arm.name} C-space",
            bounds=tuple(b),
            start=tuple(float(v) for v in np.asarray(self.world.start)),
            goal=tuple(float(v) for v in np.asarray(self.world.goal)),
            description="configuration space (θ1, θ2), rad",
        )

    def with_goal(self, goal) -> ArmField:
        """The same field aiming at another goal configuration (the hand's target follows)."""
        g = jnp.asarray(self.checked_goal(goal), self.world.goal.dtype)
        hx, hy = self.skeleton(g[0], g[1])[-1]
        return dataclasses.replace(
            self,
            world=self.world._replace(goal=g),
            workspace=self.workspace._replace(goal=jnp.stack([hx, hy])),
        )

    def validate_params(self, dtype=None):
        if isinstance(self.params, FieldParams):
            self.params.validate(dtype)
        return self


@jax.jit
def _clearance(field, q):
    return field.clearance_xy(q[..., 0], q[..., 1])


@jax.jit
def _arm_clearance(field, q):
    return field.arm_clearance_xy(q[..., 0], q[..., 1])


def _free(arm, w, radius, q) -> bool:
    """Whether the arm at ``q`` is clear of ``w``'s obstacles (shapely, on the link segments)."""
    from shapely.geometry import LineString

    pts = [(float(x), float(y)) for x, y in _planar(arm, jnp.asarray(q[0]), jnp.asarray(q[1]))]
    links = LineString(pts)
    return all(links.distance(o.geometry()) > radius for o in w.obstacles)


def arm_field(
    world,
    arm: Arm | None = None,
    *,
    start,
    goal=None,
    params: FieldParams | None = None,
    spec: FieldSpec = FieldSpec(walls=False),
    points: int = 8,
    radius: float | None = None,
) -> ArmField:
    """The C-space field of a planar 2-joint ``arm`` in ``world``.

    The goal configuration (unless given) is the one within the joint limits, with the links
    clear of the obstacles, that puts the hand on the world's goal; none or two are refused.

    Args:
      world: a :class:`worlds.World`, a name or a path: the obstacles, and (unless ``goal``)
        the hand's target, its ``goal``; its ``robot_radius`` is the links' radius unless
        ``radius``.
      arm: a planar arm of two joints (default :func:`~arms.planar_2r` at the origin).
      start: the start configuration ``(θ1, θ2)``, rad.
      goal: the goal configuration, rad (default: the one within the limits whose hand is at
        the world's goal).
      params, spec: the workspace field's (:class:`fields.FieldParams`, :class:`fields.FieldSpec`).
      points: control points per link.
      radius: the links' radius, metres.
    """
    w = world if isinstance(world, worlds.World) else worlds.load(world)
    arm = planar_2r() if arm is None else arm
    if not isinstance(arm, Arm) or arm.task != "xy" or arm.n != 2:
        raise ParameterError(f"arm_field: the arm must be a planar arm of two joints, got {arm!r}")
    if not np.allclose(np.asarray(arm.tool), np.eye(4)):
        raise ParameterError(
            "arm_field: the arm must have no tool offset (the hand is the last joint's frame)"
        )
    radius = (
        w.robot_radius if radius is None else positive("arm_field", "radius", radius, zero=True)
    )
    points = integer("arm_field", "points", points, lo=1, hi=64)
    lo, hi = arm.qlim.T
    q0 = check_q(arm, start, "arm_field")
    if q0.shape != (2,) or np.any(q0 < lo) or np.any(q0 > hi):
        fail(
            "arm_field", "start", f"a configuration within the joint limits {arm.qlim.tolist()}", q0
        )
    if goal is None:
        target = np.asarray(w.goal, float)
        sols, blocked = [], []
        for sd in (
            (lo + hi) / 2,
            lo + 0.25 * (hi - lo),
            lo + 0.75 * (hi - lo),
            [lo[0] + 0.25 * (hi[0] - lo[0]), lo[1] + 0.75 * (hi[1] - lo[1])],
            [lo[0] + 0.75 * (hi[0] - lo[0]), lo[1] + 0.25 * (hi[1] - lo[1])],
        ):
            r = inverse_kinematics(arm, target, sd, restarts=16, tol=1e-6)
            if r.status == IKStatus.SOLVED and not any(
                np.allclose(r.q, s, atol=1e-4) for s in sols + blocked
            ):
                (sols if _free(arm, w, radius, r.q) else blocked).append(np.asarray(r.q))
        if not sols:
            raise ParameterError(
                f"arm_field: no configuration within the joint limits puts the hand on "
                f"the goal {target.tolist()} clear of the obstacles"
            )
        if len(sols) > 1:
            raise ParameterError(
                f"arm_field: two configurations within the joint limits reach the goal "
                "clear of the obstacles "
                f"{target.tolist()} ({np.round(sols[0], 4).tolist()} and "
                f"{np.round(sols[1], 4).tolist()}): narrow the elbow's limits or give goal="
            )
        qg = sols[0]
    else:
        qg = check_q(arm, goal, "arm_field")
        if qg.shape != (2,) or np.any(qg < lo) or np.any(qg > hi):
            fail(
                "arm_field",
                "goal",
                f"a configuration within the joint limits {arm.qlim.tolist()}",
                qg,
            )
    hand = _planar(arm, jnp.asarray(qg[0]), jnp.asarray(qg[1]))[-1]
    w_hand = dataclasses.replace(w, goal=(float(hand[0]), float(hand[1])), robot_radius=radius)
    cspace = worlds.World(
        name=f"{w.name} (C-space)",
        bounds=(lo[0], lo[1], hi[0], hi[1]),
        start=tuple(map(float, q0)),
        goal=tuple(map(float, qg)),
        description=f"configuration space of the {arm.name} arm in {w.name}",
    )
    params = FieldParams() if params is None else params
    f = ArmField(
        compile_world(cspace),
        params,
        compile_world(w_hand),
        ArmSpec(arm=arm, field=spec, points=points, radius=float(radius)),
    )
    f.validate_params(f.world.bounds.dtype)
    if float(f.arm_clearance(jnp.asarray(qg))) <= 0:
        raise ParameterError(
            f"arm_field: the goal configuration {np.round(qg, 4).tolist()} puts the arm in an obstacle"
        )
    return f


def cspace_grid(field: ArmField, resolution: int) -> dict:
    """The C-space field on a ``resolution`` x ``resolution`` grid of joint angles over its
    bounds, for plots: ``theta1`` ``[n]``, ``theta2`` ``[n]`` (rad), ``potential`` ``[n, n]``
    and ``free`` ``[n, n]`` (the arm clear of every obstacle). Unlike
    :func:`fields.potential_grid` both axes get ``resolution`` points, whatever their ranges.
    """
    resolution = integer("cspace_grid", "resolution", resolution, 2)
    lo1, lo2, hi1, hi2 = (float(v) for v in np.asarray(field.world.bounds))
    t1, t2 = np.linspace(lo1, hi1, resolution), np.linspace(lo2, hi2, resolution)
    qq = np.stack(np.meshgrid(t1, t2), -1)
    q = jnp.asarray(qq.reshape(-1, 2), field.world.bounds.dtype)
    u = np.asarray(field.potential(q)).reshape(qq.shape[:2])
    free = np.asarray(field.arm_clearance(q)).reshape(qq.shape[:2]) > 0
    return {"theta1": t1, "theta2": t2, "potential": u, "free": free}


def arm_world(name: str = "arm_post"):
    """``(world, arm, start, params)`` of a shipped arm scenario.

    ``arm_post``: a 2R arm (1 m links; the shoulder turns from -225° to 135°, its stop behind
    the post, the elbow within ±170°) at the origin, pointing right;
    the target to its left; a post where the elbow-up solution would put the elbow. Pulled
    straight at the target, the arm swings up into the post and stops there: a spurious
    minimum of the C-space field. Swung the other way, under the shoulder, it reaches (the
    elbow-down solution, the only one clear of the post).
    """
    if name not in ARM_WORLDS:
        fail("arm_world", "name", f"one of {', '.join(ARM_WORLDS)}", name)
    w = worlds.World(
        name="arm_post",
        bounds=(-2.5, -2.5, 2.5, 2.5),
        start=(1.955, 0.296),
        goal=(-1.4, 0.2),
        obstacles=(worlds.Obstacle("post", worlds.Circle((-0.55, 0.85), 0.25)),),
        robot_radius=0.05,
        expect="local_minimum",
        description="a 2R arm, a post in the elbow-up way to the target",
    )
    lim = math.radians(170.0)
    arm = planar_2r(1.0, 1.0, qlim=((math.radians(-225.0), math.radians(135.0)), (-lim, lim)))
    return w, arm, (0.0, 0.3), FieldParams(rho0=0.3)
