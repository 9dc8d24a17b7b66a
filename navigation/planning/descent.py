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
the disk of that radius is free, so the robot can never touch an obstacle (a step whose end
the coordinates' rounding carries onto a wall is refused: the robot stays, and a robot
pressed there stalls, ``LOCAL_MINIMUM``).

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
closes after ``window`` descent steps and is judged then. A start is judged before the
first step: ``COLLISION`` where the robot does not fit, ``REACHED`` within the tolerance,
``CUT_OFF`` where the field has no way from it to the goal (a grid field's start in a
region its grid does not join to the goal: :meth:`fields.GridField.cut_off_xy`; at the
grid's resolution, so a passage narrower than it resolves is closed to it, as to its
descents). A refused step (below) is not taken, and nothing is judged of where it would
have ended (neither ``REACHED`` nor ``COLLISION``): ``REACHED`` always means
``final_position`` is within ``goal_tolerance``.

Escapes (``DescentConfig.escapes``): Barraquand and Latombe's randomised potential planner.
At a local minimum the robot makes a random walk (Gaussian steps of ``walk_step`` metres,
always capped by the clearance), ``walk_steps`` long and twice as long at each further
escape, then descends again. A walk step that would end within a tenth of ``walk_step``
of an obstacle, nearer than it started, is refused (the robot stays). Random numbers come
from the JAX key only.
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

from potnav.fields.buckets import MEMBERS_MIN, bucket
from potnav.fields.protocol import is_field
from potnav.navigation.planning.descent_queue import run_paths
from potnav.navigation.planning.descent_types import (
    DEFAULT_SLOTS,
    METHODS,
    BatchResult,
    DescentConfig,
    DescentParams,
    DescentResult,
    Status,
)
from potnav.navigation.planning.devices import local_devices
from potnav.worlds.checks import ParameterError, fail, integer

__all__ = [
    "Status",
    "DescentParams",
    "DescentConfig",
    "DescentResult",
    "BatchResult",
    "descend",
    "descend_batch",
    "prepare",
    "member_keys",
    "DEFAULT_KEY",
    "METHODS",
    "DEFAULT_SLOTS",
    "POSITION_RESOLUTION",
    "PROGRESS_PIECES",
    "PROGRESS_PIECE_MIN",
]


POSITION_RESOLUTION = 1.0e-4


def _check_precision(world, starts, dtype):
    """Refuses a world whose coordinates ``dtype`` cannot resolve to
    :data:`POSITION_RESOLUTION`: a step smaller than the spacing of the numbers near a
    position is lost to rounding (the descent would stall where it is only unrepresentable;
    it is then labelled a stall, but a world this coarse is refused up front)."""
    if any(isinstance(a, jax.core.Tracer) for a in (world.bounds, world.goal, starts)):
        return
    scale = float(
        max(
            np.max(np.abs(np.asarray(world.bounds, float))),
            np.max(np.abs(np.asarray(world.goal, float))),
            np.max(np.abs(np.asarray(starts, float))),
        )
    )
    spacing = float(np.spacing(np.asarray(scale, dtype)))
    if spacing > POSITION_RESOLUTION:
        raise ParameterError(
            f"descend: the coordinates reach {scale:g} m, where {np.dtype(dtype).name} numbers "
            f"are {spacing:.3g} m apart, coarser than the {POSITION_RESOLUTION:g} m a descent "
            "needs (small steps would be lost to rounding); move the world nearer the origin "
            "or use float64 (jax.config.update('jax_enable_x64', True))"
        )


def prepare(field, starts, params, config):
    """Checks a descent's inputs; returns the starts as a ``[B, 2]`` array of the field's
    dtype (a NumPy array unless traced), and the dtype."""
    if not is_field(field):
        raise TypeError(
            "field must be a field of fields.KINDS (fields.Field, "
            f"fields.navigation_function, fields.harmonic, ...), got {type(field).__name__}"
        )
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
    host = raw is not None and raw.dtype.kind in "fiub"  # on the host: nothing compiles
    starts = np.asarray(raw, dtype) if host else jnp.asarray(starts, dtype)
    if starts.ndim != 2 or starts.shape[1] != 2 or starts.shape[0] < 1:
        fail("descend", "starts", "of shape [B, 2] with B >= 1", got=f"shape {starts.shape}")
    if not isinstance(starts, jax.core.Tracer) and not np.all(np.isfinite(np.asarray(starts))):
        fail("descend", "starts", "finite", np.asarray(starts))
    _check_precision(field.world, starts, dtype)
    return starts, dtype


#: The data of ``jax.random.key(0)`` (threefry, JAX's default), the key of a descent given
#: none: built on the host, so that a single descent compiles no key program.
DEFAULT_KEY = np.zeros(2, np.uint32)


