"""navigation.timing: the notes' worked examples, closed forms, limits, continuity, scaling."""

from __future__ import annotations

import numpy as np
import pytest

from potnav import fields, worlds
from potnav import navigation as nav
from potnav.navigation.timing import (
    BSPLINE,
    CATMULL_ROM,
    PROFILES,
    VIA_METHODS,
    Trajectory,
    concatenate,
    cubic,
    quintic,
    scurve,
    scurve_time,
    simplify_path,
    time_parameterise,
    trapezoidal,
    trapezoidal_time,
    via_points,
)

# --- The notes' worked examples -------------------------------------------------------


def test_cubic_30_to_75_in_5_s():
    """Niku example 5.1: theta(1..4) = 34.68, 45.84, 59.16, 70.32 deg; 10.8 deg/s² at t = 0."""
    tr = cubic(30.0, 75.0, 5.0)
    np.testing.assert_allclose(
        tr.sample([1, 2, 3, 4]).q[:, 0], [34.68, 45.84, 59.16, 70.32], atol=1e-12
    )
    assert tr.sample([0.0]).qdd[0, 0] == pytest.approx(10.8, abs=1e-12)
    np.testing.assert_allclose(tr.coefficients[::-1, 0, 0], [30, 0, 5.4, -0.72], atol=1e-12)


def test_cubic_continuing_to_105_in_3_s():
    """Example 5.2: 75 -> 105 deg in 3 s from rest: 75, 0, 10, -2.222."""
    tr = cubic(75.0, 105.0, 3.0)
    np.testing.assert_allclose(tr.coefficients[::-1, 0, 0], [75, 0, 10, -20 / 9], atol=1e-12)


def test_quintic_with_5_deg_s2_end_accelerations():
    """Example 5.3: 30 -> 75 deg in 5 s, a0 = 5, af = -5: 30, 0, 2.5, 1.6, -0.58, 0.0464;
    the largest acceleration is 8.7 deg/s²."""
    tr = quintic(30.0, 75.0, 5.0, a0=5.0, af=-5.0)
    np.testing.assert_allclose(
        tr.coefficients[::-1, 0, 0], [30, 0, 2.5, 1.6, -0.58, 0.0464], atol=1e-12
    )
    assert tr.limits().a[0] == pytest.approx(8.70, abs=0.005)


def test_cubic_15_to_75_in_3_s():
    """Craig example 7.1: a0 = 15, a1 = 0, a2 = 20, a3 = -4.44."""
    tr = cubic(15.0, 75.0, 3.0)
    np.testing.assert_allclose(tr.coefficients[::-1, 0, 0], [15, 0, 20, -40 / 9], atol=1e-12)


def test_catmull_rom_and_bspline_are_the_matrix_forms_of_the_notes():
    rng = np.random.default_rng(0)
    p = rng.normal(size=(7, 2))
    t = np.arange(7.0)
    u = np.linspace(0, 1, 11)
    U = np.stack([np.ones_like(u), u, u**2, u**3], -1)
    cr = via_points(t, p, "catmull-rom")
    for i in range(1, 5):  # interior segments, between p[i] and p[i+1]
        expect = U @ CATMULL_ROM @ p[i - 1 : i + 3]
        np.testing.assert_allclose(cr.sample(i + u).q, expect, atol=1e-12)
    bs = via_points(t, p, "bspline")
    ctrl = np.concatenate([p[:1], p[:1], p, p[-1:], p[-1:]])
    dt = t[-1] / (len(ctrl) - 3)
    for i in range(len(ctrl) - 3):
        expect = U @ BSPLINE @ ctrl[i : i + 4]
        np.testing.assert_allclose(bs.sample(dt * (i + u)).q, expect, atol=1e-12)
    assert not np.allclose(bs.sample([3.0]).q[0], p[3])  # does not pass through its points


# --- Randomised laws ------------------------------------------------------------------


def _random_states(rng, n, axes):
    q0 = rng.normal(scale=2.0, size=(n, axes))
    qf = q0 + rng.normal(scale=2.0, size=(n, axes))
    # Exact zeros and equal start and end in some cases.
    qf[::7] = q0[::7]
    q0[::5, 0] = 0.0
    qf[::11, 0] = 0.0
    return q0, qf


