r"""From a path (a polyline, e.g. a descent's positions) to a timed trajectory.

``time_parameterise(path, v_max=..., a_max=..., profile=...)``:

* ``profile="trapezoidal"``, ``"scurve"`` or ``"quintic"``: along the polyline, rest to rest,
  within the speed ``v_max``, the acceleration ``a_max`` (norms; and the jerk ``j_max`` for
  the S-curve). A polyline turns at once at its corners, which no finite acceleration
  follows, so each corner is blended (``corners="blend"``: the velocity turns in a blend
  sized so that the acceleration stays within ``a_max``; the curve cuts the corner by
  ``info["deviation"]`` at most) or taken at rest (``corners="stop"``: at every corner
  turning by more than ``corner_angle``; gentler ones are blended). See
  :mod:`navigation.timing.corners`.
* ``profile="topp"``: minimum time under per-axis velocity and acceleration limits along a
  shape-preserving (PCHIP) curve through the points, by TOPP-RA's reachability analysis (the
  ``toppra`` package), checked exactly; see :mod:`navigation.timing.topp`.

Every result is within its limits by the exact report (:meth:`Trajectory.limits`, which
counts jumps at knots) and continuous in velocity. Clearance: with a ``world`` (2-D paths),
the timed curve keeps the robot clear of every obstacle and wall (checked densely with exact
distances, :func:`trajectory_clearance`; blends are shrunk and TOPP's curve is pulled to the
polyline where they come too close, or a :class:`PathNotClear` is raised when the polyline
itself is not clear). Without a world no clearance is guaranteed: a blend cuts corners and
the PCHIP curve bends within each segment's bounding box, either of which can touch an
obstacle the polyline avoids.

``simplify``: Douglas-Peucker with tolerance ``simplify`` metres first; with a ``world``, a
shortcut is kept only if the robot (its radius) stays clear of every obstacle and wall along
it (shapely), so simplification never cuts a corner into an obstacle.

``shortcut`` (with a ``world``): greedy visibility shortcuts (:func:`shortcut_path`) that
keep the robot ``shortcut`` metres clear; they cut the loops of random-walk escapes and
the zig-zags of oscillations, which Douglas-Peucker keeps (they are not near a line).
"""

from __future__ import annotations

import numpy as np

from potnav.navigation.timing.corners import blended
from potnav.navigation.timing.names import CORNERS, PROFILES
from potnav.navigation.timing.topp import geometry, reversals, topp
from potnav.navigation.timing.trajectory import (
    POSITIVE_RANGE,
    Trajectory,
    check_finite,
    check_positive,
)
from potnav.worlds.checks import ParameterError, fail, one_of, positive
from potnav.worlds.sample import clear_of_obstacles, clearances, inside_walls

__all__ = [
    "time_parameterise",
    "simplify_path",
    "shortcut_path",
    "trajectory_clearance",
    "PathNotClear",
    "CLEARANCE_RESOLUTION",
]


#: Points of a path closer than this to the previous point kept are the same point, metres
#: (or the axes' units): timing cannot resolve a motion this small (its durations start at
#: 1e-6 s), and the descent's steps never shrink to it before it stops.
PATH_RESOLUTION = 1.0e-9


def _dedupe(path):
    """The path without the points within :data:`PATH_RESOLUTION` of the last one kept."""
    if len(path) < 2:
        return path
    step = np.linalg.norm(np.diff(path, axis=0), axis=1)
    if np.all(step > PATH_RESOLUTION):
        return path
    keep, last = [0], path[0]
    for i in range(1, len(path)):
        if np.linalg.norm(path[i] - last) > PATH_RESOLUTION:
            keep.append(i)
            last = path[i]
    return path[keep]


def _segments_free(a, bs, world, margin: float = 0.0) -> np.ndarray:
    """``[m]``: whether the robot (its radius plus ``margin``) stays clear of every obstacle
    and wall along each straight segment from ``a`` to ``bs[k]`` (shapely, vectorised)."""
    import shapely

    bs = np.atleast_2d(np.asarray(bs, float))
    r = world.robot_radius + margin
    pts = np.concatenate([np.asarray(a, float)[None], bs])
    inside = inside_walls(pts, world, r)  # the workspace is convex: both ends inside keeps
    # the segment in
    free = inside[1:] & inside[0]
    lines = shapely.linestrings(np.stack([np.broadcast_to(pts[0], bs.shape), bs], axis=1))
    free &= clear_of_obstacles(lines, world, r)
    return free


def _segment_is_free(a, b, world):
    return bool(_segments_free(a, b, world)[0])


