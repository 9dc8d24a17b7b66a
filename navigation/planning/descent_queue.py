"""The work queue: slots that step together and are refilled with the next members as theirs
finish, on one device or sharded over many, and the runs that keep every member's path."""

from __future__ import annotations

import contextlib
import functools
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from potnav.fields.buckets import MEMBERS_MIN, bucket
from potnav.fields.memory import check_memory
from potnav.navigation.planning.descent_step import (
    Batch,
    Out,
    State,
    broadcast_params,
    evaluate,
    planar_norm,
    step,
)
from potnav.navigation.planning.descent_types import (
    EMPTY,
    REFILL_EVERY,
    RUNNING,
    BatchResult,
    Status,
)
from potnav.navigation.planning.devices import AXIS, mesh

__all__ = [
    "Packed",
    "pack",
    "unpack",
    "FLOAT_ROWS",
    "INT_ROWS",
    "fresh",
    "record",
    "hand_in",
    "refill",
    "run_queue",
    "cut_off",
    "CUT_CHUNK",
    "run_members",
    "run_paths",
    "TAIL_QUEUE",
    "TAIL_SHRINK",
    "PATH_FIRST_BYTES",
    "PATH_FIRST_ROWS",
    "PATH_ROWS_MIN",
]


#: The per-slot numbers that a step changes, packed into one float and one integer array
#: ``[rows, C]`` for the loop's carry (:class:`Packed`): the names and rows of each.
FLOAT_ROWS = (
    ("q", 2), ("u", 1), ("g", 2), ("c", 1), ("v", 2), ("prev", 2), ("anchor", 2),
    ("travel1", 1), ("travel2", 1), ("length", 1), ("min_c", 1),
)  # fmt: skip
INT_ROWS = ("mid", "k", "bpos", "n_rev", "status", "n_steps", "period", "walk", "n_esc")


class Packed(NamedTuple):
    """A :class:`State` as the queue's loop carries it: what a step changes in two arrays,
    ``floats`` ``[15, C]`` (:data:`FLOAT_ROWS`) and ``ints`` ``[9, C]`` (:data:`INT_ROWS`),
    so that the loop carries two arrays where it carried twenty (the escapes and the
    members' constant numbers as they are). The step itself reads and writes the named
    views (:func:`unpack`, :func:`pack`): the same arithmetic, the same bits. Measured on
    `cluttered` (16,384 starts, 1,024 slots), it is 2-3% faster, and the step's body has as
    many fusions (XLA:CPU computes each row in a fusion of its own and copies it in)."""

    floats: Any
    ints: Any
    esc: Any
    fp: Any
    dp: Any
    d_ref: Any


def pack(s: State) -> Packed:
    rows = [getattr(s, n).reshape(k, -1) for n, k in FLOAT_ROWS]
    return Packed(
        jnp.concatenate(rows),
        jnp.stack([getattr(s, n) for n in INT_ROWS]),
        s.esc,
        s.fp,
        s.dp,
        s.d_ref,
    )


def unpack(p: Packed) -> State:
    views, i = {}, 0
    for n, k in FLOAT_ROWS:
        views[n] = p.floats[i] if k == 1 else p.floats[i : i + k]
        i += k
    views.update({n: p.ints[j] for j, n in enumerate(INT_ROWS)})
    return State(**views, esc=p.esc, fp=p.fp, dp=p.dp, d_ref=p.d_ref)


def fresh(ids, b: Batch, E: int) -> State:
    """The initial state of members ``ids`` ([C], -1 for an empty slot)."""
    N, C, dtype = b.q0.shape[1], ids.shape[0], b.q0.dtype
    i = jnp.clip(ids, 0, N - 1)
    q = b.q0[:, i]
    zeros = jnp.zeros((C,), dtype)
    izeros = jnp.zeros((C,), jnp.int32)
    return State(
        mid=ids,
        k=izeros,
        q=q,
        u=b.u0[i],
        g=b.g0[:, i],
        c=b.c0[i],
        v=jnp.zeros((2, C), dtype),
        prev=jnp.zeros((2, C), dtype),
        bpos=izeros,
        anchor=q,
        travel1=zeros,
        travel2=zeros,
        n_rev=izeros,
        status=jnp.where(ids >= 0, b.status0[i], EMPTY),
        n_steps=izeros,
        length=zeros,
        min_c=b.c0[i],
        period=izeros,
        walk=izeros,
        n_esc=izeros,
        esc=jnp.zeros((E, 2, C), dtype),
        fp=jax.tree_util.tree_map(lambda a: a[i], b.field.params),
        dp=jax.tree_util.tree_map(lambda a: a[i], b.dp),
        d_ref=b.d_ref[i],
    )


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
        q=put(out.q, s.q),
        u=put(out.u, s.u),
        gnorm=put(out.gnorm, planar_norm(s.g[0], s.g[1])),
        status=put(out.status, s.status),
        n_steps=put(out.n_steps, s.n_steps),
        length=put(out.length, s.length),
        min_c=put(out.min_c, s.min_c),
        period=put(out.period, s.period),
        n_esc=put(out.n_esc, s.n_esc),
        esc=put(out.esc, s.esc),
    )
    return out, done


