r"""Trajectories: a path plus a timing law, as a piecewise polynomial in time (SciPy ``PPoly``).

Notation: ``t`` time in seconds from the start; ``q(t)`` positions ``[n_axes]`` (metres, or
radians or degrees for joints: the code does not care); ``qd``, ``qdd``, ``qddd`` velocity,
acceleration and jerk. A trajectory of ``m`` pieces has knots ``t_0 = 0 < ... < t_m =
duration``; on each piece every axis is one polynomial. NumPy/SciPy only: no JAX here.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from math import factorial
from typing import NamedTuple

import numpy as np
from scipy.interpolate import PPoly

from potnav.worlds.checks import ParameterError, fail, finite, positive

__all__ = [
    "Trajectory",
    "TrajectorySample",
    "LimitReport",
    "Jump",
    "CONTINUITY_RTOL",
    "concatenate",
    "from_pieces",
    "merge_axes",
    "check_positive",
    "check_finite",
    "POSITIVE_RANGE",
    "MAGNITUDE_MAX",
]


#: The range of every positive number timing takes (durations in s, limits in their units
#: per s, s² and s³, tolerances in metres): wide for any robot, narrow enough that the
#: polynomial coefficients (up to distance / duration⁵) stay finite in float64.
POSITIVE_RANGE = (1.0e-6, 1.0e6)
#: The largest magnitude of a position, a speed or a time that timing takes.
MAGNITUDE_MAX = 1.0e9


def check_finite(owner: str, name: str, value) -> np.ndarray:
    """``value`` as floats, refusing NaN, inf and magnitudes over :data:`MAGNITUDE_MAX`."""
    a = finite(owner, name, value, array=True)
    # (The extremes, not |a|: no temporary as large as the input.)
    if a.size and not (-MAGNITUDE_MAX <= a.min() and a.max() <= MAGNITUDE_MAX):
        fail(
            owner,
            name,
            f"of magnitude at most {MAGNITUDE_MAX:g}",
            got=f"{float(np.max(np.abs(a))):g}",
        )
    return a


def _one_piece(cs, s, n):
    """The polynomials of one piece (each ``c`` ``[order, 1, n]``, highest power first) at
    local times ``s`` ``[N, 1]``, summed as SciPy's ``PPoly`` sums them (``0 + c[-1] +
    c[-2] s + c[-3] s^2 + ...``, the powers by repeated products), so the result is
    ``PPoly``'s bit for bit, with the powers of ``s`` shared by the position and its
    derivatives and the sums made in place."""
    out = []
    for c in cs:
        res = np.empty((len(s), n))
        res[:] = 0.0 + c[-1, 0]
        out.append(res)
    z, tmp = s.copy(), np.empty((len(s), n))
    for p in range(1, max(c.shape[0] for c in cs)):
        if p > 1:
            z *= s
        for c, res in zip(cs, out):
            if p < c.shape[0]:
                np.multiply(c[-1 - p, 0], z, out=tmp)
                res += tmp
    return out


def check_positive(owner: str, name: str, value) -> np.ndarray:
    """``value`` as floats, each in :data:`POSITIVE_RANGE`."""
    lo, hi = POSITIVE_RANGE
    return positive(owner, name, value, lo=lo, hi=hi, array=True)


class TrajectorySample(NamedTuple):
    """``q``, ``qd``, ``qdd``, ``qddd``: each ``[len(t), n_axes]``."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    qddd: np.ndarray


class Jump(NamedTuple):
    """A discontinuity across a knot (an interior one, or an end of a trajectory that starts
    and stops at rest: ``info["rest_ends"]``): derivative ``order`` (0 position, 1 velocity,
    2 acceleration) of ``axis`` changes by ``size`` (left minus right) at time ``t``, so
    derivative ``order + 1`` is unbounded there."""

    order: int
    axis: int
    t: float
    size: float


#: Two sides of a knot agree when they differ by at most this fraction of the derivative's
#: largest magnitude over the whole trajectory (rounding of the piecewise construction).
CONTINUITY_RTOL = 1.0e-7


