"""Navigation: gradient-descent planners on potential fields (``navigation.planning``, JAX)
and trajectory timing (``navigation.timing``, NumPy/SciPy, any number of axes).

The two halves load apart: ``from potnav.navigation import timing`` (or a timing name from here) loads
no JAX; the planning names load :mod:`navigation.planning`, and JAX, on first use (PEP 562).

>>> from potnav import fields, navigation
>>> r = navigation.descend(fields.Field("open"), [1.5, 1.5])
>>> r.outcome.name
'REACHED'
>>> tr = navigation.time_parameterise(r.path[: int(r.n_steps) + 1], v_max=0.5, a_max=0.5)
>>> tr.limits().within(0.5, 0.5)
True
"""

from potnav.worlds.lazy import lazy_names

_PLANNING = (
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
)
_TIMING = (
    "Trajectory",
    "TrajectorySample",
    "LimitReport",
    "concatenate",
    "linear",
    "cubic",
    "quintic",
    "trapezoidal",
    "trapezoidal_time",
    "scurve",
    "scurve_time",
    "via_points",
    "VIA_METHODS",
    "CATMULL_ROM",
    "BSPLINE",
    "time_parameterise",
    "simplify_path",
    "shortcut_path",
    "PROFILES",
    "CORNERS",
    "Jump",
    "PathNotClear",
    "trajectory_clearance",
)

__getattr__, __dir__, __all__ = lazy_names(
    __name__, {"planning": _PLANNING, "timing": _TIMING}, globals()
)
