"""The names the timing functions take (plain Python: the CLI builds its options from them
without loading SciPy)."""

__all__ = ["PROFILES", "CORNERS", "VIA_METHODS"]

#: The timing laws of :func:`navigation.time_parameterise`.
PROFILES = ("trapezoidal", "scurve", "quintic", "topp")
#: How corners are taken: blended at speed, or at rest (sharper than ``corner_angle``).
CORNERS = ("blend", "stop")
#: The via-point schemes of :func:`navigation.via_points`.
VIA_METHODS = (
    "cubic-zero",
    "cubic-heuristic",
    "cubic-c2",
    "quintic",
    "lspb",
    "catmull-rom",
    "bspline",
)
