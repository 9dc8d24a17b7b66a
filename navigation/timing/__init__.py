"""Trajectory timing (NumPy/SciPy only, any number of axes): a path plus a timing law.

Profiles between two states (:func:`cubic`, :func:`quintic`, :func:`trapezoidal`,
:func:`scurve`), through via points (:func:`via_points`), and from a descent path
(:func:`time_parameterise`), all as a :class:`Trajectory` (a SciPy ``PPoly``).
"""

from navigation.timing.profiles import cubic, quintic, scurve, scurve_time, trapezoidal, trapezoidal_time
from navigation.timing.retime import PROFILES, shortcut_path, simplify_path, time_parameterise
from navigation.timing.trajectory import LimitReport, Trajectory, TrajectorySample, concatenate
from navigation.timing.via import BSPLINE, CATMULL_ROM, VIA_METHODS, via_points

__all__ = ["Trajectory", "TrajectorySample", "LimitReport", "concatenate", "cubic", "quintic",
           "trapezoidal", "trapezoidal_time", "scurve", "scurve_time", "via_points",
           "VIA_METHODS", "CATMULL_ROM", "BSPLINE", "time_parameterise", "simplify_path", "shortcut_path",
           "PROFILES"]