def refill(s: State, free, nxt, b: Batch):
    """The ``free`` slots take the next waiting members, in order: ``(state, next)``."""
    N = b.q0.shape[1]
    rank = jnp.cumsum(free, dtype=jnp.int32) - 1
    ids = jnp.where(free, jnp.where(nxt + rank < N, nxt + rank, -1), s.mid).astype(jnp.int32)
    nxt = jnp.minimum(nxt + jnp.sum(free, dtype=jnp.int32), N).astype(jnp.int32)
    new = fresh(ids, b, s.esc.shape[0])
    s = jax.tree_util.tree_map(
        lambda a, c: jnp.where(free.reshape((1,) * (a.ndim - 1) + (-1,)), c, a), s, new
    )
    return s, nxt


#: A queue of at least TAIL_QUEUE times as many members as slots finishes its tail in a
#: queue TAIL_SHRINK times narrower (a second compiled loop: worth it only for long queues).
TAIL_QUEUE = 16
TAIL_SHRINK = 4


#: Starts judged cut off or not at once (a grid field tests 16 segments for each).
CUT_CHUNK = 4096


def cut_off(field, q0, chunk: int | None = None):
    """``field.cut_off_xy`` of the starts ``q0`` ``[2, N]`` (None for a field that never
    says), ``chunk`` (default :data:`CUT_CHUNK`) starts at a time: a grid field may test
    16 segments for a start. (A loop over chunks, not a vmap: the field's own gathering
    of the starts that need the tests would run every branch under vmap.)"""
    N = q0.shape[1]
    chunk = CUT_CHUNK if chunk is None else chunk
    if N <= chunk or field.cut_off_xy(q0[0, :1], q0[1, :1]) is None:
        return field.cut_off_xy(q0[0], q0[1])
    k = -(-N // chunk)
    padded = jnp.concatenate([q0, jnp.broadcast_to(q0[:, :1], (2, k * chunk - N))], axis=1)
    chunks = jnp.transpose(padded.reshape(2, k, chunk), (1, 0, 2))
    return jax.lax.map(lambda c: field.cut_off_xy(c[0], c[1]), chunks).reshape(-1)[:N]


def run_queue(q0, field, dparams, keys, config, slots=None, rows=None):
    """The batched descent of ``N`` members, ``q0`` ``[2, N]``, on ``field`` (any kind of
    the field protocol); its params and ``dparams`` broadcast to ``[N]``; ``keys``
    ``[N, 2]``; ``config`` a :class:`DescentConfig`, of which only the
    :class:`DescentShape` is static (:meth:`DescentConfig.split`). Kept paths have
    ``rows`` rows (default ``max_steps + 1``): a member's positions beyond them are
    dropped (see :func:`run_paths`).

    A work queue: ``slots`` members (all of them by default) step together (:func:`step`);
    a slot whose member finishes hands in its results (:func:`hand_in`) and takes the next
    waiting start (:func:`refill`), so the work done is the steps the members actually
    take, not N times the slowest. Every member runs on its own clock (step count, random
    stream), so its result does not depend on the slot, the batch or its neighbours.

    Everything a step does is O(slots): the window statistics are running sums over
    consecutive windows of ``W`` descent steps (judged when a window closes), not rings of
    the last W steps, which would cost W times as much memory traffic per step.
    """
    shape, limits = config.split()
    R = (config.max_steps + 1 if rows is None else rows) if shape.record_path else 1
    return _queue(q0, field, dparams, keys, limits, None, shape, slots, R)


@functools.partial(jax.jit, static_argnames=("shape", "slots", "rows"))
def _queue(q0, field, dparams, keys, limits, live, shape, slots, rows):
    """:func:`run_queue` with the config split: ``limits`` traced, ``shape``, ``slots`` and
    ``rows`` (the kept paths' rows, 1 without paths) static; ``live`` ``[N]`` (or
    ``None``: all) marks the members that run, the others being padding that never takes
    a slot's steps (its results are whatever, and dropped)."""
    N = q0.shape[1]
    C = N if slots is None else max(1, min(int(slots), N))
    dtype = q0.dtype
    R = rows
    field = field.with_params(broadcast_params(field.params, N, dtype))
    world = field.world
    dp_all = broadcast_params(dparams, N, dtype)
    # Every start is evaluated once, up front, in one batch.
    u_all, g_all, c_all = evaluate(q0, field)
    dist0 = planar_norm(q0[0] - world.goal[0], q0[1] - world.goal[1])
    status_all = jnp.where(dist0 <= dp_all.goal_tolerance, Status.REACHED, RUNNING)
    cut = cut_off(field, q0)
    if cut is not None:  # a start the field knows to be cut off from the goal is not run
        status_all = jnp.where(cut & (status_all == RUNNING), Status.CUT_OFF, status_all)
    status_all = jnp.where(c_all <= 0, Status.COLLISION, status_all)
    if live is not None:  # padding is finished before it starts: its slot is refilled
        status_all = jnp.where(live, status_all, Status.MAX_STEPS)
    status_all = status_all.astype(jnp.int32)
    b = Batch(
        field=field,
        shape=shape,
        limits=limits,
        dp=dp_all,
        keys=keys,
        d_ref=jnp.maximum(dist0, dp_all.goal_tolerance),
        q0=q0,
        u0=u_all,
        g0=g_all,
        c0=c_all,
        status0=status_all,
    )
    E = max(shape.escapes, 1)
    out = Out(
        q=q0,
        u=u_all,
        gnorm=planar_norm(g_all[0], g_all[1]),
        status=status_all,
        n_steps=jnp.zeros((N,), jnp.int32),
        length=jnp.zeros((N,), dtype),
        min_c=c_all,
        period=jnp.zeros((N,), jnp.int32),
        n_esc=jnp.zeros((N,), jnp.int32),
        esc=jnp.zeros((E, 2, N), dtype),
        path=jnp.broadcast_to(q0, (R, 2, N)),
    )
    state = fresh(jnp.arange(C, dtype=jnp.int32), b, E)

    def inner(_, carry):
        p, out = carry
        s = unpack(p)
        before = s.n_steps
        s = step(s, b)
        if shape.record_path:
            out = record(s, out, before)
        return pack(s), out

    def body(carry):
        p, out, nxt = carry
        # A few steps between refills: a member that finishes waits (frozen) for at most
        # REFILL_EVERY - 1 steps, and the refill's cost is shared by them all.
        p, out = jax.lax.fori_loop(0, REFILL_EVERY, inner, (p, out))
        s = unpack(p)
        out, done = hand_in(s, out)
        s, nxt = refill(s, done | (s.mid < 0), nxt, b)
        return pack(s), out, nxt

    # The queue's tail: in a long queue, once every member has a slot and at most a
    # quarter of the slots are busy, the busy ones move into a queue a quarter the size, so
    # that the last stragglers do not cost the full width (its own loop: static shapes).
    carry = (pack(state), out, jnp.asarray(C, jnp.int32))
    mid = lambda p: p.ints[0]  # noqa: E731  (INT_ROWS[0])
    tail = C // TAIL_SHRINK if N >= TAIL_QUEUE * C and C // TAIL_SHRINK >= 1 else 0
    if tail:
        carry = jax.lax.while_loop(
            lambda c: (c[2] < N) | (jnp.sum(mid(c[0]) >= 0, dtype=jnp.int32) > tail), body, carry
        )
        order = jnp.argsort(mid(carry[0]) < 0, stable=True)[:tail]  # busy slots first
        carry = (jax.tree_util.tree_map(lambda a: a[..., order], carry[0]),) + carry[1:]
    _, out, _ = jax.lax.while_loop(lambda c: jnp.any(mid(c[0]) >= 0), body, carry)
    path = out.path
    if shape.record_path:
        row = jnp.arange(R)[:, None, None]
        path = jnp.where(row > out.n_steps[None, None, :], out.q[None], path)
    else:
        path = out.q[None]
    return BatchResult(
        path=jnp.transpose(path, (2, 0, 1)),
        n_steps=out.n_steps,
        status=out.status,
        path_length=out.length,
        min_clearance=out.min_c,
        final_gradient_norm=out.gnorm,
        final_position=out.q.T,
        final_potential=out.u,
        oscillation_period=out.period,
        n_escapes=out.n_esc,
        escape_points=jnp.transpose(out.esc, (2, 0, 1)),
    )


@functools.lru_cache(maxsize=64)
def _sharded_queue(devices: tuple, shape, slots, rows):
    """:func:`run_queue` over ``devices``, each running its own block of members (one
    compiled function per devices, shape, slots and rows)."""
    m = jax.sharding.PartitionSpec(AXIS)
    whole = jax.sharding.PartitionSpec()

    def local(starts, field, fparams, dparams, keys, limits, live):
        return _queue(
            starts.T,
            field.with_params(fparams),
            dparams,
            keys,
            limits,
            live,
            shape,
            slots,
            rows,
        )

    return jax.jit(
        jax.shard_map(
            local,
            mesh=mesh(devices),
            in_specs=(m, whole, m, m, m, whole, m),
            out_specs=m,
            check_vma=False,
        )
    )


def _gather_members(p, idx, n, dtype):
    """The params ``p`` (each leaf a scalar or one per member ``[n]``) broadcast to ``[n]``
    and gathered at ``idx``, on the host."""
    return type(p)(*(np.broadcast_to(np.asarray(v, dtype), (n,))[idx] for v in p))


def run_members(q0, field, dparams, keys, config, slots=None, rows=None, devices=None):
    """:func:`run_queue` on ``devices`` (a tuple; default: the default device alone), at a
    canonical size: the ``N`` members ``q0`` ``[2, N]`` are padded to a bucket
    (:func:`fields.buckets.bucket`, at least :data:`fields.buckets.MEMBERS_MIN` unless
    there is one member; on more than one device, a bucket per device), and so are the kept paths' rows, so that nearby
    batch sizes and step counts share one program. Padding members never run (they are
    marked finished); the results are cut back to ``N`` members and ``rows`` rows. On more
    than one device, each runs its block as its own queue. Every member runs on its own
    clock, so the results are the same, bit for bit, whatever the padding and devices."""
    shape, limits = config.split()
    R = (config.max_steps + 1 if rows is None else rows) if shape.record_path else 1
    if isinstance(q0, jax.core.Tracer):
        return _queue(q0, field, dparams, keys, limits, None, shape, slots, R)
    N, dtype = q0.shape[1], q0.dtype
    D = len(devices) if devices else 1
    per = -(-N // D)
    # One member alone (a single descent) stays one wide: XLA compiles a one-wide queue in
    # about 60% of the time a 32-wide one takes, and single descents are common.
    n = (1 if per == 1 else bucket(per, MEMBERS_MIN)) * D
    idx = np.arange(n) % N
    live = np.arange(n) < N
    q = np.asarray(q0)[:, idx]
    fparams = _gather_members(field.params, idx, N, dtype)
    dp = _gather_members(dparams, idx, N, dtype)
    k = np.asarray(keys)[idx]
    Rb = bucket(R, PATH_ROWS_MIN) if shape.record_path else 1
    if D == 1:
        with jax.default_device(devices[0]) if devices else contextlib.nullcontext():
            r = _queue(q, field.with_params(fparams), dp, k, limits, live, shape, slots, Rb)
    else:
        local_slots = min(int(slots), n // D) if slots is not None else None
        r = _sharded_queue(tuple(devices), shape, local_slots, Rb)(
            q.T, field, fparams, dp, k, limits, live
        )
    r = BatchResult(*(np.asarray(a)[:N] for a in r))
    return r._replace(path=r.path[:, :R]) if Rb != R else r


#: The fewest rows kept paths are given (their bucket's least): every descent of fewer
#: steps shares one program.
PATH_ROWS_MIN = 1024
#: Bytes of kept paths allocated at the first try; longer paths are run again with room
#: for them (see :func:`run_paths`), so memory follows the steps taken, not ``max_steps``.
PATH_FIRST_BYTES = 256 << 20
#: The most rows a kept path gets at the first try.
PATH_FIRST_ROWS = 1 << 16


def run_paths(q0, field, dparams, keys, config, slots=None, devices=None):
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
        check_memory(
            3 * bucket(rows, PATH_ROWS_MIN) * row_bytes,
            f"descend: the kept paths of {N} descent(s) of up to {rows - 1} steps "
            f"(max_steps = {T}; record_path=False keeps none)",
        )
        return run_members(q0, field, dparams, keys, config, slots, rows, devices)

    if isinstance(q0, jax.core.Tracer):
        return run(T + 1)
    rows = min(T + 1, max(PATH_ROWS_MIN, min(PATH_FIRST_ROWS, PATH_FIRST_BYTES // row_bytes)))
    r = run(rows)
    longest = int(np.max(r.n_steps))
    if rows == T + 1 or longest < rows:
        return r
    return run(min(T + 1, 1 << int(longest).bit_length()))


#: The coarsest spacing of representable positions a descent accepts, metres: float32
