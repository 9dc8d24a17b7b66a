r"""Time-optimal timing along a geometric path under per-axis limits: TOPP-RA.

The path is a curve :math:`q(s)` through the points, in arc length of the polyline. The
limits :math:`|\dot q_i| \le v_i`, :math:`|\ddot q_i| \le a_i` become, with
:math:`\dot q = q'\dot s` and :math:`\ddot q = q'\ddot s + q''\dot s^2`, linear bounds on
:math:`(u, x) = (\ddot s, \dot s^2)` at every point of a grid in :math:`s`. The
reachability analysis of TOPP-RA (Pham and Pham, "A new approach to time-optimal path
parameterization based on reachability analysis", IEEE T-RO 2018) computes the controllable
sets backward from rest at the end, then the greedy forward pass inside them, so it never
stalls; we use the ``toppra`` package, the authors' implementation, for these passes, with
one change: PCHIP's second derivative steps at its knots, so the acceleration bound is
imposed with q'' from both sides of every grid point (toppra's stock constraint takes the
right side only, and its timing then exceeds the limit just before each knot).

Between grid points :math:`\ddot s` is constant, so :math:`s(t)` is a quadratic in time and
:math:`q(s(t))` (a cubic of a quadratic) is an exact polynomial of degree 6 per grid interval.
The grid enforces the limits at its points only: where the exact peaks inside an interval
exceed a limit, the interval is halved and TOPP-RA run again; what is left is removed by
stretching the trajectory in time by the smallest factor that brings every exact peak
(:meth:`Trajectory.limits`) within its limit (a fraction of a percent;
``info["stretched"]`` says how much).

Geometry: a shape-preserving cubic (PCHIP, C1) through the points: between two points each
coordinate stays between its two values, so the curve stays in the bounding box of each
segment (a C2 spline through sparse points can swing metres wide of the polyline). That is
no clearance guarantee: with a ``world``, :func:`navigation.timing.time_parameterise`
checks the curve and refines it where it comes too close.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import PchipInterpolator, PPoly

from potnav.navigation.timing.trajectory import Trajectory, concatenate
from potnav.worlds.checks import ParameterError

__all__ = ["topp", "geometry", "grid", "toppra_duration"]

#: The grid: at least this many intervals per segment of the polyline, and none longer than
#: the path's length over :data:`GRID_INTERVALS` (the limits hold exactly at grid points).
GRID_PER_SEGMENT = 2
GRID_INTERVALS = 4000


def geometry(points) -> PchipInterpolator:
    """The curve ``q(s)`` through ``points`` ``[n, d]``, in the polyline's arc length."""
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    return PchipInterpolator(s, points, axis=0)


#: Extra grid points at these fractions of an interval from both ends of every segment:
#: PCHIP's second derivative steps at the knots, where TOPP-RA's interpolation scheme (the
#: limits at both ends of an interval of constant sddot) is most conservative; clustering
#: points there brings the duration within 1% of the converged optimum at a quarter of the
#: uniform grid it would otherwise need.
KNOT_FRACTIONS = (0.1, 0.4)


def grid(s, h=None) -> np.ndarray:
    """The grid in arc length for knots ``s``, intervals at most ``h`` long (default: the
    length over :data:`GRID_INTERVALS`): see :data:`GRID_PER_SEGMENT` and
    :data:`KNOT_FRACTIONS`."""
    h = s[-1] / GRID_INTERVALS if h is None else h
    n = np.maximum(GRID_PER_SEGMENT, np.ceil(np.diff(s) / h).astype(int))
    parts = []
    for i in range(len(n)):
        w = (s[i + 1] - s[i]) / n[i]
        ends = [s[i] + f * w for f in KNOT_FRACTIONS] + [s[i + 1] - f * w for f in KNOT_FRACTIONS]
        parts.append(np.sort(np.concatenate([np.linspace(s[i], s[i + 1], n[i] + 1)[:-1], ends])))
    return np.concatenate(parts + [s[-1:]])