@dataclasses.dataclass(frozen=True)
class LimitReport:
    """The largest |velocity|, |acceleration| and |jerk| of each axis and when they occur,
    found analytically: inside every piece (at its ends and where the next derivative
    vanishes), and across every interior knot (and at the two ends of a trajectory whose
    ``info["rest_ends"]`` says it starts and stops at rest), where a jump of position, velocity or
    acceleration makes the derivative above it unbounded: that peak is ``inf`` at the knot,
    and every jump is listed in ``jumps``.

    Attributes: ``v``, ``a``, ``j`` ``[n_axes]``; ``t_v``, ``t_a``, ``t_j`` ``[n_axes]`` s;
    ``jumps``, a tuple of :class:`Jump` (largest first).
    """

    v: np.ndarray
    a: np.ndarray
    j: np.ndarray
    t_v: np.ndarray
    t_a: np.ndarray
    t_j: np.ndarray
    jumps: tuple = ()

    def within(self, v_max=None, a_max=None, j_max=None, rtol: float = 1e-9) -> bool:
        """Whether every axis stays within the given limits (relative tolerance ``rtol``): a
        trajectory with a jump of the order below a limit is never within it."""
        ok = True
        for peak, lim in ((self.v, v_max), (self.a, a_max), (self.j, j_max)):
            if lim is not None:
                ok &= bool(np.all(peak <= np.asarray(lim, float) * (1 + rtol) + 1e-300))
        return ok

    def continuous(self, order: int) -> bool:
        """Whether position and its derivatives up to ``order`` are continuous at every knot."""
        return not any(jp.order <= order for jp in self.jumps)


