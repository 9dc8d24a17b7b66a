r"""Task-space (Cartesian) trajectories: a straight line or via wayframes in position and
angle-axis orientation, timed along the path by a profile of :mod:`navigation.timing`, and
converted to joints by inverse kinematics at every sample (Niku sec. 5.3-5.4 and 5.9: the
procedure "increment t, compute the hand's pose from the trajectory function, solve the
inverse kinematics, send the joints").

The path parameter runs along each segment from one wayframe to the next; a segment's length
is ``hypot(|Δp|, ρ |Δθ|)`` with the rotation ``Δθ`` (SciPy ``Rotation``, the angle of the
relative rotation) weighed by ``rotation_scale`` ρ (a length). Orientation is SciPy's
``Slerp`` between the wayframes, position linear; the profile runs along each segment, rest
to rest (the trapezoidal profile along a line is the notes' division by x = ½at² until
cruise; the linear profile sampled evenly is their division into equal segments).

What can go wrong is detected and labelled (:data:`PROBLEMS`), never hidden:

* ``out_of_reach``: a sample outside the workspace (the line leaves it), or the path
  between two samples passing through the workspace's hole (inside ``r_min`` of
  :attr:`Arm.reach`, by the closed-form distance from each straight piece to the centre),
  at the time it enters;
* ``joint_limit``: a sample reachable only beyond a joint limit;
* ``singular``: a sample at or near a singularity (the task Jacobian's singular values
  ratio below ``singular_rtol``): the joint rates blow up as ``1/σ_min``;
* ``joint_rate``: a joint rate ``J⁺ẋ`` above ``joint_v_max``;
* ``branch_jump``: consecutive samples on different IK branches (the sign of the square
  Jacobian's determinant changes away from a singularity), or a joint moving more than
  ``max_joint_step`` and more than twice what its rates at the two samples explain (the
  notes' "sudden change in the joint angles", figure 5.3b);
* ``not_converged``: IK failed for another reason;
* ``deviation``: the joint trajectory through the samples takes the hand further than
  ``deviation_tol`` from the path between samples (checked at 4 points per interval).
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from potnav.arms.chain import Arm, check_q, end_pose, jacobian
from potnav.arms.ik import ANGLE_ROUNDING, IKStatus, inverse_kinematics
from potnav.arms.joint import joint_trajectory
from potnav.arms.names import JOINT_PROFILES
from potnav.navigation.timing import VIA_METHODS, Trajectory, concatenate, via_points
from potnav.navigation.timing.trajectory import check_finite, check_positive
from potnav.worlds.checks import ParameterError, fail, integer, one_of, positive

__all__ = ["PROBLEMS", "TaskProblem", "TaskTrajectory", "task_trajectory", "task_line"]

PROBLEMS = (
    "out_of_reach",
    "joint_limit",
    "singular",
    "joint_rate",
    "branch_jump",
    "not_converged",
    "deviation",
)
#: The default ``deviation_tol`` as a fraction of the arm's reach. The notes' figure 5.6 (the
#: 2R's line in 5 segments) leaves the line by 5.0 cm between samples, 2.5% of the 2 m reach.
DEVIATION_TOL = 0.05
_IK_PROBLEM = {
    IKStatus.OUT_OF_REACH: "out_of_reach",
    IKStatus.JOINT_LIMIT: "joint_limit",
    IKStatus.SINGULAR: "singular",
    IKStatus.NOT_CONVERGED: "not_converged",
}


class TaskProblem(NamedTuple):
    """One labelled problem: ``kind`` (one of :data:`PROBLEMS`), the sample ``index``, its
    time ``t`` (s) and a ``detail`` in words."""

    kind: str
    index: int
    t: float
    detail: str


@dataclasses.dataclass(frozen=True)
class TaskTrajectory:
    """A task-space trajectory and its joint-space image.

    Attributes:
      times: ``[N]`` sample times, s.
      points: ``[N, m]`` the path's end-effector positions at the samples (m = 2 or 3).
      poses: ``[N, 4, 4]`` the path's poses at the samples.
      q: ``[N, n]`` IK solutions (meaningful where ``status`` is SOLVED).
      status: ``[N]`` :class:`~arms.IKStatus` per sample.
      deviation: ``[N]`` distance of FK(q) from the path at the samples (task units).
      deviation_between: the largest distance of the joint trajectory's end effector from
        the timed path between samples (4 points per interval); NaN without a joint trajectory.
      sigma_ratio: ``[N]`` σ_min / σ_max of the task Jacobian at the samples.
      joint_rates: ``[N, n]`` ``J⁺ ẋ`` at the samples (rad/s).
      path: the timed path parameter (a 1-axis Trajectory of arc length).
      joint: a Trajectory through the samples (``joint_method``), or None when a sample failed.
      problems: a tuple of :class:`TaskProblem`.
    """

    times: np.ndarray
    points: np.ndarray
    poses: np.ndarray
    q: np.ndarray
    status: np.ndarray
    deviation: np.ndarray
    deviation_between: float
    sigma_ratio: np.ndarray
    joint_rates: np.ndarray
    path: Trajectory
    joint: Trajectory | None
    problems: tuple

    @property
    def ok(self) -> bool:
        """No problem at all."""
        return not self.problems

    def kinds(self) -> set:
        """The kinds of problem found."""
        return {p.kind for p in self.problems}


def _wayframes(arm: Arm, waypoints, rotvecs, q_seed):
    W = check_finite("task_trajectory", "waypoints", waypoints).astype(float)
    m = 2 if arm.task == "xy" else 3
    if W.ndim != 2 or W.shape[1] != m or len(W) < 2:
        fail(
            "task_trajectory",
            "waypoints",
            f"[k >= 2, {m}] positions for the {arm.name} arm",
            got=f"shape {W.shape}",
        )
    base_pose = end_pose(arm, q_seed)
    if rotvecs is None:
        R = Rotation.from_matrix(np.broadcast_to(base_pose[:3, :3], (len(W), 3, 3)))
    else:
        if arm.task != "pose":
            raise ParameterError(
                f"task_trajectory: rotvecs need a pose arm; {arm.name} is {arm.task}"
            )
        rv = check_finite("task_trajectory", "rotvecs", rotvecs).astype(float)
        if rv.shape != (len(W), 3):
            fail(
                "task_trajectory",
                "rotvecs",
                f"[{len(W)}, 3] angle-axis vectors",
                got=f"shape {rv.shape}",
            )
        R = Rotation.from_rotvec(rv)
    P = np.zeros((len(W), 3))
    P[:, :m] = W
    if m == 2:
        P[:, 2] = base_pose[2, 3]
    return P, R, m


def task_trajectory(
    arm: Arm,
    waypoints,
    *,
    rotvecs=None,
    profile: str = "trapezoidal",
    duration=None,
    v_max=None,
    a_max=None,
    j_max=None,
    samples: int | None = None,
    seed=None,
    rotation_scale: float | None = None,
    joint_method: str = "cubic-c2",
    joint_v_max=None,
    singular_rtol: float = 1e-2,
    max_joint_step: float = np.pi / 4,
    deviation_tol=None,
    progress=None,
) -> TaskTrajectory:
    """A timed path through ``waypoints`` (a straight line for two), solved by IK at every
    sample (see the module docstring).

    Args:
      arm: an :class:`~arms.Arm`.
      waypoints: ``[k, 2]`` (xy arms) or ``[k, 3]`` positions, the arm's units.
      rotvecs: ``[k, 3]`` angle-axis orientations (pose arms; None: the seed's orientation
        throughout).
      profile: one of :data:`~arms.JOINT_PROFILES`, run along each segment.
      duration: the whole motion, s (split in proportion to the segments' lengths); or
        minimum time under ``v_max``, ``a_max`` (and ``j_max`` for scurve) along the path.
      samples: the number of samples, evenly spaced in time (the notes' 5 segments are 6
        samples); default 101.
      seed: the starting joint angles: IK picks the branch nearest them, then follows it.
      rotation_scale: ρ, a length (default a tenth of the reach).
      joint_method: the via-point method of the joint trajectory through the samples.
      joint_v_max: per-joint rate limit for the ``joint_rate`` label (None: not checked).
      singular_rtol, max_joint_step: the thresholds of ``singular`` and ``branch_jump``.
      deviation_tol: the ``deviation`` label's threshold, the arm's units (default
        :data:`DEVIATION_TOL` times the reach).
      progress: called as ``progress(done, samples)`` after each sample's IK.

    Examples (the notes' figure 5.6: α, β from 20°, 30° to 40°, 80° in a line, 5 segments):
      >>> import numpy as np
      >>> from potnav import arms
      >>> arm = arms.planar_2r()
      >>> a, b = arms.end_pose(arm, np.radians([[20, 30], [40, 80]]))[:, :2, 3]
      >>> tt = task_trajectory(arm, [a, b], profile="linear", duration=5.0, samples=6,
      ...                      seed=np.radians([20, 30]))
      >>> np.degrees(tt.q).round().astype(int).tolist()
      [[20, 30], [15, 55], [16, 69], [21, 77], [29, 81], [40, 80]]
      >>> tt.ok, bool(tt.deviation.max() < 1e-6)
      (True, True)
    """
    profile = one_of("task_trajectory", "profile", profile, JOINT_PROFILES)
    joint_method = one_of("task_trajectory", "joint_method", joint_method, VIA_METHODS)
    q_seed = _seed(arm, seed)
    P, R, m = _wayframes(arm, waypoints, rotvecs, q_seed)
    rho = (
        0.1 * arm.scale
        if rotation_scale is None
        else positive("task_trajectory", "rotation_scale", rotation_scale)
    )
    samples = (
        101 if samples is None else integer("task_trajectory", "samples", samples, lo=2, hi=100_000)
    )
    singular_rtol = positive("task_trajectory", "singular_rtol", singular_rtol, lo=1e-12, hi=1.0)
    max_joint_step = positive("task_trajectory", "max_joint_step", max_joint_step)
    deviation_tol = (
        DEVIATION_TOL * arm.scale
        if deviation_tol is None
        else positive("task_trajectory", "deviation_tol", deviation_tol)
    )
    if joint_v_max is not None:
        joint_v_max = np.broadcast_to(
            check_positive("task_trajectory", "joint_v_max", joint_v_max), (arm.n,)
        )
    path = _TimedPath(P, R, rho, profile, duration, v_max, a_max, j_max)
    times = np.linspace(0.0, path.ends[-1], samples)
    poses, vel, omega = path.along(times)
    targets = poses if arm.task == "pose" else poses[:, :m, 3]
    q, status = _solve(arm, targets, q_seed, progress)
    F = end_pose(arm, q)
    deviation = np.linalg.norm(F[:, :m, 3] - poses[:, :m, 3], axis=1)
    J = jacobian(arm, q)
    sv = np.linalg.svd(J, compute_uv=False)
    sigma_ratio = sv[:, -1] / np.maximum(sv[:, 0], 1e-300)
    xd = np.concatenate([vel, omega], 1) if arm.task == "pose" else vel[:, :m]
    rates = np.stack([np.linalg.lstsq(J[i], xd[i], rcond=None)[0] for i in range(samples)])
    problems = _sample_problems(
        status, times, poses[:, :m, 3], sigma_ratio, rates, singular_rtol, joint_v_max
    )
    problems += _branch_jumps(
        q, status, times, J, sigma_ratio, rates, singular_rtol, max_joint_step
    )
    problems += _through_the_hole(arm, m, path.legs, path.ends, path.S, P, times, poses[:, :m, 3])
    joint, between = None, float("nan")
    if np.all(status == IKStatus.SOLVED):
        joint = via_points(times, q, joint_method)
        between, problem = _deviation_between(arm, m, path, joint, times, deviation_tol)
        problems += problem
    legs = path.legs
    timed = concatenate(legs, velocity_jumps=profile == "linear") if len(legs) > 1 else legs[0]
    problems.sort(key=lambda p: (p.index, PROBLEMS.index(p.kind)))
    return TaskTrajectory(
        times,
        poses[:, :m, 3],
        poses,
        q,
        status,
        deviation,
        between,
        sigma_ratio,
        rates,
        timed,
        joint,
        tuple(problems),
    )


def _seed(arm: Arm, seed) -> np.ndarray:
    """The IK's first seed: ``seed`` checked, or the middle of the joint ranges."""
    lo, hi = arm.qlim.T
    q_seed = (lo + hi) / 2 if seed is None else check_q(arm, seed, "task_trajectory")
    if q_seed.ndim != 1:
        fail("task_trajectory", "seed", f"[{arm.n}] joint angles", got=f"shape {q_seed.shape}")
    if np.any(q_seed < lo - ANGLE_ROUNDING) or np.any(q_seed > hi + ANGLE_ROUNDING):
        fail(
            "task_trajectory",
            "seed",
            f"within the joint limits {np.round(arm.qlim, 6).tolist()}",
            q_seed.tolist(),
        )
    return q_seed


class _TimedPath:
    """The wayframes ``P`` ``[k, 3]``, ``R`` (rotations) joined by straight segments of length
    ``hypot(|Δp|, ρ|Δθ|)``, each timed rest to rest by the profile along its arc length:
    ``L`` the lengths, ``S`` the arc length at the wayframes, ``legs`` the timed segments and
    ``ends`` the times at which they end (from 0)."""

    def __init__(self, P, R, rho, profile, duration, v_max, a_max, j_max):
        self.P, self.R = P, R
        self.rel = rel = [R[i].inv() * R[i + 1] for i in range(len(P) - 1)]
        L = np.array(
            [
                np.hypot(np.linalg.norm(P[i + 1] - P[i]), rho * rel[i].magnitude())
                for i in range(len(P) - 1)
            ]
        )
        if np.any(L <= 0):
            raise ParameterError(
                f"task_trajectory: wayframes {int(np.argmin(L))} and {int(np.argmin(L)) + 1} are the same"
            )
        S = np.concatenate([[0.0], np.cumsum(L)])  # arc length at the wayframes
        if duration is not None:
            if any(x is not None for x in (v_max, a_max, j_max)):
                raise ParameterError(
                    "task_trajectory: give a duration or the path limits, not both"
                )
            T = float(check_positive("task_trajectory", "duration", duration))
            legs = [
                joint_trajectory([S[k]], [S[k + 1]], profile=profile, duration=T * L[k] / S[-1])
                for k in range(len(L))
            ]
        else:
            legs = [
                joint_trajectory(
                    [S[k]], [S[k + 1]], profile=profile, v_max=v_max, a_max=a_max, j_max=j_max
                )
                for k in range(len(L))
            ]
        self.L, self.S, self.legs = L, S, legs
        self.ends = np.concatenate([[0.0], np.cumsum([g.duration for g in legs])])

    def along(self, t):
        """Pose [k, 4, 4], linear velocity [k, 3] and angular velocity [k, 3] at times t."""
        P, R, L, S, legs, ends, rel = self.P, self.R, self.L, self.S, self.legs, self.ends, self.rel
        k = np.clip(np.searchsorted(ends, t, side="right") - 1, 0, len(legs) - 1)
        poses, vel, omega = np.zeros((len(t), 4, 4)), np.zeros((len(t), 3)), np.zeros((len(t), 3))
        for i, leg in enumerate(legs):
            sel = k == i
            if not np.any(sel):
                continue
            smp = leg.sample(t[sel] - ends[i])
            u = np.clip((smp.q[:, 0] - S[i]) / L[i], 0.0, 1.0)
            ud = smp.qd[:, 0] / L[i]
            poses[sel, :3, 3] = P[i] + u[:, None] * (P[i + 1] - P[i])
            poses[sel, :3, :3] = Slerp([0.0, 1.0], Rotation.concatenate([R[i], R[i + 1]]))(
                u
            ).as_matrix()
            poses[sel, 3, 3] = 1.0
            vel[sel] = ud[:, None] * (P[i + 1] - P[i])
            omega[sel] = ud[:, None] * R[i].apply(rel[i].as_rotvec())
        return poses, vel, omega


def _solve(arm: Arm, targets, q_seed, progress):
    """The notes' loop: IK at each sample, seeded by the last solution; ``(q, status)``."""
    samples = len(targets)
    q = np.zeros((samples, arm.n))
    status = np.zeros(samples, int)
    last = q_seed
    for i in range(samples):  # the notes' loop: each sample seeded by the last solution
        r = inverse_kinematics(arm, targets[i], last, restarts=8 if i == 0 else 0)
        if r.status != IKStatus.SOLVED and i:  # lost the branch: the nearest solution anywhere
            r2 = inverse_kinematics(arm, targets[i], last, restarts=8)
            r = r2 if r2.status == IKStatus.SOLVED else r
        q[i], status[i] = r.q, int(r.status)
        if r.status == IKStatus.SOLVED:
            last = r.q
        if progress is not None:
            progress(i + 1, samples)
    return q, status


def _sample_problems(status, times, points, sigma_ratio, rates, singular_rtol, joint_v_max) -> list:
    """Each sample's own problems: IK failures, singularities, joint rates over the limit."""
    problems = []
    for i in range(len(times)):
        if status[i] != IKStatus.SOLVED:
            problems.append(
                TaskProblem(
                    _IK_PROBLEM[IKStatus(status[i])],
                    i,
                    float(times[i]),
                    f"IK: {IKStatus(status[i]).name.lower()} at {np.round(points[i], 6).tolist()}",
                )
            )
        elif sigma_ratio[i] < singular_rtol:
            problems.append(
                TaskProblem(
                    "singular",
                    i,
                    float(times[i]),
                    f"σ_min/σ_max = {sigma_ratio[i]:.3g}; joint rates up to {np.abs(rates[i]).max():.3g}",
                )
            )
        if (
            joint_v_max is not None
            and status[i] == IKStatus.SOLVED
            and np.any(np.abs(rates[i]) > joint_v_max)
        ):
            j = int(np.argmax(np.abs(rates[i]) / joint_v_max))
            problems.append(
                TaskProblem(
                    "joint_rate",
                    i,
                    float(times[i]),
                    f"joint {j} at {rates[i, j]:.3g} rad/s, limit {joint_v_max[j]:g}",
                )
            )
    return problems


def _branch_jumps(q, status, times, J, sigma_ratio, rates, singular_rtol, max_joint_step) -> list:
    """``branch_jump`` between consecutive solved samples (see the module docstring)."""
    problems = []
    ok = np.nonzero(status == IKStatus.SOLVED)[0]
    square = J.shape[1] == J.shape[2]
    det = np.linalg.det(J) if square else np.ones(len(times))
    for a, b in zip(ok[:-1], ok[1:]):
        step = np.abs(q[b] - q[a])
        # What the rates at both ends explain (with margin), never less than max_joint_step.
        allowed = np.maximum(
            max_joint_step,
            2.0 * (times[b] - times[a]) * np.maximum(np.abs(rates[a]), np.abs(rates[b])),
        )
        flipped = (
            square
            and det[a] * det[b] < 0
            and sigma_ratio[a] >= singular_rtol
            and sigma_ratio[b] >= singular_rtol
        )
        if np.any(step > allowed) or flipped:
            j = int(np.argmax(step / allowed))
            why = (
                "the Jacobian's determinant changes sign: another IK branch"
                if flipped
                else f"more than the joint rates explain ({allowed[j]:.3g} rad)"
            )
            problems.append(
                TaskProblem(
                    "branch_jump",
                    int(b),
                    float(times[b]),
                    f"joint {j} moves {step[j]:.3g} rad between samples {a} and {b}: {why}",
                )
            )
    return problems


def _deviation_between(arm: Arm, m: int, path: _TimedPath, joint, times, deviation_tol):
    """How far the joint trajectory through the samples takes the hand off the path, at 4
    points per interval, and the ``deviation`` problem if that is over the tolerance."""
    tm = (times[:-1, None] + np.diff(times)[:, None] * np.array([0.2, 0.4, 0.6, 0.8])).ravel()
    want, _, _ = path.along(tm)
    got = end_pose(arm, joint.sample(tm).q)
    off = np.linalg.norm(got[:, :m, 3] - want[:, :m, 3], axis=1)
    between = float(off.max())
    if between <= deviation_tol:
        return between, []
    j = int(np.argmax(off > deviation_tol))
    i = j // 4
    return between, [
        TaskProblem(
            "deviation",
            i,
            float(tm[j]),
            f"between samples {i} and {i + 1} the hand leaves the path by "
            f"up to {between:.3g} (tolerance {deviation_tol:.3g}): more samples "
            "keep it nearer",
        )
    ]


def _through_the_hole(arm: Arm, m: int, legs, ends, S, P, times, points) -> list:
    """``out_of_reach`` where the path between two samples enters the reach shell's hole
    (``|p - c| < r_min``) from outside it, with the time it enters. Between samples the path is
    straight (or bends at a wayframe, which is added as a vertex), and the distance from a
    straight piece to the centre has a closed form: the nearest point is the projection of
    the centre, clipped to the piece. (Leaving through ``r_max`` between samples is
    impossible: the distance to the centre is convex along a straight piece, so it is largest
    at an end, a sample or a wayframe, each checked by IK.)"""
    centre, r_min, _ = arm.reach
    if r_min <= 0:
        return []
    c = np.asarray(centre, float)[:m]
    eps = 1e-9 * arm.scale
    found = []
    for i in range(len(times) - 1):
        # The path from sample i to i + 1: the samples with the wayframes reached between
        # them; piece j lies on leg k + j.
        k = int(np.clip(np.searchsorted(ends, times[i], side="right") - 1, 0, len(legs) - 1))
        inner = [w for w in range(1, len(ends) - 1) if times[i] < ends[w] < times[i + 1]]
        verts = [points[i]] + [P[w, :m] for w in inner] + [points[i + 1]]
        for j, (a, b) in enumerate(zip(verts[:-1], verts[1:])):
            d, e = b - a, a - c
            A = float(np.dot(d, d))
            u = float(np.clip(-np.dot(e, d) / max(A, 1e-300), 0.0, 1.0))
            nearest = float(np.linalg.norm(e + u * d))
            if nearest >= r_min - eps or np.linalg.norm(e) < r_min - eps:
                continue  # clear of the hole, or already in it (the sample says so)
            # Where it enters: the smaller root of |e + u d| = r_min (both ends are outside).
            B, C = 2 * float(np.dot(d, e)), float(np.dot(e, e)) - r_min**2
            u0 = float(np.clip((-B - np.sqrt(max(B * B - 4 * A * C, 0.0))) / (2 * A), 0.0, 1.0))
            t = _time_at(
                legs[k + j],
                ends[k + j],
                S[k + j],
                S[k + j + 1],
                P[k + j, :m],
                P[k + j + 1, :m],
                a + u0 * d,
                max(times[i], ends[k + j]),
                min(times[i + 1], ends[k + j + 1]),
            )
            found.append(
                TaskProblem(
                    "out_of_reach",
                    i,
                    t,
                    f"between samples {i} and {i + 1} the path passes {nearest:.3g} from "
                    f"the centre, inside the workspace's hole (r_min = {r_min:.3g})",
                )
            )
            break
    return found


def _time_at(leg, start, s0, s1, p0, p1, point, lo, hi) -> float:
    """The time in ``[lo, hi]`` at which a leg (from ``p0`` at arc length ``s0``, starting at
    time ``start``, to ``p1`` at ``s1``) passes ``point`` on it: bisection on its arc length,
    which is monotone in time (every profile is rest to rest)."""
    target = s0 + (s1 - s0) * np.linalg.norm(point - p0) / max(np.linalg.norm(p1 - p0), 1e-300)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if leg.sample(np.array([mid - start])).q[0, 0] < target:
            lo = mid
        else:
            hi = mid
    return float(0.5 * (lo + hi))


def task_line(
    arm: Arm,
    q0,
    q1,
    *,
    profile: str,
    duration: float,
    samples: int,
    dense: int = 201,
    progress=None,
):
    """The hand on the straight line between its poses at the joint angles ``q0`` and ``q1``
    (radians), in ``duration`` seconds and ``samples`` samples of :func:`task_trajectory`
    (seeded at ``q0``), and the joints at ``dense`` equal times for drawing: the joint
    trajectory's where every sample solved, else IK at each of the dense times.

    Returns ``(trajectory, ends, dense_t, dense_q)``: the :class:`TaskTrajectory`, the hand's
    two positions ``[2, 3]``, the times ``[dense]`` and the joint angles ``[dense, n]``.
    """
    P = end_pose(arm, np.stack([np.asarray(q0, float), np.asarray(q1, float)]))
    m = 2 if arm.task == "xy" else 3
    rot = Rotation.from_matrix(P[:, :3, :3]).as_rotvec() if arm.task == "pose" else None
    tt = task_trajectory(
        arm,
        P[:, :m, 3],
        rotvecs=rot,
        profile=profile,
        duration=duration,
        samples=samples,
        progress=progress,
        seed=q0,
    )
    t_dense = np.linspace(0.0, duration, dense)
    if tt.joint is not None:  # the joints between the samples, as the arm would move
        dense_q = tt.joint.sample(t_dense).q
    else:  # a sample failed: the IK of a fine sampling of the line instead
        dense_q = task_trajectory(
            arm,
            P[:, :m, 3],
            rotvecs=rot,
            profile=profile,
            duration=duration,
            samples=dense,
            seed=q0,
        ).q
    return tt, P[:, :3, 3], t_dense, dense_q
