"""Timing that keeps its promises: limit reports that see every jump, feasible corners,
TOPP within 1% of TOPP-RA, and timed curves that keep the robot clear of a world."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from potnav import navigation as nav
from potnav import worlds
from potnav.navigation.timing import concatenate, cubic, time_parameterise, toppra_duration
from potnav.navigation.timing.trajectory import from_pieces

V, A, J = 0.8, 1.5, 4.0


def _kw(profile):
    return dict(j_max=J) if profile == "scurve" else {}


def _zigzag():
    x = np.linspace(0, 4, 400)
    return np.stack([x, 0.3 * np.sign(np.sin(9 * x)) * np.minimum(1, 5 * np.abs(np.sin(9 * x)))], 1)


def _random_polyline(seed):
    """A random walk of 50-500 points with a persistent heading (turns of ~0.6 rad, the odd
    reversal) and steps of 2 cm to 1 m."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(50, 501))
    heading = np.cumsum(rng.normal(scale=0.6, size=n - 1))
    step = rng.uniform(0.02, 1.0, n - 1)[:, None]
    return np.concatenate(
        [[[0.0, 0.0]], np.cumsum(step * np.stack([np.cos(heading), np.sin(heading)], 1), 0)]
    )


def _check_samples(tr, v, a, n=100_001):
    """|v| and |a| within the limits on ``n`` samples (1e-6 relative), no jump of velocity
    between samples beyond a_max dt (1% slack), and the report agrees."""
    t = np.linspace(0.0, tr.duration, n)
    s = tr.sample(t)
    assert np.all(np.abs(s.qd) <= v * (1 + 1e-6)), np.abs(s.qd).max()
    assert np.all(np.abs(s.qdd) <= a * (1 + 1e-6)), np.abs(s.qdd).max()
    dv = np.abs(np.diff(s.qd, axis=0)).max()
    assert dv <= a * (t[1] - t[0]) * 1.01, (dv, a * (t[1] - t[0]))
    assert tr.limits().within(v, a, rtol=1e-6)
    assert tr.limits().continuous(1)
    ends = tr.sample([0.0, tr.duration])
    np.testing.assert_allclose(ends.qd, 0.0, atol=1e-9)


# --- 1. Honest limit reports ------------------------------------------------------------


def test_a_velocity_jump_built_by_hand_is_within_no_acceleration_limit():
    # Along x at 1 m/s for 1 s, then along y at 1 m/s: the velocity turns at once.
    tr = from_pieces(
        [0.0, 1.0, 2.0], np.array([[[1.0, 0.0], [0.0, 1.0]], [[0.0, 0.0], [1.0, 0.0]]])
    )
    rep = tr.limits()
    assert np.all(np.isinf(rep.a)) and np.all(rep.t_a == 1.0)
    assert not rep.within(1.0, 1e12) and rep.within(1.0)
    assert {(j.order, j.axis, j.t) for j in rep.jumps} == {(1, 0, 1.0), (1, 1, 1.0)}
    assert not rep.continuous(1) and rep.continuous(0)
    # A position jump is an unbounded velocity; an acceleration jump an unbounded jerk.
    hop = from_pieces([0.0, 1.0, 2.0], np.array([[[0.0], [0.0]], [[0.0], [0.5]]]))
    assert np.isinf(hop.limits().v[0]) and not hop.limits().within(1e12)
    lspb = nav.trapezoidal(0.0, 1.0, v_max=1.0, a_max=1.0)
    assert np.isinf(lspb.limits().j[0]) and lspb.limits().within(1.0, 1.0)
    assert not lspb.limits().within(1.0, 1.0, 1e9)


def test_concatenate_refuses_a_velocity_jump_unless_allowed():
    up = cubic(0.0, 1.0, 1.0, v0=0.0, vf=1.0)
    on = cubic(1.0, 1.5, 1.0, v0=0.0, vf=0.0)
    with pytest.raises(ValueError, match="velocity jump"):
        concatenate([up, on])
    with pytest.raises(ValueError, match="velocity jump"):
        up.then(on)
    both = up.then(on, velocity_jumps=True)
    assert np.isinf(both.limits().a[0]) and both.limits().jumps[0].t == pytest.approx(1.0)
    smooth = up.then(cubic(1.0, 2.0, 1.0, v0=1.0, vf=0.0))
    assert np.isfinite(smooth.limits().a[0])