def _resample(path, spacing):
    """The polyline with points added so that no segment is longer than ``spacing``."""
    out = [path[:1]]
    for a, b in zip(path[:-1], path[1:]):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / spacing)))
        out.append(a + (b - a) * (np.arange(1, n + 1) / n)[:, None])
    return np.concatenate(out)


def shortcut_path(path, world, margin: float = 0.05) -> np.ndarray:
    """Greedy shortcuts for a 2-D path in ``world``: from the first point, jump to the
    farthest later point that a straight segment reaches with the robot at least ``margin``
    metres clear of everything, and repeat from there. Where no such jump exists (the path
    itself runs closer than ``margin``), the path's own next point is kept. The result is a
    subsequence of the points, from the first to the last: the loops of random-walk
    escapes and the zig-zags of an oscillation are cut.

    Examples:
      >>> import numpy as np
      >>> from potnav import worlds
      >>> shortcut_path(np.array([[1.0, 1.0], [2.0, 1.5], [3.0, 1.0], [9.0, 9.0]]),
      ...               worlds.load("open")).tolist()
      [[1.0, 1.0], [9.0, 9.0]]
    """
    path = _dedupe(check_finite("shortcut_path", "path", path).astype(float))
    if path.ndim != 2 or path.shape[1] != 2:
        fail("shortcut_path", "path", "of shape [n, 2]", got=f"shape {path.shape}")
    margin = positive("shortcut_path", "margin", margin, zero=True)
    keep, i = [0], 0
    while i < len(path) - 1:
        free = _segments_free(path[i], path[i + 1 :], world, margin)
        later = np.nonzero(free)[0]
        i = i + 1 + (int(later[-1]) if len(later) else 0)
        keep.append(i)
    return path[keep]


def simplify_path(path, tolerance: float, world=None) -> np.ndarray:
    """Douglas-Peucker simplification that keeps every point within ``tolerance`` of the
    result and, with a ``world`` (2-D paths), never shortcuts through an obstacle."""
    path = _dedupe(check_finite("simplify_path", "path", path).astype(float))
    tol = float(check_positive("simplify_path", "simplify", tolerance))
    if world is not None and path.shape[1] != 2:
        raise ParameterError("simplify_path: a world goes with 2-D paths")
    if len(path) <= 2:
        return path
    keep = np.zeros(len(path), bool)
    keep[[0, -1]] = True
    stack = [(0, len(path) - 1)]
    while stack:
        i, j = stack.pop()
        if j - i < 2:
            continue
        a, b = path[i], path[j]
        ab = b - a
        L2 = ab @ ab
        mid = path[i + 1 : j]
        tpar = np.clip(((mid - a) @ ab) / L2, 0, 1) if L2 > 0 else np.zeros(len(mid))
        dist = np.linalg.norm(mid - (a + tpar[:, None] * ab), axis=1)
        k = int(np.argmax(dist))
        if dist[k] <= tol and (world is None or _segment_is_free(a, b, world)):
            continue
        split = i + 1 + k
        keep[split] = True
        stack += [(i, split), (split, j)]
    return path[keep]


#: The spacing of the clearance check along a timed curve, metres: the robot moves at most
#: this far between two checked positions, so a clearance above half of it at every one of
#: them keeps the whole curve clear (distances are 1-Lipschitz).
CLEARANCE_RESOLUTION = 1.0e-3
#: Rounds of refinement (blends halved, TOPP's curve pulled to the polyline) before giving up.
CLEARANCE_ROUNDS = 24


class PathNotClear(ParameterError):
    """The polyline itself comes within the robot's radius of an obstacle or a wall, so no
    timing along it keeps the robot clear."""


def trajectory_clearance(tr: Trajectory, world, resolution: float = CLEARANCE_RESOLUTION):
    """The clearance of the robot along a timed 2-D trajectory in ``world``.

    Positions are taken at most ``resolution`` metres apart along the curve (time steps from
    the exact peak speed) and measured exactly (:func:`worlds.clearances`: circles in closed
    form, polygons by shapely). Returns ``(clearance, position, clear)``: the least sampled
    clearance (metres beyond the robot's radius), where it occurs, and whether the whole
    curve is clear (every sample more than ``resolution / 2`` clear: between samples the
    robot is at most that much nearer).
    """
    if tr.n_axes != 2:
        raise ParameterError("trajectory_clearance: a world goes with 2-D trajectories")
    q = _curve_samples(tr, resolution)
    c = clearances(world, q)
    i = int(np.argmin(c))
    return float(c[i]), q[i], bool(c[i] > 0.5 * resolution)


