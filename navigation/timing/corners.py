r"""Arc-length profiles along a polyline that keep every derivative they claim bounded.

A polyline turns at once at its corners: followed exactly at speed :math:`c > 0`, the
velocity jumps there and the acceleration is unbounded. Here every corner is either
**blended** or **stopped at**:

* *blend*: at corner :math:`p_k` between unit directions :math:`u_{k-1}` and :math:`u_k`, the
  velocity moves in a straight line from :math:`c_k u_{k-1}` to :math:`c_k u_k` in time
  :math:`T_b` (the notes' LSPB via points, Craig sec. 7.3, generalised to any shape of speed
  change), so the blend starts :math:`\ell_k = c_k T_b / 2` before the corner and ends
  :math:`\ell_k` after it, and cuts the corner by at most :math:`\ell_k |u_k - u_{k-1}| / 4`.
  The curve is convex and stays in the triangle :math:`(p_k - \ell_k u_{k-1}, p_k, p_k +
  \ell_k u_k)`, which is what the clearance check tests.
* *stop*: :math:`c_k = 0`; the direction changes at rest, exactly on the polyline.

Between corners the motion is straight, along the polyline, with a speed change from
:math:`c_k` up to a peak (cruise) and down to :math:`c_{k+1}`. A speed change of size
:math:`\Delta` lasts :math:`T(\Delta)` and covers :math:`(c + c') T / 2` (every shape is
symmetric); the profile names its shape :math:`\sigma(\tau)`, the fraction of the velocity
change done at :math:`\tau = t / T`:

* ``trapezoidal``: :math:`\sigma = \tau`, constant acceleration :math:`\Delta / T = a`
  (parabolic blends; the acceleration steps, so the jerk is unbounded);
* ``quintic``: :math:`\sigma = 3\tau^2 - 2\tau^3`, the notes' quintic between states
  (q, v, a = 0), acceleration continuous, peak :math:`1.5 \Delta / T = a`;
* ``scurve``: the jerk-limited double S (jerk phase, constant acceleration, jerk phase).

The corner speeds :math:`c_k` are the largest that every limit allows: at most ``v``; each
blend at most half of each adjacent segment (and the clearance cap); then a backward pass
(can still slow down to :math:`c_{k+1}` within the straight part) and a forward pass (can
reach it from :math:`c_{k-1}`), in closed form. Limits are on the norms: speed
:math:`|\dot q| \le v`, :math:`|\ddot q| \le a`, :math:`|\dddot q| \le j`, which bound every
axis too.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import PPoly

from potnav.navigation.timing.trajectory import Trajectory

__all__ = ["blended", "SHAPES"]

SHAPES = ("trapezoidal", "quintic", "scurve")

#: Durations below this are not emitted as pieces, seconds (timing's least duration is 1e-6 s).
_TINY = 1.0e-12


class _Shape:
    """A speed change's shape for limits ``a`` (and ``j``): its duration for a change of
    ``delta`` (vectorised) and its pieces of sigma on [0, 1]."""

    def __init__(self, name, a, j=None):
        self.name, self.a, self.j = name, float(a), (None if j is None else float(j))

    def duration(self, delta):
        delta = np.abs(np.asarray(delta, float))
        if self.name == "trapezoidal":
            return delta / self.a
        if self.name == "quintic":
            return 1.5 * delta / self.a
        da, dj = delta / self.a, delta / self.j
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(
                dj <= da * da,
                da + np.where(da > 0, dj / np.where(da > 0, da, 1), 0),
                2 * np.sqrt(dj),
            )

    def reach(self, c_end, S):
        """The largest start speed ``c >= c_end`` whose change to ``c_end`` fits in ``S``
        (closed form)."""
        if self.name in ("trapezoidal", "quintic"):
            k = 1.0 if self.name == "trapezoidal" else 1.5
            return np.sqrt(c_end * c_end + 2 * self.a * S / k)
        a, j = self.a, self.j
        # Delta >= a²/j: (2c' + D)(D/a + a/j)/2 = S, a quadratic in D.
        B = 2 * c_end / a + a / j
        C = 2 * c_end * a / j - 2 * S
        D = (-B + np.sqrt(B * B - 4 * C / a)) / (2 / a)
        if D >= a * a / j:
            return c_end + D
        # Delta < a²/j: (2c' + D) sqrt(D/j) = S; with y = sqrt(D): y³ + 2c'y - S sqrt(j) = 0,
        # one real root (Cardano).
        p, q = 2 * c_end, -S * np.sqrt(j)
        r = np.sqrt(q * q / 4 + p**3 / 27)
        y = np.cbrt(-q / 2 + r) + np.cbrt(-q / 2 - r)
        return c_end + y * y

    def pieces(self, delta):
        """Pieces of sigma: ``[(tau0, tau1, coefficients low to high in tau - tau0)]``."""
        if self.name == "trapezoidal":
            return [(0.0, 1.0, np.array([0.0, 1.0]))]
        if self.name == "quintic":
            return [(0.0, 1.0, np.array([0.0, 0.0, 3.0, -2.0]))]
        da, dj = abs(delta) / self.a, abs(delta) / self.j
        # Jerk phases of Tj = dj / da in T = da + Tj, or of half of T = 2 sqrt(dj) each.
        r = dj / (da * da + dj) if dj <= da * da else 0.5
        if r == 0.0:
            return [(0.0, 1.0, np.array([0.0, 1.0]))]
        al = 1.0 / (1.0 - r)
        out = [(0.0, r, np.array([0.0, 0.0, al / (2 * r)]))]
        if r < 0.5:
            out.append((r, 1 - r, np.array([al * r / 2, al])))
        s1 = 1.0 - al * r / 2  # sigma(1 - r), by symmetry
        out.append((1 - r, 1.0, np.array([s1, al, -al / (2 * r)])))
        return out


def _change(q0, va, vb, T, shape, delta):
    """Pieces ``(durations, coefficients [order, m, n] high to low)`` of a velocity change from
    ``va`` to ``vb`` (vectors) in ``T`` s, starting at ``q0``."""
    dv = vb - va
    hs, cs = [], []
    q = np.asarray(q0, float)
    for t0, t1, sig in shape.pieces(delta):
        h = (t1 - t0) * T
        if h <= _TINY:
            continue
        # sigma(t'/T) and its integral in local time t': coefficient m scales by T^-m.
        scale = T ** -np.arange(len(sig))
        s_t = sig * scale  # sigma in t'
        integ = np.concatenate([[0.0], s_t / np.arange(1, len(s_t) + 1)])  # int sigma dt'
        c = np.zeros((len(integ), len(q)))
        c[0] = q
        c[1] += va
        c += integ[:, None] * dv[None, :]
        hs.append(h)
        cs.append(c)
        q = np.polynomial.polynomial.polyval(h, c)  # the end of this piece, [n]
    return hs, cs, q


def _sigma_half_integral(shape, delta):
    """The integral of sigma over [0, 1/2] (the blend's cut of the corner)."""
    total = 0.0
    for t0, t1, sig in shape.pieces(delta):
        hi = min(t1, 0.5)
        if hi <= t0:
            continue
        integ = np.concatenate([[0.0], sig / np.arange(1, len(sig) + 1)])
        total += np.polynomial.polynomial.polyval(hi - t0, integ)
    return total


def blended(
    pts, v, a, shape_name, j=None, corners="blend", corner_angle=0.0, blend_cap=None
) -> Trajectory:
    """The trajectory along the polyline ``pts`` ``[n, d]`` (distinct consecutive points),
    rest to rest, within speed ``v``, acceleration ``a`` (and jerk ``j`` for ``scurve``).

    ``corners``: ``"blend"`` blends every corner; ``"stop"`` comes to rest at every corner
    that turns by more than ``corner_angle`` radians and blends the others. ``blend_cap``
    ``[n]``: the longest each corner's blend may reach along its segments, metres (the
    clearance check shrinks it). ``info`` holds ``corner_speed`` ``[n]``, ``blend_length``
    ``[n]`` and ``deviation`` (the largest cut of a corner, metres).
    """
    shape = _Shape(shape_name, a, j)
    L, u, du, bent, c, ell, S = _corner_speeds(pts, v, shape, corners, corner_angle, blend_cap)
    w = _peak_speeds(c, S, v, shape)
    hs, cs = _pieces(pts, u, du, bent, c, ell, S, w, shape)
    n = len(pts)
    order = max(len(cc) for cc in cs)
    coef = np.zeros((order, len(cs), pts.shape[1]))
    for i, cc in enumerate(cs):  # low to high -> high to low, padded
        coef[order - len(cc) :, i] = cc[::-1]
    knots = np.concatenate([[0.0], np.cumsum(hs)])
    cut = [
        2 * ell[k] * du[k] * _sigma_half_integral(shape, c[k] * du[k])
        for k in range(1, n - 1)
        if bent[k] and c[k] > 0
    ]
    info = {"corner_speed": c, "blend_length": ell, "deviation": float(max(cut, default=0.0))}
    return Trajectory(PPoly(coef, knots), info=info)


def _corner_speeds(pts, v, shape, corners, corner_angle, blend_cap):
    """The speed ``c`` ``[n]`` at each vertex (0 at the ends and stopped corners; at a
    blended corner the most whose blend fits its room and that the straight parts can reach
    and leave), and the geometry it follows from: segment lengths ``L``, directions ``u``,
    the turns' ``|Δu|``, which vertices bend, the blends' reach ``ell`` along each segment
    and the straight parts' lengths ``S``."""
    seg = np.diff(pts, axis=0)
    L = np.linalg.norm(seg, axis=1)
    u = seg / L[:, None]
    n = len(pts)
    du = np.zeros(n)
    du[1:-1] = np.linalg.norm(u[1:] - u[:-1], axis=1)
    turn = np.zeros(n)
    turn[1:-1] = np.arccos(np.clip(np.sum(u[1:] * u[:-1], axis=1), -1.0, 1.0))
    # Speed caps at the vertices: rest at the ends and at stopped corners.
    cap = np.full(n, float(v))
    cap[[0, -1]] = 0.0
    if corners == "stop":
        cap[turn > corner_angle] = 0.0
    room = np.zeros(n)
    room[1:-1] = 0.5 * np.minimum(L[:-1], L[1:])
    if blend_cap is not None:
        room = np.minimum(room, blend_cap)

    def half_length(c):  # the blend's reach along each segment at speed c
        return 0.5 * c * shape.duration(c * du)

    # The largest c whose blend fits its room: bisection (half_length grows with c).
    bent = du > 1e-12
    lo, hi = np.zeros(n), cap.copy()
    fits = half_length(hi) <= room
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        ok = half_length(mid) <= room
        lo, hi = np.where(ok, mid, lo), np.where(ok, hi, mid)
    cap = np.where(bent & ~fits, lo, cap)
    ell = np.where(bent, half_length(cap), 0.0)
    S = L - ell[:-1] - ell[1:]
    c = cap.copy()
    for k in range(n - 2, -1, -1):  # backward: can still slow down to c[k + 1]
        c[k] = min(c[k], float(shape.reach(c[k + 1], max(S[k], 0.0))))
    for k in range(n - 1):  # forward: can speed up to c[k + 1]
        c[k + 1] = min(c[k + 1], float(shape.reach(c[k], max(S[k], 0.0))))
    ell = np.where(bent, half_length(c), 0.0)
    S = np.maximum(L - ell[:-1] - ell[1:], 0.0)
    return L, u, du, bent, c, ell, S


def _dist(shape, c0, c1):
    """The distance covered while the speed changes from ``c0`` to ``c1``."""
    return 0.5 * (c0 + c1) * shape.duration(c1 - c0)


def _peak_speeds(c, S, v, shape):
    """The peak speed ``[n - 1]`` of each straight part between vertex speeds ``c``."""
    n = len(c)

    def dist(c0, c1):
        return _dist(shape, c0, c1)

    # Peak speed per straight part: v if it fits, else bisection (the distance grows with it).
    c0, c1 = c[:-1], c[1:]
    base = np.maximum(c0, c1)
    lo, hi = base.copy(), np.full(n - 1, float(v))
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        ok = dist(c0, mid) + dist(mid, c1) <= S
        lo, hi = np.where(ok, mid, lo), np.where(ok, hi, mid)
    return np.where(dist(c0, hi) + dist(hi, c1) <= S, hi, lo)


def _pieces(pts, u, du, bent, c, ell, S, w, shape):
    """The polynomial pieces ``(durations, coefficients)``, low order first, of the blends
    and of each straight part's speed-up, cruise and slow-down."""
    n = len(pts)

    def dist(c0, c1):
        return _dist(shape, c0, c1)

    hs, cs = [], []
    for k in range(n - 1):
        if k > 0 and bent[k] and c[k] > 0:  # the blend round corner k
            T = float(shape.duration(c[k] * du[k]))
            if T > _TINY:
                h, cc, _ = _change(
                    pts[k] - ell[k] * u[k - 1], c[k] * u[k - 1], c[k] * u[k], T, shape, c[k] * du[k]
                )
                hs.extend(h)
                cs.extend(cc)
        q = pts[k] + ell[k] * u[k]
        T1, T2 = float(shape.duration(w[k] - c[k])), float(shape.duration(w[k] - c[k + 1]))
        cruise = S[k] - dist(c[k], w[k]) - dist(w[k], c[k + 1])
        for va, vb, T in (
            (c[k], w[k], T1),
            (None, None, cruise / w[k] if w[k] > 0 else 0.0),
            (w[k], c[k + 1], T2),
        ):
            if T <= _TINY:
                continue
            if va is None:  # the cruise
                cc = np.zeros((2, pts.shape[1]))
                cc[0], cc[1] = q, w[k] * u[k]
                hs.append(T)
                cs.append(cc)
                q = q + T * w[k] * u[k]
                continue
            h, cc, q = _change(q, va * u[k], vb * u[k], T, shape, vb - va)
            hs.extend(h)
            cs.extend(cc)
    return hs, cs
