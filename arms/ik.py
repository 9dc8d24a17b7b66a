r"""Inverse kinematics: damped least squares (Levenberg-Marquardt) within joint limits, with
failures labelled instead of wrong answers.

The residual is the task error: position (``xy`` or ``xyz``), and for a ``pose`` arm also
the difference of the rotation matrices :math:`R(q) - R^*` scaled by the arm's reach, which
is zero only when the orientations agree (unlike the skew-part error, which also vanishes
at half a turn). Each iteration takes
:math:`\Delta q = (J^\top J + \lambda\,\mathrm{diag}(J^\top J))^{-1} J^\top e`,
projects ``q + Δq`` onto the joint limits, and keeps it only if the error falls (then
:math:`\lambda \leftarrow \lambda/3`, else :math:`\lambda \leftarrow 4\lambda`), so it is
damped far from the solution and Gauss-Newton (quadratic) near it. The seed and ``restarts``
more starts (seeded, within the limits) run together; the answer is the solution nearest the
seed: the branch the seed picks.

Labels (:class:`IKStatus`), decided on the host after the solve: ``SOLVED`` (position within
``tol`` times the reach and orientation within ``tol`` rad, measured with SciPy's
``Rotation``), ``OUT_OF_REACH`` (the target lies outside the shell of :attr:`Arm.reach`: no
configuration reaches it), ``JOINT_LIMIT`` (a joint rests on a limit that the error pushes
it against), ``SINGULAR`` (stuck at a configuration whose Jacobian has lost rank: the
target is at the edge of the workspace or the solver cannot leave the singularity) and
``NOT_CONVERGED``.
"""

from __future__ import annotations

import enum
import functools
import hashlib
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from scipy.spatial.transform import Rotation

from potnav.arms.chain import Arm, check_q
from potnav.worlds.checks import ParameterError, fail, finite, integer, positive

__all__ = ["IKStatus", "IKResult", "inverse_kinematics", "target_pose", "SINGULAR_RTOL"]

#: How far outside its limits (rad) a seed may be and count as on them: float32's rounding of
#: an angle of up to a few turns (an IK answer at π in float32 is 8.7e-8 beyond it).
ANGLE_ROUNDING = 1.0e-6
#: A configuration is singular when the smallest singular value of its task Jacobian is
#: below this fraction of the largest.
SINGULAR_RTOL = 1.0e-4
#: Targets not solved from the seed and ``restarts`` starts get a second round of this many
#: times as many starts.
RETRY_FACTOR = 4


class IKStatus(enum.IntEnum):
    SOLVED = 0
    OUT_OF_REACH = 1
    JOINT_LIMIT = 2
    SINGULAR = 3
    NOT_CONVERGED = 4


class IKResult(NamedTuple):
    """Per target: ``q`` ``[..., n]`` (the best configuration found, meaningful only where
    ``status`` is ``SOLVED``), ``status`` ``[...]`` (:class:`IKStatus` values),
    ``position_error`` (task units), ``angle_error`` (rad; 0 without orientation) and
    ``sigma_min`` (the task Jacobian's smallest singular value at ``q``)."""

    q: np.ndarray
    status: np.ndarray
    position_error: np.ndarray
    angle_error: np.ndarray
    sigma_min: np.ndarray

    @property
    def solved(self) -> np.ndarray:
        return self.status == IKStatus.SOLVED


def target_pose(position, rotvec=None) -> np.ndarray:
    """A 4x4 pose from a position ``[..., 3]`` and an angle-axis rotation vector ``[..., 3]``
    (SciPy's ``Rotation.from_rotvec``; none: the identity)."""
    p = finite("target_pose", "position", position, array=True)
    if p.shape[-1:] != (3,):
        fail("target_pose", "position", "of shape [..., 3]", got=f"shape {p.shape}")
    T = np.broadcast_to(np.eye(4), p.shape[:-1] + (4, 4)).copy()
    T[..., :3, 3] = p
    if rotvec is not None:
        r = finite("target_pose", "rotvec", rotvec, array=True)
        if r.shape != p.shape:
            fail(
                "target_pose",
                "rotvec",
                f"of the position's shape {p.shape}",
                got=f"shape {r.shape}",
            )
        T[..., :3, :3] = (
            Rotation.from_rotvec(r.reshape(-1, 3)).as_matrix().reshape(p.shape[:-1] + (3, 3))
        )
    return T


def _targets(arm: Arm, target):
    """Targets as ``[N, 4, 4]`` poses (positions padded) and their leading shape."""
    t = finite("inverse_kinematics", "target", target, array=True)
    if arm.task == "pose":
        if t.shape[-2:] != (4, 4):
            fail(
                "inverse_kinematics",
                "target",
                "4x4 poses [..., 4, 4] for a pose arm (see arms.target_pose)",
                got=f"shape {t.shape}",
            )
        R = t[..., :3, :3]
        if not np.allclose(R @ np.swapaxes(R, -1, -2), np.eye(3), atol=1e-6):
            raise ParameterError("inverse_kinematics: target rotations must be orthonormal")
        if np.any(np.linalg.det(R) <= 0):
            raise ParameterError(
                "inverse_kinematics: target rotations must be proper "
                "(determinant +1), got a reflection (determinant -1)"
            )
        return t.reshape(-1, 4, 4), t.shape[:-2]
    m = 2 if arm.task == "xy" else 3
    if t.ndim == 0 or t.shape[-1] != m:
        fail(
            "inverse_kinematics",
            "target",
            f"positions [..., {m}] for an {arm.task} arm",
            got=f"shape {t.shape}",
        )
    T = np.broadcast_to(np.eye(4), t.shape[:-1] + (4, 4)).copy()
    T[..., :m, 3] = t
    return T.reshape(-1, 4, 4), t.shape[:-1]