def _curve_samples(tr, resolution):
    if tr.pp is None:
        return tr.sample([0.0]).q
    speed = float(np.linalg.norm(tr.limits().v)) if tr.duration > 0 else 0.0
    speed = speed if np.isfinite(speed) else float(np.max(np.abs(tr.sample(tr.knots).qd)))
    n = int(min(max(2, np.ceil(tr.duration * speed / resolution) + 1), 5e7))
    return tr.sample(np.linspace(0.0, tr.duration, n)).q


def _check_polyline(pts, world):
    free = _segments_free_pairs(pts, world)
    if not free.all():
        i = int(np.nonzero(~free)[0][0])
        raise PathNotClear(
            f"time_parameterise: the path itself comes within the robot's radius "
            f"of an obstacle or wall between points {i} {pts[i].round(3).tolist()} "
            f"and {i + 1} {pts[i + 1].round(3).tolist()}: no timing along it keeps "
            "the robot clear"
        )


def _segments_free_pairs(pts, world) -> np.ndarray:
    """``[n - 1]``: whether each segment ``pts[k] -> pts[k + 1]`` is clear (shapely)."""
    import shapely

    r = world.robot_radius
    free = inside_walls(pts, world, r)
    free = free[:-1] & free[1:]
    lines = shapely.linestrings(np.stack([pts[:-1], pts[1:]], axis=1))
    free &= clear_of_obstacles(lines, world, r)
    return free


def _triangles_free(tri, world) -> np.ndarray:
    """``[m]``: whether the robot clears every triangle ``tri`` ``[m, 3, 2]`` (the hull of a
    blend) by its radius (shapely)."""
    import shapely

    r = world.robot_radius
    free = inside_walls(tri.reshape(-1, 2), world, r).reshape(-1, 3).all(axis=1)
    polys = shapely.polygons(np.concatenate([tri, tri[:, :1]], axis=1))
    free &= clear_of_obstacles(polys, world, r)
    return free


def _blended_clear(pts, v, a, shape, j, corners, corner_angle, world):
    """The blended trajectory with every blend's triangle clear: blends that touch anything
    are halved, and after :data:`CLEARANCE_ROUNDS` the robot stops at that corner."""
    cap = np.full(len(pts), np.inf)
    for _ in range(CLEARANCE_ROUNDS):
        tr = blended(pts, v, a, shape, j, corners, corner_angle, cap)
        ell = tr.info["blend_length"]
        k = np.nonzero(ell[1:-1] > 0)[0] + 1
        if not len(k):
            return tr
        u0 = (pts[k] - pts[k - 1]) / np.linalg.norm(pts[k] - pts[k - 1], axis=1)[:, None]
        u1 = (pts[k + 1] - pts[k]) / np.linalg.norm(pts[k + 1] - pts[k], axis=1)[:, None]
        tri = np.stack([pts[k] - ell[k, None] * u0, pts[k], pts[k] + ell[k, None] * u1], axis=1)
        bad = ~_triangles_free(tri, world)
        if not bad.any():
            return tr
        cap[k[bad]] = 0.5 * ell[k[bad]]
    cap[k[bad]] = 0.0
    return blended(pts, v, a, shape, j, corners, corner_angle, cap)


def _topp_clear(pts, v, a, world):
    """TOPP along the PCHIP curve, pulled towards the polyline where it may come too close:
    see :func:`_pieces_free`; round each corner of a piece that fails, points are added on
    both segments a quarter of the shorter one from it, which confines the curve there to
    ever smaller boxes round the (clear) polyline."""
    for _ in range(CLEARANCE_ROUNDS):
        free = _pieces_free(pts, world)
        if free.all():
            return topp(pts, v, a)
        k = np.nonzero(~free)[0]
        corners = np.unique(np.clip(np.concatenate([k, k + 1]), 1, len(pts) - 2))
        pts = _pull_corners(pts, corners)
    i = int(np.nonzero(~free)[0][0])
    raise ParameterError(
        f"time_parameterise: the TOPP curve could not be kept clear near "
        f"{pts[i].round(3).tolist()} after {CLEARANCE_ROUNDS} refinements"
    )


