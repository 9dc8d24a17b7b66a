r"""Executing a timed trajectory on the Pymunk point robot: PD plus feed-forward tracking.

At each control tick :math:`t_k = k\,dt` the controller reads the robot's position
:math:`q` and velocity :math:`v` and the desired :math:`q_d, v_d, a_d` (the trajectory's
acceleration is taken at the middle of the coming period, which the force is held over), and
applies

.. math:: F = m \left(a_d + k_p (q_d - q) + k_d (v_d - v)\right) + c\, v,

clipped to the force limit per axis, where :math:`c v` cancels the robot's drag
(:math:`c = m (1 - \gamma) / h`, the drag of :mod:`envs.simulation` per unit speed). With
exact feed-forward the error obeys :math:`\ddot e + k_d \dot e + k_p e = 0`: the default
gains (:math:`k_p = 400\,s^{-2}`, :math:`k_d = 40\,s^{-1}`) are critically damped at
20 rad/s. After the trajectory ends the controller holds its last point for ``settle``
seconds.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from potnav import worlds
from potnav.envs.simulation import Contact, PointRobot, RobotParams
from potnav.fields.memory import check_memory
from potnav.worlds.checks import ParameterError, fail, positive

__all__ = ["Execution", "execute", "TRACKING_ROBOT", "control_ticks", "TICK_BYTES"]

#: The robot that :func:`execute` simulates by default: the env's robot, controlled at
#: 100 Hz (the env's is 20 Hz) with the same 5 ms Pymunk step.
TRACKING_ROBOT = RobotParams(dt=0.01, substeps=2)
#: Bytes one control tick of an execution holds: the desired states sampled up front, the
#: plain floats the loop reads, the recorded states (measured about 600 on CPython 3.11).
TICK_BYTES = 700
#: Ticks between two calls of an execution's ``progress``.
PROGRESS_TICKS = 10_000


def control_ticks(
    owner: str, duration: float, settle: float, dt: float, tick_bytes: int = TICK_BYTES
) -> int:
    """The control ticks of executing a trajectory of ``duration`` s plus ``settle`` s at
    period ``dt``, refused (naming them) when their memory exceeds the budget
    (:func:`fields.memory.check_memory`), before anything is allocated."""
    n = int(math.ceil((duration + settle) / dt)) + 1
    check_memory(
        n * tick_bytes,
        f"{owner}: the trajectory's {duration:.4g} s plus {settle:g} s of "
        f"settling at dt = {dt:g} s, {n:,} control ticks,",
    )
    return n


@dataclasses.dataclass(frozen=True)
class Execution:
    """What happened when a trajectory was executed (arrays over the ``n`` control ticks,
    the last one after the final period).

    Attributes:
      t: ``[n]`` s.
      position, velocity: the robot's actual ``[n, 2]`` (m, m/s).
      desired_position, desired_velocity: the trajectory's ``[n, 2]``.
      force: ``[n, 2]`` N, the force held from each tick (the last row is zero).
      error: ``[n]`` m, :math:`|q - q_d|`.
      max_error, rms_error: of ``error`` while the trajectory runs and settles, m.
      contacts: every :class:`envs.Contact` with an obstacle or wall.
      reached_goal: the final position is within ``goal_tolerance`` of the goal.
      final_distance: from the final position to the goal, m.
      saturated: the number of ticks at which the force limit clipped the controller.
    """

    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    desired_position: np.ndarray
    desired_velocity: np.ndarray
    force: np.ndarray
    error: np.ndarray
    max_error: float
    rms_error: float
    contacts: tuple[Contact, ...]
    reached_goal: bool
    final_distance: float
    saturated: int

    @property
    def collided(self) -> bool:
        return bool(self.contacts)


def execute(
    world,
    trajectory,
    *,
    robot: RobotParams = TRACKING_ROBOT,
    kp: float = 400.0,
    kd: float = 40.0,
    settle: float = 1.0,
    goal=None,
    goal_tolerance: float = 0.05,
    progress=None,
) -> Execution:
    """Follow ``trajectory`` (a 2-axis :class:`navigation.Trajectory`, metres) with the point
    robot in ``world`` (a :class:`worlds.World`, a name or a path), from the trajectory's
    first point at rest.

    Args:
      robot: the robot and the control period (``robot.dt``); default :data:`TRACKING_ROBOT`.
      kp, kd: PD gains on position (s⁻²) and velocity (s⁻¹), per unit mass.
      settle: seconds to keep holding the final point after the trajectory ends.
      goal: the point that counts as the goal (default the world's).
      goal_tolerance: m.
      progress: called as ``progress(done, total)`` in control ticks as it goes (a long
        execution: about 100,000 ticks a second here). Executions whose ticks would not
        fit in memory are refused before they start (:func:`control_ticks`).

    Returns:
      An :class:`Execution`.

    Examples:
      >>> import numpy as np
      >>> from potnav.navigation import time_parameterise
      >>> tr = time_parameterise(np.array([[1.5, 1.5], [8.5, 8.5]]), v_max=0.8, a_max=1.0,
      ...                        profile="quintic")
      >>> ex = execute("open", tr)
      >>> ex.reached_goal, ex.max_error < 0.005, ex.collided
      (True, True, False)
    """
    world = world if isinstance(world, worlds.World) else worlds.load(world)
    if getattr(trajectory, "n_axes", None) != 2:
        fail(
            "execute",
            "trajectory",
            "a Trajectory of 2 axes (x, y)",
            got=f"{getattr(trajectory, 'n_axes', type(trajectory).__name__)}",
        )
    kp, kd = positive("execute", "kp", kp, zero=True), positive("execute", "kd", kd, zero=True)
    settle = positive("execute", "settle", settle, zero=True)
    goal_tolerance = positive("execute", "goal_tolerance", goal_tolerance, zero=True)
    goal = np.asarray(world.goal if goal is None else goal, float)
    if goal.shape != (2,) or not np.all(np.isfinite(goal)):
        fail("execute", "goal", "a finite point (x, y)", goal)
    start = np.asarray(trajectory.sample(0.0).q, float).reshape(2)
    sim = PointRobot(world, robot, position=start)
    if sim.clearance() < 0:
        raise ParameterError(
            f"execute: the trajectory starts at ({start[0]:g}, {start[1]:g}), where the robot "
            f"overlaps an obstacle or wall by {-sim.clearance():.3g} m"
        )
    p = sim.params
    dt, m, fmax = p.dt, p.mass, p.max_force
    c = m * (1.0 - p.drag) / p.h
    n = control_ticks("execute", trajectory.duration, settle, dt)
    t = np.arange(n) * dt
    desired = trajectory.sample(t)
    a_ff = trajectory.sample(np.minimum(t + 0.5 * dt, trajectory.duration)).qdd
    a_ff[t + 0.5 * dt > trajectory.duration] = 0.0  # at rest after the end
    pos, vel, force = np.zeros((n, 2)), np.zeros((n, 2)), np.zeros((n, 2))
    saturated = 0
    # Plain floats in the loop: it runs once per tick, and NumPy's per-call cost would
    # dominate a 2-vector's arithmetic.
    qd_, vd_, ad_ = desired.q.tolist(), desired.qd.tolist(), a_ff.tolist()
    for k in range(n):
        (x, y), (vx, vy) = sim.position, sim.velocity
        pos[k], vel[k] = (x, y), (vx, vy)
        if progress is not None and (k % PROGRESS_TICKS == 0 or k == n - 1):
            progress(k + 1, n)
        if k == n - 1:
            break
        (xd, yd), (vxd, vyd), (axd, ayd) = qd_[k], vd_[k], ad_[k]
        fx = m * (axd + kp * (xd - x) + kd * (vxd - vx)) + c * vx
        fy = m * (ayd + kp * (yd - y) + kd * (vyd - vy)) + c * vy
        if abs(fx) > fmax or abs(fy) > fmax:
            saturated += 1
            fx, fy = max(-fmax, min(fmax, fx)), max(-fmax, min(fmax, fy))
        force[k] = (fx, fy)
        sim.step((fx, fy))
    error = np.linalg.norm(pos - desired.q, axis=1)
    final = float(np.linalg.norm(pos[-1] - goal))
    return Execution(
        t=t,
        position=pos,
        velocity=vel,
        desired_position=np.asarray(desired.q),
        desired_velocity=np.asarray(desired.qd),
        force=force,
        error=error,
        max_error=float(error.max()),
        rms_error=float(np.sqrt(np.mean(error**2))),
        contacts=tuple(sim.contacts),
        reached_goal=final <= goal_tolerance,
        final_distance=final,
        saturated=saturated,
    )
