"""Trajectory timing (NumPy, SciPy and toppra; no JAX; any number of axes): a path plus a timing law.

Profiles between two states (:func:`cubic`, :func:`quintic`, :func:`trapezoidal`,
:func:`scurve`), through via points (:func:`via_points`), and from a descent path
(:func:`time_parameterise`: arc-length profiles with blended or stopped corners, or
time-optimal TOPP-RA), all as a :class:`Trajectory` (a SciPy ``PPoly``) whose
:meth:`Trajectory.limits` report counts the jumps at its knots.
"""

from potnav.navigation.timing.corners import CORNERS
from potnav.navigation.timing.profiles import (
    cubic,
    linear,
    quintic,
    scurve,
    scurve_time,
    trapezoidal,
    trapezoidal_time,
)
from potnav.navigation.timing.retime import (
    PROFILES,
    PathNotClear,
    shortcut_path,
    simplify_path,
    time_parameterise,
    trajectory_clearance,
)
from potnav.navigation.timing.topp import toppra_duration
from potnav.navigation.timing.trajectory import (
    Jump,
    LimitReport,
    Trajectory,
    TrajectorySample,
    concatenate,
)
from potnav.navigation.timing.via import BSPLINE, CATMULL_ROM, VIA_METHODS, via_points

__all__ = [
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
    "toppra_duration",
]
