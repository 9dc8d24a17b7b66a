r"""A Pymunk two-link arm that executes joint trajectories with torques.

The planar 2R arm of :func:`arms.planar_2r` as two dynamic Pymunk bodies (uniform rods of
mass ``m_i``, segment shapes of the world's ``robot_radius``) on pivot joints: the shoulder
pinned to the base, the elbow to the end of link 1. The world is top-down (no gravity); its
obstacles are static shapes as in :class:`envs.PointRobot` (no walls: the arm's reach is its
bound). The links do not collide with each other.

The controller is computed torque (Craig ch. 10; Siciliano et al. sec. 8.5.2) on the arm's
rigid-body model,

.. math:: \tau = M(q)\,(\ddot q_d + K_p e + K_d \dot e) + C(q, \dot q)\,\dot q,

with :math:`e = q_d - q` and, for rods of mass :math:`m_i`, length :math:`l_i`, centre
:math:`c_i = l_i/2` and inertia :math:`I_i` about it,
:math:`M_{11} = I_1 + I_2 + m_1 c_1^2 + m_2(l_1^2 + c_2^2 + 2 l_1 c_2 \cos q_2)`,
:math:`M_{12} = I_2 + m_2(c_2^2 + l_1 c_2 \cos q_2)`, :math:`M_{22} = I_2 + m_2 c_2^2`,
:math:`C\dot q = m_2 l_1 c_2 \sin q_2\,(-2\dot q_1 \dot q_2 - \dot q_2^2,\ \dot q_1^2)`.
The masses and inertias are read from the Pymunk bodies, so the model is the simulated arm.
Torques are clipped to ``max_torque``; each joint's torque acts on its outer link and, as
reaction, on its inner one. The torques are held for a control period of ``dt`` and applied
at every one of its ``substeps`` (Pymunk resets them after each step).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pymunk

from potnav import worlds
from potnav.arms.chain import end_pose
from potnav.envs.simulation import OBSTACLE, Contact, convex_pieces
from potnav.envs.tracking import control_ticks
from potnav.worlds.checks import ParameterError, fail, finite, integer, positive

__all__ = ["ArmParams", "PymunkArm", "ArmExecution", "execute_arm"]

ARM = 3
#: Bytes one control tick of an arm's execution holds (joint and hand states, poses).
ARM_TICK_BYTES = 2000


@dataclasses.dataclass(frozen=True)
class ArmParams:
    """The arm's physics and clock: link ``masses`` (kg), ``max_torque`` (N m per joint),
    ``dt`` (the control period, s) and ``substeps`` (Pymunk steps per period)."""

    masses: tuple = (1.0, 1.0)
    max_torque: float = 200.0
    dt: float = 0.01
    substeps: int = 10

    def validate(self) -> ArmParams:
        if len(self.masses) != 2:
            fail("ArmParams", "masses", "two link masses", self.masses)
        for m in self.masses:
            positive("ArmParams", "masses", m, lo=1e-6, hi=1e6)
        positive("ArmParams", "max_torque", self.max_torque, lo=1e-6, hi=1e9)
        positive("ArmParams", "dt", self.dt, lo=1e-5, hi=1.0)
        integer("ArmParams", "substeps", self.substeps, lo=1, hi=1000)
        return self


class PymunkArm:
    """The 2R arm in Pymunk (see the module docstring). ``q``, ``qd``: joint angles (rad)
    and rates (rad/s), relative (θ2 from link 1); ``contacts``: every :class:`envs.Contact`
    of a link with an obstacle, ``position`` the contact point where it began, ``depth`` the
    deepest overlap at the end of a control period (m)."""

    def __init__(self, world, arm, q0, params: ArmParams = ArmParams()):
        self.world = world if isinstance(world, worlds.World) else worlds.load(world)
        if (
            arm.task != "xy"
            or arm.n != 2
            or any(ln.offset or ln.flip for ln in arm.links)
            or not np.allclose(np.asarray(arm.base)[:3, :3], np.eye(3))
            or not np.allclose(np.asarray(arm.tool), np.eye(4))
        ):
            raise ParameterError(
                "PymunkArm: the arm must be a planar 2R arm (arms.planar_2r: no offsets, "
                "flips, base rotation or tool)"
            )
        if not self.world.robot_radius > 0:
            raise ParameterError(
                f"PymunkArm: the links' radius is the world's robot_radius, which must be "
                f"positive, got {self.world.robot_radius!r}"
            )
        self.arm, self.params = arm, params.validate()
        self.lengths = [float(ln.a) for ln in arm.links]
        self.base = (float(np.asarray(arm.base)[0, 3]), float(np.asarray(arm.base)[1, 3]))
        self.radius = float(self.world.robot_radius)
        space = pymunk.Space()
        space.collision_slop = 0.001 * self.radius
        self.space = space
        self.obstacle_of = {}
        for o in self.world.obstacles:
            if o.is_circle:
                shapes = [
                    pymunk.Circle(
                        space.static_body, o.shape.radius, offset=tuple(map(float, o.shape.center))
                    )
                ]
            else:
                shapes = [pymunk.Poly(space.static_body, v) for v in convex_pieces(o.shape)]
            for s in shapes:
                s.collision_type, s.friction, s.elasticity = OBSTACLE, 0.0, 0.0
                self.obstacle_of[s] = o.id
        if self.obstacle_of:
            space.add(*self.obstacle_of)
        self.bodies, self.shapes = [], []
        for L, m in zip(self.lengths, params.masses):
            b = pymunk.Body()
            s = pymunk.Segment(b, (0.0, 0.0), (L, 0.0), self.radius)
            s.mass = float(m)  # Pymunk derives the centre (L/2) and the inertia
            s.collision_type, s.friction, s.elasticity = ARM, 0.0, 0.0
            s.filter = pymunk.ShapeFilter(group=1)
            self.bodies.append(b)
            self.shapes.append(s)
        b1, b2 = self.bodies
        self.joints = [
            pymunk.PivotJoint(space.static_body, b1, self.base, (0.0, 0.0)),
            pymunk.PivotJoint(b1, b2, (self.lengths[0], 0.0), (0.0, 0.0)),
        ]
        for j in self.joints:
            j.collide_bodies = False
        space.add(b1, self.shapes[0], b2, self.shapes[1], *self.joints)
        space.on_collision(ARM, OBSTACLE, begin=self._begin, separate=self._separate)
        self.time, self.contacts, self._open = 0.0, [], {}
        self.set_state(q0)

    def _begin(self, arbiter, space, data):
        other = arbiter.shapes[1] if arbiter.shapes[0] in self.shapes else arbiter.shapes[0]
        pts = arbiter.contact_point_set.points
        p = pts[0].point_a if pts else (math.nan, math.nan)
        c = Contact(self.obstacle_of.get(other, "?"), self.time, (float(p[0]), float(p[1])))
        c.depth = max([0.0] + [-q.distance for q in pts])
        self._open[id(arbiter.shapes[0]), id(arbiter.shapes[1])] = (
            c,
            arbiter.shapes[0],
            arbiter.shapes[1],
        )
        self.contacts.append(c)

    def _separate(self, arbiter, space, data):
        c = self._open.pop((id(arbiter.shapes[0]), id(arbiter.shapes[1])), None)
        if c is not None:
            c[0].end_time = self.time + self.params.dt

    def _deepen(self):
        """Each open contact's depth: the deepest overlap at the end of a control period."""
        for c, a, b in self._open.values():
            pts = a.shapes_collide(b).points
            c.depth = max([c.depth] + [-q.distance for q in pts])

    def set_state(self, q, qd=(0.0, 0.0)):
        """Put the arm at joint angles ``q`` with rates ``qd`` (bodies placed consistently)."""
        q1, q2 = (float(v) for v in q)
        w1, w2 = (float(v) for v in qd)
        b1, b2 = self.bodies
        # The angle first: Pymunk turns a body about its centre of gravity, moving its origin.
        b1.angle, b1.position = q1, self.base
        elbow = (
            self.base[0] + self.lengths[0] * math.cos(q1),
            self.base[1] + self.lengths[0] * math.sin(q1),
        )
        b2.angle, b2.position = q1 + q2, elbow
        # Pymunk's body velocity is its centre of gravity's: v = v_origin + w x r_cog.
        l1 = self.lengths[0]
        c1, c2 = self.bodies[0].center_of_gravity.x, self.bodies[1].center_of_gravity.x
        w2a = w1 + w2
        b1.velocity = (-w1 * c1 * math.sin(q1), w1 * c1 * math.cos(q1))
        b2.velocity = (
            -w1 * l1 * math.sin(q1) - w2a * c2 * math.sin(q1 + q2),
            w1 * l1 * math.cos(q1) + w2a * c2 * math.cos(q1 + q2),
        )
        b1.angular_velocity, b2.angular_velocity = w1, w2a
        for b in self.bodies:
            self.space.reindex_shapes_for_body(b)

    @property
    def q(self) -> np.ndarray:
        b1, b2 = self.bodies
        return np.array([b1.angle, b2.angle - b1.angle])

    @property
    def qd(self) -> np.ndarray:
        b1, b2 = self.bodies
        return np.array([b1.angular_velocity, b2.angular_velocity - b1.angular_velocity])

    def model(self, q, qd):
        """``(M [2, 2], C q̇ [2])`` of the simulated arm at ``(q, qd)``."""
        (m1, m2), (l1, _) = [b.mass for b in self.bodies], self.lengths
        I1, I2 = (b.moment for b in self.bodies)  # Chipmunk's moment is about the centre of gravity
        c1, c2 = (b.center_of_gravity.x for b in self.bodies)
        cos2, sin2 = math.cos(q[1]), math.sin(q[1])
        M = np.array(
            [
                [
                    I1 + I2 + m1 * c1**2 + m2 * (l1**2 + c2**2 + 2 * l1 * c2 * cos2),
                    I2 + m2 * (c2**2 + l1 * c2 * cos2),
                ],
                [I2 + m2 * (c2**2 + l1 * c2 * cos2), I2 + m2 * c2**2],
            ]
        )
        h = m2 * l1 * c2 * sin2
        return M, np.array([-h * (2 * qd[0] * qd[1] + qd[1] ** 2), h * qd[0] ** 2])

    def step(self, tau):
        """Hold joint torques ``tau`` (clipped to ``max_torque``) for one control period."""
        t1, t2 = np.clip(np.asarray(tau, float), -self.params.max_torque, self.params.max_torque)
        b1, b2 = self.bodies
        h = self.params.dt / self.params.substeps
        for _ in range(self.params.substeps):
            b1.torque, b2.torque = float(t1 - t2), float(t2)
            self.space.step(h)
        self._deepen()
        self.time += self.params.dt