def _toppra(curve, v, a, gridpoints, stock=False):
    """``(x, duration, gridpoints)``: ``x = sdot²`` at the grid points (None: the grid toppra
    proposes) from TOPP-RA, with
    the acceleration bounded on both sides of every grid point (``stock``: toppra's own
    constraint, which takes q'' from the right of each point only)."""
    import toppra
    import toppra.algorithm
    import toppra.constraint

    class _Path(toppra.interpolator.AbstractGeometricPath):
        def __call__(self, ss, order=0):
            return curve(ss, order) if order else curve(ss)

        @property
        def dof(self):
            return curve.c.shape[2]

        @property
        def path_interval(self):
            return np.array([curve.x[0], curve.x[-1]])

        @property
        def waypoints(self):
            return None

    class _Acceleration(toppra.constraint.LinearConstraint):
        """|q' u + q'' x| <= a with q'' from both sides of every grid point: PCHIP's second
        derivative steps at its knots, and each interval is bounded by its own piece at both
        ends (TOPP-RA's interpolation scheme pairs point i and i + 1 for interval i)."""

        def __init__(self):
            super().__init__()
            self.dof = curve.c.shape[2]
            self.set_discretization_type(toppra.constraint.DiscretizationType.Interpolation)
            self.identical = True

        def compute_constraint_params(self, path, gridpoints, *args, **kwargs):
            d = self.dof
            ps = curve(gridpoints, 1)
            pss = np.concatenate([_second_left(curve, gridpoints), curve(gridpoints, 2)], axis=1)
            F = np.concatenate([np.eye(2 * d), -np.eye(2 * d)])
            g = np.tile(a, 4)
            return toppra.constraint.linear_constraint.canlinear_colloc_to_interpolate(
                np.concatenate([ps, ps], axis=1),
                pss,
                np.zeros_like(pss),
                F,
                g,
                None,
                None,
                gridpoints,
                identical=True,
            )

    toppra.setup_logging("WARNING")
    vlim = np.stack([-v, v], axis=1)
    inst = toppra.algorithm.TOPPRA(
        [
            toppra.constraint.JointVelocityConstraint(vlim),
            toppra.constraint.JointAccelerationConstraint(np.stack([-a, a], axis=1))
            if stock
            else _Acceleration(),
        ],
        _Path(),
        gridpoints=gridpoints,
        parametrizer="ParametrizeConstAccel",
    )
    out = inst.compute_parameterization(0.0, 0.0)
    sd = out[1]
    if gridpoints is None:
        gridpoints = np.asarray(inst.problem_data.gridpoints, float)
    if sd is None or not np.all(np.isfinite(sd)):
        raise ParameterError(
            "time_parameterise: TOPP-RA found no feasible timing along the path "
            "(a point where the limits allow no motion)"
        )
    x = np.maximum(np.asarray(sd, float), 0.0) ** 2
    rt = np.sqrt(x)
    ds = np.diff(gridpoints)
    return x, float(np.sum(2 * ds / np.maximum(rt[:-1] + rt[1:], 1e-300))), gridpoints


def _second_left(curve, s):
    """q''(s) from the piece on the left of each ``s`` (at a knot: the piece that ends there)."""
    i = np.clip(np.searchsorted(curve.x, s, side="left") - 1, 0, curve.c.shape[1] - 1)
    tau = (s - curve.x[i])[:, None]
    return 6 * curve.c[0, i] * tau + 2 * curve.c[1, i]