def test_the_old_zigzag_report_no_longer_lies():
    """Followed exactly, the zig-zag's corners are velocity jumps: the report says so for a
    hand-made exact follower, and every profile now returns a trajectory without one."""
    path = _zigzag()
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    exact = from_pieces(
        s / V, np.stack([np.diff(path, axis=0) / np.diff(s / V)[:, None], path[:-1]])
    )
    assert not exact.limits().within(V, A)
    for profile in nav.PROFILES:
        tr = time_parameterise(path, v_max=V, a_max=A, profile=profile, **_kw(profile))
        _check_samples(tr, V, A)


# --- 2. Feasible corners -----------------------------------------------------------------


@pytest.mark.parametrize("profile", ["trapezoidal", "quintic", "scurve"])
def test_corners_blend_within_the_limits_or_stop(profile):
    path = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [2.1, 4.0]])
    blend = time_parameterise(path, v_max=V, a_max=A, profile=profile, **_kw(profile))
    stop = time_parameterise(
        path, v_max=V, a_max=A, profile=profile, corners="stop", corner_angle=0.2, **_kw(profile)
    )
    for tr in (blend, stop):
        _check_samples(tr, V, A, n=20_001)
        speed = np.linalg.norm(tr.sample(np.linspace(0, tr.duration, 20_001)).qd, axis=1)
        assert speed.max() <= V * (1 + 1e-9)
        if profile == "scurve":
            assert tr.limits().within(V, A, J, rtol=1e-6)
    # Stop: at rest on the 90-degree corner, exactly on it; the 3-degree one is blended.
    assert stop.info["corner_speed"][1] == 0.0 and stop.info["corner_speed"][2] > 0
    assert blend.info["corner_speed"][1] > 0
    q = stop.sample(stop.knots).q
    assert np.min(np.linalg.norm(q - path[1], axis=1)) < 1e-9
    # Blend: cuts the corner by at most info["deviation"], and is faster.
    q = blend.sample(np.linspace(0, blend.duration, 200_001)).q
    cut = np.min(np.linalg.norm(q - path[1], axis=1))
    assert 0 < cut <= blend.info["deviation"] * (1 + 1e-6)
    assert blend.duration < stop.duration


def test_a_limit_that_would_not_be_enforced_is_refused():
    path = _zigzag()[:50]
    for profile in ("trapezoidal", "quintic", "topp"):
        with pytest.raises(ValueError, match="j_max is enforced by the scurve profile only"):
            time_parameterise(path, v_max=V, a_max=A, j_max=J, profile=profile)
    with pytest.raises(ValueError, match="corners is for the arc-length profiles"):
        time_parameterise(path, v_max=V, a_max=A, corners="stop")
    with pytest.raises(ValueError, match="corners must be one of"):
        time_parameterise(path, v_max=V, a_max=A, profile="trapezoidal", corners="round")


@pytest.mark.parametrize(
    "seeds", [range(5), pytest.param(range(5, 200), marks=pytest.mark.slow)], ids=["5", "195"]
)
def test_every_profile_on_random_polylines_keeps_its_limits(seeds):
    for seed in seeds:
        path = _random_polyline(seed)
        for profile in nav.PROFILES:
            tr = time_parameterise(path, v_max=V, a_max=A, profile=profile, **_kw(profile))
            _check_samples(tr, V, A)
            np.testing.assert_allclose(tr.sample([0.0, tr.duration]).q, path[[0, -1]], atol=1e-9)


# --- 3. Time-optimal TOPP ------------------------------------------------------------------


@pytest.mark.parametrize(
    "seeds", [range(4), pytest.param(range(4, 20), marks=pytest.mark.slow)], ids=["4", "16"]
)
def test_topp_is_near_toppra(seeds):
    """The zig-zag (TOPP-RA's 26.4 s on its own grid in the issue, against 65.3 s of the old
    split-budget passes) and seeded random polylines of 50-500 points: within 3% of the
    ``toppra`` package on the same curve and grid (whose limits hold at its grid points
    only), and faster than toppra's timing made to keep the limits exactly."""
    cases = ([_zigzag()] if 0 in seeds else []) + [_random_polyline(1000 + s) for s in seeds]
    for path in cases:
        tr = time_parameterise(path, v_max=V, a_max=A, profile="topp")
        ref = toppra_duration(path, [V, V], [A, A])
        assert ref * 0.999 <= tr.duration <= ref * 1.01
        assert tr.duration < toppra_duration(path, [V, V], [A, A], exact=True)
        assert tr.limits().within(V, A, rtol=1e-9)
    if 0 in seeds:
        zig = time_parameterise(_zigzag(), v_max=V, a_max=A, profile="topp")
        assert zig.duration == pytest.approx(26.4, rel=0.01)  # the TOPP-RA figure
        assert np.abs(zig.sample(np.linspace(0, zig.duration, 10001)).qd).max() > 0.6


