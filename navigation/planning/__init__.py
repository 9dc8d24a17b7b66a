"""Planners (JAX): gradient descent, diagnostics, sweeps, the minima atlas (batches sharded
across devices and processes, sweeps checkpointed); beside them CHOMP and the notes'
constrained optimisation, and OMPL's sampling planners (:mod:`navigation.planning.sampling`)."""

from potnav.navigation.planning import sampling
from potnav.navigation.planning.checkpoint import CheckpointWarning
from potnav.navigation.planning.descent import (
    METHODS,
    BatchResult,
    DescentConfig,
    DescentParams,
    DescentResult,
    Status,
    descend,
    descend_batch,
)
from potnav.navigation.planning.devices import local_devices
from potnav.navigation.planning.minima import (
    CRITICAL_KINDS,
    STALL_RELATIVE,
    CriticalPoint,
    MinimaAtlas,
    find_minima,
)
from potnav.navigation.planning.notes import NotesResult, notes_optimise
from potnav.navigation.planning.sweep import SweepResult, chunk_members, sweep
from potnav.navigation.planning.trajopt import (
    ChompConfig,
    ChompParams,
    ChompResult,
    OptStatus,
    chomp,
    resample,
    straight_line,
)

__all__ = [
    "METHODS",
    "BatchResult",
    "DescentConfig",
    "DescentParams",
    "DescentResult",
    "Status",
    "descend",
    "descend_batch",
    "CriticalPoint",
    "MinimaAtlas",
    "find_minima",
    "CRITICAL_KINDS",
    "STALL_RELATIVE",
    "SweepResult",
    "chunk_members",
    "sweep",
    "CheckpointWarning",
    "local_devices",
    "ChompConfig",
    "ChompParams",
    "ChompResult",
    "OptStatus",
    "chomp",
    "resample",
    "straight_line",
    "NotesResult",
    "notes_optimise",
    "sampling",
]