def toppra_duration(points, v, a, exact: bool = False) -> float:
    """The ``toppra`` package's duration with its stock joint velocity and acceleration
    constraints, on the same curves (split at :func:`reversals`), units and initial grid as
    :func:`topp`. Its limits hold at the grid points only (and there with q'' from the right
    of each knot), so by the exact report it exceeds them; ``exact``: its timing composed
    exactly as :func:`topp` composes its own and stretched until the exact report holds.
    The reference :func:`topp` is measured against."""
    points, v, a = np.asarray(points, float), np.asarray(v, float), np.asarray(a, float)
    L = float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))
    T0 = float(np.sqrt(L / np.min(a)))
    p, vu, au = points / L, v * T0 / L, a * T0 * T0 / L
    stops = reversals(p)
    total = 0.0
    for i, j in zip(np.r_[0, stops], np.r_[stops, len(p) - 1]):
        curve = geometry(p[i : j + 1])
        x, duration, g = _toppra(curve, vu, au, grid(curve.x, 1.0 / GRID_INTERVALS), stock=True)
        if exact:
            rep = _compose(curve, g, x).limits()
            duration *= max(1.0, float(np.max(rep.v / vu)), float(np.sqrt(np.max(rep.a / au))))
        total += duration
    return total * T0


def _compose(curve, fine, x) -> Trajectory:
    """q(t) on each grid interval: the curve's cubic in s composed with s(t) (a quadratic of
    constant sddot), degree 6, for every interval at once."""
    rt = np.sqrt(np.maximum(x, 0.0))
    ds = np.diff(fine)
    dt = 2 * ds / np.maximum(rt[:-1] + rt[1:], 1e-300)
    sdd = (x[1:] - x[:-1]) / (2 * ds)
    knots = np.concatenate([[0.0], np.cumsum(dt)])
    K = len(dt)
    j = np.clip(np.searchsorted(curve.x, 0.5 * (fine[:-1] + fine[1:])) - 1, 0, curve.c.shape[1] - 1)
    # u(t) = s(t) - x_j = a0 + a1 t + a2 t², low to high.
    u = np.stack([fine[:-1] - curve.x[j], rt[:-1], 0.5 * sdd], axis=1)

    def mul(p, q):  # row-wise polynomial products, low to high
        out = np.zeros((K, p.shape[1] + q.shape[1] - 1))
        for i in range(p.shape[1]):
            out[:, i : i + q.shape[1]] += p[:, i : i + 1] * q
        return out

    u2 = mul(u, u)
    powers = [np.ones((K, 1)), u, u2, mul(u2, u)]
    c = np.zeros((7, K, curve.c.shape[2]))
    for m, pw in enumerate(powers):  # curve.c is high to low: c_m is row 3 - m
        cm = curve.c[3 - m][j]  # [K, n_axes]
        c[7 - pw.shape[1] :] += (pw[:, ::-1].T)[:, :, None] * cm[None]
    return Trajectory(PPoly(c, knots))


def stretch(tr: Trajectory, k: float) -> Trajectory:
    """The same path k >= 1 times slower: velocity / k, acceleration / k², jerk / k³."""
    c = tr.pp.c.copy()
    order = c.shape[0]
    for m in range(order):
        c[m] /= k ** (order - 1 - m)
    return Trajectory(PPoly(c, tr.pp.x * k), info=tr.info)


#: Grid refinement: intervals whose exact peaks exceed a limit by more than this fraction are
#: halved and TOPP-RA run again, at most :data:`REFINE_ROUNDS` times; what is left is
#: removed by stretching the whole trajectory.
REFINE_RTOL = 5.0e-3
REFINE_ROUNDS = 4


def topp(points, v, a) -> Trajectory:
    """The time-optimal trajectory along the PCHIP curve through ``points`` ``[n, d]`` under
    per-axis limits ``v``, ``a`` ``[d]``, rest to rest, within the limits by the exact report.

    The grid starts as :func:`grid`; where the timed curve exceeds a limit between grid
    points, those intervals are halved and TOPP-RA is run again (see
    :data:`REFINE_RTOL`). ``info``: ``stretched`` (the final factor, >= 1),
    ``toppra_duration`` (TOPP-RA's on the final grid), ``grid_points``, ``refinements``.
    """
    # TOPP-RA's tolerances are absolute: give it a path of length 1 and accelerations of 1
    # (time in units of sqrt(L / a)), and scale the result back, so durations do not
    # depend on the units.
    L = float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))
    T0 = float(np.sqrt(L / np.min(a)))
    tr = _topp_unit(points / L, v * T0 / L, a * T0 * T0 / L)
    c = tr.pp.c.copy()
    order = c.shape[0]
    for m in range(order):  # q(t) = L q1(t / T0): the t^p coefficient scales by L / T0^p
        c[m] *= L / T0 ** (order - 1 - m)
    tr.info["toppra_duration"] *= T0
    return Trajectory(PPoly(c, tr.pp.x * T0), info=tr.info)