def member_keys(key, n):
    """One raw PRNG key per member ``[n, 2]``: ``jax.random.split(key, n)`` (or the
    ``[n, 2]`` keys given)."""
    if key is None:
        key = DEFAULT_KEY
    elif not isinstance(key, np.ndarray):
        key = jnp.asarray(key)
        if jnp.issubdtype(key.dtype, jax.dtypes.prng_key):
            key = jax.random.key_data(key)
    if key.shape == (2,):
        if n == 1:
            return np.asarray(key)[None]
        if jax.config.jax_threefry_partitionable and not isinstance(key, jax.core.Tracer):
            # Each split key depends on its index alone: split to a bucket (one program
            # for nearby sizes) and keep the first n.
            return np.asarray(jax.random.split(key, bucket(n, MEMBERS_MIN)))[:n]
        return jax.random.split(key, n)
    if key.shape == (n, 2):
        return key
    fail("descend", "key", f"one PRNG key or one per member ([{n}, 2])", got=f"shape {key.shape}")


#: A batch run with a progress callback runs in about this many pieces, one call each,
#: none smaller than PROGRESS_PIECE_MIN members (each piece is its own work queue).
PROGRESS_PIECES = 10
PROGRESS_PIECE_MIN = 1024


def _on_device(result):
    """The result's NumPy arrays as JAX arrays (transfers: nothing compiles); traced ones
    as they are."""
    return type(result)(
        *(f if isinstance(f, jax.core.Tracer) else jax.device_put(np.asarray(f)) for f in result)
    )


def _members_of(tree, idx, n):
    """The entries ``idx`` of every leaf of ``tree`` that has one per member (a leading
    axis of ``n``); scalars stay."""
    return jax.tree_util.tree_map(
        lambda a: a[idx] if jnp.ndim(a) and jnp.shape(a)[0] == n else a, tree
    )


def _concat_results(parts, n):
    """One :class:`BatchResult` of the pieces ``parts`` (their first ``n`` members); kept
    paths are padded to the longest with each member's final position."""
    rows = max(p.path.shape[1] for p in parts)
    paths = [
        np.concatenate(
            [
                np.asarray(p.path),
                np.repeat(np.asarray(p.path[:, -1:]), rows - p.path.shape[1], axis=1),
            ],
            axis=1,
        )
        for p in parts
    ]
    fields_ = [
        np.concatenate([np.asarray(getattr(p, f)) for p in parts])[:n]
        for f in BatchResult._fields[1:]
    ]
    return BatchResult(np.concatenate(paths)[:n], *fields_)


def descend_batch(
    field,
    starts,
    params: DescentParams = DescentParams(),
    config: DescentConfig = DescentConfig(),
    key=None,
    *,
    slots: int = DEFAULT_SLOTS,
    devices=None,
    progress: Callable[[int, int], None] | None = None,
) -> BatchResult:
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
        return _on_device(run_paths(starts.T, field, params, keys, config, int(slots), devices))
    size = min(N, max(PROGRESS_PIECE_MIN, -(-N // PROGRESS_PIECES)))
    parts = []
    for lo in range(0, N, size):
        idx = np.arange(lo, lo + size) % N  # the last piece wraps round: same shape
        parts.append(
            run_paths(
                starts[idx].T,
                field.with_params(_members_of(field.params, idx, N)),
                _members_of(params, idx, N),
                keys[idx],
                config,
                int(slots),
                devices,
            )
        )
        progress(min(lo + size, N), N)
    return _on_device(parts[0] if len(parts) == 1 else _concat_results(parts, N))


def descend(
    field,
    start,
    params: DescentParams = DescentParams(),
    config: DescentConfig = DescentConfig(),
    key=None,
) -> DescentResult:
    """Descends the potential of ``field`` from ``start`` (``[2]``, metres).

    Examples:
      >>> from potnav import fields, navigation
      >>> r = navigation.descend(fields.Field("u_trap"), [1.5, 5.0])
      >>> navigation.Status(int(r.status)).name
      'LOCAL_MINIMUM'
    """
    start = start if isinstance(start, jax.core.Tracer) else np.asarray(start)
    if start.shape != (2,):
        fail("descend", "start", "of shape [2]", got=f"shape {start.shape}")
    keys = member_keys(key, 1)
    starts, _ = prepare(field, start[None], params, config)
    out = run_paths(starts.T, field, params, keys, config)
    if isinstance(out.status, jax.core.Tracer):
        return DescentResult(*(f[0] for f in out))
    return _on_device(DescentResult(*(np.asarray(f)[0] for f in out)))
