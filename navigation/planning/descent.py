r"""Gradient-descent planners on a potential field, and the honest labels of their outcomes.

Notation: ``q`` a position (metres), :math:`U` the potential of a :class:`fields.Field`,
:math:`g = \nabla U(q)`, :math:`c(q)` the clearance (distance to the nearest obstacle or wall
minus the robot radius), :math:`\gamma` the step size. A batch of ``B`` members runs as one
array program with the batch in the arrays' last axis: positions are ``[2, B]`` inside, and
every field and descent parameter may be a scalar or one value per member (``[B]``), which
is how a sweep over step sizes and influence distances runs in one compiled call.

Update rules (``DescentConfig.method``):

* ``fixed``: :math:`q \leftarrow q - \gamma g`.
* ``normalised``: :math:`q \leftarrow q - \gamma g / \|g\|` (steps of ``step_size`` metres).
* ``armijo``: backtracking from :math:`\alpha = \gamma` by ``armijo_shrink`` until
  :math:`U(q - \alpha g) \le U(q) - c_1 \alpha \|g\|^2`.
* ``momentum``: heavy ball, :math:`v \leftarrow \mu v - \gamma g,\ q \leftarrow q + v`.

With ``safeguard`` each step is shortened to at most ``safety`` times the current clearance:
the disk of that radius is free, so the robot can never touch an obstacle.

Outcomes (:class:`Status`), decided after every step, first match wins: ``DIVERGED`` (a
non-finite value, or the distance to the goal grew a thousandfold), ``COLLISION`` (the new
clearance is <= 0, or the straight segment from the last point crosses an obstacle: two
free-space disks that cover it prove it safe, otherwise it is tested exactly),
``REACHED`` (within ``goal_tolerance``), ``LOCAL_MINIMUM`` (the gradient norm is below
``gradient_tolerance``, or the robot moved less than ``stall_tolerance`` metres over a
window of ``window`` descent steps), ``OSCILLATION`` (over a window at least one step in
four reverses its predecessor, the net displacement is under a quarter of the distance
travelled, and the swing is not dying out: the second half of the window travels at least
0.45 times as far as the first; the period reported is the number of steps per two
reversals) and, when ``max_steps`` run out, ``MAX_STEPS``. Windows are consecutive: each
closes after ``window`` descent steps and is judged then.

Escapes (``DescentConfig.escapes``): Barraquand and Latombe's randomised potential planner.
At a local minimum the robot makes a random walk (Gaussian steps of ``walk_step`` metres,
always capped by the clearance), ``walk_steps`` long and twice as long at each further
escape, then descends again. Random numbers come from the JAX key only.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
from typing import Any, Callable, NamedTuple, Optional

import jax
import jax.numpy as jnp
import numpy as np

from potnav.fields.forms import safe_norm
from potnav.fields.memory import check_memory
from potnav.fields.potentials import check_representable
from potnav.fields.protocol import is_field
from potnav.navigation.planning.devices import AXIS, local_devices, mesh, pad_members
from potnav.worlds.checks import ParameterError, boolean, fail, integer, interval, one_of, positive

def _norm(x, y):
    return safe_norm(x, y, jnp)


__all__ = ["Status", "DescentParams", "DescentConfig", "DescentResult", "BatchResult",
           "descend", "descend_batch", "METHODS", "DEFAULT_SLOTS"]

METHODS = ("fixed", "normalised", "armijo", "momentum")
RUNNING = -1
EMPTY = -2  # a work-queue slot with no member
#: Members stepped together by default. Fewer slots waste less on a finished batch's tail;
#: more amortise each step's fixed cost. 1024 is the best of 1024..16384 on `cluttered`.
DEFAULT_SLOTS = 1024
#: Steps between two refills of the work queue.
REFILL_EVERY = 8
#: How far beyond its start (as a multiple of the start's distance to the goal) an iterate
#: may go before the run counts as diverged.
DIVERGENCE_FACTOR = 1.0e3


class Status(enum.IntEnum):
    """How a descent ended."""

    REACHED = 0
    LOCAL_MINIMUM = 1
    OSCILLATION = 2
    COLLISION = 3
    MAX_STEPS = 4
    DIVERGED = 5


class DescentParams(NamedTuple):
    """The numbers of a descent, all traced (scalars, or one value per batch member).

    Attributes:
      step_size: gamma (for ``normalised``: the step length in metres).
      goal_tolerance: distance to the goal that counts as reached, metres.
      gradient_tolerance: gradient norm below which the robot is at a critical point.
      stall_tolerance: metres travelled over a window below which the robot is stuck.
      momentum: mu of the heavy-ball method, in [0, 1).
      armijo_c: sufficient-decrease constant c1 of the line search, in (0, 1).
      armijo_shrink: backtracking factor of the line search, in (0, 1).
      safety: fraction of the clearance a safeguarded step may use, in (0, 1).
      walk_step: standard deviation of a random-walk step of an escape, metres.
    """

    step_size: Any = 0.01
    goal_tolerance: Any = 0.05
    gradient_tolerance: Any = 1e-3
    stall_tolerance: Any = 1e-3
    momentum: Any = 0.9
    armijo_c: Any = 1e-4
    armijo_shrink: Any = 0.5
    safety: Any = 0.5
    walk_step: Any = 0.3

    def validate(self, dtype=None) -> "DescentParams":
        """Raises ``ValueError`` naming the first parameter out of its range, or that
        ``dtype`` (the compute dtype, default JAX's float) cannot hold."""
        unit = {"momentum": "[)", "armijo_c": "()", "armijo_shrink": "()", "safety": "()"}
        for name, v in self._asdict().items():
            if isinstance(v, jax.core.Tracer):
                continue
            if name in unit:
                a = interval("DescentParams", name, v, 0.0, 1.0, closed=unit[name], array=True)
            else:
                a = positive("DescentParams", name, v, array=True)
            check_representable("DescentParams", name, a, dtype, zero=name == "momentum")
        return self


@dataclasses.dataclass(frozen=True)
class DescentConfig:
    """The shape of a descent (static: changing it recompiles).

    Attributes:
      method: one of ``fixed``, ``normalised``, ``armijo``, ``momentum``.
      max_steps: the most steps a member takes.
      window: steps over which stalls and oscillations are judged.
      safeguard: cap every step by the clearance (no collision is then possible).
      escapes: how many random-walk escapes from local minima (0: none).
      walk_steps: length of the first random walk, in steps (doubling at each escape).
      max_backtracks: the most halvings of one Armijo line search.
      record_path: keep every position (off in sweeps, which need only the outcome).
    """

    method: str = "fixed"
    max_steps: int = 1000
    window: int = 32
    safeguard: bool = True
    escapes: int = 0
    walk_steps: int = 100
    max_backtracks: int = 20
    record_path: bool = True

    def __post_init__(self):
        one_of("DescentConfig", "method", self.method, METHODS)
        for name, low in (("max_steps", 1), ("window", 4), ("escapes", 0), ("walk_steps", 1),
                          ("max_backtracks", 1)):  # (the counters are int32)
            integer("DescentConfig", name, getattr(self, name), low, 2**31 - 2)
        for name in ("safeguard", "record_path"):
            boolean("DescentConfig", name, getattr(self, name))
        if self.escapes >= 31 or self.walk_steps * 2 ** self.escapes >= 2**31 - 1:
            fail("DescentConfig", "escapes", f"such that the last random walk, walk_steps * "
                 f"2**escapes = {self.walk_steps} * 2**escapes steps, stays below 2**31 - 1",
                 self.escapes)


class DescentResult(NamedTuple):
    """One descent. Positions in metres; ``path`` is padded with the final position.

    Attributes:
      path: ``[max_steps + 1, 2]``, or, when ``max_steps`` is long, fewer rows that still
        hold every step taken (``[1, 2]``, the final position, if paths are not kept).
        Rows past ``n_steps`` repeat the final position.
      n_steps: steps taken.
      status: a :class:`Status` value.
      path_length: metres travelled.
      min_clearance: the least clearance along the path, metres: exact over every point
        and every straight segment between two (``fields.distance.segment_clearance``); in
        the field's own units for a field whose points are not a world's (an arm's C-space:
        radians, a lower bound).
      final_gradient_norm: the gradient norm at the final position.
      final_position: ``[2]``.
      final_potential: the potential at the final position.
      oscillation_period: period in steps of a detected oscillation, else 0.
      n_escapes: random-walk escapes made.
      escape_points: ``[max(escapes, 1), 2]``, where each escape started (zeros beyond
        ``n_escapes``).
    """

    path: Any
    n_steps: Any
    status: Any
    path_length: Any
    min_clearance: Any
    final_gradient_norm: Any
    final_position: Any
    final_potential: Any
    oscillation_period: Any
    n_escapes: Any
    escape_points: Any

    @property
    def outcome(self) -> Status:
        return Status(int(self.status))


class BatchResult(DescentResult):
    """:class:`DescentResult` with a leading batch axis on every field."""

    def __getitem__(self, i):
        if isinstance(i, (int, np.integer)):
            return DescentResult(*(np.asarray(f)[i] for f in self))
        return super().__getitem__(i)


class State(NamedTuple):
    """The work queue's slots ``[C]`` (positions ``[2, C]``): each slot's member and
    everything its next step reads."""

    mid: Any        # [C] the member each slot runs (-1: empty)
    k: Any          # [C] steps the slot's member has taken (its own clock)
    q: Any          # [2, B]
    u: Any          # [B]
    g: Any          # [2, B]
    c: Any          # [B]
    v: Any          # [2, B] momentum velocity
    prev: Any       # [2, B] last step
    bpos: Any       # [B] descent steps in the current window
    anchor: Any     # [2, B] where the current window began
    travel1: Any    # [B] distance travelled in the window's first half
    travel2: Any    # [B] ... and in its second half
    n_rev: Any      # [B] steps in the window that reversed their predecessor
    status: Any     # [B]
    n_steps: Any    # [B]
    length: Any     # [B]
    min_c: Any      # [B]
    period: Any     # [B]
    walk: Any       # [B] random-walk steps left
    n_esc: Any      # [B]
    esc: Any        # [E, 2, B]
    fp: Any         # the field's params of each slot's member, each [B]
    dp: Any         # DescentParams of each slot's member, each [B]
    d_ref: Any      # [B] the member's divergence reference distance


class Out(NamedTuple):
    """Per member ``[N]`` (or ``[2, N]``, ``[E, 2, N]``, ``[T + 1, 2, N]``): the results."""

    q: Any
    u: Any
    gnorm: Any
    status: Any
    n_steps: Any
    length: Any
    min_c: Any
    period: Any
    n_esc: Any
    esc: Any
    path: Any


class Batch(NamedTuple):
    """What every step of a batch reads and none changes: the field, the members'
    parameters ``[N]``, keys ``[N, 2]``, reference distances ``[N]`` and first evaluation."""

    field: Any      # the field (any kind of the protocol), its params each [N]
    config: Any
    dp: Any         # DescentParams, each [N]
    keys: Any       # [N, 2]
    d_ref: Any      # [N] the distance beyond DIVERGENCE_FACTOR times which a member diverged
    q0: Any         # [2, N]
    u0: Any         # [N]
    g0: Any         # [2, N]
    c0: Any         # [N]
    status0: Any    # [N]


def _broadcast_params(p, n, dtype):
    return type(p)(*(jnp.broadcast_to(jnp.asarray(v, dtype), (n,)) for v in p))


def evaluate(q, field):
    """The potential ``[C]``, gradient ``[2, C]`` and clearance ``[C]`` at ``q`` ``[2, C]``."""
    u, gx, gy, c = field.evaluate_xy(q[0], q[1])
    return u, jnp.stack([gx, gy]), c


def propose(s: State, field, dp, config):
    """The descent step ``dq`` ``[2, C]`` of each slot by ``config.method``, before any
    safeguard, and the new momentum velocity."""
    gnorm = _norm(s.g[0], s.g[1])
    if config.method == "fixed":
        return -dp.step_size * s.g, s.v
    if config.method == "normalised":
        return -dp.step_size * s.g / jnp.where(gnorm > 0, gnorm, 1.0), s.v
    if config.method == "momentum":
        v = dp.momentum * s.v - dp.step_size * s.g
        return v, v
    # armijo: backtracking line search, batch-wide, each member frozen once accepted.
    alpha = dp.step_size
    if config.safeguard:
        alpha = jnp.minimum(alpha, dp.safety * jnp.maximum(s.c, 0.0)
                            / jnp.where(gnorm > 0, gnorm, 1.0))
    g2 = gnorm * gnorm

    def trial(carry):
        j, alpha, pending = carry
        qt = s.q - alpha * s.g
        ut = field.value_xy(qt[0], qt[1], "total")
        ok = ut <= s.u - dp.armijo_c * alpha * g2
        pending = pending & ~ok
        return j + 1, jnp.where(pending, alpha * dp.armijo_shrink, alpha), pending

    _, alpha, _ = jax.lax.while_loop(
        lambda c: (c[0] < config.max_backtracks) & jnp.any(c[2]), trial,
        (jnp.asarray(0), alpha, s.status == RUNNING))
    return -alpha * s.g, s.v


def walk_noise(keys, k, dtype):
    """A random-walk step's direction ``[2, C]``: each member's own stream at its step
    ``k``, so that it does not depend on the slot or the batch."""
    return jax.vmap(lambda key, k: jax.random.normal(jax.random.fold_in(key, k), (2,), dtype))(
        keys, k).T


def safeguard(dq, v, s: State, dp, walking, config):
    """Caps each step at ``safety`` times the clearance (every step with
    ``config.safeguard``; random-walk steps always): ``(dq, v, step length)``."""
    step = _norm(dq[0], dq[1])
    if config.safeguard or config.escapes:
        cap = dp.safety * jnp.maximum(s.c, 0.0)
        capped = (step > cap) & (True if config.safeguard else walking)
        scale = jnp.where(capped, cap / jnp.where(step > 0, step, 1.0), 1.0)
        dq = dq * scale
        step = step * scale
        v = jnp.where(capped, dq, v) if config.method == "momentum" else v
    return dq, v, step


#: The exact segment test runs on the slots that need it, gathered, while they are at most
#: one in SEGMENT_SHARE of the slots (about one in seven need it on `cluttered`); beyond
#: that it runs on every slot. Queues of fewer than SEGMENT_GATHER_MIN slots (whose
#: compilation would cost more than the gathering saves) test every slot in place.
SEGMENT_SHARE = 4
SEGMENT_GATHER_MIN = 512


def segment_clearances(s: State, q1, c1, step, check, field):
    """The exact clearance ``[C]`` of each step's segment where ``check`` and the endpoints
    do not settle it, else inf: what the step adds to the path's least clearance.

    The segment is safe where the free disks around both ends cover it, and then its
    clearance is at least (c0 + c1 - step) / 2 (the clearance is 1-Lipschitz). The exact
    segment test runs only where some disk is too small, or where that bound could lower
    the member's least clearance so far: min_clearance is the path's exact clearance,
    segments included. The endpoints' own clearances (``s.c``, ``c1``) enter the least
    clearance directly, so only the distance from the segment to the obstacles is computed
    (the field's ``segment_clearance``: for a world's field,
    :func:`fields.distance.segment_obstacle_distance`). The slots that need it (about one
    in seven on `cluttered`, nearly every step) are gathered and tested alone when they are
    few; when many are, all slots are tested; when none, none.
    """
    C = c1.shape[0]
    near = jnp.minimum(s.min_c, c1)
    uncertain = check & ((step >= s.c + c1) | (0.5 * (s.c + c1 - step) < near))
    inf = jnp.full(c1.shape, jnp.inf, c1.dtype)

    def exact(ax, ay, bx, by):
        return field.segment_clearance(ax, ay, bx, by)

    def every():
        return jnp.where(uncertain, exact(s.q[0], s.q[1], q1[0], q1[1]), jnp.inf)

    K = C // SEGMENT_SHARE
    if C < SEGMENT_GATHER_MIN:
        return jax.lax.cond(jnp.any(uncertain), every, lambda: inf)

    def gathered():
        idx = jnp.nonzero(uncertain, size=K, fill_value=C)[0]  # C: no slot, dropped
        j = jnp.minimum(idx, C - 1)
        d = exact(s.q[0][j], s.q[1][j], q1[0][j], q1[1][j])
        return inf.at[idx].set(d, mode="drop")

    n = jnp.sum(uncertain, dtype=jnp.int32)
    return jax.lax.switch(jnp.where(n == 0, 0, jnp.where(n <= K, 1, 2)),
                          (lambda: inf, gathered, every))


class Window(NamedTuple):
    """The window's running statistics after a step, and what it says when it closes."""

    bpos: Any
    travel1: Any
    travel2: Any
    n_rev: Any
    closes: Any
    travel: Any
    oscillating: Any
    period: Any


def window(s: State, dq, step, q1, dp, walking, W):
    """Adds a step to the window of ``W`` descent steps from ``s.anchor``; judged when it
    closes: back and forth (at least one reversal in four steps, the net displacement under
    a quarter of the distance travelled) with a swing that is not dying out is an
    oscillation, its period the steps per two reversals."""
    dot = dq[0] * s.prev[0] + dq[1] * s.prev[1]
    rev = dot < -0.5 * step * _norm(s.prev[0], s.prev[1])
    first_half = s.bpos < W // 2
    travel1 = s.travel1 + jnp.where(first_half, step, 0.0)
    travel2 = s.travel2 + jnp.where(first_half, 0.0, step)
    n_rev = s.n_rev + rev
    bpos = s.bpos + 1
    closes = (bpos >= W) & ~walking
    travel = travel1 + travel2
    net = _norm(q1[0] - s.anchor[0], q1[1] - s.anchor[1])
    oscillating = closes & (4 * n_rev >= W) & (net <= 0.25 * travel) & \
        (travel > dp.stall_tolerance) & (travel2 >= 0.45 * travel1)
    period = jnp.round(2.0 * W / jnp.maximum(n_rev, 1)).astype(jnp.int32)
    return Window(bpos, travel1, travel2, n_rev, closes, travel, oscillating, period)


def judge(diverged, collided, reached, stuck, oscillating, last_step):
    """The status cascade: the first that holds of diverged, collided, reached, stuck (a
    local minimum), oscillating, else still running; at the last step, ``MAX_STEPS``."""
    new_status = jnp.select(
        [diverged, collided, reached, stuck, oscillating],
        [Status.DIVERGED, Status.COLLISION, Status.REACHED, Status.LOCAL_MINIMUM,
         Status.OSCILLATION], RUNNING)
    return jnp.where(last_step & (new_status == RUNNING), Status.MAX_STEPS, new_status)


def step(s: State, b: Batch) -> State:
    """One step of every slot: propose, safeguard, move, evaluate, test the segment, update
    the window, judge, escape, and keep the move (or not)."""
    config = b.config
    N, dtype = b.q0.shape[1], s.q.dtype
    W, T, E = config.window, config.max_steps, s.esc.shape[0]
    # The members' numbers were gathered into their slots when they took them (fresh).
    field = b.field.with_params(s.fp)
    world = field.world
    dp, d_ref = s.dp, s.d_ref
    active = s.status == RUNNING
    dq, v = propose(s, field, dp, config)
    walking = s.walk > 0
    if config.escapes:
        i = jnp.clip(s.mid, 0, N - 1)
        dq = jnp.where(walking, dp.walk_step * walk_noise(b.keys[i], s.k, dtype), dq)
    dq, v, step_ = safeguard(dq, v, s, dp, walking, config)
    q1 = s.q + dq
    # The move that the coordinates' precision realised: a step too small for it is
    # lost, and counts as no motion (a stall), not as the step that was asked for.
    dq = q1 - s.q
    step_ = _norm(dq[0], dq[1])
    u1, g1, c1 = evaluate(q1, field)
    gx0, gy0 = world.goal[0], world.goal[1]
    dist1 = _norm(q1[0] - gx0, q1[1] - gy0)
    finite = jnp.isfinite(u1) & jnp.all(jnp.isfinite(q1), 0) & jnp.all(jnp.isfinite(g1), 0)
    diverged = ~finite | (dist1 > DIVERGENCE_FACTOR * d_ref)
    seg_c = segment_clearances(s, q1, c1, step_, active & ~diverged, field)
    collided = (c1 <= 0) | (seg_c <= 0)
    reached = dist1 <= dp.goal_tolerance
    w = window(s, dq, step_, q1, dp, walking, W)
    gnorm1 = _norm(g1[0], g1[1])
    stuck = ((gnorm1 <= dp.gradient_tolerance) | (w.closes & (w.travel <= dp.stall_tolerance))) \
        & ~walking
    last_step = s.k + 1 >= T
    new_status = judge(diverged, collided, reached, stuck, w.oscillating, last_step)
    # An escape replaces a local minimum while escapes remain.
    escape = active & (new_status == Status.LOCAL_MINIMUM) & (s.n_esc < config.escapes) & \
        ~last_step
    new_status = jnp.where(escape, RUNNING, new_status)
    moved = active & ~diverged
    if config.escapes:
        # A random-walk step that would end within a tenth of a walk step of an obstacle
        # (and nearer than it started) is refused: the walk explores free space instead
        # of creeping, step by shrinking step, onto a wall.
        refused = walking & (c1 < 0.1 * dp.walk_step) & (c1 < s.c)
        new_status = jnp.where(refused & (new_status == Status.COLLISION), RUNNING, new_status)
        moved = moved & ~refused
        step_ = jnp.where(refused, 0.0, step_)
        seg_c = jnp.where(refused, jnp.inf, seg_c)
    keep = lambda new, old: jnp.where(moved, new, old)  # noqa: E731
    q = keep(q1, s.q)
    # A new window opens when one closes, while walking, and after an escape.
    restart = w.closes | walking | escape
    esc = s.esc
    if config.escapes:
        esc = jax.vmap(lambda e, n, qq, do: jnp.where(do, e.at[n % E].set(qq), e),
                       in_axes=(2, 0, 1, 0), out_axes=2)(s.esc, s.n_esc, q1, escape)
    walk = jnp.where(escape, config.walk_steps * (2 ** s.n_esc),
                     jnp.maximum(s.walk - (active & walking), 0))
    return State(
        mid=s.mid, k=s.k + active, q=q, u=keep(u1, s.u), g=keep(g1, s.g), c=keep(c1, s.c),
        v=keep(v, s.v), prev=keep(dq, s.prev),
        bpos=jnp.where(restart, 0, w.bpos), anchor=jnp.where(restart, q, s.anchor),
        travel1=jnp.where(restart, 0.0, w.travel1), travel2=jnp.where(restart, 0.0, w.travel2),
        n_rev=jnp.where(restart, 0, w.n_rev),
        status=jnp.where(active, new_status, s.status).astype(jnp.int32),
        n_steps=s.n_steps + moved, length=s.length + jnp.where(moved, step_, 0.0),
        min_c=jnp.where(moved, jnp.minimum(s.min_c, jnp.minimum(c1, seg_c)), s.min_c),
        period=jnp.where(active & (new_status == Status.OSCILLATION), w.period, s.period),
        walk=walk, n_esc=s.n_esc + escape, esc=esc, fp=s.fp, dp=s.dp, d_ref=s.d_ref)


def fresh(ids, b: Batch, E: int) -> State:
    """The initial state of members ``ids`` ([C], -1 for an empty slot)."""
    N, C, dtype = b.q0.shape[1], ids.shape[0], b.q0.dtype
    i = jnp.clip(ids, 0, N - 1)
    q = b.q0[:, i]
    zeros = jnp.zeros((C,), dtype)
    izeros = jnp.zeros((C,), jnp.int32)
    return State(
        mid=ids, k=izeros, q=q, u=b.u0[i], g=b.g0[:, i], c=b.c0[i],
        v=jnp.zeros((2, C), dtype), prev=jnp.zeros((2, C), dtype), bpos=izeros, anchor=q,
        travel1=zeros, travel2=zeros, n_rev=izeros,
        status=jnp.where(ids >= 0, b.status0[i], EMPTY), n_steps=izeros, length=zeros,
        min_c=b.c0[i], period=izeros, walk=izeros, n_esc=izeros,
        esc=jnp.zeros((E, 2, C), dtype),
        fp=jax.tree_util.tree_map(lambda a: a[i], b.field.params),
        dp=jax.tree_util.tree_map(lambda a: a[i], b.dp), d_ref=b.d_ref[i])


def record(s: State, out: Out, before) -> Out:
    """The position of every member that moved goes into its path, at its own step."""
    N = out.q.shape[1]
    col = jnp.where(s.n_steps > before, s.mid, N)  # N: out of range, dropped
    return out._replace(path=out.path.at[s.n_steps, :, col].set(s.q.T, mode="drop"))


def hand_in(s: State, out: Out):
    """Finished members' results go into ``out``; returns it and the finished slots."""
    N = out.q.shape[1]
    done = (s.mid >= 0) & (s.status != RUNNING)
    col = jnp.where(done, s.mid, N)
    put = lambda a, v: a.at[..., col].set(v, mode="drop")  # noqa: E731
    out = out._replace(
        q=put(out.q, s.q), u=put(out.u, s.u), gnorm=put(out.gnorm, _norm(s.g[0], s.g[1])),
        status=put(out.status, s.status), n_steps=put(out.n_steps, s.n_steps),
        length=put(out.length, s.length), min_c=put(out.min_c, s.min_c),
        period=put(out.period, s.period), n_esc=put(out.n_esc, s.n_esc),
        esc=put(out.esc, s.esc))
    return out, done


def refill(s: State, free, nxt, b: Batch):
    """The ``free`` slots take the next waiting members, in order: ``(state, next)``."""
    N = b.q0.shape[1]
    rank = jnp.cumsum(free, dtype=jnp.int32) - 1
    ids = jnp.where(free, jnp.where(nxt + rank < N, nxt + rank, -1), s.mid).astype(jnp.int32)
    nxt = jnp.minimum(nxt + jnp.sum(free, dtype=jnp.int32), N).astype(jnp.int32)
    new = fresh(ids, b, s.esc.shape[0])
    s = jax.tree_util.tree_map(
        lambda a, c: jnp.where(free.reshape((1,) * (a.ndim - 1) + (-1,)), c, a), s, new)
    return s, nxt


#: A queue of at least TAIL_QUEUE times as many members as slots finishes its tail in a
#: queue TAIL_SHRINK times narrower (a second compiled loop: worth it only for long queues).
TAIL_QUEUE = 16
TAIL_SHRINK = 4


@functools.partial(jax.jit, static_argnames=("config", "slots", "rows"))
def run_queue(q0, field, dparams, keys, config, slots=None, rows=None):
    """The batched descent of ``N`` members, ``q0`` ``[2, N]``, on ``field`` (any kind of
    the field protocol); its params and ``dparams`` broadcast to ``[N]``; ``keys``
    ``[N, 2]``. Kept paths have ``rows`` rows (default ``max_steps + 1``): a
    member's positions beyond them are dropped (see :func:`_run_paths`).

    A work queue: ``slots`` members (all of them by default) step together (:func:`step`);
    a slot whose member finishes hands in its results (:func:`hand_in`) and takes the next
    waiting start (:func:`refill`), so the work done is the steps the members actually
    take, not N times the slowest. Every member runs on its own clock (step count, random
    stream), so its result does not depend on the slot, the batch or its neighbours.

    Everything a step does is O(slots): the window statistics are running sums over
    consecutive windows of ``W`` descent steps (judged when a window closes), not rings of
    the last W steps, which would cost W times as much memory traffic per step.
    """
    N = q0.shape[1]
    C = N if slots is None else max(1, min(int(slots), N))
    dtype = q0.dtype
    T = config.max_steps
    R = (T + 1 if rows is None else rows) if config.record_path else 1
    field = field.with_params(_broadcast_params(field.params, N, dtype))
    world = field.world
    dp_all = _broadcast_params(dparams, N, dtype)
    # Every start is evaluated once, up front, in one batch.
    u_all, g_all, c_all = evaluate(q0, field)
    dist0 = _norm(q0[0] - world.goal[0], q0[1] - world.goal[1])
    status_all = jnp.where(c_all <= 0, Status.COLLISION,
                           jnp.where(dist0 <= dp_all.goal_tolerance, Status.REACHED, RUNNING))
    status_all = status_all.astype(jnp.int32)
    b = Batch(field=field, config=config, dp=dp_all, keys=keys,
              d_ref=jnp.maximum(dist0, dp_all.goal_tolerance), q0=q0, u0=u_all, g0=g_all,
              c0=c_all, status0=status_all)
    E = max(config.escapes, 1)
    out = Out(q=q0, u=u_all, gnorm=_norm(g_all[0], g_all[1]), status=status_all,
              n_steps=jnp.zeros((N,), jnp.int32), length=jnp.zeros((N,), dtype),
              min_c=c_all, period=jnp.zeros((N,), jnp.int32), n_esc=jnp.zeros((N,), jnp.int32),
              esc=jnp.zeros((E, 2, N), dtype),
              path=jnp.broadcast_to(q0, (R, 2, N)))
    state = fresh(jnp.arange(C, dtype=jnp.int32), b, E)

    def inner(_, carry):
        s, out = carry
        before = s.n_steps
        s = step(s, b)
        if config.record_path:
            out = record(s, out, before)
        return s, out

    def body(carry):
        s, out, nxt = carry
        # A few steps between refills: a member that finishes waits (frozen) for at most
        # REFILL_EVERY - 1 steps, and the refill's cost is shared by them all.
        s, out = jax.lax.fori_loop(0, REFILL_EVERY, inner, (s, out))
        out, done = hand_in(s, out)
        s, nxt = refill(s, done | (s.mid < 0), nxt, b)
        return s, out, nxt

    # The queue's tail: in a long queue, once every member has a slot and at most a
    # quarter of the slots are busy, the busy ones move into a queue a quarter the size, so
    # that the last stragglers do not cost the full width (its own loop: static shapes).
    carry = (state, out, jnp.asarray(C, jnp.int32))
    tail = C // TAIL_SHRINK if N >= TAIL_QUEUE * C and C // TAIL_SHRINK >= 1 else 0
    if tail:
        carry = jax.lax.while_loop(
            lambda c: (c[2] < N) | (jnp.sum(c[0].mid >= 0, dtype=jnp.int32) > tail), body, carry)
        order = jnp.argsort(carry[0].mid < 0, stable=True)[:tail]  # busy slots first
        carry = (jax.tree_util.tree_map(lambda a: a[..., order], carry[0]),) + carry[1:]
    _, out, _ = jax.lax.while_loop(lambda c: jnp.any(c[0].mid >= 0), body, carry)
    path = out.path
    if config.record_path:
        row = jnp.arange(R)[:, None, None]
        path = jnp.where(row > out.n_steps[None, None, :], out.q[None], path)
    else:
        path = out.q[None]
    return BatchResult(
        path=jnp.transpose(path, (2, 0, 1)), n_steps=out.n_steps, status=out.status,
        path_length=out.length, min_clearance=out.min_c, final_gradient_norm=out.gnorm,
        final_position=out.q.T, final_potential=out.u, oscillation_period=out.period,
        n_escapes=out.n_esc, escape_points=jnp.transpose(out.esc, (2, 0, 1)))


@functools.lru_cache(maxsize=64)
def _sharded_queue(devices: tuple, config, slots, rows):
    """:func:`run_queue` over ``devices``, each running its own block of members (one
    compiled function per devices, config, slots and rows)."""
    m = jax.sharding.PartitionSpec(AXIS)
    whole = jax.sharding.PartitionSpec()

    def local(starts, field, fparams, dparams, keys):
        return run_queue(starts.T, field.with_params(fparams), dparams, keys, config, slots,
                         rows)
    return jax.jit(jax.shard_map(local, mesh=mesh(devices), in_specs=(m, whole, m, m, m),
                                 out_specs=m, check_vma=False))


def run_members(q0, field, dparams, keys, config, slots=None, rows=None, devices=None):
    """:func:`run_queue` on ``devices`` (a tuple; default: the default device alone). On
    more than one, the members ``q0`` ``[2, N]`` are padded to a multiple of their number
    and split into equal blocks (:mod:`navigation.planning.devices`); each device runs its
    block as its own queue, and the result is the same, bit for bit."""
    if not devices or isinstance(q0, jax.core.Tracer):
        return run_queue(q0, field, dparams, keys, config, slots, rows)
    if len(devices) == 1:
        with jax.default_device(devices[0]):
            return run_queue(q0, field, dparams, keys, config, slots, rows)
    N, D, dtype = q0.shape[1], len(devices), q0.dtype
    n = -(-N // D) * D
    pad = lambda a: pad_members(a, n)  # noqa: E731
    fparams = jax.tree_util.tree_map(pad, _broadcast_params(field.params, N, dtype))
    dp = jax.tree_util.tree_map(pad, _broadcast_params(dparams, N, dtype))
    local_slots = min(int(slots), n // D) if slots is not None else None
    r = _sharded_queue(tuple(devices), config, local_slots, rows)(
        pad(q0.T), field, fparams, dp, pad(jnp.asarray(keys)))
    return BatchResult(*(a[:N] for a in r))


#: Bytes of kept paths allocated at the first try; longer paths are run again with room
#: for them (see :func:`_run_paths`), so memory follows the steps taken, not ``max_steps``.
PATH_FIRST_BYTES = 256 << 20
#: The most rows a kept path gets at the first try.
PATH_FIRST_ROWS = 1 << 16


def _run_paths(q0, field, dparams, keys, config, slots=None, devices=None):
    """:func:`run_members`, with kept paths only as long as the longest descent needs.

    The first run keeps ``max_steps + 1`` positions per member when that is few (at most
    ``PATH_FIRST_ROWS``, or ``PATH_FIRST_BYTES`` for the batch, but at least 1024);
    otherwise, if a member took more steps than it kept, the batch runs once more with
    room for exactly the longest (rounded up to a power of two, so that few sizes compile).
    Every member runs on its own clock, so both runs give the same results, and the paths
    are complete. Under a JAX transformation the full ``max_steps + 1`` rows are kept."""
    if not config.record_path:
        return run_members(q0, field, dparams, keys, config, slots, None, devices)
    N, T = q0.shape[1], config.max_steps
    row_bytes = 2 * N * q0.dtype.itemsize

    def run(rows):
        # The buffer, its padding with the final positions and the transposed result.
        check_memory(3 * rows * row_bytes,
                     f"descend: the kept paths of {N} descent(s) of up to {rows - 1} steps "
                     f"(max_steps = {T}; record_path=False keeps none)")
        return run_members(q0, field, dparams, keys, config, slots,
                           None if rows == T + 1 else rows, devices)

    if isinstance(q0, jax.core.Tracer):
        return run(T + 1)
    rows = min(T + 1, max(1024, min(PATH_FIRST_ROWS, PATH_FIRST_BYTES // row_bytes)))
    r = run(rows)
    longest = int(jnp.max(r.n_steps))
    if rows == T + 1 or longest < rows:
        return r
    return run(min(T + 1, 1 << int(longest).bit_length()))


#: The coarsest spacing of representable positions a descent accepts, metres: float32
#: numbers are farther apart than this beyond 1,024 m (1.2e-4 m).
POSITION_RESOLUTION = 1.0e-4


def _check_precision(world, starts, dtype):
    """Refuses a world whose coordinates ``dtype`` cannot resolve to
    :data:`POSITION_RESOLUTION`: a step smaller than the spacing of the numbers near a
    position is lost to rounding (the descent would stall where it is only unrepresentable;
    it is then labelled a stall, but a world this coarse is refused up front)."""
    if any(isinstance(a, jax.core.Tracer) for a in (world.bounds, world.goal, starts)):
        return
    scale = float(max(np.max(np.abs(np.asarray(world.bounds, float))),
                      np.max(np.abs(np.asarray(world.goal, float))),
                      np.max(np.abs(np.asarray(starts, float)))))
    spacing = float(np.spacing(np.asarray(scale, dtype)))
    if spacing > POSITION_RESOLUTION:
        raise ParameterError(
            f"descend: the coordinates reach {scale:g} m, where {np.dtype(dtype).name} numbers "
            f"are {spacing:.3g} m apart, coarser than the {POSITION_RESOLUTION:g} m a descent "
            "needs (small steps would be lost to rounding); move the world nearer the origin "
            "or use float64 (jax.config.update('jax_enable_x64', True))")


def prepare(field, starts, params, config):
    """Checks a descent's inputs; returns the starts as a ``[B, 2]`` array of the field's
    dtype, and the dtype."""
    if not is_field(field):
        raise TypeError("field must be a field of fields.KINDS (fields.Field, "
                        f"fields.navigation_function, fields.harmonic, ...), got {type(field).__name__}")
    if not isinstance(params, DescentParams):
        raise TypeError(f"params must be DescentParams, got {type(params).__name__}")
    if not isinstance(config, DescentConfig):
        raise TypeError(f"config must be DescentConfig, got {type(config).__name__}")
    dtype = field.world.bounds.dtype
    params.validate(dtype)
    field.validate_params(dtype)
    raw = np.asarray(starts) if not isinstance(starts, jax.core.Tracer) else None
    if raw is not None and raw.dtype.kind in "fiu" and np.any(np.abs(raw) > np.finfo(dtype).max):
        fail("descend", "starts", f"finite in {np.dtype(dtype).name}", raw)
    starts = jnp.asarray(starts, dtype)
    if starts.ndim != 2 or starts.shape[1] != 2 or starts.shape[0] < 1:
        fail("descend", "starts", "of shape [B, 2] with B >= 1", got=f"shape {starts.shape}")
    if not isinstance(starts, jax.core.Tracer) and not np.all(np.isfinite(np.asarray(starts))):
        fail("descend", "starts", "finite", np.asarray(starts))
    _check_precision(field.world, starts, dtype)
    return starts, dtype


def member_keys(key, n):
    """One raw PRNG key per member ``[n, 2]``: ``jax.random.split(key, n)`` (or the
    ``[n, 2]`` keys given)."""
    if key is None:
        key = jax.random.key(0)
    key = jnp.asarray(key)
    if jnp.issubdtype(key.dtype, jax.dtypes.prng_key):
        key = jax.random.key_data(key)
    if key.shape == (2,):
        return jax.random.split(key, n) if n > 1 else key[None]
    if key.shape == (n, 2):
        return key
    fail("descend", "key", f"one PRNG key or one per member ([{n}, 2])", got=f"shape {key.shape}")


#: A batch run with a progress callback runs in about this many pieces, one call each,
#: none smaller than PROGRESS_PIECE_MIN members (each piece is its own work queue).
PROGRESS_PIECES = 10
PROGRESS_PIECE_MIN = 1024


def _members_of(tree, idx, n):
    """The entries ``idx`` of every leaf of ``tree`` that has one per member (a leading
    axis of ``n``); scalars stay."""
    return jax.tree_util.tree_map(
        lambda a: a[idx] if jnp.ndim(a) and jnp.shape(a)[0] == n else a, tree)


def _concat_results(parts, n):
    """One :class:`BatchResult` of the pieces ``parts`` (their first ``n`` members); kept
    paths are padded to the longest with each member's final position."""
    rows = max(p.path.shape[1] for p in parts)
    paths = [np.concatenate([np.asarray(p.path), np.repeat(np.asarray(p.path[:, -1:]),
                             rows - p.path.shape[1], axis=1)], axis=1) for p in parts]
    fields_ = [np.concatenate([np.asarray(getattr(p, f)) for p in parts])[:n]
               for f in BatchResult._fields[1:]]
    return BatchResult(np.concatenate(paths)[:n], *fields_)


def descend_batch(field, starts, params: DescentParams = DescentParams(),
                  config: DescentConfig = DescentConfig(), key=None, *,
                  slots: int = DEFAULT_SLOTS, devices=None,
                  progress: Optional[Callable[[int, int], None]] = None) -> BatchResult:
    """Descends from every start at once, in one compiled call.

    Args:
      field: a field of any kind (:data:`fields.KINDS`); its parameters may hold one value
        per member ``[B]``.
      starts: ``[B, 2]`` start positions, metres.
      params: :class:`DescentParams`, each entry a scalar or ``[B]``.
      config: :class:`DescentConfig` (static).
      key: a PRNG key (split into one per member) or ``[B, 2]`` raw keys, for escapes.
      slots: how many members step together on each device (a work queue feeds the rest
        in as members finish); results do not depend on it.
      devices: where to run: ``None`` (every device of this process, the batch split
        evenly between them), a count, a list of devices or a ``jax.sharding.Mesh``
        (:func:`navigation.planning.devices.local_devices`); results do not depend on it
        or on ``slots``, but for the reservation of :mod:`navigation.planning.devices`
        (a fused multiply-add near contact or in a grid field's interpolation).
      progress: called as ``progress(done, total)`` as members finish; the batch then runs
        in about :data:`PROGRESS_PIECES` pieces (same results).

    Returns:
      A :class:`BatchResult`: every field of :class:`DescentResult` with a leading ``[B]``.
      Member ``i`` equals ``descend(field, starts[i], params_i, config, keys[i])``, where
      ``keys = jax.random.split(key, B)``.
    """
    starts, _ = prepare(field, starts, params, config)
    slots = integer("descend_batch", "slots", slots, 1)
    devices = local_devices(devices)
    N = starts.shape[0]
    keys = member_keys(key, N)
    if progress is None or isinstance(starts, jax.core.Tracer):
        return _run_paths(starts.T, field, params, keys, config, min(int(slots), N), devices)
    size = min(N, max(PROGRESS_PIECE_MIN, -(-N // PROGRESS_PIECES)))
    parts = []
    for lo in range(0, N, size):
        idx = np.arange(lo, lo + size) % N  # the last piece wraps round: same shape
        parts.append(_run_paths(starts[idx].T, field.with_params(
            _members_of(field.params, idx, N)), _members_of(params, idx, N), keys[idx],
            config, min(int(slots), size), devices))
        progress(min(lo + size, N), N)
    return parts[0] if len(parts) == 1 else _concat_results(parts, N)


def descend(field, start, params: DescentParams = DescentParams(),
            config: DescentConfig = DescentConfig(), key=None) -> DescentResult:
    """Descends the potential of ``field`` from ``start`` (``[2]``, metres).

    Examples:
      >>> from potnav import fields, navigation
      >>> r = navigation.descend(fields.Field("u_trap"), [1.5, 5.0])
      >>> navigation.Status(int(r.status)).name
      'LOCAL_MINIMUM'
    """
    start = jnp.asarray(start)
    if start.shape != (2,):
        fail("descend", "start", "of shape [2]", got=f"shape {start.shape}")
    keys = member_keys(key, 1)
    starts, _ = prepare(field, start[None], params, config)
    out = _run_paths(starts.T, field, params, keys, config)
    return DescentResult(*(f[0] for f in out))
