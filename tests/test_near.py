"""The near-obstacle grid (fields.near): the field through a cell's lists equals the
all-edges field, the clearance is a lower bound that is exact within the reach, and large
worlds descend as they do over every edge."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from potnav import fields, worlds
from potnav import navigation as nav
from potnav.fields import distance, near, potentials
from potnav.fields.protocol import forward_gradient
from potnav.worlds.checks import ParameterError
from tests.conftest import reference_distances

RHO0 = 0.6


def _probes(w, n=300, seed=0):
    """Random points over the bounds (and a little beyond), every vertex and every edge's
    midpoint: points far from, near, on and inside the obstacles."""
    rng = np.random.default_rng(seed)
    x0, y0, x1, y1 = w.bounds
    pts = [rng.uniform([x0 - 0.3, y0 - 0.3], [x1 + 0.3, y1 + 0.3], size=(n, 2))]
    for o in w.obstacles:
        if o.is_circle:
            c = np.asarray(o.shape.center)
            pts.append(np.stack([c, c + [o.shape.radius + 0.05, 0.0]]))
        else:
            v = np.asarray(o.shape.exterior.coords)
            pts.append(0.5 * (v[:-1] + v[1:]) + 0.01)
    return np.concatenate(pts)[: n + 40]


@pytest.fixture(scope="module")
def stacked(random_worlds):
    """The 100 random worlds in float64, with grids for RHO0 forced on every one, and
    their probe points padded to one length."""
    probes = [_probes(w, seed=i) for i, w in enumerate(random_worlds)]
    k = max(len(p) for p in probes)
    q = np.stack([np.concatenate([p, np.repeat(p[-1:], k - len(p), 0)]) for p in probes])
    with jax.enable_x64(True):
        reach = RHO0 + 0.1
        cw = fields.compile_worlds(random_worlds, near=reach)
        yield cw, q, reach


def test_the_field_through_the_grid_equals_the_field_over_every_edge(random_worlds, stacked):
    cw, q, reach = stacked
    params = fields.FieldParams(rho0=RHO0, goal_power=1.0)
    with jax.enable_x64(True):
        # The lists leave obstacles out (the test is not one that cannot fail).
        real = np.asarray(cw.poly_mask).sum(1)[:, None] + np.asarray(cw.circle_mask).sum(1)[:, None]
        listed = (np.asarray(cw.near.polygons) < cw.n_polygons).sum(-1) + (
            np.asarray(cw.near.circles) < cw.n_circles
        ).sum(-1)
        assert np.mean(listed < real) > 0.5
        specs = (fields.FieldSpec("combined", "khatib"), fields.FieldSpec("conic", "gnron"))

        def every(w, p):
            # Both kinds, through the grid and over every edge: one vmapped program.
            out = []
            for spec in specs:
                for mode in ("on", "off"):

                    def u(x, y, spec=spec, mode=mode):
                        return potentials.value_xy(x, y, w, params, spec, "total", mode), ()

                    out.append(jnp.stack(forward_gradient(u, p[:, 0], p[:, 1])[:3]))
            return jnp.stack(out)

        got = np.asarray(jax.jit(jax.vmap(every))(cw, jnp.asarray(q)))
        for k in (0, 2):
            np.testing.assert_allclose(got[:, k], got[:, k + 1], rtol=1e-6, atol=1e-12)


def test_the_clearance_through_the_grid_is_a_lower_bound_exact_within_reach(random_worlds, stacked):
    cw, q, reach = stacked
    with jax.enable_x64(True):
        got = np.asarray(
            jax.jit(jax.vmap(lambda w, p: distance.near_clearance(p[:, 0], p[:, 1], w)))(
                cw, jnp.asarray(q)
            )
        )
    for i, w in enumerate(random_worlds):
        rp, rc, wall = reference_distances(w, q[i])
        nearest = np.min(np.concatenate([rp, rc, wall[None]]), axis=0)
        exact = nearest - w.robot_radius
        assert np.all(got[i] <= exact + 1e-9), w.name
        within = nearest <= reach
        np.testing.assert_allclose(got[i][within], exact[within], atol=1e-9, err_msg=w.name)


def test_a_segment_through_the_grid_is_a_lower_bound_exact_below_its_floor(stacked):
    cw, q, reach = stacked
    rng = np.random.default_rng(1)
    b = q + rng.normal(0.0, 0.2, q.shape)
    with jax.enable_x64(True):

        def both(w, a, b):
            args = (a[:, 0], a[:, 1], b[:, 0], b[:, 1])
            return (
                distance.near_segment_obstacle_clearance(*args, w),
                distance.segment_obstacle_clearance(*args, w),
            )

        got, exact = (np.asarray(x) for x in jax.jit(jax.vmap(both))(cw, jnp.asarray(q), b))
    # min(exact, level), the level the floor less the grid's step: long segments that the
    # lists do not settle are tested over every edge, and no collision is invented.
    r = np.asarray(cw.robot_radius)[:, None]
    with jax.enable_x64(True):
        cells = np.asarray(
            jax.vmap(lambda w, p: near.cell_of(p[:, 0], p[:, 1], w.near))(cw, jnp.asarray(q))
        )
    floor = np.take_along_axis(np.asarray(cw.near.floor), cells, axis=1)
    level = floor - np.asarray(cw.near.step)[:, None] - r
    assert np.mean(exact < level) > 0.2 and np.mean(exact >= level) > 0.05
    # (A world of no obstacles: "nothing" is inf over every edge, the far pad's 1e7 here.)
    np.testing.assert_allclose(
        np.minimum(got, 1e6), np.minimum(exact, level).clip(max=1e6), atol=1e-9
    )
    far = q + np.asarray([[3.0, 0.0]])  # segments longer than the grid's step
    with jax.enable_x64(True):
        got, exact = (np.asarray(x) for x in jax.jit(jax.vmap(both))(cw, jnp.asarray(q), far))
    np.testing.assert_allclose(
        np.minimum(got, 1e6), np.minimum(exact, level).clip(max=1e6), atol=1e-9
    )


@pytest.fixture(scope="module")
def medium():
    """A world of 300 boxes, L shapes and circles, 40 m a side: large enough for a grid
    (and of few edges per polygon, so that its programs compile quickly)."""
    return worlds.random_world(
        7, 300, bounds=(0.0, 0.0, 40.0, 40.0), kinds=("box", "circle", "l_shape"), size=(0.4, 1.6)
    )


def test_a_large_world_descends_through_the_grid_as_over_every_edge(medium):
    with_grid = fields.compile_world(medium)
    assert with_grid.near is not None
    every_edge = with_grid._replace(near=None)
    starts = worlds.sample_free(medium, 32, np.random.default_rng(2), margin=0.05)
    cfg = nav.DescentConfig(max_steps=300)
    a = nav.descend_batch(fields.Field(with_grid), starts, config=cfg)
    b = nav.descend_batch(fields.Field(every_edge), starts, config=cfg)
    for name in ("status", "n_steps", "path", "final_position", "path_length"):
        np.testing.assert_array_equal(np.asarray(getattr(a, name)), np.asarray(getattr(b, name)))
    # The least clearance is exact below the grid's level (rho0), and between it and the
    # exact value above.
    level = float(with_grid.near.reach - with_grid.near.step) - medium.robot_radius
    ca, cb = np.asarray(a.min_clearance), np.asarray(b.min_clearance)
    low = cb < level - 1e-5
    np.testing.assert_allclose(ca[low], cb[low], rtol=1e-6, atol=1e-6)
    assert np.all(ca[~low] >= level - 1e-5) and np.all(ca <= cb + 1e-6)


def test_the_grid_reaches_as_far_as_the_field_needs(medium):
    cw = fields.compile_world(medium)
    need = fields.FieldParams().rho0 + medium.robot_radius
    assert float(cw.near.reach) == pytest.approx(need * (1 + near.STEP_SHARE), rel=1e-6)
    assert fields.Field(cw).world.near is cw.near  # no rebuild when it reaches far enough
    wide = fields.Field(cw, fields.FieldParams(rho0=2.0))
    assert float(wide.world.near.reach) >= 2.0 + medium.robot_radius
    # A sweep builds one grid for its largest influence distance.
    swept = fields.Field(cw).with_reach(3.0)
    assert float(swept.world.near.reach) >= 3.0 + medium.robot_radius
    assert swept.with_params(swept.params._replace(rho0=2.5)).world.near is swept.world.near
    # A rho0 traced by the caller's own jit, beyond the grid's reach, is evaluated over
    # every edge: the same field as without a grid.
    q = jnp.asarray(worlds.sample_free(medium, 64, np.random.default_rng(3), margin=0.05))
    every = fields.Field(cw._replace(near=None), fields.FieldParams(rho0=2.0)).gradient(q)

    @jax.jit
    def traced(rho0):
        f = fields.Field(cw, fields.FieldParams(rho0=rho0))
        return jax.vmap(lambda p: jnp.stack(f.gradient_xy(p[:, None])[:, 0]))(q)

    np.testing.assert_allclose(np.asarray(traced(2.0)), np.asarray(every), rtol=1e-5, atol=1e-6)


def test_a_grid_beyond_the_memory_budget_is_refused(medium, monkeypatch):
    cw = fields.compile_world(medium, near=False)
    monkeypatch.setenv("POTNAV_MEMORY_BUDGET", "10000")
    with pytest.raises(ParameterError, match="near-obstacle grid of .* cells"):
        near.build_near(cw, 1.1)


def test_bad_reach_is_refused():
    cw = fields.compile_world("cluttered", near=False)
    with pytest.raises(ParameterError, match="reach must be a positive distance"):
        near.build_near(cw, -1.0)


def test_large_world_has_about_ten_thousand_edges_and_is_seeded():
    w = worlds.large_world()
    edges = sum(
        0 if o.is_circle else sum(len(r.coords) - 1 for r in [o.shape.exterior, *o.shape.interiors])
        for o in w.obstacles
    )
    assert len(w.obstacles) == 2400 and 9_000 <= edges <= 11_000
    assert worlds.large_world().obstacles == w.obstacles
    cw = fields.compile_world(w)
    assert cw.near is not None and cw.near.polygons.shape[-1] * near.NEAR_GAIN <= cw.n_polygons
