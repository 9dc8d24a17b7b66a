r"""CHOMP: covariant Hamiltonian optimisation for motion planning (Zucker et al., IJRR 2013),
for the point robot, on the world's exact clearance; batched over initialisations and
parameters in one compiled call.

A trajectory is ``N + 2`` waypoints :math:`q_0, \dots, q_{N+1}` at equal time steps
:math:`\Delta t = 1/(N+1)` of a unit duration; the ends are fixed and the ``N`` interior
waypoints :math:`\xi` ``[N, 2]`` are optimised. The objective is
:math:`U(\xi) = F_{obs}(\xi) + \lambda F_{smooth}(\xi)` with

* smoothness :math:`F_{smooth} = \tfrac12 \big(w_v \sum_i \|q_{i+1} - q_i\|^2/\Delta t
  + w_a \sum_i \|q_{i+1} - 2 q_i + q_{i-1}\|^2/\Delta t^3\big)`, the discrete
  :math:`\tfrac12\int w_v\|\dot q\|^2 + w_a\|\ddot q\|^2\,dt`; it is
  :math:`\tfrac12 \xi^T A \xi + \xi^T b + c` with :math:`A = K^T K` from the
  finite-difference matrices (:func:`smoothness_metric`);
* obstacles :math:`F_{obs} = \sum_i c(d(q_i))\,\|\dot q_i\|\,\Delta t`, the paper's cost of
  the clearance :math:`d` (signed distance to the nearest obstacle or wall minus the robot
  radius, exact, from :mod:`fields.distance`)

  .. math:: c(d) = -d + \varepsilon/2 \ (d < 0), \quad (d - \varepsilon)^2 / (2\varepsilon)
     \ (0 \le d \le \varepsilon), \quad 0 \ (d > \varepsilon),

  integrated along the path (arc length: the velocity :math:`\dot q_i` is the central
  difference), with the paper's functional gradient
  :math:`\|\dot q\|\,[(I - \hat{\dot q}\hat{\dot q}^T)\nabla c - c\,\kappa]`,
  :math:`\kappa = \|\dot q\|^{-2}(I - \hat{\dot q}\hat{\dot q}^T)\,\ddot q`.

The update is covariant: :math:`\xi \leftarrow \xi - \eta^{-1} A^{-1} \nabla U`, scaled down
as a whole when it would move a waypoint more than ``max_step`` metres (the direction is
kept). :math:`A` is factored once per shape, in float64 (its condition number grows as
:math:`N^4`), and applied as a dense inverse.

A path across a thin wall, or a straight line on an axis of symmetry, has no sideways
gradient (the clearance's gradient points along it, and the functional gradient drops
that part): CHOMP stalls there in collision. Then, or after ``window`` iterations still in
collision, it restarts from the initialisation kicked across itself by a smooth random
profile drawn from :math:`N(0, A^{-1})` (the prior of the paper's Hamiltonian Monte Carlo
restarts), ``perturbation`` metres high times 1, 2, 3, 1, 2, ... (at most ``restarts``).
Each member's random stream is ``fold_in(key, i)``.

Outcomes (:class:`OptStatus`), honest as the descent's: ``CONVERGED`` (every segment is
clear by the exact segment test, and the last step moved no waypoint more than ``tol``
metres or a window of ``window`` iterations lowered the cost by less than ``rtol`` of
it), ``NOT_CONVERGED`` (clear, but the iterations ran out first), ``COLLISION`` (some
segment still hits an obstacle), ``DIVERGED`` (a non-finite value).

Example (README): ``nav.chomp(w, nav.straight_line(w.start, w.goal, 48))`` on ``u_trap``.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import scipy.linalg

from potnav import fields
from potnav.fields.distance import clearance, segment_clearance
from potnav.fields.memory import check_memory
from potnav.fields.protocol import forward_gradient, is_field
from potnav.worlds.checks import ParameterError, integer, positive

__all__ = [
    "OptStatus",
    "ChompParams",
    "ChompConfig",
    "ChompResult",
    "chomp",
    "straight_line",
    "resample",
    "smoothness_metric",
    "obstacle_cost",
    "chomp_costs",
    "chomp_gradient",
    "chomp_step",
    "path_clearance",
    "compiled_world",
    "initial_paths",
    "metric_factors",
    "smoothness_terms",
]


class OptStatus(enum.IntEnum):
    """How a trajectory optimisation ended (CHOMP and the notes' formulation)."""

    CONVERGED = 0
    NOT_CONVERGED = 1
    COLLISION = 2
    DIVERGED = 3


class ChompParams(NamedTuple):
    """CHOMP's numbers, all traced (scalars, or one value per batch member).

    Attributes:
      eta: the step's regulariser: the update is ``-(1/eta) A^-1 grad U``.
      lam: the weight of smoothness against obstacles (lambda of the paper).
      epsilon: the clearance (m) below which the obstacle cost starts.
      max_step: the most metres a waypoint may move in one iteration.
      tol: an iteration that moves no waypoint more than this (m) has converged.
      rtol: a window of iterations (``ChompConfig.window``) on a clear path that lowers the
        cost by less than this fraction of it has converged.
      perturbation: the size (m, largest waypoint displacement) of a random restart's kick.
    """

    eta: Any = 1.0
    lam: Any = 1e-4
    epsilon: Any = 0.3
    max_step: Any = 0.1
    tol: Any = 1e-4
    rtol: Any = 0.02
    perturbation: Any = 1.0

    def validate(self) -> ChompParams:
        for name, v in self._asdict().items():
            if not isinstance(v, jax.core.Tracer):
                positive("ChompParams", name, v, array=True)
        return self


@dataclasses.dataclass(frozen=True)
class ChompConfig:
    """The settings of a CHOMP run: ``n_waypoints`` and ``iterations`` shape its arrays
    (changing them recompiles); the weights, restarts and window are traced.

    Attributes:
      n_waypoints: the interior waypoints ``N`` (the ends are fixed).
      iterations: the most iterations.
      velocity_weight, acceleration_weight: ``w_v``, ``w_a`` of the smoothness (the metric
        ``A``); at least one is positive.
      restarts: the most random restarts when the optimisation stalls in collision.
      window: iterations after which a path still in collision is kicked.
    """

    n_waypoints: int = 48
    iterations: int = 500
    velocity_weight: float = 0.0
    acceleration_weight: float = 1.0
    restarts: int = 8
    window: int = 50

    def __post_init__(self):
        integer("ChompConfig", "n_waypoints", self.n_waypoints, 1, 100_000)
        integer("ChompConfig", "iterations", self.iterations, 1, 2**31 - 2)
        integer("ChompConfig", "restarts", self.restarts, 0, 2**31 - 2)
        integer("ChompConfig", "window", self.window, 1, 2**31 - 2)
        positive("ChompConfig", "velocity_weight", self.velocity_weight, zero=True)
        positive("ChompConfig", "acceleration_weight", self.acceleration_weight, zero=True)
        if self.velocity_weight == 0 and self.acceleration_weight == 0:
            raise ParameterError(
                "ChompConfig: velocity_weight and acceleration_weight are both "
                "0; at least one must be positive (the metric A)"
            )


class ChompResult(NamedTuple):
    """CHOMP's outcome (a leading batch axis on every field for a batch).

    Attributes:
      path: ``[N + 2, 2]``, the optimised trajectory with its fixed ends.
      status: an :class:`OptStatus` value.
      iterations: iterations made.
      restarts: random restarts made (kicks out of a stall in collision).
      cost, obstacle_cost, smoothness_cost: ``[iterations + 1]`` histories (U, F_obs,
        F_smooth) from the initialisation on, NaN after the last iteration.
      min_clearance: the least clearance of the path, exact over every segment (m).
      path_length: metres.
    """

    path: Any
    status: Any
    iterations: Any
    restarts: Any
    cost: Any
    obstacle_cost: Any
    smoothness_cost: Any
    min_clearance: Any
    path_length: Any

    @property
    def outcome(self) -> OptStatus:
        return OptStatus(int(self.status))

    @property
    def collision_free(self):
        """Whether every segment is clear (exact segment test)."""
        return np.asarray(self.min_clearance) > 0


# -- initialisations ------------------------------------------------------------------------
def straight_line(start, goal, n_waypoints: int) -> np.ndarray:
    """``n_waypoints + 2`` equally spaced points from ``start`` to ``goal``, ``[N + 2, 2]``."""
    t = np.linspace(0.0, 1.0, integer("straight_line", "n_waypoints", n_waypoints, 1) + 2)
    a, b = np.asarray(start, float), np.asarray(goal, float)
    return a + t[:, None] * (b - a)


def resample(path, n_waypoints: int) -> np.ndarray:
    """The polyline ``path`` ``[M, 2]`` (``M >= 2``) resampled at ``n_waypoints + 2`` points
    equally spaced in arc length, its ends kept: a descent path or user waypoints as a
    CHOMP initialisation."""
    p = np.asarray(path, float)
    if p.ndim != 2 or p.shape[1] != 2 or len(p) < 2:
        raise ParameterError(
            f"resample: path must be [M, 2] points with M >= 2, got shape {p.shape}"
        )
    if not np.all(np.isfinite(p)):
        raise ParameterError("resample: path has a non-finite coordinate")
    n = integer("resample", "n_waypoints", n_waypoints, 1)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    if s[-1] == 0:
        return np.repeat(p[:1], n + 2, axis=0)
    t = np.linspace(0.0, s[-1], n + 2)
    out = np.column_stack([np.interp(t, s, p[:, 0]), np.interp(t, s, p[:, 1])])
    out[0], out[-1] = p[0], p[-1]
    return out


def _is_one_path(inits) -> bool:
    """Whether ``inits`` is one polyline ``[M, 2]`` (not a batch of them)."""
    if len(inits) == 0:
        raise ParameterError("chomp: no initialisation given")
    return np.ndim(inits) == 2 if isinstance(inits, np.ndarray) else np.ndim(inits[0]) == 1


def initial_paths(inits, n_waypoints: int) -> np.ndarray:
    """A batch ``[B, N + 2, 2]`` from one polyline ``[M, 2]``, a list of polylines (each
    resampled) or an array ``[B, M, 2]``."""
    if _is_one_path(inits):
        return resample(inits, n_waypoints)[None]
    return np.stack([resample(p, n_waypoints) for p in inits])


# -- the metric -------------------------------------------------------------------------------
def _differences(n: int, order: int) -> np.ndarray:
    """Finite differences of ``order`` on ``n + 2`` points, ``[n + 2 - order, n + 2]``."""
    return np.diff(np.eye(n + 2), n=order, axis=0)


#: Dense ``[N, N]`` float64 matrices CHOMP holds at once while it builds its metric (measured:
#: 2 GB at N = 6,000, about 7).
METRIC_MATRICES = 8


@functools.lru_cache(maxsize=32)
def metric_factors(n: int, w_v: float, w_a: float):
    """``A`` ``[n, n]``, its inverse and the Cholesky factor of the inverse (float64)."""
    check_memory(
        METRIC_MATRICES * 8 * n * n,
        f"chomp: the dense {n:,} x {n:,} smoothness metric "
        f"(its inverse and factors, float64) of n_waypoints = {n:,}",
    )
    dt = 1.0 / (n + 1)
    k1, k2 = _differences(n, 1), _differences(n, 2)
    a = (w_v * k1.T @ k1 / dt + w_a * k2.T @ k2 / dt**3)[1:-1, 1:-1]
    inv = scipy.linalg.cho_solve(scipy.linalg.cho_factor(a), np.eye(n))
    inv = (inv + inv.T) / 2
    return a, inv, np.linalg.cholesky(inv)


def smoothness_metric(config: ChompConfig = ChompConfig()) -> np.ndarray:
    """The metric ``A`` ``[N, N]`` (float64) of the smoothness ``½ ξᵀAξ + ξᵀb + c``."""
    return metric_factors(
        config.n_waypoints, float(config.velocity_weight), float(config.acceleration_weight)
    )[0].copy()


def compiled_world(world, dtype=None) -> fields.CompiledWorld:
    """The compiled world of a field, a :class:`worlds.World`, a name or a path."""
    if is_field(world):
        return world.world
    return fields.compile_world(world, dtype=dtype)


# -- costs and gradients (one trajectory; vmapped for a batch) --------------------------------
def obstacle_cost(d, epsilon):
    """The paper's :math:`c(d)` of clearances ``d`` (m)."""
    inside = -d + epsilon / 2
    near = (d - epsilon) ** 2 / (2 * epsilon)
    return jnp.where(d < 0, inside, jnp.where(d <= epsilon, near, 0.0))


def _clearance_and_gradient(world, q):
    def d(x, y):
        return clearance(x, y, world), None

    v, gx, gy, _ = forward_gradient(d, q[:, 0], q[:, 1])
    return v, jnp.stack([gx, gy], axis=-1)


def _kinematics(full):
    """Central-difference velocity and second difference at the interior points (unit-time
    scaling), and the step dt."""
    n = full.shape[0] - 2
    dt = 1.0 / (n + 1)
    vel = (full[2:] - full[:-2]) / (2 * dt)
    acc = (full[2:] - 2 * full[1:-1] + full[:-2]) / dt**2
    return vel, acc, dt


def smoothness_terms(full, config: ChompConfig):
    """``F_smooth`` of ``full`` and its gradient ``A ξ + b`` ``[N, 2]``, in difference form
    (``½ QᵀMQ`` with the metric's large entries would cancel catastrophically in float32)."""
    dt = 1.0 / (full.shape[0] - 1)
    w_v, w_a = config.velocity_weight, config.acceleration_weight
    d1 = jnp.diff(full, axis=0)
    d2 = jnp.diff(full, n=2, axis=0)
    value = 0.5 * (w_v * jnp.sum(d1 * d1) / dt + w_a * jnp.sum(d2 * d2) / dt**3)
    pad = lambda y, k: jnp.pad(y, ((k, k), (0, 0)))  # noqa: E731
    grad = (
        -w_v * jnp.diff(pad(d1, 1), axis=0) / dt + w_a * jnp.diff(pad(d2, 2), n=2, axis=0) / dt**3
    )  # Kᵀ K Q
    return value, grad[1:-1]


def _evaluate(world, full, params: ChompParams, config: ChompConfig):
    """``((U, F_obs, F_smooth), grad U)`` of the trajectory ``full`` ``[N + 2, 2]``: one
    evaluation of the clearance and its gradient serves both."""
    vel, acc, dt = _kinematics(full)
    d, grad_d = _clearance_and_gradient(world, full[1:-1])
    eps = params.epsilon
    cost = obstacle_cost(d, eps)
    speed2 = jnp.sum(vel * vel, axis=-1)
    moving = speed2 > 0
    speed = jnp.sqrt(jnp.where(moving, speed2, 1.0))
    f_obs = jnp.sum(jnp.where(moving, speed, 0.0) * cost * dt)
    f_smooth, g_smooth = smoothness_terms(full, config)
    dcost = jnp.where(d < 0, -1.0, jnp.where(d <= eps, (d - eps) / eps, 0.0))
    grad_c = dcost[:, None] * grad_d
    unit = vel / speed[:, None]

    def across(v):  # (I - û ûᵀ) v
        return v - jnp.sum(v * unit, axis=-1, keepdims=True) * unit

    kappa = across(acc) / jnp.where(moving, speed2, 1.0)[:, None]
    g_obs = (
        jnp.where(moving[:, None], speed[:, None] * (across(grad_c) - cost[:, None] * kappa), 0.0)
        * dt
    )
    return (f_obs + params.lam * f_smooth, f_obs, f_smooth), g_obs + params.lam * g_smooth


def chomp_costs(world, full, params: ChompParams, config: ChompConfig = ChompConfig()):
    """``(U, F_obs, F_smooth)`` of the trajectory ``full`` ``[N + 2, 2]``."""
    return _evaluate(world, full, params, config)[0]


def chomp_gradient(world, full, params: ChompParams, config: ChompConfig = ChompConfig()):
    """:math:`\\nabla U` ``[N, 2]`` at the interior waypoints: the obstacle term's functional
    gradient plus ``lam`` times the smoothness gradient ``A ξ + b``."""
    return _evaluate(world, full, params, config)[1]


def chomp_step(world, full, params: ChompParams, config: ChompConfig, metric_inv):
    """The covariant update ``-(1/eta) A^-1 grad U`` ``[N, 2]`` before the ``max_step`` cap
    (``metric_inv``: ``A^-1``, see :func:`smoothness_metric`)."""
    return -(metric_inv @ chomp_gradient(world, full, params, config)) / params.eta


def path_clearance(world, full):
    """The least clearance (m) over every segment of ``full`` ``[M, 2]``, exact."""
    a, b = full[:-1], full[1:]
    return jnp.min(segment_clearance(a[:, 0], a[:, 1], b[:, 0], b[:, 1], world))


def _run_one(world, full0, params: ChompParams, key, metric_inv, chol_inv, config: _Traced):
    """One CHOMP run. Iteration ``k`` evaluates the path ``P_k`` (its costs and gradient, in
    one evaluation: the loop holds a single copy of the clearance's program, which is what
    compiling costs), records it, judges it, and unless it is done steps to ``P_{k+1}`` and
    takes that path's exact clearance."""
    iterations = config.iterations  # (static: the history's length)
    nan = jnp.full((iterations + 1,), jnp.nan, full0.dtype)
    tangent = full0[2:] - full0[:-2]
    tangent = tangent / jnp.maximum(jnp.sqrt(jnp.sum(tangent * tangent, -1)), 1e-12)[:, None]
    normal0 = jnp.stack([-tangent[:, 1], tangent[:, 0]], axis=-1)
    false = jnp.asarray(False)

    def cond(carry):
        return ~carry[2]

    def body(carry):
        k, full, _, _, hist, left, key, mark, clear, small, kicked = carry
        costs, grad = _evaluate(world, full, params, config)
        hist = tuple(h.at[k].set(c) for h, c in zip(hist, costs))
        # Converged: the step that made P_k moved no waypoint more than `tol` metres, or a
        # window's cost fell by less than `rtol` of itself, on a path that is clear.
        at_boundary = (k > 0) & (k % config.window == 0)
        flat = at_boundary & (mark - costs[0] <= params.rtol * jnp.abs(costs[0]))
        converged = (small | flat) & ~kicked & (clear > 0)
        finished = converged | ~jnp.isfinite(costs[0]) | (k >= iterations)
        mark = jnp.where(at_boundary | (k == 0), costs[0], mark)

        step = -(metric_inv @ grad) / params.eta
        move = jnp.max(jnp.sqrt(jnp.sum(step * step, axis=-1)))
        scale = jnp.minimum(1.0, params.max_step / jnp.maximum(move, 1e-30))
        nxt = full.at[1:-1].add(step * scale)
        small_next = move * scale <= params.tol
        clear_next = path_clearance(world, nxt)
        # Stuck in collision (a path across a thin wall, or on an axis of symmetry, where
        # the clearance gradient has no sideways part): a stall, or `window` iterations still
        # in collision, restarts from the initialisation kicked across itself by a smooth
        # random profile drawn from N(0, A^-1) (the prior of the paper's Hamiltonian Monte
        # Carlo restarts), of `perturbation` metres times 1, 2, 3, 1, 2, 3, ... (the
        # restart's number). Never on the last step, so that the final path's clearance is
        # the one taken here.
        made = config.restarts - left
        stuck = (
            (small_next | ((k + 1) % config.window == 0))
            & (left > 0)
            & (clear_next <= 0)
            & (k + 1 < iterations)
        )
        key, sub = jax.random.split(key)
        profile = chol_inv @ jax.random.normal(sub, (full.shape[0] - 2,), full.dtype)
        profile = profile * (params.perturbation * (1 + made % 3)) / jnp.max(jnp.abs(profile))
        nxt = jnp.where(stuck, full0.at[1:-1].add(profile[:, None] * normal0), nxt)
        keep = lambda old, new: jnp.where(finished, old, new)  # noqa: E731
        return (
            keep(k, k + 1),
            keep(full, nxt),
            finished,
            converged,
            hist,
            keep(left, left - stuck.astype(left.dtype)),
            key,
            mark,
            keep(clear, clear_next),
            keep(small, small_next),
            keep(kicked, stuck),
        )

    k, full, _, converged, hist, left, _, _, clear, _, _ = jax.lax.while_loop(
        cond,
        body,
        (
            jnp.asarray(0, jnp.int32),
            full0,
            false,
            false,
            (nan, nan, nan),
            jnp.asarray(config.restarts, jnp.int32),
            key,
            nan[0],
            jnp.asarray(-jnp.inf, full0.dtype),
            false,
            false,
        ),
    )
    finite = jnp.all(jnp.isfinite(full)) & jnp.isfinite(hist[0][k])
    status = jnp.where(
        ~finite,
        OptStatus.DIVERGED,
        jnp.where(
            clear <= 0,
            OptStatus.COLLISION,
            jnp.where(converged, OptStatus.CONVERGED, OptStatus.NOT_CONVERGED),
        ),
    )
    length = jnp.sum(jnp.sqrt(jnp.sum(jnp.diff(full, axis=0) ** 2, axis=-1)))
    return ChompResult(
        full, status.astype(jnp.int32), k, config.restarts - left, *hist, clear, length
    )


class _Traced(NamedTuple):
    """A :class:`ChompConfig` inside the compiled run: its weights, restarts and window
    traced, its ``iterations`` (the history's length) a Python int."""

    iterations: int
    velocity_weight: Any
    acceleration_weight: Any
    restarts: Any
    window: Any


@functools.partial(jax.jit, static_argnames=("iterations",))
def _run_batch(world, full0, params, keys, metric_inv, chol_inv, numbers, iterations):
    """CHOMP on a batch: compiled once per iteration count and shapes (the weights,
    restarts and window are ``numbers``, traced)."""
    config = _Traced(iterations, *numbers)
    return jax.vmap(_run_one, in_axes=(None, 0, 0, 0, None, None, None))(
        world, full0, params, keys, metric_inv, chol_inv, config
    )


def chomp(
    world, init, params: ChompParams = ChompParams(), config: ChompConfig = ChompConfig(), key=None
) -> ChompResult:
    """CHOMP from the initialisation(s) ``init`` on ``world`` (a field, a world, a name).

    Args:
      world: where; its exact clearance (robot radius included) is the obstacle distance.
      init: one polyline ``[M, 2]`` (a :func:`straight_line`, a descent path, user
        waypoints: resampled to ``N + 2`` points by arc length, its ends kept as the fixed
        start and goal), or a batch of them (a list, or an array ``[B, M, 2]``).
      params: :class:`ChompParams`; each entry a scalar or one value per batch member.
      config: :class:`ChompConfig`.
      key: a JAX key for the random restarts (default ``jax.random.key(0)``); member ``i``
        uses ``fold_in(key, i)``, so a member's result does not depend on the batch.

    Returns:
      A :class:`ChompResult`, with a leading batch axis when ``init`` is a batch. One
      compile per (waypoints, iterations, batch size, world bucket): the weights, restarts
      and window are traced.
    """
    if not isinstance(config, ChompConfig):
        raise ParameterError(f"chomp: config must be a ChompConfig, got {type(config).__name__}")
    params = ChompParams(*params).validate()
    single = _is_one_path(init)
    full0 = initial_paths(init, config.n_waypoints)
    cw = compiled_world(world)
    dtype = cw.edge_a.dtype
    _check_ends(cw, full0)
    B = len(full0)
    try:
        p = ChompParams(*(jnp.broadcast_to(jnp.asarray(v, dtype), (B,)) for v in params))
    except ValueError:
        raise ParameterError(
            f"chomp: every ChompParams entry must be a scalar or have one "
            f"value per initialisation ({B})"
        ) from None
    key = jax.random.key(0) if key is None else key
    keys = jax.vmap(lambda i: jax.random.fold_in(key, i))(jnp.arange(B))
    _, inv, chol = metric_factors(
        config.n_waypoints, float(config.velocity_weight), float(config.acceleration_weight)
    )
    r = _run_batch(
        cw,
        jnp.asarray(full0, dtype),
        p,
        keys,
        jnp.asarray(inv, dtype),
        jnp.asarray(chol, dtype),
        (
            np.asarray(config.velocity_weight, dtype),
            np.asarray(config.acceleration_weight, dtype),
            np.int32(config.restarts),
            np.int32(config.window),
        ),
        config.iterations,
    )
    r = ChompResult(*(np.asarray(f) for f in r))
    return ChompResult(*(f[0] for f in r)) if single else r


def _check_ends(cw, full0):
    """Refuses a start or goal in collision (there is no collision-free trajectory then)."""
    ends = np.concatenate([full0[:, 0], full0[:, -1]])
    c = np.asarray(fields.protocol._clearance(cw, jnp.asarray(ends, cw.edge_a.dtype)))
    bad = np.flatnonzero(c <= 0)
    if len(bad):
        i = bad[0]
        which = "start" if i < len(full0) else "goal"
        raise ParameterError(
            f"chomp: the {which} {tuple(np.round(ends[i], 6))} of "
            f"initialisation {i % len(full0)} is in collision (clearance "
            f"{c[i]:.3g} m); no trajectory from it can be collision-free"
        )
