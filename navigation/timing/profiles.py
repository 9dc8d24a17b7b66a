r"""Point-to-point profiles between two states, for any number of axes.

``q0``, ``qf`` (and velocities, accelerations) are scalars or arrays ``[n_axes]``; every axis
starts and ends together. Coefficients follow the lecture notes (Niku ch. 5, Craig ch. 7):

* cubic: :math:`a_0 = q_0,\ a_1 = v_0,\ a_2 = 3\Delta/T^2 - (2v_0 + v_f)/T,\
  a_3 = -2\Delta/T^3 + (v_f + v_0)/T^2`, with :math:`\Delta = q_f - q_0`.
* quintic: the 6x6 boundary-value system in position, velocity and acceleration.
* linear: constant velocity from start to end, the lecture notes' joint-space example
  (Niku sec. 5.4: "the arm will be instantaneously accelerated"); it jumps from rest to
  speed and back, so its limit report names those two jumps and an unbounded acceleration.
* trapezoidal (LSPB): constant acceleration, cruise, constant deceleration.
* scurve: the jerk-limited double S (Biagiotti and Melchiorri, *Trajectory Planning for
  Automatic Machines and Robots*, sec. 3.4), minimum time, rest to rest.

Multi-axis minimum-time profiles are synchronised the normalised-joint way: the slowest axis
sets the duration, the others run the same profile shape with their limits scaled down
(time scaling by k scales velocity by k, acceleration by k², jerk by k³), so no limit is
exceeded and every axis arrives together.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import PPoly

from potnav.navigation.timing.trajectory import (
    Trajectory,
    check_finite,
    check_positive,
    from_pieces,
    merge_axes,
)
from potnav.worlds.checks import ParameterError, fail

__all__ = [
    "linear",
    "cubic",
    "quintic",
    "trapezoidal",
    "scurve",
    "trapezoidal_time",
    "scurve_time",
    "lspb_axis",
]


def _axes(owner, *values, names):
    arrs = [np.atleast_1d(check_finite(owner, n, v)).astype(float) for n, v in zip(names, values)]
    n = max(a.size for a in arrs)
    out = []
    for name, a in zip(names, arrs):
        if a.ndim != 1 or a.size not in (1, n):
            fail(owner, name, f"a scalar or have {n} axes", got=f"shape {a.shape}")
        out.append(np.broadcast_to(a, (n,)).copy())
    return out


def _duration(owner, duration):
    return float(check_positive(owner, "duration", duration))


def cubic(q0, qf, duration, v0=0.0, vf=0.0) -> Trajectory:
    """The cubic from ``(q0, v0)`` to ``(qf, vf)`` in ``duration`` seconds.

    Examples:
      >>> tr = cubic(30.0, 75.0, 5.0)
      >>> round(float(tr.sample([0.0]).qdd[0, 0]), 6)   # 10.8 deg/s² at the start
      10.8
    """
    T = _duration("cubic", duration)
    q0, qf, v0, vf = _axes("cubic", q0, qf, v0, vf, names=("q0", "qf", "v0", "vf"))
    d = qf - q0
    a2 = 3 * d / T**2 - (2 * v0 + vf) / T
    a3 = -2 * d / T**3 + (vf + v0) / T**2
    return from_pieces([0.0, T], np.stack([a3, a2, v0, q0])[:, None, :])


def linear(q0, qf, duration=None, *, v_max=None) -> Trajectory:
    """Constant velocity from ``q0`` to ``qf``: by ``duration``, or in minimum time at
    ``v_max`` (per axis), every axis arriving together (the notes' normalised joints).

    It starts and stops with a velocity jump from and to rest: ``info["rest_ends"]`` makes
    :meth:`Trajectory.limits` list both jumps, so its acceleration is never within a limit.
    For the non-normalised case (each axis at its own ``v_max``, stopping when it arrives),
    see :func:`arms.joint_trajectory`.

    Examples:
      >>> tr = linear([20.0, 30.0], [40.0, 80.0], v_max=10.0)    # degrees, 10 deg/s
      >>> tr.duration, tr.sample([1.0]).q.round(6).tolist()
      (5.0, [[24.0, 40.0]])
      >>> tr.limits().within(v_max=10.0), tr.limits().within(a_max=1e6)
      (True, False)
    """
    q0, qf = _axes("linear", q0, qf, names=("q0", "qf"))
    d = qf - q0
    n = len(d)
    if (duration is None) == (v_max is None):
        raise ParameterError("linear: give a duration or v_max (not both)")
    if duration is None:
        v = np.broadcast_to(check_positive("linear", "v_max", v_max), (n,)).astype(float)
        T = float(np.max(np.abs(d) / v))
        if T == 0:
            return Trajectory(None, hold=q0, info={"profile": ["rest"] * n})
    else:
        T = _duration("linear", duration)
    tr = from_pieces([0.0, T], np.stack([d / T, q0])[:, None, :])
    tr.info.update(profile=["rest" if d[i] == 0 else "linear" for i in range(n)], rest_ends=True)
    return tr


def quintic(q0, qf, duration, v0=0.0, vf=0.0, a0=0.0, af=0.0) -> Trajectory:
    """The quintic from ``(q0, v0, a0)`` to ``(qf, vf, af)`` in ``duration`` seconds."""
    T = _duration("quintic", duration)
    q0, qf, v0, vf, a0, af = _axes(
        "quintic", q0, qf, v0, vf, a0, af, names=("q0", "qf", "v0", "vf", "a0", "af")
    )
    # With c0..c2 fixed by the start, the end conditions give c3..c5 (closed form).
    d = qf - q0 - v0 * T - 0.5 * a0 * T**2
    dv = vf - v0 - a0 * T
    da = af - a0
    c3 = (20 * d - 8 * dv * T + da * T**2) / (2 * T**3)
    c4 = (-30 * d + 14 * dv * T - 2 * da * T**2) / (2 * T**4)
    c5 = (12 * d - 6 * dv * T + da * T**2) / (2 * T**5)
    return from_pieces([0.0, T], np.stack([c5, c4, c3, 0.5 * a0, v0, q0])[:, None, :])


def _piece_chain(p0, segments):
    """A 1-D PPoly from constant-jerk (or constant-acceleration) segments: ``segments`` is a
    list of (duration, jerk, v_start, a_start) integrated exactly from position ``p0``."""
    xs, cs = [0.0], []
    p = p0
    for h, j, v, a in segments:
        cs.append([j / 6.0, a / 2.0, v, p])
        p = p + v * h + a * h * h / 2 + j * h**3 / 6
        xs.append(xs[-1] + h)
    return np.asarray(xs), np.asarray(cs).T


def lspb_axis(q0, d, v, a, T):
    """One axis of an LSPB: distance ``d`` (signed) with cruise speed ``v`` and acceleration
    ``a`` (both positive, consistent with ``T``), as a 1-D PPoly over [0, T]."""
    if d == 0:
        return PPoly(np.array([[0.0], [q0]]), np.array([0.0, T]))
    s = np.sign(d)
    tb = v / a
    tc = max(T - 2 * tb, 0.0)
    segs = [(tb, 0.0, 0.0, s * a)]
    if tc > 0:
        segs.append((tc, 0.0, s * v, 0.0))
    segs.append((tb, 0.0, s * v, -s * a))
    x, c = _piece_chain(q0, segs)
    x[-1] = T
    return PPoly(c[1:], x)  # constant-acceleration pieces: order 3 (drop the zero jerk row)


def trapezoidal_time(distance, v_max, a_max):
    """The minimum duration of a rest-to-rest LSPB over ``distance`` (closed form):
    ``d/v + v/a`` if the cruise speed is reached (``d a >= v²``), else ``2 sqrt(d/a)``."""
    d, v, a = (
        np.abs(np.asarray(distance, float)),
        np.asarray(v_max, float),
        np.asarray(a_max, float),
    )
    return np.where(d * a >= v * v, d / v + v / a, 2 * np.sqrt(d / a))


def trapezoidal(
    q0, qf, duration=None, *, v_max=None, a_max=None, v_cruise=None, blend_time=None, v0=0.0, vf=0.0
) -> Trajectory:
    """Linear segment with parabolic blends (LSPB).

    By duration: give ``duration`` and at most one of ``v_cruise`` (the cruise velocity, per
    axis, between |Δ|/T and 2|Δ|/T), ``blend_time`` (0 < tb <= T/2) or ``a_max`` (the blend
    acceleration; at least 4|Δ|/T²). With none, the cruise velocity is 1.5 |Δ|/T (the Robotics
    Toolbox default). Minimum time: give ``v_max`` and ``a_max`` (and no duration); an axis that
    cannot reach ``v_max`` gets a triangle. ``info["profile"]`` says which per axis.
    Minimum time may start and end moving: ``v0``, ``vf`` (per axis, along the direction of
    travel, at most ``v_max``); by duration the profile is rest to rest.

    Examples:
      >>> tr = trapezoidal(0.0, 1.0, v_max=1.0, a_max=1.0)     # reaches 1 m/s: d/v + v/a
      >>> tr.duration
      2.0
      >>> round(trapezoidal(0.0, 0.25, v_max=1.0, a_max=1.0).duration, 12)   # triangle: 2 sqrt(d/a)
      1.0
    """
    q0, qf, v0, vf = _axes("trapezoidal", q0, qf, v0, vf, names=("q0", "qf", "v0", "vf"))
    d = qf - q0
    n = len(d)
    D = np.abs(d)
    if np.any(v0 != 0) or np.any(vf != 0):
        if duration is not None:
            raise ParameterError(
                "trapezoidal: v0 and vf go with minimum time (v_max, a_max), not with a duration"
            )
        return _lspb_moving(q0, d, v0, vf, v_max, a_max)
    if duration is None:
        if v_max is None or a_max is None:
            raise ParameterError(
                "trapezoidal: give a duration, or both v_max and a_max for minimum time"
            )
        if v_cruise is not None or blend_time is not None:
            raise ParameterError("trapezoidal: v_cruise and blend_time go with a duration")
        v = np.broadcast_to(check_positive("trapezoidal", "v_max", v_max), (n,)).astype(float)
        a = np.broadcast_to(check_positive("trapezoidal", "a_max", a_max), (n,)).astype(float)
        t_axis = trapezoidal_time(D, v, a)
        T = float(np.max(t_axis))
        if T == 0:
            return Trajectory(None, hold=q0, info={"profile": ["rest"] * n})
        # Normalised synchronisation: the same shape, run slower (k <= 1).
        k = t_axis / T
        v, a = v * k, a * k * k
        peak = np.where(D * a >= v * v, v, np.sqrt(D * a))
        acc = a
    else:
        T = _duration("trapezoidal", duration)
        given = [x is not None for x in (v_cruise, blend_time, a_max)]
        if sum(given) > 1:
            raise ParameterError(
                "trapezoidal: give at most one of v_cruise, blend_time, a_max with a duration"
            )
        if v_max is not None:
            raise ParameterError(
                "trapezoidal: v_max is for minimum time; with a duration give v_cruise"
            )
        if v_cruise is not None:
            peak = np.broadcast_to(
                check_positive("trapezoidal", "v_cruise", v_cruise), (n,)
            ).astype(float)
            bad = (D > 0) & ((peak * T < D * (1 - 1e-12)) | (peak * T > 2 * D * (1 + 1e-12)))
            if np.any(bad):
                raise ParameterError(
                    f"trapezoidal: v_cruise must lie between |qf - q0|/T and "
                    f"2|qf - q0|/T, got {peak.tolist()} for T = {T:g}"
                )
            tb = np.where(D > 0, T - D / np.where(peak > 0, peak, 1), 0)
        elif blend_time is not None:
            tb = np.broadcast_to(
                check_positive("trapezoidal", "blend_time", blend_time), (n,)
            ).astype(float)
            if np.any(tb > T / 2 * (1 + 1e-12)):
                raise ParameterError(
                    f"trapezoidal: blend_time must be at most duration/2 = {T / 2:g}"
                )
            peak = D / (T - tb)
        elif a_max is not None:
            acc = np.broadcast_to(check_positive("trapezoidal", "a_max", a_max), (n,)).astype(float)
            need = 4 * D / T**2
            if np.any(acc < need * (1 - 1e-12)):
                raise ParameterError(
                    f"trapezoidal: a_max must be at least 4|qf - q0|/T² = "
                    f"{need.max():g} to finish in {T:g} s"
                )
            disc = np.maximum(acc * acc * T * T - 4 * acc * D, 0.0)
            tb = T / 2 - np.sqrt(disc) / (2 * acc)
            peak = acc * tb
        else:
            peak = 1.5 * D / T
            tb = T - D / np.where(peak > 0, peak, 1)
        tb = np.minimum(tb, T / 2)
        acc = np.where(tb > 0, peak / np.where(tb > 0, tb, 1), 0.0)
    axes = [
        lspb_axis(q0[i], d[i], peak[i], acc[i], T)
        if D[i] > 0 and acc[i] > 0
        else PPoly(np.array([[0.0], [q0[i]]]), np.array([0.0, T]))
        for i in range(n)
    ]
    tr = merge_axes(axes)
    tr.info["profile"] = [
        "rest"
        if D[i] == 0
        else ("triangle" if acc[i] > 0 and peak[i] / acc[i] >= T / 2 * (1 - 1e-9) else "trapezoid")
        for i in range(n)
    ]
    return tr


def _lspb_phases(D, u0, uf, vp, a):
    """Durations (t1, tc, t3) of speed u0 -> vp -> (cruise) -> uf over distance D."""
    t1, t3 = abs(vp - u0) / a, abs(vp - uf) / a
    d1, d3 = 0.5 * (u0 + vp) * t1, 0.5 * (vp + uf) * t3
    return t1, (D - d1 - d3) / vp, t3


def _lspb_moving(q0, d, v0, vf, v_max, a_max):
    """Minimum-time LSPB from speed v0 to vf (along the motion), synchronised."""
    if v_max is None or a_max is None:
        raise ParameterError("trapezoidal: v0 and vf need v_max and a_max")
    n = len(d)
    v = np.broadcast_to(check_positive("trapezoidal", "v_max", v_max), (n,)).astype(float)
    a = np.broadcast_to(check_positive("trapezoidal", "a_max", a_max), (n,)).astype(float)
    D = np.abs(d)
    s = np.where(d != 0, np.sign(d), 1.0)
    u0, uf = v0 * s, vf * s  # speeds along the motion
    for name, u, raw in (("v0", u0, v0), ("vf", uf, vf)):
        if np.any(np.abs(raw) > v * (1 + 1e-12)):
            raise ParameterError(f"trapezoidal: |{name}| = {np.abs(raw).max():g} exceeds v_max")
        if np.any((u < 0) | ((D == 0) & (raw != 0))):
            raise ParameterError(
                f"trapezoidal: {name} points against the motion (this profile never reverses)"
            )
    if np.any(np.abs(uf**2 - u0**2) / (2 * a) > D * (1 + 1e-12)):
        raise ParameterError(
            "trapezoidal: cannot change speed from v0 to vf within |qf - q0| under a_max"
        )
    vp = np.minimum(v, np.sqrt(a * D + 0.5 * (u0**2 + uf**2)))
    t_axis = np.array(
        [sum(_lspb_phases(D[i], u0[i], uf[i], vp[i], a[i])) if D[i] else 0.0 for i in range(n)]
    )
    T = float(t_axis.max())
    axes = []
    for i in range(n):
        if D[i] == 0:
            axes.append(PPoly(np.array([[0.0], [q0[i]]]), np.array([0.0, T])))
            continue
        lo, hi = 1e-12 * v[i], vp[i]
        if t_axis[i] < T:  # slow this axis down to the common duration: bisect the speed
            total = lambda x: sum(_lspb_phases(D[i], u0[i], uf[i], x, a[i]))  # noqa: E731
            if total(lo) < T:
                raise ParameterError(
                    f"trapezoidal: axis {i} cannot be slowed to the common "
                    f"duration {T:g} s with v0/vf as given"
                )
            for _ in range(200):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if total(mid) >= T else (lo, mid)
            peak = hi
        else:
            peak = vp[i]
        t1, tc, t3 = _lspb_phases(D[i], u0[i], uf[i], peak, a[i])
        segs = [
            (t1, 0.0, s[i] * u0[i], s[i] * np.sign(peak - u0[i]) * a[i]),
            (max(tc, 0.0), 0.0, s[i] * peak, 0.0),
            (t3, 0.0, s[i] * peak, s[i] * np.sign(uf[i] - peak) * a[i]),
        ]
        segs = [g for g in segs if g[0] > 0]
        x, c = _piece_chain(q0[i], segs)
        x[-1] = T
        axes.append(PPoly(c[1:], x))
    tr = merge_axes(axes)
    tr.info["profile"] = ["rest" if D[i] == 0 else "trapezoid" for i in range(n)]
    return tr


def scurve_time(distance, v_max, a_max, j_max):
    """The minimum duration of a rest-to-rest double-S over ``distance`` (closed form), and the
    phase durations ``(T, Tj, Ta, Tv)``: jerk phase, acceleration phase, cruise."""
    D, v, a, j = (float(x) for x in (abs(distance), v_max, a_max, j_max))
    if D == 0:
        return 0.0, 0.0, 0.0, 0.0

    # Acceleration phase that reaches the speed vp (a reached if vp j >= a²).
    def accel(vp):
        if vp * j >= a * a:
            return a / j, vp / a + a / j
        tj = np.sqrt(vp / j)
        return tj, 2 * tj

    tj, ta = accel(v)
    if D >= v * ta:  # cruise at v_max
        return 2 * ta + (D - v * ta) / v, tj, ta, (D - v * ta) / v
    # No cruise: the peak speed vp with D = vp * Ta(vp).
    vp = (-a * a / j + np.sqrt(a**4 / j**2 + 4 * a * D)) / 2
    if vp * j < a * a:
        vp = (D * np.sqrt(j) / 2) ** (2.0 / 3.0)
    tj, ta = accel(vp)
    return 2 * ta, tj, ta, 0.0


def _scurve_axis(q0, d, v, a, j, T):
    if d == 0:
        return PPoly(np.array([[0.0], [q0]]), np.array([0.0, T]))
    s = np.sign(d)
    _, tj, ta, tv = scurve_time(abs(d), v, a, j)
    segs, vel, acc = [], 0.0, 0.0

    def add(h, jerk):
        nonlocal vel, acc
        if h > 0:
            segs.append((h, s * jerk, vel, acc))
            vel += acc * h + s * jerk * h * h / 2
            acc += s * jerk * h

    add(tj, j)
    add(ta - 2 * tj, 0.0)
    add(tj, -j)
    acc = 0.0  # exactly 0 after the phase (not 1e-17)
    add(tv, 0.0)
    add(tj, -j)
    add(ta - 2 * tj, 0.0)
    add(tj, j)
    x, c = _piece_chain(q0, segs)
    x[-1] = T
    return PPoly(c, x)


def scurve(q0, qf, *, v_max, a_max, j_max) -> Trajectory:
    """The jerk-limited double-S profile in minimum time, rest to rest, synchronised.

    Examples:
      >>> tr = scurve(0.0, 10.0, v_max=2.0, a_max=1.0, j_max=1.0)
      >>> round(tr.duration, 12)   # 2 Ta + Tv with Tj = 1, Ta = 3, Tv = 2
      8.0
    """
    q0, qf = _axes("scurve", q0, qf, names=("q0", "qf"))
    d = qf - q0
    n = len(d)
    v = np.broadcast_to(check_positive("scurve", "v_max", v_max), (n,)).astype(float)
    a = np.broadcast_to(check_positive("scurve", "a_max", a_max), (n,)).astype(float)
    j = np.broadcast_to(check_positive("scurve", "j_max", j_max), (n,)).astype(float)
    t_axis = np.array([scurve_time(d[i], v[i], a[i], j[i])[0] for i in range(n)])
    T = float(t_axis.max())
    if T == 0:
        return Trajectory(None, hold=q0, info={"profile": ["rest"] * n})
    k = t_axis / T
    axes = [
        _scurve_axis(q0[i], d[i], v[i] * k[i], a[i] * k[i] ** 2, j[i] * k[i] ** 3, T)
        for i in range(n)
    ]
    tr = merge_axes(axes)
    tr.info["profile"] = ["scurve" if d[i] else "rest" for i in range(n)]
    return tr