class Trajectory:
    """A timed trajectory of ``n_axes`` axes over ``[0, duration]``.

    Args:
      pp: a ``scipy.interpolate.PPoly`` with values of shape ``[n_axes]`` and breakpoints
        from 0 to the duration; or ``None`` with ``hold`` for a trajectory of zero duration.
      hold: the position of a zero-duration trajectory.

    Outside ``[0, duration]`` the trajectory holds its end positions at rest.

    Examples:
      >>> from potnav.navigation.timing import cubic
      >>> tr = cubic(30.0, 75.0, 5.0)
      >>> tr.duration, tr.n_axes
      (5.0, 1)
      >>> [round(float(q), 2) for q in tr.sample([1, 2, 3, 4]).q[:, 0]]
      [34.68, 45.84, 59.16, 70.32]
    """

    def __init__(self, pp: PPoly | None, hold=None, info: dict | None = None):
        self.info = dict(info or {})
        if pp is None:
            self._hold = np.atleast_1d(np.asarray(hold, float))
            self.pp = None
            return
        if pp.c.ndim != 3:
            raise ParameterError("Trajectory: the PPoly must have values of shape [n_axes]")
        if abs(pp.x[0]) > 0:
            raise ParameterError("Trajectory: breakpoints must start at t = 0")
        self.pp = pp
        self._hold = None
        self._d = [pp.derivative(k) if pp.c.shape[0] > k else None for k in (1, 2, 3)]

    @property
    def duration(self) -> float:
        return 0.0 if self.pp is None else float(self.pp.x[-1])

    @property
    def n_axes(self) -> int:
        return len(self._hold) if self.pp is None else self.pp.c.shape[2]

    @property
    def knots(self) -> np.ndarray:
        """The piece boundaries ``[m + 1]``, seconds."""
        return np.array([0.0]) if self.pp is None else np.asarray(self.pp.x)

    @property
    def coefficients(self) -> np.ndarray:
        """``[order, m, n_axes]``, highest power first, in local time ``t - knots[i]``."""
        return np.zeros((1, 0, self.n_axes)) if self.pp is None else np.asarray(self.pp.c)

    def sample(self, t) -> TrajectorySample:
        """Position, velocity, acceleration and jerk at times ``t`` (seconds)."""
        t = check_finite("Trajectory.sample", "t", np.atleast_1d(t)).ravel()
        n = self.n_axes
        if self.pp is None:
            q = np.broadcast_to(self._hold, (len(t), n)).copy()
            z = np.zeros((len(t), n))
            return TrajectorySample(q, z, z.copy(), z.copy())
        T = self.duration
        tc = np.clip(t, 0.0, T)
        outside = (t < 0) | (t > T)
        ds = [d for d in self._d if d is not None]
        if len(self.pp.x) == 2:  # one piece (cubic, quintic, ...): its local time is t
            q, *vs = _one_piece([self.pp.c] + [d.c for d in ds], tc[:, None], n)
        else:
            q, vs = self.pp(tc), [d(tc) for d in ds]
        vs += [np.zeros((len(t), n)) for _ in range(3 - len(vs))]
        if outside.any():  # held at rest before the start and after the end
            for v in vs:
                v[outside] = 0.0
        return TrajectorySample(q, *vs)

    def limits(self) -> LimitReport:
        """The exact peaks of |v|, |a|, |j| per axis, jumps at knots included (see
        :class:`LimitReport`)."""
        n = self.n_axes
        if self.pp is None:
            z = np.zeros(n)
            return LimitReport(z, z, z, z, z, z)
        c, x = self.pp.c, self.pp.x
        h = np.diff(x)
        peaks = []
        for k in (1, 2, 3):
            best, when = np.zeros(n), np.zeros(n)
            for ax in range(n):
                val, t = _peak(_deriv(c[:, :, ax], k), h)
                i = int(np.argmax(val))
                best[ax], when[ax] = val[i], x[i] + t[i]
            peaks.append([best, when])
        jumps = self._jumps([np.max(np.abs(self.pp.c[-1]), axis=0)] + [p[0] for p in peaks])
        jumps += self._rest_jumps(peaks[0][0])
        jumps.sort(key=lambda jp: -abs(jp.size))
        for jp in jumps:  # largest first: the first jump of each (order, axis) is its time
            best, when = peaks[jp.order]
            if np.isfinite(best[jp.axis]):
                best[jp.axis], when[jp.axis] = np.inf, jp.t
        (v, tv), (a, ta), (j, tj) = peaks
        return LimitReport(v, a, j, tv, ta, tj, tuple(jumps))

    def piece_peaks(self, order: int) -> np.ndarray:
        """``[m, n_axes]``: the largest |derivative ``order``| inside each piece (exact, as in
        :meth:`limits`, knots not compared)."""
        if self.pp is None:
            return np.zeros((0, self.n_axes))
        h = np.diff(self.pp.x)
        return np.stack(
            [_peak(_deriv(self.pp.c[:, :, ax], order), h)[0] for ax in range(self.n_axes)], axis=-1
        )

    def _jumps(self, scale) -> list:
        """Every jump of position, velocity and acceleration across an interior knot, larger
        than :data:`CONTINUITY_RTOL` of the derivative's peak (``scale[order]``)."""
        c, x = self.pp.c, self.pp.x
        if len(x) < 3:
            return []
        h = np.diff(x)[:-1]
        out = []
        for order in range(3):
            d = _deriv(c, order) if order else c
            left = np.stack([_horner(d[:, :-1, ax], h) for ax in range(self.n_axes)], -1)
            right = d[-1, 1:]  # the next piece at its own t = 0
            # Knot times are rounded to about 1e-15 T: the order above moves this far.
            tol = CONTINUITY_RTOL * scale[order] + 1e-12 * x[-1] * scale[order + 1] + 1e-300
            size = left - right
            for i, ax in zip(*np.nonzero(np.abs(size) > tol)):
                out.append(Jump(order, int(ax), float(x[i + 1]), float(size[i, ax])))
        out.sort(key=lambda jp: -abs(jp.size))
        return out

    def _rest_jumps(self, v_peak) -> list:
        """With ``info["rest_ends"]`` (a trajectory from rest to rest that starts or stops
        moving, such as :func:`~navigation.timing.linear`): the velocity jumps at its two ends."""
        if not self.info.get("rest_ends"):
            return []
        out = []
        for t in (0.0, self.duration):
            v = (
                np.asarray(self._d[0](t), float)
                if self._d[0] is not None
                else np.zeros(self.n_axes)
            )
            for ax in np.nonzero(np.abs(v) > CONTINUITY_RTOL * v_peak + 1e-300)[0]:
                # left minus right, as at an interior knot: rest before t = 0, rest after the end.
                out.append(Jump(1, int(ax), t, float(-v[ax] if t == 0.0 else v[ax])))
        return out

    def acceleration_integral(self, dt: float = 0.01, min_samples: int = 200) -> float:
        """The integral of the squared acceleration over the trajectory, (units)²/s³: what a
        robot following it feels. The trapezoid rule on an even sampling, ``dt`` s apart (at
        least ``min_samples`` samples)."""
        t = np.linspace(0.0, self.duration, max(min_samples, int(self.duration / dt)))
        a = self.sample(t).qdd
        return float(np.trapezoid(np.sum(a * a, axis=1), t))

    def then(self, other: Trajectory, velocity_jumps: bool = False) -> Trajectory:
        """This trajectory followed by ``other`` (shifted to start where this one ends); see
        :func:`concatenate`."""
        return concatenate([self, other], velocity_jumps=velocity_jumps)

    def __repr__(self):
        return f"Trajectory(duration={self.duration:g} s, n_axes={self.n_axes}, pieces={len(self.knots) - 1})"


