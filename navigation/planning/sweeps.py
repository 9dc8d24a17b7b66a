"""Parameter sweeps: step sizes x a field parameter x starts, as one flat batch.

The second axis varies the field's swept parameter (``field.swept``): the influence
distance ``rho0`` of the additive field, ``kappa`` of a navigation function; a grid field
(harmonic, wavefront) has none, and its sweep has one column (``values = [nan]``).
Member ``m`` of the flat batch is ``(s, i, n)`` in C order over ``[S, I, N]``; it runs with
``step_size = step_sizes[s]`` and the parameter ``values[i]`` from ``starts[n]``. The batch is
cut into chunks of one fixed size (the last one padded), so one compiled function serves
every chunk and memory stays bounded however large the grid.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import jax
import numpy as np

from potnav.fields.memory import check_memory
from potnav.fields.params import check_representable
from potnav.navigation.planning.checkpoint import RESULTS, Checkpoint, fingerprint
from potnav.navigation.planning.descent import member_keys, prepare
from potnav.navigation.planning.descent_queue import run_members
from potnav.navigation.planning.descent_types import (
    DEFAULT_SLOTS,
    DescentConfig,
    DescentParams,
    Status,
)
from potnav.navigation.planning.devices import allgather, local_devices
from potnav.worlds.checks import fail, integer, positive

__all__ = ["SweepResult", "sweep", "chunk_members"]


@dataclasses.dataclass(frozen=True)
class SweepResult:
    """The outcome of every run of a sweep, indexed ``[step_size, value, start]`` (``value``: of ``parameter``).

    Attributes:
      status, n_steps, path_length, min_clearance: ``[S, I, N]`` NumPy arrays.
      step_sizes: ``[S]``; values: ``[I]`` (the values of ``parameter``: rho0 in
        metres, or kappa); starts: ``[N, 2]``; parameter: the swept field parameter's name,
        or ``None`` for a field without one (then ``values`` is ``[nan]``).
    """

    status: np.ndarray
    n_steps: np.ndarray
    path_length: np.ndarray
    min_clearance: np.ndarray
    step_sizes: np.ndarray
    values: np.ndarray
    starts: np.ndarray
    parameter: str | None = "rho0"

    def counts(self, status) -> np.ndarray:
        """``[S, I]``: how many runs of each cell ended with ``status``."""
        return np.sum(self.status == int(status), axis=-1)

    def share(self, status) -> np.ndarray:
        """``[S, I]``: the fraction of each cell's runs that ended with ``status``."""
        return self.counts(status) / self.status.shape[-1]

    @property
    def success_rate(self) -> np.ndarray:
        """``[S, I]``: the share of runs that reached the goal."""
        return self.share(Status.REACHED)

    @property
    def mean_steps(self) -> np.ndarray:
        """``[S, I]``: mean steps over all runs of a cell."""
        return self.n_steps.mean(axis=-1)

    @property
    def mean_path_length(self) -> np.ndarray:
        """``[S, I]``: mean path length, metres, of the runs that reached the goal (NaN in a
        cell where none did: there is no successful path to measure)."""
        ok = self.status == Status.REACHED
        total = np.where(ok, self.path_length, 0.0).sum(axis=-1)
        n = ok.sum(axis=-1)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(n > 0, total / np.maximum(n, 1), np.nan)


#: A checkpointed sweep cuts at least CHECKPOINT_CHUNKS chunks, a sweep on several processes
#: at least CHUNKS_PER_PROCESS per process, none of fewer than CHUNK_MIN members: a kill
#: then loses little, and every process has work.
CHECKPOINT_CHUNKS = 64
CHUNKS_PER_PROCESS = 16
CHUNK_MIN = 8192


