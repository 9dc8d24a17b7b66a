"""fields: distances against shapely, gradients against finite differences and closed forms,
no NaN anywhere, sweeps as vmaps, and the laws of the potential."""

from __future__ import annotations

import itertools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from jax.test_util import check_grads

from potnav import fields, worlds
from potnav.fields import value_xy
from potnav.fields.distance import obstacle_distances, workspace_distance
from tests.conftest import reference_distances

SPECS = [
    fields.FieldSpec(a, r)
    for a, r in itertools.product(fields.ATTRACTIVE_FORMS, fields.REPULSIVE_FORMS)
]


@jax.jit
def _distances(cw, q):
    rp, rc = obstacle_distances(q[:, 0], q[:, 1], cw)
    return rp, rc, workspace_distance(q[:, 0], q[:, 1], cw)


def _random_points(world, n, seed, margin=0.0):
    xmin, ymin, xmax, ymax = world.bounds
    rng = np.random.default_rng(seed)
    return np.stack(
        [
            rng.uniform(xmin - margin, xmax + margin, n),
            rng.uniform(ymin - margin, ymax + margin, n),
        ],
        -1,
    )


@pytest.mark.parametrize("x64,tol", [(False, 1e-5), (True, 1e-9)], ids=["float32", "float64"])
@pytest.mark.parametrize("name", sorted(worlds.names()))
def test_distance_equals_shapely_on_10000_points(name, x64, tol):
    """Signed distance to every obstacle and to the walls, float32 within 1e-5 m and float64
    within 1e-9 m of shapely's, negative inside obstacles."""
    w = worlds.load(name)
    with jax.enable_x64(x64):
        cw = fields.compile_world(w)
        dtype = np.float64 if x64 else np.float32
        q = _random_points(w, 10_000, seed=len(name)).astype(dtype)
        rp, rc, wall = (np.asarray(a) for a in _distances(cw, jnp.asarray(q)))
        ref_p, ref_c, ref_w = reference_distances(w, q.astype(float))
        P, C = len(ref_p), len(ref_c)
        np.testing.assert_allclose(rp[:P], ref_p, rtol=0, atol=tol)
        np.testing.assert_allclose(rc[:C], ref_c, rtol=0, atol=tol)
        np.testing.assert_allclose(wall, ref_w, rtol=0, atol=tol)
        # Signs: clear of the boundary, inside is negative, outside positive.
        clear = np.abs(ref_p) > 10 * tol
        assert np.array_equal(np.sign(rp[:P])[clear], np.sign(ref_p)[clear])
        if P:
            assert (ref_p < 0).any() or name in ("open",), "the sample should hit an obstacle"
        # The clearance is the nearest of all, minus the robot radius.
        clr = np.asarray(fields.clearance(jnp.asarray(q), cw))
        ref = np.min(np.concatenate([ref_p, ref_c, ref_w[None]]), axis=0) - w.robot_radius
        np.testing.assert_allclose(clr, ref, rtol=0, atol=tol * 2)


def test_distance_to_random_worlds_of_every_kind_equals_shapely(random_worlds):
    with jax.enable_x64(True):
        for w in random_worlds[:20]:
            cw = fields.compile_world(w)
            q = _random_points(w, 2_000, seed=1, margin=0.5)
            rp, rc, wall = (np.asarray(a) for a in _distances(cw, jnp.asarray(q)))
            ref_p, ref_c, ref_w = reference_distances(w, q)
            np.testing.assert_allclose(rp[: len(ref_p)], ref_p, atol=1e-9, err_msg=w.name)
            np.testing.assert_allclose(rc[: len(ref_c)], ref_c, atol=1e-9, err_msg=w.name)
            np.testing.assert_allclose(wall, ref_w, atol=1e-9, err_msg=w.name)


def assert_gradients_close(a, b, rtol):
    """Gradients agree within ``rtol`` of their norm (inside obstacles they reach 1e6, and a
    float32 component is only exact relative to that)."""
    a, b = np.asarray(a), np.asarray(b)
    err = np.linalg.norm(a - b, axis=-1) / (1.0 + np.linalg.norm(b, axis=-1))
    assert err.max() <= rtol, f"max relative gradient difference {err.max():.2e} > {rtol:g}"


