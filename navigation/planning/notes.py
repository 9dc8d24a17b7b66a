r"""The lecture notes' trajectory optimisation: the shortest smooth chain of waypoints that
keeps its distance from the obstacles,

.. math:: \min_{P_1..P_N} \sum_{n=1}^{N+1} \|P_n - P_{n-1}\|^2 \quad \text{s.t.} \quad
   \|P_n - \text{obstacle}\| \ge r + \delta \ \text{at every waypoint and on every segment},

with :math:`P_0` the start and :math:`P_{N+1}` the goal fixed (../shared/seeds/004, the
comparison of planners). The clearance is the world's exact one (signed distance minus the
robot radius ``r``, :mod:`fields.distance`); on a segment it is the exact segment clearance.

Solved with SciPy's SLSQP (sequential least squares programming): a well-kept SQP method for
a smooth objective under smooth inequality constraints, dense, for the tens of waypoints the
notes pose; its objective, constraints and their Jacobians come from JAX in float64
(``jax.jacfwd`` of the clearances). SLSQP rather than ``trust-constr``: on these problems it
converges in tens of iterations where trust-constr takes hundreds, and an augmented
Lagrangian over optax would be a hand-written solver.

The constraint violation :math:`\max(0, \delta - \min \text{clearance})` is reported; the
path is labelled as CHOMP's (:class:`navigation.planning.trajopt.OptStatus`).
"""

from __future__ import annotations

import functools
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import scipy.optimize

from potnav.fields.distance import clearance, segment_clearance
from potnav.navigation.planning.trajopt import OptStatus, compiled_world, resample
from potnav.worlds.checks import ParameterError, integer, positive

__all__ = ["NotesResult", "notes_optimise"]


class NotesResult(NamedTuple):
    """The notes' optimisation's outcome.

    Attributes:
      path: ``[N + 2, 2]`` with the fixed ends.
      status: an :class:`OptStatus` value: ``CONVERGED`` (SLSQP succeeded and the violation
        is within ``tol``), ``NOT_CONVERGED`` (collision-free, but SLSQP stopped without
        success or the violation exceeds ``tol``), ``COLLISION`` (a segment hits an
        obstacle).
      violation: ``max(0, delta - least clearance)`` over waypoints and segments (m).
      min_clearance: the least clearance of any segment (m, exact).
      cost: the objective, the sum of squared segment lengths (m²).
      path_length: metres.
      iterations: SLSQP's iterations.
      message: SLSQP's own words.
    """

    path: Any
    status: int
    violation: float
    min_clearance: float
    cost: float
    path_length: float
    iterations: int
    message: str

    @property
    def outcome(self) -> OptStatus:
        return OptStatus(int(self.status))


def _clearances(world, full):
    """Waypoint clearances ``[N]`` then segment clearances ``[N + 1]`` of ``full``."""
    inner = full[1:-1]
    wp = clearance(inner[:, 0], inner[:, 1], world)
    a, b = full[:-1], full[1:]
    seg = segment_clearance(a[:, 0], a[:, 1], b[:, 0], b[:, 1], world)
    return jnp.concatenate([wp, seg])


@functools.lru_cache(maxsize=8)
def _functions(n: int):
    def full_of(x, ends):
        return jnp.concatenate([ends[:1], x.reshape(n, 2), ends[1:]])

    def cons(x, ends, world, delta):
        return _clearances(world, full_of(x, ends)) - delta

    return jax.jit(cons), jax.jit(jax.jacfwd(cons))


def notes_optimise(
    world,
    init,
    *,
    n_waypoints: int = 24,
    delta: float = 0.05,
    tol: float = 1e-4,
    max_iter: int = 200,
) -> NotesResult:
    """The notes' formulation from the polyline ``init`` ``[M, 2]`` (a straight line, a
    descent path, user waypoints; resampled to ``n_waypoints + 2`` points by arc length,
    its ends the fixed start and goal).

    Args:
      world: a field, a world, a name or a path.
      delta: the margin ``δ`` (m) beyond the robot's radius.
      tol: the constraint violation (m) accepted as satisfied.
      max_iter: SLSQP's most iterations.
    """
    n = integer("notes_optimise", "n_waypoints", n_waypoints, 1, 2000)
    delta = positive("notes_optimise", "delta", delta, zero=True)
    tol = positive("notes_optimise", "tol", tol)
    max_iter = integer("notes_optimise", "max_iter", max_iter, 1)
    full0 = resample(init, n)
    with jax.enable_x64(True):
        cw = jax.tree_util.tree_map(  # a field's compiled world is float32: cast it
            lambda a: jnp.asarray(a, jnp.float64) if jnp.issubdtype(a.dtype, jnp.floating) else a,
            compiled_world(world),
        )
        ends = jnp.asarray(full0[[0, -1]], jnp.float64)
        c_end = np.asarray(clearance(ends[:, 0], ends[:, 1], cw))
        for name, c, p in zip(("start", "goal"), c_end, full0[[0, -1]]):
            if c <= 0:
                raise ParameterError(
                    f"notes_optimise: the {name} {tuple(np.round(p, 6))} is in "
                    f"collision (clearance {c:.3g} m)"
                )
        cons, jac = _functions(n)
        d = jnp.float64(delta)

        def objective(x):
            full = np.concatenate([full0[:1], x.reshape(n, 2), full0[-1:]])
            diff = np.diff(full, axis=0)
            g = np.zeros_like(full)
            g[1:] += 2 * diff
            g[:-1] -= 2 * diff
            return float(np.sum(diff * diff)), g[1:-1].ravel()

        res = scipy.optimize.minimize(
            objective,
            full0[1:-1].ravel(),
            jac=True,
            method="SLSQP",
            constraints=[
                {
                    "type": "ineq",
                    "fun": lambda x: np.asarray(cons(x, ends, cw, d)),
                    "jac": lambda x: np.asarray(jac(x, ends, cw, d)),
                }
            ],
            options={"maxiter": max_iter, "ftol": 1e-10},
        )
        path = np.concatenate([full0[:1], res.x.reshape(n, 2), full0[-1:]])
        c = np.asarray(cons(jnp.asarray(res.x), ends, cw, d)) + delta
    violation = float(max(0.0, delta - c.min()))
    seg = float(c[n:].min())
    status = (
        OptStatus.COLLISION
        if seg <= 0
        else OptStatus.CONVERGED
        if res.success and violation <= tol
        else OptStatus.NOT_CONVERGED
    )
    if not np.all(np.isfinite(path)):
        status = OptStatus.DIVERGED
    return NotesResult(
        path,
        int(status),
        violation,
        seg,
        float(res.fun),
        float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1))),
        int(res.nit),
        str(res.message),
    )
