"""Trajectory timing (NumPy, SciPy and toppra; no JAX; any number of axes): a path plus a timing law.

Profiles between two states (:func:`cubic`, :func:`quintic`, :func:`trapezoidal`,
:func:`scurve`), through via points (:func:`via_points`), and from a descent path
(:func:`time_parameterise`: arc-length profiles with blended or stopped corners, or
time-optimal TOPP-RA), all as a :class:`Trajectory` (a SciPy ``PPoly``) whose
:meth:`Trajectory.limits` report counts the jumps at its knots.

Names load from their modules on first use (SciPy with the first that needs it).
"""

from potnav.worlds.lazy import lazy_names

__getattr__, __dir__, __all__ = lazy_names(
    __name__,
    {
        "names": ("PROFILES", "CORNERS", "VIA_METHODS"),
        "profiles": (
            "cubic",
            "linear",
            "quintic",
            "scurve",
            "scurve_time",
            "trapezoidal",
            "trapezoidal_time",
        ),
        "retime": (
            "PathNotClear",
            "shortcut_path",
            "simplify_path",
            "time_parameterise",
            "trajectory_clearance",
        ),
        "topp": ("toppra_duration",),
        "trajectory": ("Jump", "LimitReport", "Trajectory", "TrajectorySample", "concatenate"),
        "via": ("BSPLINE", "CATMULL_ROM", "via_points"),
    },
    globals(),
)
