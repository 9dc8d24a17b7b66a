r"""From a path (a polyline, e.g. a descent's positions) to a timed trajectory.

``time_parameterise(path, v_max=..., a_max=..., profile=...)``:

* ``profile="trapezoidal"``, ``"scurve"`` or ``"quintic"``: one 1-D profile of the arc length
  ``s(t)`` along the polyline, rest to rest, within the speed ``v_max`` and tangential
  acceleration ``a_max`` (``j_max`` for the S-curve); the positions follow the polyline
  exactly, so at its corners the direction of motion turns at once (fine for densely sampled
  paths; for corners, use ``"topp"``).
* ``profile="topp"``: minimum time under per-axis velocity and acceleration limits along the
  whole path. The points are interpolated in arc length, q(s), by a shape-preserving cubic
  (PCHIP, C1): between two points each coordinate stays between its two values, so the curve
  never leaves the box of its segment's ends (a C2 spline through sparse points can swing
  metres wide of the polyline, and through an obstacle). The limits
  become bounds on the path speed and acceleration :math:`\dot s, \ddot s`
  (:math:`|q_i'\dot s| \le v_i`, :math:`|q_i'\ddot s + q_i''\dot s^2| \le a_i`), and the
  classic forward (accelerate) and backward (decelerate) passes over :math:`x = \dot s^2` on a
  grid give the fastest speed profile (Bobrow; Pham's TOPP-RA is the modern form). Each
  axis's acceleration budget is split, half for turning and half along the path, which
  decouples the bounds (at most a factor sqrt(2) slower than the coupled optimum).
  Zig-zags of an oscillating descent are curvature, and are slowed for. The result is checked
  against the limits analytically and stretched in time if rounding left it over.

``simplify``: Douglas-Peucker with tolerance ``simplify`` metres first; with a ``world``, a
shortcut is kept only if the robot (its radius) stays clear of every obstacle and wall along
it (shapely), so simplification never cuts a corner into an obstacle.

``shortcut`` (with a ``world``): greedy visibility shortcuts (:func:`shortcut_path`) that
keep the robot ``shortcut`` metres clear; they cut the loops of random-walk escapes and
the zig-zags of oscillations, which Douglas-Peucker keeps (they are not near a line).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.polynomial import polynomial as P
from scipy.interpolate import PchipInterpolator, PPoly

from navigation.timing.profiles import scurve, trapezoidal
from navigation.timing.trajectory import POSITIVE_RANGE, Trajectory, check_finite, check_positive
from worlds.checks import ParameterError, fail, one_of, positive

__all__ = ["time_parameterise", "simplify_path", "shortcut_path", "PROFILES"]

PROFILES = ("trapezoidal", "scurve", "quintic", "topp")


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
    xmin, ymin, xmax, ymax = world.bounds
    pts = np.concatenate([np.asarray(a, float)[None], bs])
    inside = np.min([pts[:, 0] - xmin, xmax - pts[:, 0], pts[:, 1] - ymin, ymax - pts[:, 1]],
                    axis=0) > r  # the box is convex: both ends inside keeps the segment in
    free = inside[1:] & inside[0]
    lines = shapely.linestrings(np.stack([np.broadcast_to(pts[0], bs.shape), bs], axis=1))
    for o in world.obstacles:
        if o.is_circle:
            free &= shapely.distance(shapely.Point(o.shape.center), lines) - o.shape.radius > r
        else:
            free &= ~shapely.intersects(o.shape, lines) & (shapely.distance(o.shape, lines) > r)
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
      >>> import numpy as np, worlds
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
        free = _segments_free(path[i], path[i + 1:], world, margin)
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
        mid = path[i + 1:j]
        tpar = np.clip(((mid - a) @ ab) / L2, 0, 1) if L2 > 0 else np.zeros(len(mid))
        dist = np.linalg.norm(mid - (a + tpar[:, None] * ab), axis=1)
        k = int(np.argmax(dist))
        if dist[k] <= tol and (world is None or _segment_is_free(a, b, world)):
            continue
        split = i + 1 + k
        keep[split] = True
        stack += [(i, split), (split, j)]
    return path[keep]


def _compose(poly_s, shift, coeffs_q):
    """Coefficients (low to high) of q(s(t)) for q a polynomial in (s - shift)."""
    inner = P.polysub(poly_s, [shift])
    out = np.zeros(1)
    power = np.ones(1)
    for c in coeffs_q:  # low to high
        out = P.polyadd(out, c * power)
        power = P.polymul(power, inner)
    return out


def _along_polyline(s_traj: Trajectory, path, s_knots):
    """q(t) for s(t) a 1-D trajectory along the polyline with vertices ``path`` at arc
    lengths ``s_knots``: pieces split wherever s(t) passes a vertex."""
    pp = s_traj.pp
    pieces_t, pieces_c = [0.0], []
    d = path.shape[1]
    seg_dir = np.diff(path, axis=0) / np.diff(s_knots)[:, None]
    for i in range(pp.c.shape[1]):
        t0, t1 = pp.x[i], pp.x[i + 1]
        cs = pp.c[::-1, i, 0]  # low to high, local time
        s0, s1 = np.polyval(cs[::-1], 0.0), np.polyval(cs[::-1], t1 - t0)
        inside = np.flatnonzero((s_knots > s0 + 1e-12) & (s_knots < s1 - 1e-12))
        cuts = [0.0]
        for sk in s_knots[inside]:
            r = np.roots((cs - np.r_[sk, np.zeros(len(cs) - 1)])[::-1])
            r = np.real(r[(np.abs(np.imag(r)) < 1e-9) & (np.real(r) > -1e-12) & (np.real(r) < t1 - t0 + 1e-12)])
            cuts.append(float(np.clip(r.min(), 0, t1 - t0)) if len(r) else cuts[-1])
        cuts.append(t1 - t0)
        for a, b in zip(cuts[:-1], cuts[1:]):
            if b - a <= 1e-15:
                continue
            # Re-centre s at the sub-piece start.
            sub = np.array([np.polyval(np.polyder(cs[::-1], k), a) / math.factorial(k)
                            if k < len(cs) else 0.0 for k in range(len(cs))])
            s_mid = np.polyval(cs[::-1], 0.5 * (a + b))
            seg = int(np.clip(np.searchsorted(s_knots, s_mid) - 1, 0, len(seg_dir) - 1))
            c = np.zeros((len(cs), d))
            for ax in range(d):
                q = _compose(sub, s_knots[seg], [path[seg, ax], seg_dir[seg, ax]])
                c[: len(q), ax] = q
            pieces_c.append(c[::-1])
            pieces_t.append(t0 + b)
    return Trajectory(PPoly(np.stack(pieces_c, axis=1), np.asarray(pieces_t)))


def _stretch(tr: Trajectory, k: float) -> Trajectory:
    """The same path k >= 1 times slower: velocity / k, acceleration / k², jerk / k³."""
    c = tr.pp.c.copy()
    order = c.shape[0]
    for m in range(order):
        c[m] /= k ** (order - 1 - m)
    return Trajectory(PPoly(c, tr.pp.x * k), info=tr.info)


def _topp(path, v, a, grid_per_segment=2):
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    spline = PchipInterpolator(s, path, axis=0)
    # At least grid_per_segment intervals per segment, and none longer than 1/2000 of the
    # path: the speed profile is exact only at grid points, so a long segment on a coarse
    # grid would brake over its whole length instead of as late as the limits allow.
    h = s[-1] / 2000
    fine = np.concatenate([np.linspace(s[i], s[i + 1], max(grid_per_segment,
                                                              int(np.ceil((s[i + 1] - s[i]) / h))) + 1)[:-1]
                           for i in range(len(s) - 1)] + [s[-1:]])
    d1, d2 = spline(fine, 1), spline(fine, 2)
    ds = np.diff(fine)

    # Each axis's acceleration budget is split: half for turning (q'' s'^2), half along the
    # path (q' s''). The bounds then decouple: |s''| <= ab and s'^2 <= the velocity curve,
    # and the passes below are exact for them (coupled bounds make the greedy passes stall).
    d1a = np.maximum(np.abs(d1), 1e-12)
    d2a = np.maximum(np.abs(d2), 1e-300)
    ab = np.min(np.where(np.abs(d1) > 1e-12, 0.5 * a / d1a, np.inf), axis=1)
    turn = np.min(np.where(np.abs(d2) > 1e-300, 0.5 * a / d2a, np.inf), axis=1)
    speed = np.min(np.where(np.abs(d1) > 1e-12, (v / d1a) ** 2, np.inf), axis=1)
    mvc = np.minimum(speed, turn)
    # Backward: the fastest from which the robot can still brake to rest at the end.
    K = np.zeros(len(fine))
    for k in range(len(fine) - 2, -1, -1):
        K[k] = min(mvc[k], K[k + 1] + 2 * ab[k] * ds[k])
    # Forward: accelerate as hard as allowed while staying below that.
    x = np.zeros(len(fine))
    for k in range(len(fine) - 1):
        x[k + 1] = min(K[k + 1], x[k] + 2 * ab[k] * ds[k])
    rt = np.sqrt(np.maximum(x, 0.0))
    dt = 2 * ds / np.maximum(rt[:-1] + rt[1:], 1e-300)
    sdd = (x[1:] - x[:-1]) / (2 * ds)
    # q(t) on each grid interval: the spline's cubic in s composed with s(t), degree 6,
    # for every interval at once: with u(t) = s(t) - x_j = a0 + a1 t + a2 t², q = sum c_m u^m.
    knots = np.concatenate([[0.0], np.cumsum(dt)])
    K = len(dt)
    j = np.clip(np.searchsorted(spline.x, 0.5 * (fine[:-1] + fine[1:])) - 1, 0, spline.c.shape[1] - 1)
    u = np.stack([fine[:-1] - spline.x[j], rt[:-1], 0.5 * sdd], axis=1)  # [K, 3], low to high

    def mul(p, q):  # row-wise polynomial products, low to high
        out = np.zeros((K, p.shape[1] + q.shape[1] - 1))
        for i in range(p.shape[1]):
            out[:, i:i + q.shape[1]] += p[:, i:i + 1] * q
        return out

    u2 = mul(u, u)
    powers = [np.ones((K, 1)), u, u2, mul(u2, u)]
    c = np.zeros((7, K, path.shape[1]))
    for m, pw in enumerate(powers):  # spline.c is high to low: c_m is row 3 - m
        cm = spline.c[3 - m][j]  # [K, n_axes]
        c[7 - pw.shape[1]:] += (pw[:, ::-1].T)[:, :, None] * cm[None]
    return Trajectory(PPoly(c, knots))


def time_parameterise(path, *, v_max, a_max, j_max=None, profile: str = "topp",
                      simplify: float | None = None, shortcut: float | None = None,
                      world=None) -> Trajectory:
    """A timed, limit-respecting trajectory along ``path`` (``[n, n_axes]``), rest to rest.

    Args:
      path: the points, e.g. ``DescentResult.path[: n_steps + 1]``.
      v_max, a_max: limits: per axis ``[n_axes]`` (or scalars) for ``topp``; for the
        arc-length profiles the speed and tangential acceleration along the path (the
        smallest entry if given per axis).
      j_max: the jerk limit of the S-curve.
      profile: one of :data:`PROFILES` (see the module docstring).
      simplify: Douglas-Peucker tolerance, metres (None: keep every point).
      shortcut: with a ``world``: cut the path short by :func:`shortcut_path` with this
        clearance margin, metres (None: no shortcuts). For ``topp`` the shortcut polyline is
        then resampled every ``shortcut`` metres (at most 0.25 m), so that the interpolation
        bends only near the corners, well within the margin.
      world: a :class:`worlds.World`; with ``simplify`` or ``shortcut``, the shortened path
        stays clear of obstacles.

    Returns:
      A :class:`Trajectory`; ``info`` holds ``path`` (the points used) and ``profile``.
      ``tr.duration`` and ``tr.limits()`` are the duration and the limit report.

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
        fail("time_parameterise", "path", "of shape [n, n_axes] with n >= 1", got=f"shape {path.shape}")
    n_axes = path.shape[1]
    v = np.broadcast_to(check_positive("time_parameterise", "v_max", v_max), (n_axes,)).astype(float)
    a = np.broadcast_to(check_positive("time_parameterise", "a_max", a_max), (n_axes,)).astype(float)
    if profile == "scurve":
        if j_max is None:
            raise ParameterError("time_parameterise: the scurve profile needs j_max")
        j = float(np.min(check_positive("time_parameterise", "j_max", j_max)))
    pts = _dedupe(path)
    if world is not None and simplify is None and shortcut is None:
        raise ParameterError("time_parameterise: a world is used to simplify or shortcut safely; "
                             "give simplify or shortcut too")
    if simplify is not None:
        pts = simplify_path(pts, simplify, world)
    if shortcut is not None:
        if world is None:
            raise ParameterError("time_parameterise: shortcut needs the world")
        margin = float(check_finite("time_parameterise", "shortcut", shortcut))
        pts = shortcut_path(pts, world, margin)
        if profile == "topp" and margin > 0:
            pts = _resample(pts, min(margin, 0.25))
    info = {"path": pts, "profile": profile}
    if len(pts) < 2:
        return Trajectory(None, hold=pts[0], info=info)
    if profile == "topp":
        tr = _topp(pts, v, a)
        rep = tr.limits()
        k = max(1.0, float(np.max(rep.v / v)), float(np.sqrt(np.max(rep.a / a))))
        if k > 1.0:
            tr = _stretch(tr, k * (1 + 1e-12))
        tr.info.update(info, stretched=k)
        return _within_range(tr, float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1))))
    s_knots = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    L = float(s_knots[-1])
    vs, as_ = float(v.min()), float(a.min())
    if profile == "trapezoidal":
        s_tr = trapezoidal(0.0, L, v_max=vs, a_max=as_)
    elif profile == "scurve":
        s_tr = scurve(0.0, L, v_max=vs, a_max=as_, j_max=j)
    else:  # quintic: the shortest T with peak speed 15L/8T and peak acceleration 10L/(sqrt(3) T²)
        from navigation.timing.profiles import quintic
        T = max(15 * L / (8 * vs), np.sqrt(10 * L / (np.sqrt(3) * as_)))
        # (No shorter than timing's least duration: slower is within the limits too.)
        s_tr = quintic(0.0, L, _within_range(max(float(T), POSITIVE_RANGE[0]), L))
    tr = _along_polyline(s_tr, pts, s_knots)
    tr.info.update(info)
    return _within_range(tr, L)


def _within_range(tr, length):
    """``tr`` (a trajectory or a duration), refused when it lasts longer than timing's
    range: the limits are too small for the path."""
    T = tr if isinstance(tr, float) else tr.duration
    if T > POSITIVE_RANGE[1]:
        raise ParameterError(f"time_parameterise: the path of {length:g} m would take {T:.3g} s "
                             f"under these limits, more than {POSITIVE_RANGE[1]:g} s; raise v_max "
                             "and a_max")
    return tr
