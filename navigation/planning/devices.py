"""Where a flat batch runs: the devices of this process, and the processes of a job.

A batch of ``N`` members (descent starts, sweep runs) is padded to a multiple of the number
of devices ``D`` and cut into ``D`` equal contiguous blocks, one per device, by
``jax.shard_map`` over a one-axis mesh (axis ``members``). Every member runs on its own
clock (its step count, its random stream), so where it runs changes no result: a sharded
batch is bit-identical to the same batch on one device (the fields sum their obstacles in a
fixed order and differentiate in forward mode, so no reduction depends on a share's width),
with one reservation: XLA's CPU code contracts a multiply and an add into one rounding only
within a fusion, whose extent can depend on the shape, which can move a value within
``rho_min`` of contact, or of a grid field, by one unit in the last place. Nothing here assumes a CPU: the
devices are whatever ``jax.local_devices()`` holds (GPUs on a GPU host; on a CPU host,
``XLA_FLAGS=--xla_force_host_platform_device_count=4`` makes four).

Across processes (after ``jax.distributed.initialize(...)``) a sweep deals out its chunks:
chunk ``k`` runs on process ``k % process_count``, on that process's own devices, and the
results are all-gathered so that every process returns the whole sweep.
"""

from __future__ import annotations

from collections.abc import Sequence

import jax
import numpy as np

from potnav.worlds.checks import ParameterError

__all__ = ["local_devices", "allgather"]

AXIS = "members"


def local_devices(devices=None, owner: str = "descend_batch") -> tuple:
    """The devices a batch runs on, as a tuple.

    Args:
      devices: ``None`` (every device of this process: ``jax.local_devices()``), a count
        ``n`` (the first ``n`` of them), a sequence of this process's ``jax.Device``, or a
        ``jax.sharding.Mesh`` (its devices, flattened).
      owner: the function named in an error.
    """
    here = jax.local_devices()
    if devices is None:
        return tuple(here)
    if isinstance(devices, jax.sharding.Mesh):
        devices = list(np.asarray(devices.devices).ravel())
    if isinstance(devices, (bool, np.bool_)):
        raise ParameterError(
            f"{owner}: devices must be None, a count, a list of devices or a Mesh, got {devices!r}"
        )
    if isinstance(devices, (int, np.integer)):
        if not 1 <= devices <= len(here):
            raise ParameterError(
                f"{owner}: devices must be a count from 1 to the {len(here)} "
                f"device(s) of this process, got {devices}"
            )
        return tuple(here[: int(devices)])
    if not isinstance(devices, Sequence) or isinstance(devices, str):
        raise ParameterError(
            f"{owner}: devices must be None, a count, a list of devices or "
            f"a Mesh, got {type(devices).__name__}"
        )
    devices = tuple(devices)
    if not devices:
        raise ParameterError(f"{owner}: devices must not be empty")
    for d in devices:
        if not isinstance(d, jax.Device):
            raise ParameterError(
                f"{owner}: devices must be jax devices, got {type(d).__name__} {d!r}"
            )
        if d not in here:
            raise ParameterError(f"{owner}: device {d} is not one of this process's devices {here}")
    if len(set(devices)) != len(devices):
        raise ParameterError(f"{owner}: devices lists a device twice: {list(devices)}")
    return devices


def mesh(devices: tuple) -> jax.sharding.Mesh:
    """The one-axis mesh (``members``) over ``devices``."""
    return jax.sharding.Mesh(np.asarray(devices, dtype=object), (AXIS,))


def allgather(tree):
    """Every process's ``tree`` (NumPy arrays of the same shapes on every process), stacked
    on a new leading axis ``[process_count, ...]``; the tree itself on one process."""
    if jax.process_count() == 1:
        return jax.tree_util.tree_map(lambda a: np.asarray(a)[None], tree)
    from jax.experimental import multihost_utils

    return jax.tree_util.tree_map(np.asarray, multihost_utils.process_allgather(tree))