@functools.lru_cache(maxsize=64)
def _solver(arm: Arm, iterations: int):
    lo, hi = arm.qlim[:, 0], arm.qlim[:, 1]
    s = arm.scale

    def residual(q, T):
        F = arm.pose(q)
        if arm.task == "xy":
            return T[:2, 3] - F[:2, 3]
        if arm.task == "xyz":
            return T[:3, 3] - F[:3, 3]
        return jnp.concatenate([T[:3, 3] - F[:3, 3], s * (T[:3, :3] - F[:3, :3]).ravel()])

    def solve(q, T):
        def body(_, carry):
            q, lam, e2 = carry
            e = residual(q, T)
            J = -jax.jacfwd(residual)(q, T)
            A = J.T @ J
            dq = jnp.linalg.solve(
                A + lam * (jnp.diag(jnp.diag(A)) + 1e-12 * s * s * jnp.eye(arm.n)), J.T @ e
            )
            dq = dq * jnp.minimum(
                1.0, 0.5 / jnp.maximum(jnp.max(jnp.abs(dq)), 1e-300)
            )  # at most 0.5 rad
            qn = jnp.clip(q + dq, lo, hi)
            en = residual(qn, T)
            en2 = en @ en
            ok = en2 < e2
            return (
                jnp.where(ok, qn, q),
                jnp.clip(jnp.where(ok, lam / 3, lam * 4), 1e-15, 1e8),
                jnp.where(ok, en2, e2),
            )

        q = jnp.clip(q, lo, hi)
        e0 = residual(q, T)
        q, _, _ = jax.lax.fori_loop(0, iterations, body, (q, jnp.asarray(1e-2, q.dtype), e0 @ e0))
        e = residual(q, T)
        J = arm.task_jacobian(q)
        sv = jnp.linalg.svd(J, compute_uv=False)
        grad = (-jax.jacfwd(residual)(q, T)).T @ e  # the descent direction of |e|²/2
        return q, arm.pose(q), sv[-1], sv[0], grad

    return jax.jit(jax.vmap(solve))


