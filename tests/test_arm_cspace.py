"""The C-space field of a planar arm: its gradient is the sum of the control points'
Jᵀ∇U, its clearance agrees with shapely on the link segments, the safeguarded descent keeps
every link clear, and it goes through descent, sweeps and the atlas unchanged."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from shapely.geometry import LineString

from potnav import arms, fields, navigation
from potnav.navigation import Status
from potnav.worlds.checks import ParameterError

DESCENT = navigation.DescentParams(step_size=0.5, stall_tolerance=1e-4, goal_tolerance=0.02)
ARMIJO = navigation.DescentConfig(max_steps=3000, method="armijo")


@pytest.fixture(scope="module")
def scene():
    w, arm, start, params = arms.arm_world("arm_post")
    return w, arm, start, arms.arm_field(w, arm, start=start, params=params)


def _link_clearance(w, arm, q, radius):
    pts = arms.joint_origins(arm, q)[:3, :2]
    line = LineString(pts)
    return (
        min(
            line.distance(o.shape.to_shapely(quad_segs=256) if o.is_circle else o.shape)
            for o in w.obstacles
        )
        - radius
    )


def test_gradient_is_the_sum_of_control_point_jacobians():
    """∇U(θ) = J_hand(θ)ᵀ ∇U_att(hand) + Σ_k J_k(θ)ᵀ ∇U_rep(p_k), each J_k by finite-free
    closed form of a point at fraction t of a link, in float64 to 1e-6 relative."""
    with jax.enable_x64(True):
        w, arm, start, params = arms.arm_world("arm_post")
        f = arms.arm_field(w, arm, start=start, params=params)
        ws = fields.Field(f.workspace, params, f.spec.field)
        rng = np.random.default_rng(0)
        lo, hi = arm.qlim.T
        qs = lo + (hi - lo) * rng.random((200, 2))
        qs = qs[np.asarray(f.arm_clearance(qs)) > 0][:60]
        got = np.asarray(f.gradient(qs))
        l1, l2 = (ln.a for ln in arm.links)
        want = np.zeros_like(got)
        for i, (t1, t2) in enumerate(qs):
            e = np.array([np.cos(t1), np.sin(t1)]) * l1
            d = np.array([np.cos(t1 + t2), np.sin(t1 + t2)]) * l2
            de1, dd = np.array([-e[1], e[0]]), np.array([-d[1], d[0]])  # ∂/∂θ1 of e, of d
            pts, jac = [], []
            for t in np.arange(1, f.spec.points + 1) / f.spec.points:
                pts.append(t * e)
                jac.append(np.stack([t * de1, [0.0, 0.0]], 1))
            for t in np.arange(1, f.spec.points + 1) / f.spec.points:
                pts.append(e + t * d)
                jac.append(np.stack([de1 + t * dd, t * dd], 1))
            g_rep = np.asarray(ws.gradient(np.array(pts), part="repulsive"))
            g_att = np.asarray(ws.gradient((e + d)[None], part="attractive"))[0]
            want[i] = jac[-1].T @ g_att + sum(J.T @ g for J, g in zip(jac, g_rep))
        np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-9 * np.abs(want).max())


def test_clearance_against_shapely(scene):
    w, arm, _, f = scene
    rng = np.random.default_rng(1)
    lo, hi = arm.qlim.T
    qs = lo + (hi - lo) * rng.random((300, 2))
    got = np.asarray(f.arm_clearance(qs))
    want = np.array([_link_clearance(w, arm, q, f.spec.radius) for q in qs])
    free = want > 0
    np.testing.assert_allclose(got[free], want[free], atol=1e-5)
    assert np.all(got[~free] <= 0)
    assert free.mean() > 0.5 and (~free).sum() > 10
    # The C-space clearance is c_w / K, capped by the distance to the joint limits.
    c = np.asarray(f.clearance(qs))
    lim = np.minimum(qs - lo, hi - qs).min(1)
    np.testing.assert_allclose(c, np.minimum(got / f.lipschitz, lim), rtol=1e-5, atol=1e-7)


def test_safeguarded_descent_keeps_every_link_clear(scene):
    w, arm, _, f = scene
    rng = np.random.default_rng(2)
    lo, hi = arm.qlim.T
    qs = lo + (hi - lo) * rng.random((400, 2))
    qs = qs[np.asarray(f.clearance(qs)) > 0][:96]
    for cfg, dp in (
        (ARMIJO, DESCENT),
        (navigation.DescentConfig(max_steps=1500), DESCENT._replace(step_size=2.0)),
    ):
        run = navigation.descend_batch(f, qs, dp, cfg)
        assert not np.any(np.asarray(run.status) == Status.COLLISION)
        for b in range(0, len(qs), 8):
            path = np.asarray(run.path[b][: int(run.n_steps[b]) + 1])
            for q in path[:: max(1, len(path) // 40)]:
                assert _link_clearance(w, arm, q, f.spec.radius) > 0
        assert float(np.min(run.min_clearance)) > 0


def test_the_arm_world_has_a_spurious_minimum_and_a_descent_that_reaches(scene):
    w, arm, start, f = scene
    stuck = navigation.descend(f, start, DESCENT, ARMIJO)
    assert stuck.outcome == Status.LOCAL_MINIMUM
    q = stuck.path[int(stuck.n_steps)]
    assert np.linalg.norm(np.asarray(f.gradient(q[None]))) < 0.05  # a critical point, near the post
    assert _link_clearance(w, arm, q, f.spec.radius) < 0.3
    reach = navigation.descend(f, (0.0, -0.3), DESCENT, ARMIJO)
    assert reach.outcome == Status.REACHED
    hand = arms.end_pose(arm, reach.path[int(reach.n_steps)])[:2, 3]
    assert np.linalg.norm(hand - np.asarray(w.goal)) < 0.05
    atlas = navigation.find_minima(
        f,
        resolution=21,
        params=DESCENT,
        config=navigation.DescentConfig(max_steps=3000, method="armijo", record_path=False),
    )
    kinds = [p.kind for p in atlas.points]
    assert "goal" in kinds and "local_minimum" in kinds
    # Descents stopped at the elbow's stop have a gradient there: stalls at a joint stop,
    # not saddles (issue 28); the two spurious minima have a vanishing one.
    assert "saddle" not in kinds and {p.against for p in atlas.of_kind("stall")} == {"joint_stop"}
    assert all(
        p.gradient_norm <= 1e-3 * atlas.gradient_scale for p in atlas.of_kind("local_minimum")
    )
    assert 0.2 < atlas.of_kind("goal")[0].basin_fraction < 0.8
    assert not atlas.free.all()  # the post's C-obstacle


def test_a_sweep_runs_on_the_arm_field(scene):
    _, arm, start, f = scene
    starts = np.array([start, (0.0, -0.3), (-1.0, -1.0)])
    res = navigation.sweep(
        f,
        starts,
        [0.2, 0.5],
        [0.2, 0.4],
        navigation.DescentConfig(max_steps=1500, method="armijo"),
        params=DESCENT,
    )
    assert res.status.shape == (2, 2, 3)
    assert np.all(res.status[:, :, 1] == Status.REACHED)


def test_bad_input(scene):
    w, arm, start, f = scene
    with pytest.raises(ParameterError, match="two joints"):
        arms.arm_field(w, arms.lab_arm(), start=(0, 0, 0))
    with pytest.raises(
        ParameterError, match="start must be a configuration within the joint limits"
    ):
        arms.arm_field(w, arm, start=(4.0, 0.0))
    with pytest.raises(ParameterError, match="two configurations"):
        arms.arm_field("open", arms.planar_2r(4.0, 3.0, base=(5.0, 5.0)), start=(0.0, 0.5))
    with pytest.raises(ParameterError, match="puts the arm in an obstacle"):
        arms.arm_field(w, arm, start=start, goal=(np.radians(126.87), np.pi / 2))
    with pytest.raises(ParameterError, match="shape"):
        f.clearance(jnp.zeros((3,)))


def test_the_existing_plots_draw_the_arm_field(scene, tmp_path):
    """The field protocol carries the C-space field into potnav's own figures unchanged."""
    from potnav import figures
    from potnav.writers import Output, save_figure

    _, arm, start, f = scene
    atlas = navigation.find_minima(
        f,
        resolution=9,
        params=DESCENT,
        config=navigation.DescentConfig(max_steps=3000, method="armijo", record_path=False),
    )
    cw = f.cspace_world
    np.testing.assert_allclose(cw.bounds, arm.qlim.T.ravel(), atol=1e-6)  # float32 rounding
    np.testing.assert_allclose(cw.goal, np.asarray(f.goal, float))
    grid = fields.potential_grid(f, resolution=40)
    assert np.all(np.isfinite(grid.value)) and np.all(np.isfinite(grid.gradient))
    with Output(tmp_path) as out:
        files = save_figure(figures.minima_figure(cw, f, atlas), out, "minima")
        fig, _, _ = figures.field_figure(cw, f, "total", 60, "heatmap")
        files += save_figure(fig, out, "field")
    assert all((tmp_path / p.split("/")[-1]).stat().st_size > 1000 for p in files)