def chunk_members(config: DescentConfig, budget_bytes: int = 1 << 30) -> int:
    """How many members one chunk may hold to keep a chunk's arrays under ``budget_bytes``
    (each slot's state and results, the kept paths and the per-obstacle work arrays)."""
    # The state (about 30 numbers a slot: descent.State; the window is running sums, not a
    # buffer) and the results (about 20), as float32, generously; then the kept paths.
    per_member = 4 * 64 + (8 * (config.max_steps + 1) if config.record_path else 8)
    per_member += 4 * 512  # per-obstacle distances and field intermediates, generously
    return int(max(256, min(65536, budget_bytes // per_member)))


def _swept_values(field, values):
    """The field's swept parameter (``None`` for a field without one) and its values
    ``[I]``, checked (``[nan]`` without a parameter)."""
    swept = getattr(field, "swept", None)
    if swept is None:
        if values is not None:
            fail(
                "sweep",
                "values",
                f"None: a {getattr(field, 'kind', 'grid')} field has no parameter to sweep",
                values,
            )
        rho0 = np.full(1, np.nan)
    else:
        if values is None:
            fail("sweep", "values", f"values of {swept}", values)
        rho0 = positive("sweep", "values", values, array=True).reshape(-1)
        if swept == "rho0":
            rho_min = np.asarray(field.params.rho_min, float)
            if np.any(rho0 <= rho_min):
                fail("sweep", "values", f"above rho_min = {float(rho_min):g} m", values)
    return swept, rho0


def _chunk_size(config, budget_bytes, chunk_size, total, checkpoint) -> int:
    """Members per compiled call: ``chunk_size``, or what ``budget_bytes`` holds, smaller
    with a checkpoint or several processes, then evened out over the chunks."""
    if chunk_size is not None:
        integer("sweep", "chunk_size", chunk_size, 1)
    size = min(chunk_size or chunk_members(config, budget_bytes), total)
    if chunk_size is None:
        if checkpoint is not None:
            # Chunks small enough that a kill loses little; not by the process count, so
            # that the sweep resumes on any number of processes.
            size = min(size, max(CHUNK_MIN, -(-total // CHECKPOINT_CHUNKS)))
        elif jax.process_count() > 1:
            per = CHUNKS_PER_PROCESS * jax.process_count()
            size = min(size, max(CHUNK_MIN, -(-total // per)))
        size = -(-total // -(-total // size))  # equal chunks: the last one wastes least
    return size


def _run_chunks(
    field,
    swept,
    params,
    config,
    devices,
    dtype,
    size,
    store,
    progress,
    members: dict,
) -> dict:
    """This process's chunks of a sweep (from the checkpoint where done), as flat arrays.
    ``members`` holds each run's ``start`` ``[M, 2]``, ``step`` and ``value`` ``[M]`` and
    ``key`` ``[M, 2]`` (NumPy: the chunks are cut on the host, and nothing compiles)."""
    total = len(members["step"])
    out = {k: np.zeros(total, t) for k, t in RESULTS}
    chunks = range(-(-total // size))
    mine = [c for c in chunks if c % jax.process_count() == jax.process_index()]
    done, my_total = 0, sum(min(size, total - c * size) for c in mine)
    for c in mine:
        lo = c * size
        n = min(size, total - lo)
        got = store.load(c) if store is not None else None
        if got is None:
            idx = np.arange(lo, lo + size) % total  # the last chunk wraps round: same shape
            f = (
                field
                if swept is None
                else field.with_params(
                    field.params._replace(**{swept: members["value"][idx].astype(dtype)})
                )
            )
            dp = params._replace(step_size=members["step"][idx].astype(dtype))
            r = run_members(
                members["start"][idx].T.astype(dtype),
                f,
                dp,
                members["key"][idx],
                config,
                DEFAULT_SLOTS,
                devices=devices,
            )
            got = {k: np.asarray(getattr(r, k))[:n] for k, _ in RESULTS}
            if store is not None:
                store.save(c, got)
        for k in out:
            out[k][lo : lo + n] = got[k]
        done += n
        if progress is not None:
            progress(done, my_total)
    return out


def sweep(
    field,
    starts,
    step_sizes,
    values=None,
    config: DescentConfig = DescentConfig(record_path=False),
    params: DescentParams = DescentParams(),
    *,
    key=None,
    chunk_size: int | None = None,
    budget_bytes: int = 1 << 30,
    progress: Callable[[int, int], None] | None = None,
    devices=None,
    checkpoint=None,
) -> SweepResult:
    """Runs a descent for every (step size, influence distance, start).

    Args:
      field: a field of any kind; its swept parameter (``field.swept``: ``rho0`` or
        ``kappa``) is replaced by each of ``values`` in turn.
      starts: ``[N, 2]`` start positions, metres.
      step_sizes: ``[S]`` step sizes (``DescentParams.step_size``).
      values: ``[I]`` values of the swept parameter: influence distances rho0, metres
        (above ``field.params.rho_min``), or kappas; ``None`` for a field without one.
      config: the descent configuration; paths are not kept by default.
      params: the other descent parameters.
      key: PRNG key for escapes (member ``m`` uses ``jax.random.split(key, S*I*N)[m]``).
      chunk_size: members per compiled call; default from ``budget_bytes`` (and, with a
        checkpoint or several processes, smaller: see :data:`CHECKPOINT_CHUNKS`).
      budget_bytes: memory a chunk's arrays may take (default 1 GiB; see
        :func:`chunk_members`).
      progress: called as ``progress(done, total)`` after each chunk (this process's
        chunks, when there are several processes).
      devices: this process's devices to split each chunk across (``None``: all of them;
        see :func:`navigation.planning.devices.local_devices`). After
        ``jax.distributed.initialize(...)`` the chunks are dealt out to the processes
        (chunk ``k`` to process ``k % jax.process_count()``) and every process returns the
        whole result. Results do not depend on either.
      checkpoint: a directory: each finished chunk is written there (atomically), and a
        rerun with the same directory and inputs skips the chunks already done; a directory
        of a sweep of other inputs is refused (:mod:`navigation.planning.checkpoint`).

    Returns:
      A :class:`SweepResult`.

    Examples:
      >>> from potnav import fields, navigation
      >>> r = navigation.sweep(fields.Field("narrow_gap"), [[1.5, 5.0]], [0.01], [0.2, 1.0])
      >>> r.success_rate.tolist()
      [[1.0, 0.0]]
    """
    steps = positive("sweep", "step_sizes", step_sizes, array=True).reshape(-1)
    swept, rho0 = _swept_values(field, values)
    starts, dtype = prepare(field, starts, params, config)
    check_representable("sweep", "step_sizes", steps, dtype)
    if swept is not None:
        check_representable("sweep", "values", rho0, dtype)
    if swept == "rho0" and hasattr(field, "with_reach"):
        # One near-obstacle grid for the largest influence swept: every chunk shares it.
        field = field.with_reach(np.max(rho0))
    devices = local_devices(devices, "sweep")
    starts = np.asarray(starts)
    S, I, N = len(steps), len(rho0), len(starts)
    total = S * I * N
    # Per run: its step size, influence, start, key and four results (the chunks' own
    # arrays are bounded by budget_bytes).
    axis = {"rho0": "influence distances", "kappa": "kappas"}.get(swept, "(no parameter)")
    check_memory(64 * total, f"sweep: {S} step sizes x {I} {axis} x {N} starts = {total} runs")
    if config.record_path:  # a sweep returns no paths: keeping them would only cost memory
        config = dataclasses.replace(config, record_path=False)
    size = _chunk_size(config, budget_bytes, chunk_size, total, checkpoint)
    m = np.arange(total)
    keys = (
        np.asarray(member_keys(key, total)) if config.escapes else np.zeros((total, 2), np.uint32)
    )
    members = dict(
        start=starts[m % N], step=steps[m // (I * N)], value=rho0[(m // N) % I], key=keys
    )
    store = None
    if checkpoint is not None:
        store = Checkpoint(
            checkpoint,
            fingerprint(
                field, starts, steps, rho0, params, config, keys if config.escapes else None, dtype
            ),
            size,
            total,
            process=jax.process_index(),
        )
    try:
        out = _run_chunks(
            field,
            swept,
            params,
            config,
            devices,
            dtype,
            size,
            store,
            progress,
            members,
        )
    finally:
        if store is not None:
            store.close()
    if jax.process_count() > 1:
        # Every process has filled its own chunks: gather them all, everywhere.
        every = allgather(out)
        owner = (m // size) % jax.process_count()
        out = {k: np.take_along_axis(every[k], owner[None], 0)[0].astype(t) for k, t in RESULTS}
    shape = (S, I, N)
    return SweepResult(
        status=out["status"].reshape(shape),
        n_steps=out["n_steps"].reshape(shape),
        path_length=out["path_length"].reshape(shape),
        min_clearance=out["min_clearance"].reshape(shape),
        step_sizes=steps,
        values=rho0,
        starts=starts,
        parameter=swept,
    )
