"""One step of every slot of the work queue: the proposal of each method, the safeguard, the
segment test, the oscillation window and the labels (pure JAX, inside the queue's loop)."""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from potnav.fields.forms import safe_norm
from potnav.fields.near import refine
from potnav.navigation.planning.descent_types import (
    DIVERGENCE_FACTOR,
    RUNNING,
    Status,
)

__all__ = [
    "State",
    "Out",
    "Batch",
    "planar_norm",
    "broadcast_params",
    "evaluate",
    "propose",
    "walk_noise",
    "safeguard",
    "segment_clearances",
    "Window",
    "window",
    "judge",
    "step",
    "SEGMENT_SHARES",
    "SEGMENT_GATHER_MIN",
]


def planar_norm(x, y):
    """``|(x, y)|`` with a gradient at 0 (:func:`fields.forms.safe_norm`)."""
    return safe_norm(x, y, jnp)


class State(NamedTuple):
    """The work queue's slots ``[C]`` (positions ``[2, C]``): each slot's member and
    everything its next step reads."""

    mid: Any  # [C] the member each slot runs (-1: empty)
    k: Any  # [C] steps the slot's member has taken (its own clock)
    q: Any  # [2, B]
    u: Any  # [B]
    g: Any  # [2, B]
    c: Any  # [B]
    v: Any  # [2, B] momentum velocity
    prev: Any  # [2, B] last step
    bpos: Any  # [B] descent steps in the current window
    anchor: Any  # [2, B] where the current window began
    travel1: Any  # [B] distance travelled in the window's first half
    travel2: Any  # [B] ... and in its second half
    n_rev: Any  # [B] steps in the window that reversed their predecessor
    status: Any  # [B]
    n_steps: Any  # [B]
    length: Any  # [B]
    min_c: Any  # [B]
    period: Any  # [B]
    walk: Any  # [B] random-walk steps left
    n_esc: Any  # [B]
    esc: Any  # [E, 2, B]
    fp: Any  # the field's params of each slot's member, each [B]
    dp: Any  # DescentParams of each slot's member, each [B]
    d_ref: Any  # [B] the member's divergence reference distance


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

    field: Any  # the field (any kind of the protocol), its params each [N]
    shape: Any  # DescentShape (static)
    limits: Any  # DescentLimits (traced int32 scalars)
    dp: Any  # DescentParams, each [N]
    keys: Any  # [N, 2]
    d_ref: Any  # [N] the distance beyond DIVERGENCE_FACTOR times which a member diverged
    q0: Any  # [2, N]
    u0: Any  # [N]
    g0: Any  # [2, N]
    c0: Any  # [N]
    status0: Any  # [N]


def broadcast_params(p, n, dtype):
    return type(p)(*(jnp.broadcast_to(jnp.asarray(v, dtype), (n,)) for v in p))


def evaluate(q, field):
    """The potential ``[C]``, gradient ``[2, C]`` and clearance ``[C]`` at ``q`` ``[2, C]``."""
    u, gx, gy, c = field.evaluate_xy(q[0], q[1])
    return u, jnp.stack([gx, gy]), c


def propose(s: State, field, dp, config, max_backtracks):
    """The descent step ``dq`` ``[2, C]`` of each slot by ``config.method`` (a
    :class:`DescentShape`), before any safeguard, and the new momentum velocity; an Armijo
    search halves at most ``max_backtracks`` times."""
    gnorm = planar_norm(s.g[0], s.g[1])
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
        alpha = jnp.minimum(
            alpha, dp.safety * jnp.maximum(s.c, 0.0) / jnp.where(gnorm > 0, gnorm, 1.0)
        )
    g2 = gnorm * gnorm

    def trial(carry):
        j, alpha, pending = carry
        qt = s.q - alpha * s.g
        ut = field.value_xy(qt[0], qt[1], "total")
        ok = ut <= s.u - dp.armijo_c * alpha * g2
        pending = pending & ~ok
        return j + 1, jnp.where(pending, alpha * dp.armijo_shrink, alpha), pending

    _, alpha, _ = jax.lax.while_loop(
        lambda c: (c[0] < max_backtracks) & jnp.any(c[2]),
        trial,
        (jnp.asarray(0), alpha, s.status == RUNNING),
    )
    return -alpha * s.g, s.v


def walk_noise(keys, k, dtype):
    """A random-walk step's direction ``[2, C]``: each member's own stream at its step
    ``k``, so that it does not depend on the slot or the batch."""
    return jax.vmap(lambda key, k: jax.random.normal(jax.random.fold_in(key, k), (2,), dtype))(
        keys, k
    ).T


