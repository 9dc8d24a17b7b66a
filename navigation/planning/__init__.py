"""Planners (JAX): gradient descent, diagnostics, sweeps, the minima atlas (batches sharded
across devices and processes, sweeps checkpointed); beside them CHOMP and the notes'
constrained optimisation, and OMPL's sampling planners (:mod:`navigation.planning.sampling`)."""

from navigation.planning import sampling
from navigation.planning.checkpoint import CheckpointWarning
from navigation.planning.trajopt import (
    ChompConfig, ChompParams, ChompResult, OptStatus, chomp, resample, straight_line,
)
from navigation.planning.notes import NotesResult, notes_optimise
from navigation.planning.descent import (
    METHODS, BatchResult, DescentConfig, DescentParams, DescentResult, Status, descend,
    descend_batch,
)
from navigation.planning.devices import local_devices
from navigation.planning.minima import (
    CRITICAL_KINDS, STALL_RELATIVE, CriticalPoint, MinimaAtlas, find_minima,
)
from navigation.planning.sweep import SweepResult, chunk_members, sweep

__all__ = ["METHODS", "BatchResult", "DescentConfig", "DescentParams", "DescentResult",
           "Status", "descend", "descend_batch", "CriticalPoint", "MinimaAtlas", "find_minima",
           "CRITICAL_KINDS", "STALL_RELATIVE", "SweepResult", "chunk_members", "sweep", "CheckpointWarning", "local_devices",
           "ChompConfig", "ChompParams", "ChompResult", "OptStatus", "chomp", "resample",
           "straight_line", "NotesResult", "notes_optimise", "sampling"]