def _away_from_kinks(w, q, params, margin=0.05):
    """Points where the potential is smooth: clear of rho = rho0, rho = rho_min, d = d*,
    obstacle boundaries, and the medial axes (two different nearest features)."""
    ref_p, ref_c, ref_w = reference_distances(w, q)
    rho = np.concatenate([ref_p, ref_c, ref_w[None]]) - w.robot_radius
    ok = np.all(np.abs(rho - params.rho0) > margin, axis=0)
    ok &= np.all(rho > params.rho_min + margin, axis=0)
    ok &= np.abs(np.linalg.norm(q - np.asarray(w.goal), axis=1) - params.d_star) > margin
    ok &= np.linalg.norm(q - np.asarray(w.goal), axis=1) > margin
    # Medial axes: a second feature almost as near with a different nearest point.
    for o in w.obstacles:
        if o.is_circle:
            continue
        rings = [o.shape.exterior, *o.shape.interiors]
        segs = [
            shapely.LineString([a, b]) for r in rings for a, b in zip(r.coords[:-1], r.coords[1:])
        ]
        pts = shapely.points(q)
        d = np.array([shapely.distance(s, pts) for s in segs])
        near = np.array(
            [shapely.get_coordinates(shapely.shortest_line(s, pts))[1::2] for s in segs]
        )  # nearest point on each segment
        order = np.argsort(d, axis=0)
        first = np.take_along_axis(d, order[:1], 0)[0]
        p_first = near[order[0], np.arange(len(q))]
        for k in range(1, len(segs)):
            dk = np.take_along_axis(d, order[k : k + 1], 0)[0]
            pk = near[order[k], np.arange(len(q))]
            distinct = np.linalg.norm(pk - p_first, axis=1) > 1e-6
            ok &= ~(distinct & (dk - first < margin))
    xmin, ymin, xmax, ymax = w.bounds
    sides = np.sort(np.stack([q[:, 0] - xmin, xmax - q[:, 0], q[:, 1] - ymin, ymax - q[:, 1]]), 0)
    ok &= sides[1] - sides[0] > margin
    return q[ok]


def _ring_world():
    """A small world whose polygon has 24 edges (a shell and a hole, so the edge loop runs
    as a fori_loop) beside a circle: the long-polygon path at a test's cost."""
    t = np.linspace(0, 2 * np.pi, 13)[:-1]
    shell = np.stack([5 + 2.5 * np.cos(t), 5 + 2.0 * np.sin(t)], -1).round(6).tolist()
    hole = np.stack([5 + 1.2 * np.cos(t), 5 + 0.9 * np.sin(t)], -1).round(6).tolist()[::-1]
    return worlds.from_dict(
        {
            "name": "ring",
            "bounds": [0, 0, 10, 10],
            "robot_radius": 0.1,
            "start": [5.0, 5.0],
            "goal": [9.0, 9.0],
            "obstacles": [
                {"id": "ring", "polygon": shell, "holes": [hole]},
                {"id": "post", "circle": {"center": [1.5, 8.0], "radius": 0.6}},
            ],
        }
    )


@pytest.mark.parametrize(
    "name",
    [
        pytest.param("u_trap", marks=pytest.mark.slow),
        "ring",
        pytest.param("maze", marks=pytest.mark.slow),
        "saddle",
        pytest.param("sphere_world", marks=pytest.mark.slow),
    ],
)
def test_gradients_match_finite_differences_to_order_2(name):
    """check_grads, forward and reverse, order 2, float64, every form, where smooth."""
    w = _ring_world() if name == "ring" else worlds.load(name)
    params = fields.FieldParams(rho0=1.0)
    with jax.enable_x64(True):
        cw = fields.compile_world(w)
        q = _random_points(w, 400, seed=3)
        q = _away_from_kinks(w, q, params)
        assert len(q) >= 40
        rng = np.random.default_rng(0)
        # One call per form over a batch of points: each output depends on its own point
        # only, so the random directions of check_grads test every point at once.
        batch = jnp.asarray(q[rng.choice(len(q), 32, replace=False)])
        # Every form on u_trap; elsewhere the distance paths are the point, one form does.
        for spec in SPECS if name == "u_trap" else [fields.FieldSpec("combined", "gnron")]:
            # Eager: check_grads builds new transformed functions at every level, and
            # compiling each costs far more than running it once.
            def f(q, spec=spec):
                return value_xy(q[:, 0], q[:, 1], cw, params, spec, "total")

            # Finite differences of second order carry ~1e-5 relative error here.
            with jax.disable_jit():
                check_grads(f, (batch,), order=2, modes=("fwd", "rev"), atol=1e-5, rtol=1e-4)