def safeguard(dq, v, s: State, dp, walking, config):
    """Caps each step at ``safety`` times the clearance (every step with
    ``config.safeguard``; random-walk steps always): ``(dq, v, step length)``."""
    step = planar_norm(dq[0], dq[1])
    if config.safeguard or config.escapes:
        cap = dp.safety * jnp.maximum(s.c, 0.0)
        capped = (step > cap) & (True if config.safeguard else walking)
        scale = jnp.where(capped, cap / jnp.where(step > 0, step, 1.0), 1.0)
        dq = dq * scale
        step = step * scale
        v = jnp.where(capped, dq, v) if config.method == "momentum" else v
    return dq, v, step


#: The exact segment test runs on the slots that need it, gathered, while they are at most
#: one in SEGMENT_SHARES of the slots (about one in seven need it on `cluttered`); beyond
#: that on every slot. Queues of fewer than SEGMENT_GATHER_MIN slots (whose compilation
#: would cost more than the gathering saves) test every slot in place.
SEGMENT_SHARES = (4,)
SEGMENT_GATHER_MIN = 512


def segment_clearances(s: State, q1, c1, length, check, field):
    """The exact clearance ``[C]`` of each step's segment (of ``length``) where ``check``
    and the endpoints do not settle it, else inf: what the step adds to the path's least
    clearance.

    The segment is safe where the free disks around both ends cover it, and then its
    clearance is at least (c0 + c1 - length) / 2 (the clearance is 1-Lipschitz). The exact
    segment test runs only where some disk is too small, or where that bound could lower
    the member's least clearance so far: min_clearance is the path's exact clearance,
    segments included. The endpoints' own clearances (``s.c``, ``c1``) enter the least
    clearance directly, so only the distance from the segment to the obstacles is computed
    (the field's ``segment_clearance``: for a world's field,
    :func:`fields.distance.segment_obstacle_distance`). The slots that need it (about one
    in seven on `cluttered`, nearly every step) are gathered and tested alone when they are
    few, all slots are tested when many are, none when none (:func:`fields.near.refine`).
    """
    near = jnp.minimum(s.min_c, c1)
    uncertain = check & ((length >= s.c + c1) | (0.5 * (s.c + c1 - length) < near))
    inf = jnp.full(c1.shape, jnp.inf, c1.dtype)

    def exact(ax, ay, bx, by):
        return field.segment_clearance(ax, ay, bx, by)

    return refine(
        uncertain,
        inf,
        exact,
        s.q[0],
        s.q[1],
        q1[0],
        q1[1],
        shares=SEGMENT_SHARES,
        gather_min=SEGMENT_GATHER_MIN,
    )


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


def window(s: State, dq, length, q1, dp, walking, W):
    """Adds a step of ``length`` to the window of ``W`` descent steps from ``s.anchor``; judged when it
    closes: back and forth (at least one reversal in four steps, the net displacement under
    a quarter of the distance travelled) with a swing that is not dying out is an
    oscillation, its period the steps per two reversals."""
    dot = dq[0] * s.prev[0] + dq[1] * s.prev[1]
    rev = dot < -0.5 * length * planar_norm(s.prev[0], s.prev[1])
    first_half = s.bpos < W // 2
    travel1 = s.travel1 + jnp.where(first_half, length, 0.0)
    travel2 = s.travel2 + jnp.where(first_half, 0.0, length)
    n_rev = s.n_rev + rev
    bpos = s.bpos + 1
    closes = (bpos >= W) & ~walking
    travel = travel1 + travel2
    net = planar_norm(q1[0] - s.anchor[0], q1[1] - s.anchor[1])
    oscillating = (
        closes
        & (4 * n_rev >= W)
        & (net <= 0.25 * travel)
        & (travel > dp.stall_tolerance)
        & (travel2 >= 0.45 * travel1)
    )
    period = jnp.round(2.0 * W / jnp.maximum(n_rev, 1)).astype(jnp.int32)
    return Window(bpos, travel1, travel2, n_rev, closes, travel, oscillating, period)


def judge(diverged, collided, reached, stuck, oscillating, last_step):
    """The status cascade: the first that holds of diverged, collided, reached, stuck (a
    local minimum), oscillating, else still running; at the last step, ``MAX_STEPS``."""
    new_status = jnp.select(
        [diverged, collided, reached, stuck, oscillating],
        [
            Status.DIVERGED,
            Status.COLLISION,
            Status.REACHED,
            Status.LOCAL_MINIMUM,
            Status.OSCILLATION,
        ],
        RUNNING,
    )
    return jnp.where(last_step & (new_status == RUNNING), Status.MAX_STEPS, new_status)