def _deriv(c, k=1):
    """The k-th derivative of every piece: coefficients ``[order, P, ...]``, high to low."""
    for _ in range(k):
        if c.shape[0] == 1:
            return np.zeros((1,) + c.shape[1:])
        c = c[:-1] * np.arange(c.shape[0] - 1, 0, -1).reshape((-1,) + (1,) * (c.ndim - 1))
    return c


def _horner(c, t):
    out = np.zeros(c.shape[1])
    for row in c:
        out = out * t + row
    return out


def _peak(d, h):
    """Per piece ``[P]``: the largest |d(t)| over [0, h] and where: at an end or at a real
    root of d' inside (roots of all pieces at once, as eigenvalues of companion matrices
    grouped by degree)."""
    best = np.abs(_horner(d, np.zeros_like(h)))
    when = np.zeros_like(h)
    at_end = np.abs(_horner(d, h))
    take = at_end > best
    best, when = np.where(take, at_end, best), np.where(take, h, when)
    dd = _deriv(d)
    nz = dd != 0
    lead = np.where(nz.any(axis=0), nz.argmax(axis=0), dd.shape[0])
    for m in np.unique(lead):
        deg = dd.shape[0] - 1 - m
        if deg < 1:
            continue
        idx = np.nonzero(lead == m)[0]
        sub = dd[m:, idx]
        comp = np.zeros((len(idx), deg, deg))
        comp[:, 0, :] = -(sub[1:] / sub[0]).T
        comp[:, np.arange(1, deg), np.arange(deg - 1)] = 1.0
        roots = np.linalg.eigvals(comp)  # [G, deg]
        ok = (np.abs(roots.imag) < 1e-12) & (roots.real > 0) & (roots.real < h[idx, None])
        r = np.where(ok, roots.real, 0.0)
        vals = np.zeros_like(r)
        for q in range(deg):
            vals[:, q] = np.abs(_horner(d[:, idx], r[:, q]))
        vals = np.where(ok, vals, -1.0)
        q = np.argmax(vals, axis=1)
        v = vals[np.arange(len(idx)), q]
        take = v > best[idx]
        best[idx] = np.where(take, v, best[idx])
        when[idx] = np.where(take, r[np.arange(len(idx)), q], when[idx])
    return best, when