def _pieces_free(pts, world) -> np.ndarray:
    """``[n - 1]``: whether TOPP's curve between ``pts[k]`` and ``pts[k + 1]`` is certainly
    clear, exactly: a PCHIP piece whose end tangents are the segment's own direction is the
    segment, tested as such; any other stays in its segment's bounding box (PCHIP is
    monotone on every interval), which is tested instead (shapely)."""
    import shapely

    straight = np.zeros(len(pts) - 1, bool)
    cuts = reversals(pts)
    for i, k in zip(np.r_[0, cuts], np.r_[cuts, len(pts) - 1]):  # the parts topp() times
        curve = geometry(pts[i : k + 1])
        d = curve(curve.x, 1)
        sec = np.diff(pts[i : k + 1], axis=0) / np.diff(curve.x)[:, None]
        tol = 1e-9
        straight[i:k] = (np.max(np.abs(d[:-1] - sec), axis=1) <= tol) & (
            np.max(np.abs(d[1:] - sec), axis=1) <= tol
        )
    free = _segments_free_pairs(pts, world)
    lo, hi = np.minimum(pts[:-1], pts[1:]), np.maximum(pts[:-1], pts[1:])
    boxes = shapely.box(lo[:, 0], lo[:, 1], hi[:, 0], hi[:, 1])
    r = world.robot_radius
    corners = np.stack([lo, np.c_[lo[:, 0], hi[:, 1]], hi, np.c_[hi[:, 0], lo[:, 1]]], axis=1)
    box_free = inside_walls(corners.reshape(-1, 2), world, r).reshape(-1, 4).all(axis=1)
    box_free &= clear_of_obstacles(boxes, world, r)
    return np.where(straight, free, box_free)


def _pull_corners(pts, corners):
    """``pts`` with two points added round each corner index: a quarter of the shorter
    adjacent segment before and after it."""
    add = []
    for k in corners:
        d = 0.25 * min(np.linalg.norm(pts[k] - pts[k - 1]), np.linalg.norm(pts[k + 1] - pts[k]))
        u0 = (pts[k] - pts[k - 1]) / np.linalg.norm(pts[k] - pts[k - 1])
        u1 = (pts[k + 1] - pts[k]) / np.linalg.norm(pts[k + 1] - pts[k])
        add += [(k - 0.5, pts[k] - d * u0), (k + 0.5, pts[k] + d * u1)]
    order = np.argsort(
        np.concatenate([np.arange(len(pts), dtype=float), [i for i, _ in add]]), kind="stable"
    )
    return np.concatenate([pts, np.array([p for _, p in add]).reshape(-1, pts.shape[1])])[order]


def time_parameterise(
    path,
    *,
    v_max,
    a_max,
    j_max=None,
    profile: str = "topp",
    corners: str | None = None,
    corner_angle: float = 0.1,
    simplify: float | None = None,
    shortcut: float | None = None,
    world=None,
) -> Trajectory:
    """A timed, limit-respecting trajectory along ``path`` (``[n, n_axes]``), rest to rest.

    Args:
      path: the points, e.g. ``DescentResult.path[: n_steps + 1]``.
      v_max, a_max: limits: per axis ``[n_axes]`` (or scalars) for ``topp``; for the
        arc-length profiles the speed and acceleration magnitudes (the smallest entry if
        given per axis; every axis is then within it too).
      j_max: the jerk limit, for ``scurve`` only (the other profiles do not bound the jerk,
        and refuse a limit they would not enforce).
      profile: one of :data:`PROFILES` (see the module docstring).
      corners: the arc-length profiles: ``"blend"`` (the default) or ``"stop"`` (see
        :data:`CORNERS`); ``topp`` shapes its corners itself and refuses it.
      corner_angle: with ``corners="stop"``: come to rest at corners turning by more than
        this, radians; blend the rest.
      simplify: Douglas-Peucker tolerance, metres (None: keep every point).
      shortcut: with a ``world``: cut the path short by :func:`shortcut_path` with this
        clearance margin, metres (None: no shortcuts). For ``topp`` the shortcut polyline is
        then resampled every ``shortcut`` metres (at most 0.25 m), so that the interpolation
        bends only near the corners, well within the margin.
      world: a :class:`worlds.World` (2-D paths): the shortened path stays clear, and the
        timed curve keeps the robot clear (see the module docstring); :class:`PathNotClear`
        when the polyline itself is not. Without a world no clearance is guaranteed.

    Returns:
      A :class:`Trajectory`; ``info`` holds ``path`` (the points used), ``profile``, and with
      a world ``clearance`` (the least clearance along the timed curve, metres). ``tr.duration``
      and ``tr.limits()`` are the duration and the limit report.

    Examples:
      >>> import numpy as np
      >>> tr = time_parameterise(np.array([[0.0, 0.0], [1.0, 0.0]]), v_max=1.0, a_max=1.0,
      ...                        profile="trapezoidal")
      >>> tr.duration
      2.0
    """
    one_of("time_parameterise", "profile", profile, PROFILES)
    path = check_finite("time_parameterise", "path", path).astype(float)
    if path.ndim == 1:
        path = path[:, None]
    if path.ndim != 2 or len(path) < 1:
        fail(
            "time_parameterise",
            "path",
            "of shape [n, n_axes] with n >= 1",
            got=f"shape {path.shape}",
        )
    n_axes = path.shape[1]
    v = np.broadcast_to(check_positive("time_parameterise", "v_max", v_max), (n_axes,)).astype(
        float
    )
    a = np.broadcast_to(check_positive("time_parameterise", "a_max", a_max), (n_axes,)).astype(
        float
    )
    j, corners, corner_angle = _profile_options(profile, j_max, corners, corner_angle)
    if world is not None and n_axes != 2:
        raise ParameterError("time_parameterise: a world goes with 2-D paths")
    pts = _path_to_time(path, simplify, shortcut, world, profile)
    info = {"path": pts, "profile": profile}
    if profile != "topp":
        info.update(corners=corners)
    if len(pts) < 2:
        tr = Trajectory(None, hold=pts[0], info=info)
        if world is not None:
            tr.info.update(clearance=float(clearances(world, pts)[0]), clear=True)
        return tr
    length = float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))
    if world is not None:
        _check_polyline(pts, world)
    if profile == "topp":
        tr = _topp_clear(pts, v, a, world) if world is not None else topp(pts, v, a)
    else:
        shape_args = (float(v.min()), float(a.min()), profile, j, corners, corner_angle)
        if world is not None:
            tr = _blended_clear(pts, *shape_args, world)
        else:
            tr = blended(pts, *shape_args)
    tr.info.update(info)
    _within_range(tr, length)
    if world is not None:
        # Guaranteed by construction (segments and blend hulls exact, TOPP's curve sampled
        # with a bound); measured once more on the timed curve, never returned if it fails.
        clearance, where, _ = trajectory_clearance(tr, world)
        if clearance <= 0:
            raise ParameterError(
                f"time_parameterise: the timed curve touches at "
                f"{where.round(3).tolist()} (clearance {clearance:.3g} m)"
            )
        tr.info.update(clearance=clearance, clear=True)
    return tr