def inverse_kinematics(
    arm: Arm,
    target,
    seed=None,
    *,
    tol: float | None = None,
    iterations: int = 60,
    restarts: int = 8,
    key: int = 0,
) -> IKResult:
    """Joint angles that put the end effector at ``target``, honouring the joint limits.

    Args:
      arm: an :class:`~arms.Arm`.
      target: positions ``[..., 2]`` (xy arms) or ``[..., 3]`` (xyz), or 4x4 poses
        ``[..., 4, 4]`` (pose arms; :func:`target_pose` builds them from angle-axis).
      seed: ``[n]`` or ``[..., n]`` joint angles, rad: the solution nearest it is returned
        (the middle of the limits when not given); a seed outside the limits is refused.
      tol: the position tolerance as a fraction of the arm's reach, and the orientation
        tolerance in rad (default 1e-10 in float64, 1e-5 in float32).
      iterations: Levenberg-Marquardt iterations per start.
      restarts: further starts, uniform within the limits, drawn for each target from its
        own generator (seeded by ``key``, the target and its seed: the answer for a target
        does not depend on the others in the batch). A target that is inside the reach
        and not solved gets a second round of ``RETRY_FACTOR * restarts`` starts.

    Returns: an :class:`IKResult`; see the module docstring for the labels.

    Examples:
      >>> import numpy as np
      >>> from potnav import arms
      >>> r = inverse_kinematics(arms.planar_2r(), [[1.0, 1.0], [3.0, 0.0]], seed=[0.0, 1.0])
      >>> [s.name for s in map(IKStatus, r.status)], (np.degrees(r.q[0]).round(3) + 0.0).tolist()
      (['SOLVED', 'OUT_OF_REACH'], [0.0, 90.0])
    """
    T, shape = _targets(arm, target)
    N = len(T)
    x64 = jnp.result_type(float) == jnp.float64
    tol = (
        (1e-10 if x64 else 1e-5)
        if tol is None
        else positive("inverse_kinematics", "tol", tol, lo=1e-14, hi=0.5)
    )
    iterations = integer("inverse_kinematics", "iterations", iterations, lo=1, hi=10_000)
    restarts = integer("inverse_kinematics", "restarts", restarts, lo=0, hi=1000)
    lo, hi = arm.qlim[:, 0], arm.qlim[:, 1]
    if seed is None:
        seeds = np.broadcast_to((lo + hi) / 2, (N, arm.n))
    else:
        sd = check_q(arm, seed, "inverse_kinematics")
        # A seed within rounding of a limit (a float32 answer at π) is on it.
        out = (sd < lo - ANGLE_ROUNDING) | (sd > hi + ANGLE_ROUNDING)
        if np.any(out):
            j = int(np.nonzero(out.reshape(-1, arm.n).any(0))[0][0])
            fail(
                "inverse_kinematics",
                "seed",
                f"within the joint limits (joint {j}: [{lo[j]:.6g}, {hi[j]:.6g}] rad)",
                got=f"{np.round(sd.reshape(-1, arm.n)[:, j], 6).tolist()[:4]}",
            )
        if sd.ndim > 1 and sd.shape[:-1] != shape:
            fail(
                "inverse_kinematics",
                "seed",
                f"[{arm.n}] or of the targets' shape {shape + (arm.n,)}",
                got=f"shape {sd.shape}",
            )
        seeds = np.clip(
            np.broadcast_to(sd.reshape(-1, arm.n) if sd.ndim > 1 else sd, (N, arm.n)), lo, hi
        )
    dt = jnp.result_type(float)
    solver = _solver(arm, iterations)
    m = 2 if arm.task == "xy" else 3
    # Each target's restarts come from its own generator, keyed by `key` and by the target
    # and seed themselves: a target's answer never depends on the other targets beside it.
    rngs = [
        np.random.default_rng(
            [
                int(key) & 0xFFFFFFFF,
                *np.frombuffer(
                    hashlib.blake2b(T[i].tobytes() + seeds[i].tobytes(), digest_size=16).digest(),
                    np.uint32,
                ),
            ]
        )
        for i in range(N)
    ]

    def attempt(rows, k):
        """The seed and k random starts of each target in ``rows``, solved together."""
        starts = np.stack(
            [
                np.concatenate([seeds[i][None], lo + (hi - lo) * rngs[i].random((k, arm.n))])
                for i in rows
            ]
        )
        K = k + 1
        Tk = np.repeat(T[rows], K, axis=0)
        q0 = starts.reshape(-1, arm.n)
        pad = (1 << max(len(q0) - 1, 0).bit_length()) - len(q0)  # a few compiled sizes
        q, F, smin, smax, grad = (
            np.asarray(x, float)[: len(q0)]
            for x in solver(
                jnp.asarray(np.concatenate([q0, q0[-1:].repeat(pad, 0)]), dt),
                jnp.asarray(np.concatenate([Tk, Tk[-1:].repeat(pad, 0)]), dt),
            )
        )
        perr = np.linalg.norm(F[:, :m, 3] - Tk[:, :m, 3], axis=1)
        if arm.task == "pose":
            aerr = Rotation.from_matrix(
                np.einsum("nji,njk->nik", Tk[:, :3, :3], F[:, :3, :3])
            ).magnitude()
        else:
            aerr = np.zeros(len(q))
        solved = (perr <= tol * arm.scale) & (aerr <= max(tol, 1e-12))
        # The branch the seed picks: the solved start whose answer is nearest the seed.
        dist = np.linalg.norm(q.reshape(len(rows), K, arm.n) - seeds[rows][:, None], axis=2)
        dist = np.where(solved.reshape(len(rows), K), dist, np.inf)
        pick = np.where(np.isfinite(dist.min(1)), np.argmin(dist, 1), 0)  # none solved: the seed's
        idx = np.arange(len(rows)) * K + pick
        return q[idx], perr[idx], aerr[idx], smin[idx], smax[idx], grad[idx], solved[idx]

    rows = np.arange(N)
    q, perr, aerr, smin, smax, grad, solved = attempt(rows, restarts)
    centre, r_min, r_max = arm.reach
    r = np.linalg.norm(T[:, :m, 3] - centre[:m], axis=1)
    eps = 1e-9 * arm.scale
    outside = (r > r_max + eps) | (r < r_min - eps)
    again = rows[~solved & ~outside]
    if restarts and len(again):
        # A second round for the targets that may be reachable and were not solved: more
        # starts, from the same generators (near a singularity or a limit, most of them are
        # solved from another start).
        more = attempt(again, RETRY_FACTOR * restarts)
        better = more[-1]
        for a, b in zip((q, perr, aerr, smin, smax, grad, solved), more):
            a[again[better]] = b[better]
    status = np.full(N, IKStatus.NOT_CONVERGED, int)
    q_lo, q_hi = q <= lo + 1e-9, q >= hi - 1e-9
    pushed = np.any((q_lo & (grad < 0)) | (q_hi & (grad > 0)), axis=1)
    singular = smin <= SINGULAR_RTOL * np.maximum(smax, 1e-300)
    status = np.where(singular, IKStatus.SINGULAR, status)
    status = np.where(pushed, IKStatus.JOINT_LIMIT, status)
    status = np.where(outside, IKStatus.OUT_OF_REACH, status)
    status = np.where(solved, IKStatus.SOLVED, status)
    return IKResult(
        q.reshape(shape + (arm.n,)),
        status.reshape(shape),
        perr.reshape(shape),
        aerr.reshape(shape),
        smin.reshape(shape),
    )
