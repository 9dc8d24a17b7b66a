"""Navigation: gradient-descent planners on potential fields (``navigation.planning``, JAX).

>>> import fields, navigation
>>> r = navigation.descend(fields.Field("open"), [1.5, 1.5])
>>> r.outcome.name
'REACHED'
"""

from navigation.planning import (
    METHODS, BatchResult, CriticalPoint, DescentConfig, DescentParams, DescentResult,
    MinimaAtlas, Status, SweepResult, chunk_members, descend, descend_batch, find_minima, sweep,
)

__all__ = ["METHODS", "BatchResult", "DescentConfig", "DescentParams", "DescentResult",
           "Status", "descend", "descend_batch", "CriticalPoint", "MinimaAtlas", "find_minima",
           "SweepResult", "chunk_members", "sweep"]