def _profile_options(profile, j_max, corners, corner_angle):
    """The jerk limit (scurve's only), the corner mode and angle (the arc-length
    profiles' only) of ``profile``, checked: ``(j, corners, corner_angle)``."""
    j = None
    if profile == "scurve":
        if j_max is None:
            raise ParameterError("time_parameterise: the scurve profile needs j_max")
        j = float(np.min(check_positive("time_parameterise", "j_max", j_max)))
    elif j_max is not None:
        raise ParameterError(
            f"time_parameterise: j_max is enforced by the scurve profile only; "
            f"profile {profile!r} does not limit the jerk, so the limit would "
            "not hold: leave j_max out or use scurve"
        )
    if profile == "topp":
        if corners is not None:
            raise ParameterError(
                "time_parameterise: corners is for the arc-length profiles; topp "
                "shapes its corners itself (the PCHIP curve)"
            )
    else:
        corners = "blend" if corners is None else corners
        one_of("time_parameterise", "corners", corners, CORNERS)
        corner_angle = float(positive("time_parameterise", "corner_angle", corner_angle, zero=True))
    return j, corners, corner_angle


def _path_to_time(path, simplify, shortcut, world, profile):
    """The polyline that gets timed: ``path`` without repeated points, simplified and
    shortcut as asked (keeping clear of ``world``)."""
    pts = _dedupe(path)
    if simplify is not None:
        pts = simplify_path(pts, simplify, world)
    if shortcut is not None:
        if world is None:
            raise ParameterError("time_parameterise: shortcut needs the world")
        margin = float(check_finite("time_parameterise", "shortcut", shortcut))
        pts = shortcut_path(pts, world, margin)
        if profile == "topp" and margin > 0:
            pts = _resample(pts, min(margin, 0.25))
    return pts


def _within_range(tr, length):
    """``tr`` (a trajectory or a duration), refused when it lasts longer than timing's
    range: the limits are too small for the path."""
    T = tr if isinstance(tr, float) else tr.duration
    if T > POSITIVE_RANGE[1]:
        raise ParameterError(
            f"time_parameterise: the path of {length:g} m would take {T:.3g} s "
            f"under these limits, more than {POSITIVE_RANGE[1]:g} s; raise v_max "
            "and a_max"
        )
    return tr
