r"""Trajectories through via points, timed: ``via_points(times, points, method)``.

``times`` ``[n]`` (strictly increasing, seconds), ``points`` ``[n]`` or ``[n, n_axes]``. The
trajectory starts at rest at ``times[0]`` (shifted to t = 0) and ends at rest.

Methods:

* ``cubic-zero``: a cubic per segment, zero velocity at every via point.
* ``cubic-heuristic``: zero velocity where the slope changes sign, else the mean of the two
  slopes (the notes' rule).
* ``cubic-c2``: velocities chosen so that the acceleration is continuous (the clamped cubic
  spline, SciPy's ``CubicSpline``).
* ``quintic``: a quintic per segment through the C2 spline's velocities and accelerations, so
  acceleration is continuous, ending at rest with zero acceleration.
* ``lspb``: Craig's linear segments with parabolic blends of acceleration ``a_max``: passes
  near, not through, the interior via points; ``info["deviation"]`` says how near.
* ``catmull-rom``: a C1 Hermite spline through the points with Catmull-Rom tangents
  ``(p[i+1] - p[i-1]) / (t[i+1] - t[i-1])``; with uniform times it is the matrix form
  :math:`\tfrac12 [1\ u\ u^2\ u^3] M_{CR} [p_{i-1} .. p_{i+2}]^T`.
* ``bspline``: the uniform cubic B-spline with the points as control points (ends tripled, so
  it starts and ends at rest on the first and last point), :math:`\tfrac16 [1\ u\ u^2\ u^3]
  M_B [p_i .. p_{i+3}]^T`; C2, and it does not pass through the interior points. Its n + 1
  segments share the time span equally, so the times must be uniformly spaced.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline, PPoly

from potnav.navigation.timing.names import VIA_METHODS
from potnav.navigation.timing.profiles import cubic, lspb_axis, quintic
from potnav.navigation.timing.trajectory import (
    Trajectory,
    check_finite,
    check_positive,
    concatenate,
    from_pieces,
    merge_axes,
)
from potnav.worlds.checks import ParameterError, fail, one_of

__all__ = ["via_points", "CATMULL_ROM", "BSPLINE"]
#: The matrix forms of the notes (000_28f5d16402af9ffd.txt): rows are powers of u.
CATMULL_ROM = 0.5 * np.array([[0, 2, 0, 0], [-1, 0, 1, 0], [2, -5, 4, -1], [-1, 3, -3, 1]], float)
BSPLINE = np.array([[1, 4, 1, 0], [-3, 0, 3, 0], [3, -6, 3, 0], [-1, 3, -3, 1]], float) / 6.0

_MIN_POINTS = {
    "cubic-zero": 2,
    "cubic-heuristic": 2,
    "cubic-c2": 2,
    "quintic": 2,
    "lspb": 2,
    "catmull-rom": 2,
    "bspline": 2,
}


def _inputs(times, points, method):
    one_of("via_points", "method", method, VIA_METHODS)
    t = check_finite("via_points", "times", times).astype(float).ravel()
    p = check_finite("via_points", "points", points).astype(float)
    if p.ndim == 1:
        p = p[:, None]
    if p.ndim != 2 or len(p) != len(t):
        fail(
            "via_points",
            "points",
            f"of shape [n] or [n, n_axes] with n = len(times) = {len(t)}",
            got=f"shape {np.shape(points)}",
        )
    if len(t) < _MIN_POINTS[method]:
        raise ParameterError(
            f"via_points: {method} needs at least {_MIN_POINTS[method]} points, got {len(t)}"
        )
    if np.any(np.diff(t) <= 0):
        raise ParameterError("via_points: times must be strictly increasing")
    return t - t[0], p


def _segments_hermite(t, p, v):
    """Cubic per segment through positions ``p`` with velocities ``v`` ([n, n_axes])."""
    return concatenate(
        [cubic(p[i], p[i + 1], t[i + 1] - t[i], v[i], v[i + 1]) for i in range(len(t) - 1)]
    )


def _heuristic_velocities(t, p):
    slopes = np.diff(p, axis=0) / np.diff(t)[:, None]
    v = np.zeros_like(p)
    if len(p) > 2:
        left, right = slopes[:-1], slopes[1:]
        same = np.sign(left) * np.sign(right) > 0
        v[1:-1] = np.where(same, 0.5 * (left + right), 0.0)
    return v


def _lspb_through(t, p, a):
    """Craig (3rd ed., sec. 7.3) for one axis: returns the 1-D PPoly and the deviation at each
    interior via point (|q(t_k) - p_k|)."""
    n = len(t)
    td = np.diff(t)
    acc = np.zeros(n)
    tb = np.zeros(n)
    vel = np.zeros(n - 1)
    if n == 2:
        # One segment, a blend at each end: the symmetric LSPB of acceleration a.
        D = abs(p[1] - p[0])
        disc = a * a * td[0] ** 2 - 4 * a * D
        if disc < 0:
            raise ParameterError(f"via_points(lspb): a_max = {a:g} is too small for the segment")
        tb1 = td[0] / 2 - np.sqrt(disc) / (2 * a)
        return lspb_axis(p[0], p[1] - p[0], a * tb1, a, t[-1]), np.zeros(0)
    # First and last segments.
    s = np.sign(p[1] - p[0]) or 1.0
    acc[0] = s * a
    disc = td[0] ** 2 - 2 * (p[1] - p[0]) / acc[0]
    if disc < 0:
        raise ParameterError(f"via_points(lspb): a_max = {a:g} is too small for the first segment")
    tb[0] = td[0] - np.sqrt(disc)
    vel[0] = (p[1] - p[0]) / (td[0] - tb[0] / 2) if p[1] != p[0] else 0.0
    s = np.sign(p[-2] - p[-1]) or 1.0
    acc[-1] = s * a
    disc = td[-1] ** 2 + 2 * (p[-1] - p[-2]) / acc[-1]
    if disc < 0:
        raise ParameterError(f"via_points(lspb): a_max = {a:g} is too small for the last segment")
    tb[-1] = td[-1] - np.sqrt(disc)
    vel[-1] = (p[-1] - p[-2]) / (td[-1] - tb[-1] / 2) if p[-1] != p[-2] else 0.0
    for i in range(1, n - 2):
        vel[i] = (p[i + 1] - p[i]) / td[i]
    for k in range(1, n - 1):
        dv = vel[k] - vel[k - 1]
        acc[k] = (np.sign(dv) or 1.0) * a
        tb[k] = abs(dv) / a
    # Linear durations must not be negative: the blends must fit.
    for i in range(n - 1):
        lin = (
            td[i] - (tb[i] if i == 0 else tb[i] / 2) - (tb[i + 1] if i == n - 2 else tb[i + 1] / 2)
        )
        if lin < -1e-12:
            raise ParameterError(
                f"via_points(lspb): a_max = {a:g} is too small: the blends of "
                f"segment {i} overlap; raise a_max or lengthen the segment"
            )
    # Pieces: blend 0 on [0, tb0], blend k centred on t_k, blend n-1 on [T - tb, T].
    starts = [0.0] + [t[k] - tb[k] / 2 for k in range(1, n - 1)] + [t[-1] - tb[-1]]
    ends = [tb[0]] + [t[k] + tb[k] / 2 for k in range(1, n - 1)] + [t[-1]]
    x, c = [0.0], []
    q, v_in = p[0], 0.0
    for k in range(n):
        h = ends[k] - starts[k]
        v_out = vel[k] if k < n - 1 else 0.0
        if h > 0:
            c.append([0.5 * acc[k], v_in, q])
            q = q + v_in * h + 0.5 * acc[k] * h * h
            x.append(ends[k])
        if k < n - 1:
            h = starts[k + 1] - ends[k]
            if h > 0:
                c.append([0.0, v_out, q])
                q = q + v_out * h
                x.append(starts[k + 1])
        v_in = v_out
    pp = PPoly(np.asarray(c).T, np.asarray(x))
    deviation = np.abs(pp(t[1:-1]) - p[1:-1]) if n > 2 else np.zeros(0)
    return pp, deviation


def via_points(times, points, method: str = "cubic-c2", *, a_max=None) -> Trajectory:
    """A trajectory through (or, for ``lspb`` and ``bspline``, near) via points.

    Args:
      times: ``[n]`` strictly increasing times, seconds.
      points: ``[n]`` or ``[n, n_axes]``.
      method: one of :data:`VIA_METHODS` (see the module docstring).
      a_max: the blend acceleration of ``lspb`` (per axis or scalar).

    Examples:
      >>> tr = via_points([0, 2, 4], [0.0, 1.0, 0.0], "cubic-heuristic")
      >>> float(tr.sample([2.0]).qd[0, 0])   # the slope changes sign: stop at the via point
      0.0
    """
    t, p = _inputs(times, points, method)
    n, m = p.shape
    if method == "cubic-zero":
        return _segments_hermite(t, p, np.zeros_like(p))
    if method == "cubic-heuristic":
        return _segments_hermite(t, p, _heuristic_velocities(t, p))
    if method in ("cubic-c2", "quintic"):
        spline = CubicSpline(t, p, bc_type="clamped", axis=0)
        if method == "cubic-c2":
            return Trajectory(PPoly(spline.c, spline.x))
        v, a = spline(t, 1), spline(t, 2)
        a[0] = a[-1] = 0.0
        return concatenate(
            [
                quintic(p[i], p[i + 1], t[i + 1] - t[i], v[i], v[i + 1], a[i], a[i + 1])
                for i in range(n - 1)
            ]
        )
    if method == "lspb":
        if a_max is None:
            raise ParameterError("via_points(lspb): give a_max, the blend acceleration")
        acc = np.broadcast_to(check_positive("via_points", "a_max", a_max), (m,)).astype(float)
        axes, dev = zip(*[_lspb_through(t, p[:, i], acc[i]) for i in range(m)])
        tr = merge_axes(list(axes))
        tr.info["deviation"] = np.stack(dev, axis=-1) if n > 2 else np.zeros((0, m))
        return tr
    if method == "catmull-rom":
        v = np.zeros_like(p)
        if n > 2:
            v[1:-1] = (p[2:] - p[:-2]) / (t[2:] - t[:-2])[:, None]
        return _segments_hermite(t, p, v)
    # bspline
    h = np.diff(t)
    if not np.allclose(h, h[0], rtol=1e-9):
        raise ParameterError(
            "via_points(bspline): times must be uniformly spaced (a uniform "
            "B-spline shares the time span equally between its segments)"
        )
    ctrl = np.concatenate([p[:1], p[:1], p, p[-1:], p[-1:]])
    segs = len(ctrl) - 3
    dt = t[-1] / segs
    coeffs = np.empty((4, segs, m))
    powers = dt ** -np.arange(4)  # u = tau / dt: the u^k coefficient becomes tau^k / dt^k
    for i in range(segs):
        c_u = BSPLINE @ ctrl[i : i + 4]  # [4 (powers of u), m]
        coeffs[:, i, :] = (c_u * powers[:, None])[::-1]
    return from_pieces(np.linspace(0.0, t[-1], segs + 1), coeffs)
