"""Gradient-descent planners (JAX): descent, diagnostics, sweeps, the minima atlas."""

from navigation.planning.descent import (
    METHODS, BatchResult, DescentConfig, DescentParams, DescentResult, Status, descend,
    descend_batch,
)
from navigation.planning.minima import CriticalPoint, MinimaAtlas, find_minima
from navigation.planning.sweep import SweepResult, chunk_members, sweep

__all__ = ["METHODS", "BatchResult", "DescentConfig", "DescentParams", "DescentResult",
           "Status", "descend", "descend_batch", "CriticalPoint", "MinimaAtlas", "find_minima",
           "SweepResult", "chunk_members", "sweep"]