def concatenate(trajectories: Sequence[Trajectory], velocity_jumps: bool = False) -> Trajectory:
    """Joins trajectories end to start in time. Positions are not shifted: each must begin
    where the previous ended, and at the velocity it ended with (a zero-duration trajectory
    is at rest); a jump of position is refused, and so is a jump of velocity unless
    ``velocity_jumps`` (its acceleration is unbounded: :meth:`Trajectory.limits` reports it).
    """
    trs = [t for t in trajectories]
    if not trs:
        raise ParameterError("concatenate: no trajectories")
    n = trs[0].n_axes
    if any(t.n_axes != n for t in trs):
        raise ParameterError("concatenate: trajectories have different numbers of axes")
    for a, b in zip(trs[:-1], trs[1:]):
        end, start = a.sample([a.duration]).q[0], b.sample([0.0]).q[0]
        if not np.allclose(end, start, rtol=1e-9, atol=1e-9):
            raise ParameterError(
                f"concatenate: a trajectory ends at {end.tolist()} but the next "
                f"starts at {start.tolist()}"
            )
        if velocity_jumps:
            continue
        v_end, v_start = _end_velocity(a, a.duration), _end_velocity(b, 0.0)
        scale = max(1.0, float(np.max(np.abs(np.concatenate([v_end, v_start])))))
        if not np.allclose(v_end, v_start, rtol=0.0, atol=CONTINUITY_RTOL * scale):
            raise ParameterError(
                f"concatenate: a trajectory ends at velocity {v_end.tolist()} but "
                f"the next starts at {v_start.tolist()} (a velocity jump: "
                "unbounded acceleration); pass velocity_jumps=True to allow it"
            )
    timed = [t for t in trs if t.pp is not None]
    if not timed:
        return trs[-1]
    order = max(t.pp.c.shape[0] for t in timed)
    cs, xs, offset = [], [0.0], 0.0
    for t in timed:
        c = t.pp.c
        cs.append(np.concatenate([np.zeros((order - c.shape[0],) + c.shape[1:]), c]))
        xs.extend((t.pp.x[1:] + offset).tolist())
        offset += t.duration
    rest = any(
        t.info.get("rest_ends") for t in timed
    )  # a linear piece: the ends start and stop moving
    return Trajectory(
        PPoly(np.concatenate(cs, axis=1), np.asarray(xs)),
        info={"rest_ends": True} if rest else None,
    )


def _end_velocity(tr: Trajectory, t: float) -> np.ndarray:
    """The velocity at one end, taken inside the span (``sample`` is at rest outside it)."""
    if tr.pp is None or tr._d[0] is None:
        return np.zeros(tr.n_axes)
    return np.asarray(tr._d[0](t), float)


def from_pieces(knots, coeffs) -> Trajectory:
    """A trajectory from knots ``[m + 1]`` and coefficients ``[order, m, n_axes]``."""
    knots = np.asarray(knots, float)
    if len(knots) < 2:
        raise ParameterError("a trajectory needs at least one piece")
    return Trajectory(PPoly(np.asarray(coeffs, float), knots))


def merge_axes(axes: Sequence[PPoly]) -> Trajectory:
    """One trajectory from per-axis 1-D ``PPoly`` with the same duration but their own knots:
    the knots are merged and each axis re-expanded (Taylor coefficients) on every piece."""
    T = axes[0].x[-1]
    knots = np.unique(np.concatenate([a.x for a in axes]))
    # Knots closer than rounding are one knot.
    keep = np.concatenate([[True], np.diff(knots) > 1e-12 * max(T, 1.0)])
    knots = knots[keep]
    knots[-1] = T
    order = max(a.c.shape[0] for a in axes)
    c = np.zeros((order, len(knots) - 1, len(axes)))
    for j, a in enumerate(axes):
        for i in range(len(knots) - 1):
            mid = 0.5 * (knots[i] + knots[i + 1])
            piece = int(np.clip(np.searchsorted(a.x, mid, side="right") - 1, 0, a.c.shape[1] - 1))
            poly = np.poly1d(a.c[:, piece])
            # Re-centre the piece's polynomial at knots[i]: Taylor coefficients.
            dt = knots[i] - a.x[piece]
            for k in range(order):
                c[order - 1 - k, i, j] = (
                    poly.deriv(k)(dt) / factorial(k) if k <= poly.order else 0.0
                )
    return Trajectory(PPoly(c, knots))
