"""navigation.descend / descend_batch: closed forms, honest outcomes, safety, determinism."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import shapely

from potnav import fields, worlds
from potnav import navigation as nav
from potnav.navigation import DescentConfig, DescentParams, Status
from potnav.navigation.planning.descent import member_keys
from tests.conftest import RANDOM_KINDS

STRICT = dict(goal_tolerance=1e-9, gradient_tolerance=1e-30, stall_tolerance=1e-30)


@pytest.fixture(scope="module")
def bowl():
    """The textbook quadratic bowl: no obstacles, bounds far away, walls that do not repel."""
    w = worlds.World("bowl", (-1e5, -1e5, 1e5, 1e5), (3.0, -2.0), (0.5, 0.25))
    with jax.enable_x64(True):
        return fields.Field(
            w, fields.FieldParams(zeta=2.0), fields.FieldSpec(attractive="quadratic", walls=False)
        )


@pytest.mark.parametrize("gamma", [0.05, 0.3, 0.45, 0.7])
def test_fixed_step_on_the_bowl_is_the_closed_form(bowl, gamma):
    """q_k = g + (1 - gamma zeta)^k (q_0 - g), float64, to 1e-12 relative."""
    with jax.enable_x64(True):
        r = nav.descend(
            bowl,
            [3.0, -2.0],
            DescentParams(step_size=gamma, **STRICT),
            DescentConfig(max_steps=60, safeguard=False),
        )
    k = np.arange(61)[:, None]
    g, q0 = np.array([0.5, 0.25]), np.array([3.0, -2.0])
    expect = g + (1 - gamma * 2.0) ** k * (q0 - g)
    n = int(r.n_steps)
    np.testing.assert_allclose(np.asarray(r.path)[: n + 1], expect[: n + 1], rtol=1e-12, atol=1e-12)


def test_bowl_diverges_for_gamma_zeta_above_2_and_says_so(bowl):
    with jax.enable_x64(True):
        r = nav.descend(
            bowl,
            [3.0, -2.0],
            DescentParams(step_size=1.25, **STRICT),
            DescentConfig(max_steps=500, safeguard=False),
        )
    assert r.outcome == Status.DIVERGED
    path = np.asarray(r.path)
    assert np.isfinite(path).all() and np.isfinite(float(r.final_potential))
    # It followed the closed form (1 - 2.5)^k = (-1.5)^k until it was stopped.
    n = int(r.n_steps)
    expect = np.array([0.5, 0.25]) + (-1.5) ** np.arange(n + 1)[:, None] * np.array([2.5, -2.25])
    np.testing.assert_allclose(path[: n + 1], expect, rtol=1e-12)
    # It stopped at the last point within the bound; the next would have been beyond it.
    assert np.linalg.norm(path[n] - [0.5, 0.25]) <= 1e3 * np.hypot(2.5, 2.25)
    assert 1.5 ** (n + 1) * np.hypot(2.5, 2.25) > 1e3 * np.hypot(2.5, 2.25)


def test_bowl_at_gamma_zeta_exactly_2_oscillates_with_period_2(bowl):
    with jax.enable_x64(True):
        r = nav.descend(
            bowl,
            [3.0, -2.0],
            DescentParams(step_size=1.0, **STRICT),
            DescentConfig(max_steps=500, safeguard=False),
        )
    assert r.outcome == Status.OSCILLATION and int(r.oscillation_period) == 2


@pytest.fixture(scope="module")
def thin_wall():
    w = worlds.from_dict(
        {
            "name": "thin",
            "bounds": [0, 0, 10, 10],
            "robot_radius": 0.05,
            "start": [3.0, 5.0],
            "goal": [8.0, 5.0],
            "obstacles": [{"id": "wall", "polygon": [[5, 2], [5.05, 2], [5.05, 8], [5, 8]]}],
        }
    )
    return fields.Field(w)


def test_a_step_that_jumps_a_thin_wall_is_a_collision(thin_wall):
    cfg = DescentConfig(method="normalised", safeguard=False, max_steps=50)
    # From 2 m before the wall (beyond rho0, so only the attraction acts) one 2.5 m step
    # lands 0.45 m behind it.
    r = nav.descend(thin_wall, [3.0, 5.0], DescentParams(step_size=2.5), cfg)
    assert r.outcome == Status.COLLISION and int(r.n_steps) == 1
    # The end point itself is in free space: only the segment test sees the crossing.
    end = np.asarray(r.final_position)
    assert float(thin_wall.clearance(end)) > 0 and float(r.min_clearance) <= 0
    # With the safeguard on, the same steps never cross.
    safe = nav.descend(
        thin_wall,
        [3.0, 5.0],
        DescentParams(step_size=2.5),
        DescentConfig(method="normalised", max_steps=50),
    )
    assert safe.outcome != Status.COLLISION and float(safe.min_clearance) > 0


def _random_cases(n, seed):
    rng = np.random.default_rng(seed)
    cases = []
    for s in rng.integers(0, 2**31 - 1, size=n):
        w = worlds.random_world(int(s), int(rng.integers(3, 12)), kinds=RANDOM_KINDS, gap=0.15)
        cases.append((w, worlds.sample_free(w, 1, rng, margin=0.05)[0]))
    return cases


def _independent_min_clearance(w: worlds.World, path: np.ndarray) -> float:
    """The least clearance of a polyline, by shapely (float64): obstacles, circles exactly,
    and the walls."""
    line = shapely.LineString(path) if len(np.unique(path, axis=0)) > 1 else shapely.Point(path[0])
    d = np.inf
    for o in w.obstacles:
        if o.is_circle:
            d = min(d, shapely.distance(shapely.Point(o.shape.center), line) - o.shape.radius)
        else:
            d = min(
                d, -1.0 if shapely.intersects(o.shape, line) else shapely.distance(o.shape, line)
            )
    xmin, ymin, xmax, ymax = w.bounds
    d = min(d, np.min([path[:, 0] - xmin, xmax - path[:, 0], path[:, 1] - ymin, ymax - path[:, 1]]))
    return d - w.robot_radius


@pytest.mark.parametrize(
    "method", [m if m == "fixed" else pytest.param(m, marks=pytest.mark.slow) for m in nav.METHODS]
)
def test_safeguarded_descent_never_touches_an_obstacle_on_random_worlds(method):
    """500 seeded random worlds and starts (125 per method), large and small steps: every
    point and every segment keeps clearance > 0 (shapely), and every run ends with a status."""
    cases = _random_cases(125, seed=nav.METHODS.index(method))
    cw = fields.compile_worlds([w for w, _ in cases])
    starts = jnp.asarray(np.stack([q for _, q in cases]), jnp.float32)[:, :, None]  # [n, 2, 1]
    steps = jnp.asarray(
        np.random.default_rng(9).choice([0.005, 0.05, 0.3, 2.0], len(cases)), jnp.float32
    )
    cfg = DescentConfig(method=method, max_steps=300)
    spec = fields.FieldSpec()
    from potnav.navigation.planning.descent_queue import run_queue

    def one(q0, world, step):
        return run_queue(
            q0,
            fields.Field(world, fields.FieldParams(), spec),
            DescentParams(step_size=step),
            jnp.zeros((1, 2), jnp.uint32),
            cfg,
        )

    out = jax.jit(jax.vmap(one))(starts, cw, steps)
    status = np.asarray(out.status)[:, 0]
    assert set(status.tolist()) <= {int(s) for s in Status} and (status >= 0).all()
    assert not np.any(status == Status.COLLISION)
    paths = np.asarray(out.path)[:, 0]
    n_steps = np.asarray(out.n_steps)[:, 0]
    assert np.isfinite(paths).all()
    for (w, _), path, n, mc in zip(cases, paths, n_steps, np.asarray(out.min_clearance)[:, 0]):
        independent = _independent_min_clearance(w, path[: n + 1].astype(float))
        assert independent > 0, (w.name, independent)
        assert mc > 0


@pytest.fixture(scope="module")
def u_trap():
    return fields.Field("u_trap")


# Two methods by default (the fixed step and the line search with its batch-wide loop); every
# method under `make test-all`.
@pytest.mark.parametrize(
    "method",
    [
        "fixed",
        pytest.param("armijo", marks=pytest.mark.slow),
        pytest.param("normalised", marks=pytest.mark.slow),
        pytest.param("momentum", marks=pytest.mark.slow),
    ],
)
def test_descend_batch_equals_single_descents_exactly(u_trap, method):
    rng = np.random.default_rng(4)
    starts = rng.uniform(1.0, 9.0, size=(6, 2))
    starts = starts[np.asarray(u_trap.clearance(starts)) > 0.05][:4]
    steps = np.array([0.003, 0.01, 0.05, 0.2])[: len(starts)]
    cfg = DescentConfig(method=method, max_steps=400, escapes=2, walk_steps=20)
    key = jax.random.key(7)
    batch = nav.descend_batch(u_trap, starts, DescentParams(step_size=jnp.asarray(steps)), cfg, key)
    # Two slots for four members: the work queue refills slots as members finish; results
    # are the same as with a slot each.
    queued = nav.descend_batch(
        u_trap, starts, DescentParams(step_size=jnp.asarray(steps)), cfg, key, slots=2
    )
    for name, a, b in zip(nav.DescentResult._fields, batch, queued):
        assert np.array_equal(np.asarray(a), np.asarray(b)), (method, name)
    keys = jax.random.split(key, len(starts))
    for i, (q, g) in enumerate(zip(starts, steps)):
        one = nav.descend(u_trap, q, DescentParams(step_size=float(g)), cfg, keys[i])
        for name, a, b in zip(nav.DescentResult._fields, batch[i], one):
            assert np.array_equal(np.asarray(a), np.asarray(b)), (method, i, name)


def test_same_key_same_result_bit_for_bit(u_trap):
    cfg = DescentConfig(escapes=4, max_steps=3000)
    a = nav.descend(u_trap, [1.5, 5.0], config=cfg, key=jax.random.key(3))
    b = nav.descend(u_trap, [1.5, 5.0], config=cfg, key=jax.random.key(3))
    c = nav.descend(u_trap, [1.5, 5.0], config=cfg, key=jax.random.key(4))
    assert all(np.array_equal(np.asarray(x), np.asarray(y)) for x, y in zip(a, b))
    assert int(a.n_escapes) >= 1
    assert not np.array_equal(np.asarray(a.path), np.asarray(c.path))


@pytest.mark.parametrize(
    "method",
    [
        "fixed",
        pytest.param("momentum", marks=pytest.mark.slow),
        pytest.param("normalised", marks=pytest.mark.slow),
        pytest.param("armijo", marks=pytest.mark.slow),
    ],
)
def test_no_nan_for_huge_tiny_and_boundary_step_sizes(u_trap, method):
    steps = jnp.asarray([1e-12, 1e-6, 1.0, 2.0, 1e3, 1e12], jnp.float32)
    starts = np.tile([1.5, 5.0], (len(steps), 1))
    for safeguard in (True, False):
        r = nav.descend_batch(
            u_trap,
            starts,
            DescentParams(step_size=steps),
            DescentConfig(method=method, max_steps=200, safeguard=safeguard),
        )
        for name, v in zip(r._fields, r):
            assert np.isfinite(np.asarray(v, float)).all(), (method, safeguard, name)
        assert (np.asarray(r.status) >= 0).all()
        if safeguard:
            assert not np.any(np.asarray(r.status) == Status.COLLISION)


@pytest.mark.parametrize(
    "name,value,words",
    [
        ("step_size", 0.0, "DescentParams.step_size must be positive and finite"),
        ("step_size", -0.1, "DescentParams.step_size must be positive and finite"),
        (
            "goal_tolerance",
            float("nan"),
            "DescentParams.goal_tolerance must be positive and finite",
        ),
        (
            "stall_tolerance",
            float("inf"),
            "DescentParams.stall_tolerance must be positive and finite",
        ),
        ("momentum", 1.0, "DescentParams.momentum must be in [0, 1)"),
        ("safety", 0.0, "DescentParams.safety must be in (0, 1)"),
        ("armijo_shrink", 1.5, "DescentParams.armijo_shrink must be in (0, 1)"),
    ],
)
def test_bad_descent_params_are_refused_naming_the_parameter(u_trap, name, value, words):
    with pytest.raises(
        ValueError, match=words.replace("(", r"\(").replace(")", r"\)").replace("[", r"\[")
    ):
        nav.descend(u_trap, [1.5, 5.0], DescentParams(**{name: value}))


@pytest.mark.parametrize(
    "kwargs,words",
    [
        (dict(method="newton"), "DescentConfig.method must be one of"),
        (dict(max_steps=0), "DescentConfig.max_steps must be an integer from 1 to"),
        (dict(window=2), "DescentConfig.window must be an integer from 4 to"),
        (dict(escapes=-1), "DescentConfig.escapes must be an integer from 0 to"),
    ],
)
def test_bad_descent_config_is_refused(kwargs, words):
    with pytest.raises(ValueError, match=words):
        DescentConfig(**kwargs)


def test_bad_starts_are_refused(u_trap):
    with pytest.raises(ValueError, match=r"descend.start must be of shape \[2\]"):
        nav.descend(u_trap, [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="starts must be finite"):
        nav.descend_batch(u_trap, [[np.nan, 1.0]])


def test_a_start_inside_an_obstacle_is_a_collision_at_step_0(u_trap):
    r = nav.descend(u_trap, [5.7, 5.0])
    assert r.outcome == Status.COLLISION and int(r.n_steps) == 0


def test_normalised_steps_have_the_step_length_and_armijo_always_descends():
    f = fields.Field("open")
    r = nav.descend(
        f,
        [1.5, 1.5],
        DescentParams(step_size=0.1),
        DescentConfig(method="normalised", safeguard=False),
    )
    path = np.asarray(r.path)[: int(r.n_steps) + 1]
    np.testing.assert_allclose(np.linalg.norm(np.diff(path, axis=0), axis=1), 0.1, rtol=1e-5)
    r = nav.descend(
        fields.Field("u_trap"),
        [1.5, 5.0],
        DescentParams(step_size=0.5),
        DescentConfig(method="armijo"),
    )
    path = np.asarray(r.path)[: int(r.n_steps) + 1]
    u = np.asarray(fields.potential(path, fields.compile_world("u_trap")))
    assert np.all(np.diff(u) <= 1e-5 * (1 + np.abs(u[:-1])))


def test_escape_leaves_the_u_trap_and_reports_where(u_trap):
    r = nav.descend(
        u_trap, [1.5, 5.0], config=DescentConfig(escapes=8, max_steps=20000), key=jax.random.key(0)
    )
    assert r.outcome == Status.REACHED
    n = int(r.n_escapes)
    assert 1 <= n <= 8
    first = np.asarray(r.escape_points)[0]
    np.testing.assert_allclose(first, [4.71, 5.0], atol=0.02)  # where plain descent stops


@pytest.mark.slow  # a rate over 32 seeds of 20,000 steps; one escape is tested above
def test_escape_success_rate_over_seeds(u_trap):
    """The randomised planner gets out of the trap for nearly every seed (32 seeds)."""
    starts = np.tile([1.5, 5.0], (32, 1))
    r = nav.descend_batch(
        u_trap,
        starts,
        config=DescentConfig(escapes=8, max_steps=20000, record_path=False),
        key=jax.random.key(1),
    )
    assert np.mean(np.asarray(r.status) == Status.REACHED) >= 0.9


def test_reached_means_within_the_goal_tolerance_with_escapes():
    """A goal 2 cm (in clearance) from a box, escapes on: a random-walk step that would land
    in the goal's disc but nearer the box is refused (the robot stays), and is judged where
    the robot stays: every REACHED member ends within goal_tolerance (NumPy, float64)."""
    w = worlds.from_dict(
        {
            "name": "g",
            "bounds": [0, 0, 10, 10],
            "robot_radius": 0.1,
            "start": [6.0, 5.0],
            "goal": [7.28, 5.0],
            "obstacles": [{"id": "box", "polygon": [[7.4, 4], [8.4, 4], [8.4, 6], [7.4, 6]]}],
        }
    )
    r = nav.descend_batch(
        fields.Field(w),
        np.tile(w.start, (256, 1)),
        config=DescentConfig(escapes=8, max_steps=4000, record_path=False),
        key=jax.random.key(1),
    )
    status = np.asarray(r.status)
    final = np.asarray(r.final_position, np.float64)
    dist = np.linalg.norm(final - np.asarray(w.goal), axis=1)
    assert np.sum(status == Status.REACHED) > 100  # (the case is exercised)
    assert np.all(dist[status == Status.REACHED] <= DescentParams().goal_tolerance)
    np.testing.assert_array_equal(final, np.asarray(r.path, np.float64)[:, -1])
    # descend alone, with a member's own key, is that member (and REACHED is as true).
    i = int(np.flatnonzero(status == Status.REACHED)[-1])
    one = nav.descend(
        fields.Field(w),
        w.start,
        config=DescentConfig(escapes=8, max_steps=4000, record_path=False),
        key=member_keys(jax.random.key(1), 256)[i],
    )
    assert one.outcome == Status.REACHED
    np.testing.assert_array_equal(np.asarray(one.final_position, np.float64), final[i])