def test_attractive_gradients_are_the_closed_forms():
    """quadratic: zeta (q - g); conic: zeta (q - g)/|q - g|; combined: quadratic inside d*,
    zeta d* times the unit vector outside."""
    with jax.enable_x64(True):
        cw = fields.compile_world("open")
        g = np.asarray(worlds.load("open").goal)
        q = _random_points(worlds.load("open"), 500, seed=4)
        zeta, d_star = 1.7, 2.5
        p = fields.FieldParams(zeta=zeta, d_star=d_star)
        diff = q - g
        dist = np.linalg.norm(diff, axis=1, keepdims=True)

        def grad(form):
            f = lambda q: jnp.sum(fields.attractive(q, cw, p, fields.FieldSpec(attractive=form)))
            return np.asarray(jax.grad(f)(jnp.asarray(q)))

        np.testing.assert_allclose(grad("quadratic"), zeta * diff, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(grad("conic"), zeta * diff / dist, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(
            grad("combined"),
            np.where(dist <= d_star, zeta * diff, zeta * d_star * diff / dist),
            rtol=1e-12,
            atol=1e-12,
        )
        # The attraction's gradient at the goal itself is 0, not NaN, for every form.
        for form in fields.ATTRACTIVE_FORMS:
            f = lambda q: fields.attractive(q, cw, p, fields.FieldSpec(attractive=form))
            assert np.array_equal(np.asarray(jax.grad(f)(jnp.asarray(g))), [0.0, 0.0])


def test_repulsion_is_exactly_zero_beyond_rho0_and_pushes_away_inside():
    w = worlds.load("sphere_world")
    params = fields.FieldParams(rho0=0.7)
    with jax.enable_x64(True):
        cw = fields.compile_world(w)
        q = _random_points(w, 4000, seed=5)
        ref_p, ref_c, ref_w = reference_distances(w, q)
        rho = np.concatenate([ref_p, ref_c, ref_w[None]]) - w.robot_radius
        far = np.all(rho > params.rho0 + 1e-9, axis=0)
        near = (rho.min(0) > 0.02) & (rho.min(0) < params.rho0 - 0.02)
        assert far.sum() > 100 and near.sum() > 100
        u = np.asarray(fields.repulsive(jnp.asarray(q), cw, params))
        grad = np.asarray(
            jax.grad(lambda q: jnp.sum(fields.repulsive(q, cw, params)))(jnp.asarray(q))
        )
        assert np.all(u[far] == 0.0) and np.all(grad[far] == 0.0)
        assert np.all(u[near] > 0)
        # Away from the obstacles: -grad U_rep points along grad of the summed clearances,
        # here checked against the direction away from the nearest obstacle's nearest point.
        single = near & (np.sum(rho < params.rho0, axis=0) == 1)
        i = np.argmin(rho, axis=0)
        obstacles = (
            [o.shape for o in w.obstacles if not o.is_circle]
            + [o.shape.to_shapely(256) for o in w.obstacles if o.is_circle]
            + [
                shapely.box(*w.bounds).boundary
                if w.workspace is None
                else shapely.Point(w.workspace.center)
                .buffer(w.workspace.radius, quad_segs=1024)
                .exterior
            ]
        )
        for k in np.flatnonzero(single)[:200]:
            geom = obstacles[i[k]]
            target = geom.boundary if geom.geom_type == "Polygon" else geom
            nearest = np.asarray(shapely.shortest_line(target, shapely.Point(q[k])).coords[0])
            away = (q[k] - nearest) / np.linalg.norm(q[k] - nearest)
            force = -grad[k] / np.linalg.norm(grad[k])
            assert force @ away > 0.999, (q[k], force, away)


def _probe_points(w, n_random=1000, seed=0):
    """Random points, every vertex, every edge midpoint, points inside every obstacle
    (including circle centres) and the goal."""
    pts = [_random_points(w, n_random, seed)]
    for o in w.obstacles:
        if o.is_circle:
            c = np.asarray(o.shape.center)
            pts.append(np.stack([c, c + [0.5 * o.shape.radius, 0.0]]))
        else:
            for ring in [o.shape.exterior, *o.shape.interiors]:
                v = np.asarray(ring.coords)
                pts.append(v)
                pts.append(0.5 * (v[:-1] + v[1:]))
            pts.append(np.asarray(o.shape.representative_point().coords))
    pts.append(np.asarray([w.goal, w.start]))
    return np.concatenate(pts)


@pytest.mark.parametrize("x64", [False, True], ids=["float32", "float64"])
@pytest.mark.parametrize("use_jit", [True, False], ids=["jit", "eager"])
def test_no_nan_or_inf_on_100_random_worlds(random_worlds, x64, use_jit):
    probes = [_probe_points(w, seed=i) for i, w in enumerate(random_worlds)]
    k = max(len(p) for p in probes)
    # Pad every world's probes to one length with its own goal: one vmapped call.
    q = np.stack([np.concatenate([p, np.repeat(p[-2:-1], k - len(p), 0)]) for p in probes])
    specs = [fields.FieldSpec("combined", "khatib"), fields.FieldSpec("conic", "gnron")]
    params = fields.FieldParams(goal_power=1.0)
    with jax.enable_x64(x64):
        cw = fields.compile_worlds(random_worlds)
        qj = jnp.asarray(q, cw.bounds.dtype)
        for spec in specs:

            def both(cw, q, spec=spec):
                return (fields.potential(q, cw, params, spec), fields.gradient(q, cw, params, spec))

            f = jax.vmap(both)
            u, g = jax.jit(f)(cw, qj) if use_jit else f(cw, qj)
            assert np.isfinite(np.asarray(u)).all(), spec
            assert np.isfinite(np.asarray(g)).all(), spec


def test_inside_an_obstacle_the_field_is_finite_and_points_out():
    w = worlds.load("u_trap")
    cw = fields.compile_world(w)
    # Off the medial axes of the U's arms, so that the nearest boundary point is unique.
    inside = np.array([[4.3, 3.15], [5.6, 5.0], [5.0, 6.85], [4.5, 6.8]])
    g = np.asarray(fields.gradient(inside, cw))
    u = np.asarray(fields.potential(inside, cw))
    assert np.isfinite(u).all() and np.isfinite(g).all()
    poly = w.obstacles[0].shape
    for q, gq in zip(inside, g):
        nearest = np.asarray(shapely.shortest_line(poly.boundary, shapely.Point(q)).coords[0])
        out = (nearest - q) / np.linalg.norm(nearest - q)
        assert (-gq / np.linalg.norm(gq)) @ out > 0.99


def test_goal_aware_repulsion_keeps_the_goal_a_minimum():
    """goal_near_obstacle: Khatib's gradient at the goal is not 0 (the minimum moved); Ge and
    Cui's is exactly 0 and the potential there is 0, its global minimum."""
    cw = fields.compile_world("goal_near_obstacle")
    goal = np.asarray(worlds.load("goal_near_obstacle").goal)
    khatib = np.asarray(fields.gradient(goal, cw, spec=fields.FieldSpec(repulsive="khatib")))
    gnron = np.asarray(fields.gradient(goal, cw, spec=fields.FieldSpec(repulsive="gnron")))
    assert np.linalg.norm(khatib) > 1.0
    assert np.array_equal(gnron, [0.0, 0.0])
    assert float(fields.potential(goal, cw, spec=fields.FieldSpec(repulsive="gnron"))) == 0.0


def test_vmap_over_field_params_equals_a_loop_and_does_not_recompile():
    cw = fields.compile_world("u_trap")
    q = jnp.asarray(_random_points(worlds.load("u_trap"), 256, seed=6), jnp.float32)
    traces = []

    @jax.jit
    def batched(params):
        traces.append(1)  # runs only when JAX traces (compiles)
        return jax.vmap(lambda p: fields.gradient(q, cw, p))(params)

    def sweep(rho0, eta):
        n = len(rho0)
        return fields.FieldParams(
            zeta=jnp.full(n, 1.0),
            d_star=jnp.full(n, 2.0),
            eta=eta,
            rho0=rho0,
            goal_power=jnp.full(n, 2.0),
            rho_min=jnp.full(n, 0.01),
        )

    rho0 = jnp.linspace(0.2, 2.0, 8)
    eta = jnp.linspace(0.5, 4.0, 8)
    out = np.asarray(batched(sweep(rho0, eta)))
    for i in range(8):
        one = fields.gradient(q, cw, fields.FieldParams(eta=float(eta[i]), rho0=float(rho0[i])))
        assert_gradients_close(out[i], one, 1e-5)
    batched(sweep(rho0 * 0.5, eta * 2.0))
    assert len(traces) == 1, "a second sweep with new values must not recompile"
    # The public functions do not recompile for new parameter values either.
    before = fields.protocol._gradient._cache_size()
    fields.gradient(q, cw, fields.FieldParams(rho0=0.3))
    fields.gradient(q, cw, fields.FieldParams(rho0=0.4, eta=3.0))
    assert fields.protocol._gradient._cache_size() - before <= 1


def test_field_is_a_pytree_that_jits_and_vmaps_over_rho0():
    field = fields.Field("narrow_gap")
    q = jnp.asarray([[3.0, 5.0], [4.5, 5.0]])
    g = jax.jit(lambda f, q: f.gradient(q))(field, q)
    np.testing.assert_allclose(np.asarray(g), np.asarray(field.gradient(q)), rtol=1e-6)
    rho0 = jnp.asarray([0.2, 0.5, 1.0])
    many = field.params._replace(rho0=rho0)
    axes = fields.Field(field.world, field.params._replace(rho0=0), field.spec)
    axes = jax.tree_util.tree_map(lambda _: None, axes)
    axes = fields.Field(axes.world, axes.params._replace(rho0=0), field.spec)
    out = jax.vmap(lambda f: f.potential(q), in_axes=(axes,))(
        fields.Field(field.world, many, field.spec)
    )
    for i, r in enumerate([0.2, 0.5, 1.0]):
        np.testing.assert_allclose(
            np.asarray(out[i]),
            np.asarray(fields.potential(q, field.world, fields.FieldParams(rho0=r))),
            rtol=1e-6,
        )


def test_xy_layout_equals_points_last_layout():
    cw = fields.compile_world("cluttered")
    q = jnp.asarray(_random_points(worlds.load("cluttered"), 1000, seed=7), jnp.float32)
    u, g = fields.value_and_gradient_xy(q.T, cw)
    np.testing.assert_allclose(np.asarray(u), np.asarray(fields.potential(q, cw)), rtol=1e-6)
    np.testing.assert_allclose(np.asarray(fields.potential_xy(q.T, cw)), np.asarray(u), rtol=1e-6)
    with pytest.raises(ValueError, match=r"qxy must have shape \[2, ...\]"):
        fields.potential_xy(q, cw)
    np.testing.assert_allclose(
        np.asarray(g).T, np.asarray(fields.gradient(q, cw)), rtol=1e-5, atol=1e-4
    )


@pytest.mark.parametrize("kind", ["khatib", "gnron", "navigation"])
def test_a_points_value_and_gradient_do_not_depend_on_the_points_beside_it(kind):
    """``evaluate_xy`` of 512 free points at once, 64 at a time and one at a time gives the
    same bits: the obstacle sums run in a fixed order and the gradient in forward mode, so
    nothing is reduced in an order XLA picks by the batch's width. (What is left is XLA's
    contraction of a multiply and an add into one rounding, which it makes inside a fusion
    whose extent can depend on the shape: seen within ``rho_min`` of contact, where the
    kernels continue along their tangents, and in the grid kinds' interpolation.)"""
    f = fields.make_field(kind, "cluttered")
    q = worlds.sample_free(
        worlds.load("cluttered"), 512, np.random.default_rng(3), margin=0.05
    ).astype(np.float32)
    ev = jax.jit(lambda qx, qy: f.evaluate_xy(qx, qy))
    wide = [np.asarray(a) for a in ev(q[:, 0], q[:, 1])]
    for width, n in ((64, 512), (1, 8)):
        parts = [ev(q[i : i + width, 0], q[i : i + width, 1]) for i in range(0, n, width)]
        for a, narrow in zip(wide, zip(*parts)):
            np.testing.assert_array_equal(a[:n], np.concatenate([np.asarray(p) for p in narrow]))


def test_padding_contributes_exactly_nothing():
    # A world of padding only (no obstacles, walls off): the repulsion is exactly 0, and so
    # is its gradient.
    w = worlds.load("open")
    q = jnp.asarray(_random_points(w, 500, seed=8), jnp.float32)
    cw = fields.compile_world(w, n_polygons=3, n_edges=7, n_circles=2)
    spec = fields.FieldSpec(walls=False)
    assert np.all(np.asarray(fields.repulsive(q, cw, spec=spec)) == 0.0)
    grad = jax.grad(lambda q: jnp.sum(fields.repulsive(q, cw, spec=spec)))(q)
    assert np.all(np.asarray(grad) == 0.0)
    # Padding a real world changes nothing beyond float32 summation order.
    w = worlds.load("u_trap")
    plain = fields.compile_world(w)
    padded = fields.compile_world(w, n_polygons=5, n_edges=40, n_circles=3)
    np.testing.assert_allclose(
        np.asarray(fields.potential(q, padded)), np.asarray(fields.potential(q, plain)), rtol=1e-6
    )
    assert_gradients_close(fields.gradient(q, padded), fields.gradient(q, plain), 1e-6)
    with pytest.raises(ValueError, match="n_edges=4 is smaller"):
        fields.compile_world(w, n_edges=4)


def test_potential_grid_samples_the_potential():
    grid = fields.potential_grid("u_trap", resolution=41)
    assert grid.value.shape == (41, 41) and grid.gradient.shape == (41, 41, 2)
    xx, yy = np.meshgrid(grid.x, grid.y)
    direct = np.asarray(fields.potential(np.stack([xx, yy], -1), fields.compile_world("u_trap")))
    np.testing.assert_allclose(grid.value, direct, rtol=1e-6)
    for bad in (1, 2.5, True):
        with pytest.raises(ValueError, match="resolution"):
            fields.potential_grid("u_trap", resolution=bad)


@pytest.mark.parametrize(
    "name,value", [("zeta", 0.0), ("eta", -1.0), ("rho0", float("nan")), ("d_star", float("inf"))]
)
def test_bad_field_params_are_refused_naming_the_parameter(name, value):
    with pytest.raises(ValueError, match=f"FieldParams.{name} must be positive and finite"):
        fields.Field("open", fields.FieldParams(**{name: value}))
    with pytest.raises(ValueError, match="FieldParams.rho_min must be smaller than rho0"):
        fields.FieldParams(rho0=0.005).validate()
    with pytest.raises(ValueError, match="FieldSpec.repulsive must be one of"):
        fields.FieldSpec(repulsive="coulomb")


# --- Hypothesis: laws of the potential ------------------------------------------------

_HWORLDS = ["u_trap", "sphere_world", "goal_near_obstacle", "maze"]
_params = st.builds(
    fields.FieldParams,
    zeta=st.floats(0.1, 10),
    d_star=st.floats(0.1, 5),
    eta=st.floats(0.1, 10),
    rho0=st.floats(0.05, 3),
    goal_power=st.floats(1, 3),
    rho_min=st.just(0.01),
)


@settings(max_examples=60, deadline=None)
@given(
    name=st.sampled_from(_HWORLDS),
    spec=st.sampled_from(SPECS),
    params=_params,
    x=st.floats(-0.5, 10.5),
    y=st.floats(-0.5, 10.5),
)
def test_potential_is_nonnegative_and_finite(name, spec, params, x, y):
    with jax.enable_x64(True):
        u = float(fields.potential(jnp.asarray([x, y]), _compiled64(name), params, spec))
    assert np.isfinite(u) and u >= 0.0


_CACHE = {}


def _compiled64(name):
    if name not in _CACHE:
        with jax.enable_x64(True):
            _CACHE[name] = fields.compile_world(name)
    return _CACHE[name]


def _translate(w: worlds.World, tx, ty) -> worlds.World:
    obstacles = tuple(
        worlds.Obstacle(
            o.id, worlds.Circle((o.shape.center[0] + tx, o.shape.center[1] + ty), o.shape.radius)
        )
        if o.is_circle
        else worlds.Obstacle(o.id, shapely.affinity.translate(o.shape, tx, ty))
        for o in w.obstacles
    )
    xmin, ymin, xmax, ymax = w.bounds
    disk = w.workspace and worlds.Circle(
        (w.workspace.center[0] + tx, w.workspace.center[1] + ty), w.workspace.radius
    )
    return w.replace(
        bounds=(xmin + tx, ymin + ty, xmax + tx, ymax + ty),
        obstacles=obstacles,
        workspace=disk,
        start=(w.start[0] + tx, w.start[1] + ty),
        goal=(w.goal[0] + tx, w.goal[1] + ty),
    )


@settings(max_examples=40, deadline=None)
@given(
    name=st.sampled_from(_HWORLDS),
    spec=st.sampled_from(SPECS),
    tx=st.floats(-50, 50),
    ty=st.floats(-50, 50),
    x=st.floats(0, 10),
    y=st.floats(0, 10),
)
def test_translating_world_and_point_together_leaves_the_potential_unchanged(
    name, spec, tx, ty, x, y
):
    w = worlds.load(name)
    with jax.enable_x64(True):
        moved = fields.compile_world(_translate(w, tx, ty))
        u0 = float(fields.potential(jnp.asarray([x, y]), _compiled64(name), spec=spec))
        u1 = float(fields.potential(jnp.asarray([x + tx, y + ty]), moved, spec=spec))
    assert u1 == pytest.approx(u0, rel=1e-7, abs=1e-9)


def test_every_form_is_one_formula_in_every_namespace():
    """Each registered form, in float64: its value is the same under jax.numpy, NumPy and the
    env's scalar namespace, and the derivative written beside it is jax.grad of its value,
    at the goal (d = 0), inside an obstacle (rho < rho_min), in the band and beyond rho0."""
    p = fields.FieldParams(zeta=1.3, d_star=1.1, eta=0.7, rho0=0.9, goal_power=1.5, rho_min=0.02)
    rng = np.random.default_rng(4)
    offsets = np.concatenate([[[0.0, 0.0], [1e-9, 0.0]], rng.uniform(-3, 3, (60, 2))])
    rhos = np.concatenate([[-0.3, 0.0, 0.02, 0.9, 2.0], rng.uniform(-0.2, 1.5, 60)])
    with jax.enable_x64(True):
        for name, form in fields.ATTRACTIVE_FORMS.items():
            grad = jax.grad(lambda dx, dy: form(dx, dy, p, jnp)[0], argnums=(0, 1))
            for dx, dy in offsets:
                v, g = form(dx, dy, p, fields.SCALAR)
                vn, gn = form(np.float64(dx), np.float64(dy), p, np)
                ref = [float(a) for a in grad(dx, dy)]
                np.testing.assert_allclose(
                    [v, *g],
                    [float(form(dx, dy, p, jnp)[0]), *ref],
                    rtol=1e-12,
                    atol=1e-12,
                    err_msg=f"{name} at {dx, dy}",
                )
                np.testing.assert_allclose([vn, *gn], [v, *g], rtol=1e-15, atol=0, err_msg=name)
        for name, form in fields.REPULSIVE_FORMS.items():
            dk = jax.grad(lambda rho: form.kernel(rho, p, jnp)[0])
            for rho in rhos:
                k, slope = form.kernel(float(rho), p, fields.SCALAR)
                np.testing.assert_allclose(
                    [k, slope],
                    [float(form.kernel(rho, p, jnp)[0]), float(dk(rho))],
                    rtol=1e-12,
                    atol=1e-12,
                    err_msg=f"{name} at {rho}",
                )
                if rho > p.rho0:  # the env queries obstacles within rho0 only
                    assert k == 0.0 and slope == 0.0, name
            if form.factor is None:
                continue
            dF = jax.grad(lambda dx, dy: form.factor(dx, dy, p, jnp)[0], argnums=(0, 1))
            for dx, dy in offsets:
                f, g = form.factor(dx, dy, p, fields.SCALAR)
                np.testing.assert_allclose(
                    [f, *g],
                    [float(form.factor(dx, dy, p, jnp)[0]), *(float(a) for a in dF(dx, dy))],
                    rtol=1e-12,
                    atol=1e-12,
                    err_msg=f"{name} at {dx, dy}",
                )