@dataclasses.dataclass(frozen=True)
class ArmExecution:
    """A joint trajectory executed on the Pymunk arm (arrays over ``n`` control ticks).

    Attributes: ``t`` ``[n]``; ``q``, ``qd`` and ``desired_q``, ``desired_qd`` ``[n, 2]``
    (rad, rad/s); ``torque`` ``[n, 2]`` N m; ``error`` ``[n]`` rad (|q - q_d|);
    ``hand_error`` ``[n]`` m (the hand's distance from its desired place); ``max_error``,
    ``rms_error`` (rad) and ``max_hand_error`` (m); ``contacts``; ``saturated`` (ticks at which
    a torque was clipped); ``final_error`` (rad, at the end).
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    desired_q: np.ndarray
    desired_qd: np.ndarray
    torque: np.ndarray
    error: np.ndarray
    hand_error: np.ndarray
    max_error: float
    rms_error: float
    max_hand_error: float
    contacts: tuple
    saturated: int
    final_error: float

    @property
    def collided(self) -> bool:
        return bool(self.contacts)


def execute_arm(
    world,
    arm,
    trajectory,
    *,
    params: ArmParams = ArmParams(),
    kp: float = 400.0,
    kd: float = 40.0,
    settle: float = 0.5,
) -> ArmExecution:
    """Tracks a joint ``trajectory`` (2 axes, rad) on the Pymunk arm in ``world`` with the
    computed-torque controller (gains ``kp`` 1/s², ``kd`` 1/s; critically damped at 20 rad/s
    by default), then holds its end for ``settle`` s.

    Examples:
      >>> import numpy as np
      >>> from potnav import arms
      >>> tr = arms.joint_trajectory([0.0, 0.3], [1.0, 1.2], profile="quintic", v_max=1.0, a_max=2.0)
      >>> ex = execute_arm("open", arms.planar_2r(1.0, base=(5.0, 5.0)), tr)
      >>> bool(ex.max_error < 1e-3), ex.collided
      (True, False)
    """
    if trajectory.n_axes != 2:
        fail(
            "execute_arm",
            "trajectory",
            "a joint trajectory of 2 axes",
            got=f"{trajectory.n_axes} axes",
        )
    kp = positive("execute_arm", "kp", kp, zero=True, hi=1e9)
    kd = positive("execute_arm", "kd", kd, zero=True, hi=1e9)
    settle = positive("execute_arm", "settle", settle, zero=True, hi=1e4)
    q0 = trajectory.sample([0.0]).q[0]
    finite("execute_arm", "trajectory start", q0, array=True)
    sim = PymunkArm(world, arm, q0, params)
    dt = params.dt
    n = control_ticks("execute_arm", trajectory.duration, settle, dt, ARM_TICK_BYTES)
    t = np.arange(n) * dt
    want = trajectory.sample(t)
    ff = trajectory.sample(np.minimum(t + 0.5 * dt, trajectory.duration)).qdd
    ff[t + 0.5 * dt > trajectory.duration] = 0.0
    q, qd, tau = np.zeros((n, 2)), np.zeros((n, 2)), np.zeros((n, 2))
    saturated = 0
    for i in range(n):
        q[i], qd[i] = sim.q, sim.qd
        if i == n - 1:
            break
        M, Cqd = sim.model(q[i], qd[i])
        u = ff[i] + kp * (want.q[i] - q[i]) + kd * (want.qd[i] - qd[i])
        tau[i] = M @ u + Cqd
        if np.any(np.abs(tau[i]) > params.max_torque):
            saturated += 1
        sim.step(tau[i])
    err = np.linalg.norm(q - want.q, axis=1)
    hand = end_pose(arm, q)[:, :2, 3]
    hand_want = end_pose(arm, want.q)[:, :2, 3]
    herr = np.linalg.norm(hand - hand_want, axis=1)
    return ArmExecution(
        t,
        q,
        qd,
        want.q,
        want.qd,
        np.clip(tau, -params.max_torque, params.max_torque),
        err,
        herr,
        float(err.max()),
        float(np.sqrt(np.mean(err**2))),
        float(herr.max()),
        tuple(sim.contacts),
        saturated,
        float(err[-1]),
    )
