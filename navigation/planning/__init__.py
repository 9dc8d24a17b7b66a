"""Gradient-descent planners (JAX): descent, diagnostics, sweeps, the minima atlas; batches
sharded across devices and processes, sweeps checkpointed."""

from navigation.planning.checkpoint import CheckpointWarning
from navigation.planning.descent import (
    METHODS, BatchResult, DescentConfig, DescentParams, DescentResult, Status, descend,
    descend_batch,
)
from navigation.planning.devices import local_devices
from navigation.planning.minima import CriticalPoint, MinimaAtlas, find_minima
from navigation.planning.sweep import SweepResult, chunk_members, sweep

__all__ = ["METHODS", "BatchResult", "DescentConfig", "DescentParams", "DescentResult",
           "Status", "descend", "descend_batch", "CriticalPoint", "MinimaAtlas", "find_minima",
           "SweepResult", "chunk_members", "sweep", "CheckpointWarning", "local_devices"]
