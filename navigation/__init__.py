"""Navigation: gradient-descent planners on potential fields (``navigation.planning``, JAX)
and trajectory timing (``navigation.timing``, NumPy/SciPy, any number of axes).

>>> import fields, navigation
>>> r = navigation.descend(fields.Field("open"), [1.5, 1.5])
>>> r.outcome.name
'REACHED'
>>> tr = navigation.time_parameterise(r.path[: int(r.n_steps) + 1], v_max=0.5, a_max=0.5)
>>> tr.limits().within(0.5, 0.5)
True
"""

from navigation.planning import (
    METHODS, BatchResult, CriticalPoint, DescentConfig, DescentParams, DescentResult,
    MinimaAtlas, Status, SweepResult, chunk_members, descend, descend_batch, find_minima, sweep,
)
from navigation.timing import (
    BSPLINE, CATMULL_ROM, PROFILES, VIA_METHODS, LimitReport, Trajectory, TrajectorySample,
    concatenate, cubic, quintic, scurve, scurve_time, shortcut_path, simplify_path, time_parameterise,
    trapezoidal, trapezoidal_time, via_points,
)

__all__ = ["METHODS", "BatchResult", "DescentConfig", "DescentParams", "DescentResult",
           "Status", "descend", "descend_batch", "CriticalPoint", "MinimaAtlas", "find_minima",
           "SweepResult", "chunk_members", "sweep",
           "Trajectory", "TrajectorySample", "LimitReport", "concatenate", "cubic", "quintic",
           "trapezoidal", "trapezoidal_time", "scurve", "scurve_time", "via_points",
           "VIA_METHODS", "CATMULL_ROM", "BSPLINE", "time_parameterise", "simplify_path", "shortcut_path",
           "PROFILES"]