@pytest.mark.parametrize("axes", [1, 2, 6])
def test_polynomial_boundary_conditions_hold_to_1e_9(axes):
    rng = np.random.default_rng(axes)
    q0, qf = _random_states(rng, 1000, axes)
    v0, vf, a0, af = (rng.normal(size=(1000, axes)) for _ in range(4))
    v0[::3] = 0.0
    T = rng.uniform(0.05, 20.0, 1000)
    for i in range(1000):
        c = cubic(q0[i], qf[i], T[i], v0[i], vf[i])
        s = c.sample([0.0, T[i]])
        np.testing.assert_allclose(s.q, [q0[i], qf[i]], rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(s.qd, [v0[i], vf[i]], rtol=1e-9, atol=1e-9)
        qn = quintic(q0[i], qf[i], T[i], v0[i], vf[i], a0[i], af[i])
        s = qn.sample([0.0, T[i]])
        np.testing.assert_allclose(s.q, [q0[i], qf[i]], rtol=1e-9, atol=1e-9 * (1 + T[i] ** 2))
        np.testing.assert_allclose(s.qd, [v0[i], vf[i]], rtol=1e-9, atol=1e-9 * (1 + T[i]))
        np.testing.assert_allclose(s.qdd, [a0[i], af[i]], rtol=1e-9, atol=1e-9)


def _check_continuity(tr, orders):
    """Position and the first ``orders`` derivatives agree on both sides of every knot."""
    k = tr.knots[1:-1]
    if len(k) == 0:
        return
    eps = 1e-10 * max(tr.duration, 1.0)
    left, right = tr.sample(k - eps), tr.sample(k + eps)
    for order, (l, r) in enumerate(zip(left[: orders + 1], right[: orders + 1])):
        scale = 1.0 + np.abs(right[min(order + 1, 3)]).max()
        np.testing.assert_allclose(l, r, atol=1e-8 * scale, err_msg=f"order {order}")


def _check_limits(tr, v, a, j=None, n=4001):
    t = np.linspace(0, tr.duration, n)
    s = tr.sample(np.concatenate([t, tr.knots]))
    for x, lim in ((s.qd, v), (s.qdd, a), (s.qddd, j)):
        if lim is not None:
            assert np.all(np.abs(x) <= np.asarray(lim) * (1 + 1e-9) + 1e-12)
    rep = tr.limits()
    assert rep.within(v, a, j, rtol=1e-9)
    # The analytic report is never below what sampling sees.
    assert np.all(rep.v >= np.abs(s.qd).max(0) - 1e-12) and np.all(
        rep.a >= np.abs(s.qdd).max(0) - 1e-12
    )


def test_minimum_time_trapezoidal_and_scurve_durations_equal_their_closed_forms():
    rng = np.random.default_rng(5)
    Q0, QF = _random_states(rng, 400, 3)
    moving = 0
    for case in range(400):
        axes = int(rng.integers(1, 4))
        q0, qf = Q0[case : case + 1, :axes], QF[case : case + 1, :axes]
        v = rng.uniform(0.1, 3.0, axes)
        a = rng.uniform(0.1, 3.0, axes)
        j = rng.uniform(0.1, 5.0, axes)
        D = np.abs(qf[0] - q0[0])
        tr = trapezoidal(q0[0], qf[0], v_max=v, a_max=a)
        T = np.max(np.where(D * a >= v * v, D / v + v / a, 2 * np.sqrt(D / a)))
        assert tr.duration == pytest.approx(T, rel=1e-12, abs=1e-15)
        assert np.max(trapezoidal_time(D, v, a)) == pytest.approx(T, rel=1e-15, abs=1e-15)
        np.testing.assert_allclose(tr.sample([0.0, tr.duration]).q, [q0[0], qf[0]], atol=1e-9)
        if tr.duration:
            _check_limits(tr, v, a)
            _check_continuity(tr, 1)  # LSPB: C1
        sc = scurve(q0[0], qf[0], v_max=v, a_max=a, j_max=j)
        Ts = max(scurve_time(D[i], v[i], a[i], j[i])[0] for i in range(axes))
        assert sc.duration == pytest.approx(Ts, rel=1e-12, abs=1e-15)
        np.testing.assert_allclose(sc.sample([0.0, sc.duration]).q, [q0[0], qf[0]], atol=1e-9)
        if sc.duration:
            moving += 1
            _check_limits(sc, v, a, j)
            _check_continuity(sc, 2)  # double S: C2
            np.testing.assert_allclose(sc.sample([0.0, sc.duration]).qd, 0.0, atol=1e-9)
    assert 300 < moving < 400  # most cases move; some stand still (equal start and end)


@pytest.mark.parametrize(
    "D,v,a,j,T",
    [
        (10.0, 2.0, 1.0, 1.0, 8.0),  # all limits reached: Tj = 1, Ta = 3, Tv = 2
        (2.0, 2.0, 1.0, 1.0, 4.0),  # no cruise, a reached exactly: vp = 1
        (0.25, 2.0, 1.0, 1.0, 4 * 0.125 ** (1 / 3)),  # pure jerk: Tj = (D / 2j)^(1/3)
    ],
)
def test_scurve_closed_forms(D, v, a, j, T):
    assert scurve_time(D, v, a, j)[0] == pytest.approx(T, rel=1e-12)


def test_trapezoidal_by_duration_cruise_and_blend():
    tr = trapezoidal(0.0, 1.0, 2.0)  # default cruise 1.5 D/T = 0.75
    assert tr.limits().v[0] == pytest.approx(0.75, rel=1e-12)
    tr = trapezoidal([0.0, 1.0], [2.0, -1.0], 4.0, blend_time=1.0)
    np.testing.assert_allclose(tr.limits().v, [2 / 3, 2 / 3], rtol=1e-12)
    np.testing.assert_allclose(tr.limits().a, [2 / 3, 2 / 3], rtol=1e-12)
    tr = trapezoidal(0.0, 3.0, 3.0, v_cruise=1.5)
    assert tr.limits().v[0] == pytest.approx(1.5) and tr.info["profile"] == ["trapezoid"]
    assert trapezoidal(0.0, 1.0, 2.0, a_max=1.0).info["profile"] == ["triangle"]


@pytest.mark.parametrize("method", VIA_METHODS)
def test_via_points_continuity_and_end_conditions(method):
    """Every method: rest at both ends, C0 and C1 at every knot; C2 for cubic-c2, quintic and
    bspline; through every point except lspb and bspline."""
    rng = np.random.default_rng(VIA_METHODS.index(method))
    checked = False
    for trial in range(20):
        n = int(rng.integers(2, 8))
        t = np.arange(n, dtype=float) * rng.uniform(0.5, 3.0)
        if method not in ("bspline",) and trial % 2:
            t = np.cumsum(rng.uniform(0.5, 3.0, n)) - 0.5
        p = rng.normal(size=(n, 3))
        p[::3] = 0.0
        tr = via_points(t, p, method, a_max=200.0)
        ends = tr.sample([0.0, tr.duration])
        np.testing.assert_allclose(ends.qd, 0.0, atol=1e-9)
        np.testing.assert_allclose(ends.q, [p[0], p[-1]], atol=1e-9)
        k = tr.knots[1:-1]
        if len(k) == 0:
            continue
        eps = 1e-9
        left, right = tr.sample(k - eps), tr.sample(k + eps)
        scale = 1 + np.abs(right.qdd).max() + np.abs(right.qddd).max()
        np.testing.assert_allclose(left.q, right.q, atol=1e-7 * scale)
        np.testing.assert_allclose(left.qd, right.qd, atol=1e-6 * scale)
        if method in ("cubic-c2", "quintic", "bspline"):
            np.testing.assert_allclose(left.qdd, right.qdd, atol=1e-5 * scale)
        if method not in ("lspb", "bspline"):
            np.testing.assert_allclose(tr.sample(t - t[0]).q, p, atol=1e-9)
        checked = True
    assert checked


def test_cubic_heuristic_velocities_are_the_notes_rule():
    t = [0, 1, 2, 3, 4]
    p = [0.0, 1.0, 3.0, 2.0, 2.5]
    tr = via_points(t, p, "cubic-heuristic")
    qd = tr.sample([1.0, 2.0, 3.0]).qd[:, 0]
    np.testing.assert_allclose(qd, [1.5, 0.0, 0.0], atol=1e-12)  # mean, sign change, sign change


def test_lspb_passes_near_the_via_points_and_says_how_near():
    t = [0.0, 2.0, 4.0, 6.0]
    p = [0.0, 2.0, 0.5, 3.0]
    for a in (5.0, 50.0):
        tr = via_points(t, p, "lspb", a_max=a)
        dev = tr.info["deviation"][:, 0]
        actual = np.abs(tr.sample([2.0, 4.0]).q[:, 0] - [2.0, 0.5])
        np.testing.assert_allclose(dev, actual, atol=1e-12)
        assert np.all(dev > 0)
        assert tr.limits().a[0] <= a * (1 + 1e-9)
    # Harder blends pass nearer.
    d5 = via_points(t, p, "lspb", a_max=5.0).info["deviation"]
    d50 = via_points(t, p, "lspb", a_max=50.0).info["deviation"]
    assert np.all(d50 < d5)


def test_scaling_distances_and_limits_leaves_durations_unchanged():
    rng = np.random.default_rng(8)
    Q0, QF = _random_states(rng, 200, 2)
    for case in range(200):
        q0, qf = Q0[case : case + 1], QF[case : case + 1]
        v, a, j = rng.uniform(0.2, 2, 3)
        k = rng.uniform(1e-3, 1e3)
        for f in (
            lambda s: trapezoidal(s * q0[0], s * qf[0], v_max=s * v, a_max=s * a),
            lambda s: scurve(s * q0[0], s * qf[0], v_max=s * v, a_max=s * a, j_max=s * j),
        ):
            assert f(k).duration == pytest.approx(f(1.0).duration, rel=1e-9, abs=1e-12)
    path = np.cumsum(rng.normal(size=(40, 2)), axis=0)
    for prof in PROFILES:
        kw = dict(j_max=1.0) if prof == "scurve" else {}
        base = time_parameterise(path, v_max=1.0, a_max=1.0, profile=prof, **kw).duration
        for k in (0.01, 100.0):
            kw = dict(j_max=k) if prof == "scurve" else {}
            assert time_parameterise(
                k * path, v_max=k, a_max=k, profile=prof, **kw
            ).duration == pytest.approx(base, rel=1e-9)


def test_time_parameterise_a_descent_path_respects_the_limits():
    w = worlds.load("corridor")
    r = nav.descend(fields.Field(w), w.start, nav.DescentParams(step_size=0.05))
    path = np.asarray(r.path, float)[: int(r.n_steps) + 1]
    for prof in PROFILES:
        tr = time_parameterise(
            path,
            v_max=[0.5, 0.3],
            a_max=[0.4, 0.2],
            profile=prof,
            j_max=0.5 if prof == "scurve" else None,
        )
        ends = tr.sample([0.0, tr.duration])
        np.testing.assert_allclose(ends.q, [path[0], path[-1]], atol=1e-9)
        np.testing.assert_allclose(ends.qd, 0.0, atol=1e-9)
        rep = tr.limits()
        if prof == "topp":
            assert rep.within([0.5, 0.3], [0.4, 0.2], rtol=1e-9)
        else:  # along the path: speed and tangential acceleration
            speed = np.linalg.norm(tr.sample(np.linspace(0, tr.duration, 2001)).qd, axis=1)
            assert speed.max() <= 0.3 * (1 + 1e-9)
    # Minimum time: TOPP with per-axis limits is no slower than the arc-length trapezoid
    # that must respect the smallest limit on every axis.
    topp = time_parameterise(path, v_max=[0.5, 0.3], a_max=[0.4, 0.2], profile="topp")
    lspb = time_parameterise(path, v_max=[0.5, 0.3], a_max=[0.4, 0.2], profile="trapezoidal")
    assert topp.duration < lspb.duration


def test_simplification_never_cuts_a_corner_into_an_obstacle():
    import shapely

    w = worlds.load("u_trap")
    # A path round the cup: a plain Douglas-Peucker with a large tolerance would cut straight
    # through it.
    path = np.array([[1.5, 5.0], [3.0, 7.8], [5.0, 7.6], [7.0, 7.8], [8.5, 5.0]])
    path = np.concatenate(
        [np.linspace(a, b, 20, endpoint=False) for a, b in zip(path[:-1], path[1:])] + [path[-1:]]
    )
    plain = simplify_path(path, 5.0)
    assert len(plain) == 2 and shapely.LineString(plain).intersects(w.obstacles[0].shape)
    safe = simplify_path(path, 5.0, world=w)
    line = shapely.LineString(safe)
    assert line.distance(w.obstacles[0].shape) > w.robot_radius
    tr = time_parameterise(path, v_max=1.0, a_max=1.0, simplify=5.0, world=w, profile="trapezoidal")
    assert np.array_equal(tr.info["path"], safe)


def test_zero_length_path_is_a_zero_duration_trajectory():
    tr = time_parameterise([[1.0, 2.0], [1.0, 2.0], [1.0, 2.0]], v_max=1.0, a_max=1.0)
    assert tr.duration == 0.0
    s = tr.sample([0.0, 1.0])
    np.testing.assert_array_equal(s.q, [[1.0, 2.0], [1.0, 2.0]])
    assert np.all(s.qd == 0) and np.all(np.isfinite(s.qdd))
    assert trapezoidal([1.0], [1.0], v_max=1.0, a_max=1.0).duration == 0.0


def test_concatenation_and_holding_outside_the_time_span():
    a, b = cubic(0.0, 1.0, 2.0), quintic(1.0, 3.0, 1.5)
    ab = concatenate([a, b])
    assert ab.duration == pytest.approx(3.5)
    np.testing.assert_allclose(ab.sample([2.0 + 0.75]).q, b.sample([0.75]).q)
    assert ab.sample([10.0]).q[0, 0] == pytest.approx(3.0) and ab.sample([10.0]).qd[0, 0] == 0
    with pytest.raises(ValueError, match="ends at"):
        concatenate([a, cubic(2.0, 3.0, 1.0)])
    assert isinstance(a.then(b), Trajectory)


@pytest.mark.parametrize(
    "call,words",
    [
        (lambda: cubic(0, 1, 0.0), "duration must be positive and finite"),
        (lambda: cubic(0, 1, -1.0), "duration must be positive and finite"),
        (lambda: quintic(0, np.nan, 1.0), "qf must be finite"),
        (lambda: trapezoidal(0, 1, v_max=0.0, a_max=1.0), "v_max must be positive and finite"),
        (lambda: trapezoidal(0, 1, v_max=1.0, a_max=np.inf), "a_max must be positive and finite"),
        (lambda: trapezoidal(0, 1, 1.0, v_cruise=5.0), "v_cruise must lie between"),
        (lambda: trapezoidal(0, 1, 1.0, a_max=1.0), "a_max must be at least"),
        (
            lambda: scurve(0, 1, v_max=1.0, a_max=1.0, j_max=-1.0),
            "j_max must be positive and finite",
        ),
        (lambda: via_points([0, 1, 1], [0, 1, 2], "cubic-c2"), "times must be strictly increasing"),
        (lambda: via_points([0], [0], "cubic-c2"), "needs at least 2 points"),
        (lambda: via_points([0, 1, 3], [0, 1, 2], "bspline"), "uniformly spaced"),
        (lambda: via_points([0, 1, 2], [0, 5, 0], "lspb", a_max=0.1), "a_max = 0.1 is too small"),
        (lambda: via_points([0, 1], [0, 1], "hermite"), "method must be one of"),
        (lambda: time_parameterise([[0, 0], [1, np.nan]], v_max=1, a_max=1), "path must be finite"),
        (
            lambda: time_parameterise([[0, 0], [1, 1]], v_max=1, a_max=1, profile="scurve"),
            "needs j_max",
        ),
    ],
)
def test_bad_input_is_refused_naming_the_parameter(call, words):
    with pytest.raises(ValueError, match=words):
        call()


def test_normalised_joint_motion_of_the_notes():
    """Both joints start and end together: alpha 20 -> 40 deg, beta 30 -> 80 deg at most
    10 deg/s: 5 s, alpha at 4 deg/s and beta at 10 deg/s (the notes' normalised table)."""
    tr = trapezoidal([20.0, 30.0], [40.0, 80.0], v_max=10.0, a_max=1e6)
    assert tr.duration == pytest.approx(5.0, abs=1e-4)
    np.testing.assert_allclose(tr.limits().v, [4.0, 10.0], rtol=1e-5)  # blends of 1e-5 s
    np.testing.assert_allclose(
        tr.sample(np.arange(6.0)).q,
        [[20, 30], [24, 40], [28, 50], [32, 60], [36, 70], [40, 80]],
        atol=1e-3,
    )
    sc = scurve([20.0, 30.0], [40.0, 80.0], v_max=10.0, a_max=20.0, j_max=100.0)
    ends = sc.sample([0.0, sc.duration])
    np.testing.assert_allclose(ends.q, [[20, 30], [40, 80]], atol=1e-9)
    assert sc.limits().within([10.0, 10.0], [20.0, 20.0], [100.0, 100.0])


def test_timing_loads_no_jax():
    """``potnav.navigation.timing`` (and its names through ``potnav.navigation``) in a fresh
    interpreter loads neither JAX nor fields; a planning name then loads them."""
    import subprocess
    import sys

    code = (
        "import sys\nfrom potnav.navigation import timing\nfrom potnav import navigation\n"
        "from potnav.navigation import time_parameterise, cubic, PROFILES\n"
        "assert 'jax' not in sys.modules and 'potnav.fields' not in sys.modules, 'jax loaded'\n"
        "navigation.descend\n"
        "assert 'jax' in sys.modules, 'planning did not load'\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr


def test_minimum_time_lspb_with_moving_ends():
    """From v0 to vf (along the motion): ends met to 1e-9, limits kept, and for one axis the
    closed form (vp - v0)/a + (vp - vf)/a + cruise."""
    rng = np.random.default_rng(12)
    for _ in range(200):
        axes = int(rng.integers(1, 4))
        d = rng.uniform(0.5, 5.0, axes) * rng.choice([-1, 1], axes)
        v = rng.uniform(0.5, 2.0, axes)
        a = rng.uniform(0.5, 2.0, axes)
        v0 = np.sign(d) * rng.uniform(0, 0.3, axes) * v
        vf = np.sign(d) * rng.uniform(0, 0.3, axes) * v
        tr = trapezoidal(np.zeros(axes), d, v_max=v, a_max=a, v0=v0, vf=vf)
        ends = tr.sample([0.0, tr.duration])
        np.testing.assert_allclose(ends.q, [np.zeros(axes), d], atol=1e-9)
        np.testing.assert_allclose(ends.qd, [v0, vf], atol=1e-9)
        _check_limits(tr, v, a)
    D, v, a, u0, uf = 4.0, 2.0, 1.0, 1.0, 0.5
    cruise = (D - (v**2 - u0**2) / (2 * a) - (v**2 - uf**2) / (2 * a)) / v
    tr = trapezoidal(0.0, D, v_max=v, a_max=a, v0=u0, vf=uf)
    assert tr.duration == pytest.approx((v - u0) / a + (v - uf) / a + cruise, rel=1e-12)


@pytest.mark.parametrize(
    "kw,words",
    [
        (dict(vf=3.0), r"\|vf\| = 3 exceeds v_max"),
        (dict(v0=-0.5), "v0 points against the motion"),
        (dict(v0=2.0, vf=0.0, q1=0.1), "cannot change speed from v0 to vf"),
    ],
)
def test_lspb_end_velocities_that_cannot_be_met_are_refused(kw, words):
    q1 = kw.pop("q1", 4.0)
    with pytest.raises(ValueError, match=words):
        trapezoidal(0.0, q1, v_max=2.0, a_max=1.0, **kw)


def test_topp_never_leaves_the_boxes_of_the_path_segments():
    # Sparse, unevenly spaced points (a simplified random walk): a C2 cubic spline through
    # them swings far outside the polyline; TOPP's shape-preserving interpolation stays in
    # the union of the segments' bounding boxes (to 1e-9 m).
    from scipy.interpolate import CubicSpline

    rng = np.random.default_rng(4)
    path = np.cumsum(rng.normal(size=(30, 2)) * rng.uniform(0.05, 2.0, (30, 1)), axis=0)
    lo = np.minimum(path[:-1], path[1:]) - 1e-9
    hi = np.maximum(path[:-1], path[1:]) + 1e-9

    def outside(q):
        inside = np.all((q[:, None] >= lo) & (q[:, None] <= hi), axis=2).any(axis=1)
        return int((~inside).sum())

    tr = time_parameterise(path, v_max=1.0, a_max=1.0, profile="topp")
    assert outside(tr.sample(np.linspace(0, tr.duration, 20001)).q) == 0
    s = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    assert outside(CubicSpline(s, path, axis=0)(np.linspace(0, s[-1], 20001))) > 100


def _independently_clear(world, polyline, margin):
    """shapely, not the module's own test: the robot plus margin clears every obstacle and
    wall along every segment of the polyline."""
    import shapely

    line = shapely.LineString(polyline)
    r = world.robot_radius + margin
    xmin, ymin, xmax, ymax = world.bounds
    p = np.asarray(polyline)
    if np.min([p[:, 0] - xmin, xmax - p[:, 0], p[:, 1] - ymin, ymax - p[:, 1]]) <= r:
        return False
    return all(
        line.distance(o.geometry()) > r
        if not o.is_circle
        else line.distance(shapely.Point(o.shape.center)) - o.shape.radius > r
        for o in world.obstacles
    )


def test_shortcuts_cut_an_escape_path_and_keep_the_margin():
    import jax

    w = worlds.load("u_trap")
    r = nav.descend(
        fields.Field(w),
        w.start,
        config=nav.DescentConfig(escapes=8, max_steps=20000),
        key=jax.random.key(0),
    )
    path = np.asarray(r.path, float)[: int(r.n_steps) + 1]
    short = nav.shortcut_path(path, w, margin=0.05)
    # A subsequence of the points, from the first to the last ...
    idx = [int(np.nonzero(np.all(path == p, axis=1))[0][0]) for p in short]
    assert idx[0] == 0 and idx[-1] == len(path) - 1 and idx == sorted(idx)
    # ... every segment 5 cm clear (checked by shapely directly), and far shorter.
    assert _independently_clear(w, short, 0.05)
    length = np.sum(np.linalg.norm(np.diff(short, axis=0), axis=1))
    assert length < 0.1 * float(r.path_length)
    # TOPP along it, resampled so the interpolation bends only at the corners: the timed
    # curve stays clear of the cup too (every 1 cm of arc, exact distances).
    tr = time_parameterise(path, v_max=0.5, a_max=0.5, profile="topp", shortcut=0.05, world=w)
    q = tr.sample(np.linspace(0, tr.duration, 4000)).q
    assert min(w.signed_distance(p) for p in q) - w.robot_radius > 0.04
    assert tr.limits().within(0.5, 0.5, rtol=1e-9)


def test_shortcuts_keep_the_path_where_it_runs_closer_than_the_margin():
    # A path hugging the cup's outer wall 2 cm clear: no jump keeps a 5 cm margin, so the
    # path's own points are kept (never a shortcut through the wall).
    w = worlds.load("u_trap")
    path = np.array([[3.0, 2.88], [4.0, 2.88], [5.0, 2.88], [6.0, 2.88], [6.12, 3.5], [6.12, 5.0]])
    assert np.array_equal(nav.shortcut_path(path, w, margin=0.05), path)
    assert len(nav.shortcut_path(path, w, margin=0.0)) < len(path)
    with pytest.raises(ValueError, match="shortcut needs the world"):
        time_parameterise(path, v_max=1.0, a_max=1.0, shortcut=0.05)
    with pytest.raises(ValueError, match="shortcut_path.margin must be non-negative and finite"):
        nav.shortcut_path(path, w, margin=-1.0)