def _topp_unit(points, v, a) -> Trajectory:
    stops = reversals(points)
    if len(stops):
        length = float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))
        parts = [
            _topp_run(points[i : j + 1], v, a, length / GRID_INTERVALS)
            for i, j in zip(np.r_[0, stops], np.r_[stops, len(points) - 1])
        ]
        tr = concatenate(parts)
        tr.info.update(
            stretched=max(p.info["stretched"] for p in parts),
            toppra_duration=sum(p.info["toppra_duration"] for p in parts),
            grid_points=sum(p.info["grid_points"] for p in parts),
            refinements=max(p.info["refinements"] for p in parts),
            stops=stops,
        )
        return tr
    tr = _topp_run(points, v, a)
    tr.info["stops"] = stops
    return tr


def reversals(points) -> np.ndarray:
    """The interior points where every axis reverses (or stops): there the PCHIP curve's
    tangent vanishes, the path parameter may pass at any speed with the robot at rest, and
    TOPP-RA's grid is ill-conditioned, so the timing comes to rest there instead (each part
    is its own curve)."""
    d = np.diff(points, axis=0)
    rev = np.all(d[:-1] * d[1:] <= 0, axis=1)
    return np.nonzero(rev)[0] + 1


def _topp_run(points, v, a, h=None) -> Trajectory:
    curve = geometry(points)
    fine = grid(curve.x, h)
    x, t_ra = None, None
    for h_try in (1.0, 0.5, 2.0):  # TOPP-RA's LPs can fail on a degenerate grid: try others
        try:
            x, t_ra, _ = _toppra(curve, v, a, fine)
            break
        except ParameterError:
            fine = grid(curve.x, (h or curve.x[-1] / GRID_INTERVALS) * h_try / 2)
    if x is None:
        raise ParameterError(
            "time_parameterise: TOPP-RA found no feasible timing along the path "
            "(its reachability sets could not be computed on any grid)"
        )
    best = None
    for rounds in range(REFINE_ROUNDS + 1):
        tr = _compose(curve, fine, x)
        pv, pa = np.max(tr.piece_peaks(1) / v, axis=1), np.max(tr.piece_peaks(2) / a, axis=1)
        over = np.maximum(pv, pa)
        k = max(1.0, float(pv.max()), float(np.sqrt(pa.max())))  # the stretch that would fix it
        if best is None or tr.duration * k < best[0].duration * best[1]:
            best = (tr, k, t_ra, len(fine), rounds)  # refinement need not improve: keep the best
        bad = over > 1 + REFINE_RTOL
        if not bad.any() or rounds == REFINE_ROUNDS:
            break
        finer = np.sort(np.concatenate([fine, 0.5 * (fine[:-1][bad] + fine[1:][bad])]))
        try:
            x, t_ra, _ = _toppra(curve, v, a, finer)
        except ParameterError:  # keep the grids that worked; the stretch does the rest
            break
        fine = finer
    tr, k, t_ra, n_grid, rounds = best
    rep = tr.limits()  # the exact report, jumps included (velocity is continuous: none)
    k = max(1.0, float(np.max(rep.v / v)), float(np.sqrt(np.max(rep.a / a))))
    if k > 1.0:
        tr = stretch(tr, k * (1 + 1e-12))
    tr.info.update(stretched=k, toppra_duration=t_ra, grid_points=n_grid, refinements=rounds)
    return tr