def step(s: State, b: Batch) -> State:
    """One step of every slot: propose, safeguard, move, evaluate, test the segment, update
    the window, judge, escape, and keep the move (or not)."""
    config, limits = b.shape, b.limits
    N, dtype = b.q0.shape[1], s.q.dtype
    W, T, E = limits.window, limits.max_steps, s.esc.shape[0]
    # The members' numbers were gathered into their slots when they took them (fresh).
    field = b.field.with_params(s.fp)
    world = field.world
    dp, d_ref = s.dp, s.d_ref
    active = s.status == RUNNING
    dq, v = propose(s, field, dp, config, limits.max_backtracks)
    walking = s.walk > 0
    if config.escapes:
        i = jnp.clip(s.mid, 0, N - 1)
        dq = jnp.where(walking, dp.walk_step * walk_noise(b.keys[i], s.k, dtype), dq)
    dq, v, step_ = safeguard(dq, v, s, dp, walking, config)
    q1 = s.q + dq
    # The move that the coordinates' precision realised: a step too small for it is
    # lost, and counts as no motion (a stall), not as the step that was asked for.
    dq = q1 - s.q
    step_ = planar_norm(dq[0], dq[1])
    u1, g1, c1 = jax.lax.optimization_barrier(evaluate(q1, field))
    gx0, gy0 = world.goal[0], world.goal[1]
    dist1 = planar_norm(q1[0] - gx0, q1[1] - gy0)
    finite = jnp.isfinite(u1) & jnp.all(jnp.isfinite(q1), 0) & jnp.all(jnp.isfinite(g1), 0)
    diverged = ~finite | (dist1 > DIVERGENCE_FACTOR * d_ref)
    seg_c = segment_clearances(s, q1, c1, step_, active & ~diverged, field)
    collided = (c1 <= 0) | (seg_c <= 0)
    reached = dist1 <= dp.goal_tolerance
    # A refused step is not taken: the robot stays where it was, so nothing is judged of
    # where the step would have ended (REACHED means final_position is within the goal's
    # tolerance; a collision is of a step taken); a stall or a window is judged as ever.
    refused = None
    if config.escapes:
        # A random-walk step that would end within a tenth of a walk step of an obstacle
        # (and nearer than it started) is refused: the walk explores free space instead
        # of creeping, step by shrinking step, onto a wall.
        refused = walking & (c1 < 0.1 * dp.walk_step) & (c1 < s.c)
    if config.safeguard:
        # A capped step cannot reach a wall, but its end is rounded to the coordinates'
        # precision: one that rounding carried onto a wall (the robot creeping on steps
        # of an ulp) is refused, so that no collision is possible.
        refused = collided if refused is None else refused | collided
    if refused is not None:
        refused = refused & active & ~diverged
        collided, reached = collided & ~refused, reached & ~refused
    w = window(s, dq, step_, q1, dp, walking, W)
    gnorm1 = planar_norm(g1[0], g1[1])
    stuck = (
        (gnorm1 <= dp.gradient_tolerance) | (w.closes & (w.travel <= dp.stall_tolerance))
    ) & ~walking
    last_step = s.k + 1 >= T
    new_status = judge(diverged, collided, reached, stuck, w.oscillating, last_step)
    # An escape replaces a local minimum while escapes remain.
    escape = active & (new_status == Status.LOCAL_MINIMUM) & (s.n_esc < config.escapes) & ~last_step
    new_status = jnp.where(escape, RUNNING, new_status)
    moved = active & ~diverged
    if refused is not None:
        moved = moved & ~refused
        step_ = jnp.where(refused, 0.0, step_)
        seg_c = jnp.where(refused, jnp.inf, seg_c)
    keep = lambda new, old: jnp.where(moved, new, old)  # noqa: E731
    q = keep(q1, s.q)
    # A new window opens when one closes, while walking, and after an escape.
    restart = w.closes | walking | escape
    esc = s.esc
    if config.escapes:
        esc = jax.vmap(
            lambda e, n, qq, do: jnp.where(do, e.at[n % E].set(qq), e),
            in_axes=(2, 0, 1, 0),
            out_axes=2,
        )(s.esc, s.n_esc, q, escape)
    walk = jnp.where(
        escape, limits.walk_steps * (2**s.n_esc), jnp.maximum(s.walk - (active & walking), 0)
    )
    return State(
        mid=s.mid,
        k=s.k + active,
        q=q,
        u=keep(u1, s.u),
        g=keep(g1, s.g),
        c=keep(c1, s.c),
        v=keep(v, s.v),
        prev=keep(dq, s.prev),
        bpos=jnp.where(restart, 0, w.bpos),
        anchor=jnp.where(restart, q, s.anchor),
        travel1=jnp.where(restart, 0.0, w.travel1),
        travel2=jnp.where(restart, 0.0, w.travel2),
        n_rev=jnp.where(restart, 0, w.n_rev),
        status=jnp.where(active, new_status, s.status).astype(jnp.int32),
        n_steps=s.n_steps + moved,
        length=s.length + jnp.where(moved, step_, 0.0),
        min_c=jnp.where(moved, jnp.minimum(s.min_c, jnp.minimum(c1, seg_c)), s.min_c),
        period=jnp.where(active & (new_status == Status.OSCILLATION), w.period, s.period),
        walk=walk,
        n_esc=s.n_esc + escape,
        esc=esc,
        fp=s.fp,
        dp=s.dp,
        d_ref=s.d_ref,
    )