# --- 4. Clearance of the timed curve -------------------------------------------------------


def _post_world():
    w = worlds.load("open")
    return worlds.validate(
        w.replace(
            obstacles=(worlds.Obstacle("post", worlds.Circle((7.0, 4.0), 0.5)),),
            start=(1.0, 1.0),
            goal=(9.0, 1.0),
        )
    )


def _shapely_clearance(world, tr, n=100_001):
    q = tr.sample(np.linspace(0, tr.duration, n)).q
    pts = shapely.points(q)
    # Polygons by shapely, circles in closed form (shapely's would be a polygon).
    d = np.min(
        [
            np.hypot(*(q - o.shape.center).T) - o.shape.radius
            if o.is_circle
            else shapely.distance(o.geometry(), pts)
            for o in world.obstacles
        ],
        axis=0,
    )
    xmin, ymin, xmax, ymax = world.bounds
    walls = np.min([q[:, 0] - xmin, xmax - q[:, 0], q[:, 1] - ymin, ymax - q[:, 1]], axis=0)
    return float(np.minimum(d, walls).min() - world.robot_radius)


def test_the_post_beside_a_corner_is_cleared_by_every_profile():
    from potnav.envs import execute

    w = _post_world()
    path = np.array([[1.0, 1.0], [5.0, 5.0], [9.0, 1.0]])
    bare = time_parameterise(path, v_max=V, a_max=A, profile="topp")
    assert _shapely_clearance(w, bare) < 0  # without the world: through the post
    for profile in nav.PROFILES:
        for simplify in (None, 0.02):
            tr = time_parameterise(
                path, v_max=V, a_max=A, profile=profile, world=w, simplify=simplify, **_kw(profile)
            )
            assert tr.info["clear"] and _shapely_clearance(w, tr) > 0, profile
            assert tr.limits().within(V, A, rtol=1e-9)
        ex = execute(w, tr)
        assert ex.reached_goal and len(ex.contacts) == 0, profile


def test_a_path_that_is_not_clear_is_refused():
    w = _post_world()
    with pytest.raises(nav.PathNotClear, match="the path itself comes within"):
        time_parameterise(np.array([[6.0, 3.0], [8.0, 5.0]]), v_max=V, a_max=A, world=w)


def _descent_paths(seeds):
    from potnav import fields

    out = []
    for seed in seeds:
        w = worlds.random_world(seed, 12, kinds=("box", "circle"))
        r = nav.descend(
            fields.Field(w),
            w.start,
            nav.DescentParams(step_size=0.05),
            nav.DescentConfig(max_steps=3000),
        )
        if r.outcome == nav.Status.COLLISION:
            continue
        out.append((w, np.asarray(r.path, float)[: int(r.n_steps) + 1]))
    return out


@pytest.mark.parametrize(
    "seeds", [range(1), pytest.param(range(1, 100), marks=pytest.mark.slow)], ids=["1", "99"]
)
def test_timed_curves_keep_the_robot_clear_in_random_worlds(seeds):
    from potnav.envs import execute

    for w, path in _descent_paths(seeds):
        for simplify in (0.3, 1.0):
            for profile in nav.PROFILES:
                tr = time_parameterise(
                    path,
                    v_max=0.5,
                    a_max=0.5,
                    profile=profile,
                    world=w,
                    simplify=simplify,
                    **_kw(profile),
                )
                assert _shapely_clearance(w, tr) > 0, (w.name, simplify, profile)
                assert tr.limits().within(0.5, 0.5, rtol=1e-9)
                if profile == "topp" and simplify == 1.0:
                    assert len(execute(w, tr).contacts) == 0, w.name
