"""The JAX twin of the env: the Pymunk env's robot, observations and rewards; contacts that
never sink in nor tunnel; determinism; vmap over worlds; gradients through a rollout."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import shapely

from potnav import envs, fields, worlds
from potnav.envs import twin_build as tw
from potnav.fields import distance as fd

BUILT_IN = worlds.names()
CORNERS = np.array(
    [[1, 1], [1, -1], [-1, 1], [-1, -1], [1, 0], [0, 1], [-1, 0], [0, -1]], np.float32
)


def wide_open():
    """200 m of empty space: 1,000 steps at full speed never reach a wall."""
    return worlds.load("open").replace(
        name="wide", bounds=(0.0, 0.0, 200.0, 200.0), start=(100.0, 100.0), goal=(150.0, 150.0)
    )


def thin_walls():
    """Walls 2 cm thick across the world (the robot's diameter is 20 cm), and one at 45°."""
    w = worlds.load("open")
    walls = [
        worlds.Obstacle("v", shapely.box(4.99, 0.5, 5.01, 9.5)),
        worlds.Obstacle("h", shapely.box(0.5, 2.99, 4.5, 3.01)),
        worlds.Obstacle("d", shapely.LineString([(6, 1), (9, 4)]).buffer(0.01, cap_style=2)),
    ]
    return w.replace(name="thin_walls", obstacles=tuple(walls), start=(2.0, 8.0), goal=(8.0, 8.0))


def held_actions(n, seed, hold=20, scale=1.0):
    rng = np.random.default_rng(seed)
    return (scale * np.repeat(rng.uniform(-1, 1, (n // hold + 1, 2)), hold, axis=0)[:n]).astype(
        np.float64
    )


# -- the robot: the same physics as Pymunk -------------------------------------------------
def test_free_space_trajectory_matches_pymunk_to_1e5_m_over_1000_steps():
    world = wide_open()
    env = envs.PotentialNavEnv(world, max_episode_steps=None)
    acts = held_actions(1000, seed=3)
    env.reset(seed=0)
    pym = np.array([env.step(a.astype(np.float32))[4]["position"] for a in acts])
    with jax.enable_x64(True):
        twin, params = envs.PointNavTwin.from_env(env, dtype=jnp.float64)
        _, state = twin.reset(jax.random.key(0), params)

        def one(s, a):
            _, s, r, *_ = twin.step(None, s, a, params)
            return s, s.position

        _, twin_path = jax.lax.scan(one, state, jnp.asarray(acts.astype(np.float32), jnp.float64))
        twin_path = np.asarray(twin_path)
    assert np.max(np.abs(pym - world.start)) > 2  # it went somewhere
    assert np.max(np.abs(twin_path - pym)) < 1e-5


@pytest.fixture(scope="module")
def cluttered_pair():
    env = envs.PotentialNavEnv("cluttered", gradient_obs=True, n_rays=16, max_episode_steps=None)
    twin, params = envs.PointNavTwin.from_env(env)
    return env, twin, params


def test_observations_and_rewards_are_the_pymunk_envs(cluttered_pair):
    env, twin, params = cluttered_pair
    step = jax.jit(twin.step)
    obs, info = env.reset(seed=0)
    o, state = twin.reset(jax.random.key(0), params)
    np.testing.assert_allclose(np.asarray(o), obs, atol=1e-4)
    # Away from obstacles (no contact in either): the same obs, reward and info each step.
    for a in held_actions(40, seed=1, hold=10, scale=0.5).astype(np.float32):
        obs, r, term, trunc, info = env.step(a)
        o, state, r2, term2, trunc2, i2 = step(None, state, jnp.asarray(a), params)
        assert not info["contact"] and not bool(i2["contact"])
        np.testing.assert_allclose(np.asarray(o), obs, atol=2e-4)  # position, gradient, rays
        assert float(r2) == pytest.approx(r, abs=1e-5)
        assert float(i2["clearance"]) == pytest.approx(info["clearance"], abs=1e-4)
        assert bool(term2) == term and bool(i2["is_success"]) == info["is_success"]


def test_contact_reward_and_flags_follow_the_env(cluttered_pair):
    env, twin, params = cluttered_pair
    # Pushed into the left wall from beside it: a contact in both, and the same penalty.
    env.reset(options={"start": (0.15, 5.0)})
    _, state = twin.reset(jax.random.key(0), params)
    state = state._replace(
        position=jnp.array([0.15, 5.0]),
        distance=jnp.float32(np.hypot(*(np.array(env.goal) - (0.15, 5.0)))),
    )
    a = np.array([-1.0, 0.0], np.float32)
    for _ in range(5):
        _, r, *_, info = env.step(a)
        _, state, r2, *_, i2 = twin.step(None, state, jnp.asarray(a), params)
    assert info["contact"] and bool(i2["contact"])
    assert float(i2["position"][0]) == pytest.approx(0.1, abs=1e-3)
    assert float(r2) == pytest.approx(r, abs=2e-3)


# -- contacts: exact near sets, no sinking in, no tunnelling -------------------------------
@pytest.mark.parametrize("name", ["cluttered", "bugtrap", "maze", "sphere_world", "random:2"])
def test_near_sets_hold_every_capsule_within_reach_shapely(name):
    world = worlds.resolve(name)
    robot = envs.RobotParams()
    (x0, y0), cell, table = tw.near_primitives(world, robot)
    a, b, r = tw.capsules(world)
    shapes = [
        shapely.Point(p) if np.all(p == q) else shapely.LineString([p, q])
        for p, q in zip(a[:-1], b[:-1])
    ]
    reach = tw.reach(robot, world.robot_radius)
    rng = np.random.default_rng(0)
    pts = worlds.sample_free(world, 400, rng, margin=0.0)
    for x, y in pts:
        i, j = int((x - x0) // cell), int((y - y0) // cell)
        near = set(table[i, j].tolist())
        p = shapely.Point(x, y)
        for k, s in enumerate(shapes):
            if s.distance(p) - r[k] <= reach:
                assert k in near, (name, (x, y), k)


def _soak(names, n_envs, n_steps, extra=()):
    """Every world in one stacked params, every env pushed at full force along corner
    directions held for 20 steps: the deepest overlap at any substep's end, the least
    clearance at any step's end (fields, the whole world) and the least distance from a
    step's straight move to an obstacle's boundary (a crossing is 0)."""
    ws = [worlds.resolve(n) for n in names] + list(extra)
    twin, params = envs.make_twin(ws, random_start=True, diagnostics=True, max_episode_steps=10**6)
    n_w = len(ws)

    @jax.jit
    def run(params, key):
        def per_world(p, key):
            obs, st = jax.vmap(twin.reset, (0, None))(jax.random.split(key, n_envs), p)

            def block(carry, k):
                def one(c, _):
                    st, pen, clr, seg = c
                    a = jnp.asarray(CORNERS)[jax.random.randint(k, (n_envs,), 0, 8)]
                    _, st2, _, _, _, info = jax.vmap(twin.step, (None, 0, 0, None))(k, st, a, p)
                    clr = jnp.minimum(clr, jnp.min(fields.clearance(st2.position, p.world)))
                    d = fd.segment_obstacle_distance(
                        st.position[:, 0],
                        st.position[:, 1],
                        st2.position[:, 0],
                        st2.position[:, 1],
                        p.world,
                    )
                    return (
                        st2,
                        jnp.maximum(pen, info["penetration"].max()),
                        clr,
                        jnp.minimum(seg, d.min()),
                    ), None

                return jax.lax.scan(one, carry, None, length=20)[0], None

            init = (st, jnp.float32(0), jnp.float32(jnp.inf), jnp.float32(jnp.inf))
            (st, pen, clr, seg), _ = jax.lax.scan(block, init, jax.random.split(key, n_steps // 20))
            inside = jnp.all(
                (st.position > p.world.bounds[:2]) & (st.position < p.world.bounds[2:])
            )
            return pen, clr, seg, inside

        return jax.vmap(per_world)(params, jax.random.split(key, n_w))

    pen, clr, seg, inside = (np.asarray(v) for v in run(params, jax.random.key(0)))
    r = np.array([w.robot_radius for w in ws])
    return ws, pen / r, clr / r, seg / r, inside


def _check_soak(ws, pen, clr, seg, inside):
    for w, p, c, s, i in zip(ws, pen, clr, seg, inside):
        assert p <= 0.01, (w.name, "overlap at a substep's end", p)
        assert c >= -0.01, (w.name, "overlap at a step's end", c)
        assert s > 0.5, (w.name, "a step's move came near crossing a boundary", s)
        assert i, (w.name, "left the bounds")


def test_contacts_never_sink_in_nor_tunnel_on_every_world_and_2cm_walls():
    _check_soak(*_soak(BUILT_IN, n_envs=128, n_steps=400, extra=[thin_walls()]))


@pytest.mark.slow
def test_soak_1024_envs_2000_steps_corner_actions_every_world():
    _check_soak(
        *_soak(BUILT_IN + ["random:1", "random:2"], n_envs=1024, n_steps=2000, extra=[thin_walls()])
    )


POCKETS = (2, 5, 10, 45, 90)


def pocket(angle_deg):
    """A V-notch opening to the left whose inside corner is ``angle_deg`` degrees, deep
    enough that the robot's centre gets 1 m inside its mouth (its apex, where the robot
    touches both sides, is ``r / sin(angle / 2)`` from the tip), the robot 0.5 m before the
    mouth."""
    a = np.radians(angle_deg) / 2
    r, tip = 0.1, (9.0, 2.0)
    depth = r / np.sin(a) + 1.0
    x0, h = tip[0] - depth * np.cos(a), depth * np.sin(a)
    poly = [
        [x0, tip[1] - h],
        [x0, 0.2],
        [9.5, 0.2],
        [9.5, 3.8],
        [x0, 3.8],
        [x0, tip[1] + h],
        list(tip),
    ]
    return worlds.from_dict(
        {
            "name": f"pocket_{angle_deg}",
            "bounds": [0, 0, 10, 4],
            "robot_radius": r,
            "start": [x0 - 0.5, 2.0],
            "goal": [0.3, 3.7],
            "obstacles": [{"id": "v", "polygon": poly}],
        }
    )


def test_full_force_into_pockets_of_2_to_90_degrees_overlaps_under_1_percent_as_pymunk():
    # Projected Gauss-Seidel converges as cos^2 of the angle per sweep: three sweeps let
    # the twin sink 45% of its radius into the 2° pocket, 14% into 5°, 5.6% into 10°, and
    # keep 0.95 m/s into the 2° one, at rest.
    ws = [pocket(a) for a in POCKETS]
    k = np.arange(300)
    acts = np.stack([np.ones(300), 0.06 * np.sin(0.07 * k)], axis=1)  # into the apex, swaying
    with jax.enable_x64(True):
        twin, params = envs.make_twin(
            ws, dtype=jnp.float64, diagnostics=True, max_episode_steps=10**6
        )

        @jax.jit
        def run(params):  # every pocket in one program
            def per_world(p):
                _, st = twin.reset(jax.random.key(0), p)

                def one(s, a):
                    _, s, *_, info = twin.step(None, s, a, p)
                    return s, (s.position, s.velocity, info["penetration"])

                return jax.lax.scan(one, st, jnp.asarray(acts))[1]

            return jax.vmap(per_world)(params)

        path, vel, pen = (np.asarray(v) for v in run(params))
    for angle, w, p, v, d in zip(POCKETS, ws, path, vel, pen):
        r = w.robot_radius
        apex = 9.0 - r / np.sin(np.radians(angle) / 2)  # where the centre touches both sides
        env = envs.PotentialNavEnv(w, max_episode_steps=None)
        env.reset(seed=0)
        pym = np.array([env.step(a.astype(np.float32))[4]["position"] for a in acts])
        twin_deep = max(r - w.signed_distance(q) for q in p) / r  # exact, at each step's end
        pym_deep = max(r - w.signed_distance(q) for q in pym) / r
        assert d.max() / r < 0.01 and twin_deep < 0.01, (w.name, d.max() / r, twin_deep)
        assert pym_deep < 0.01, (w.name, pym_deep)
        assert abs(p[-1, 0] - apex) < 1e-3, (w.name, "the twin rests in the apex", p[-1])
        assert np.abs(v[-50:]).max() < 1e-3, (w.name, "at rest there", v[-50:])
        assert np.hypot(*(p[-1] - pym[-1])) < 0.01, (w.name, "where Pymunk's robot is")


# -- determinism, worlds in a batch --------------------------------------------------------
@pytest.fixture(scope="module")
def stacked():
    """Two worlds of different shapes (a polygon world, a disk workspace with circles),
    and one compiled rollout over both, shared by the tests."""
    names = ["u_trap", "sphere_world"]
    twin = envs.PointNavTwin(random_start=True, random_goal=True, gradient_obs=True, n_rays=4)
    run = jax.jit(jax.vmap(lambda p, k: _rollout(twin, p, k), in_axes=(0, None)))
    return names, twin, envs.twin_params(names, max_episode_steps=50), run


def _rollout(twin, params, key, n_envs=32, n_steps=60):
    auto = envs.AutoReset(twin)
    obs, st = jax.vmap(auto.reset, (0, None))(jax.random.split(key, n_envs), params)

    def one(carry, k):
        obs, st = carry
        a = jax.random.uniform(k, (n_envs, 2), minval=-1, maxval=1)
        obs, st, r, te, tr, info = jax.vmap(auto.step, (0, 0, 0, None))(
            jax.random.split(k, n_envs), st, a, params
        )
        return (obs, st), (obs, r, te | tr)

    return jax.lax.scan(one, (obs, st), jax.random.split(key, n_steps))[1]


def test_same_seed_same_rollout_bit_for_bit(stacked):
    names, twin, params, run = stacked
    a, b = run(params, jax.random.key(7)), run(params, jax.random.key(7))
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)):
        assert np.array_equal(np.asarray(x), np.asarray(y))
    c = run(params, jax.random.key(8))
    assert not np.array_equal(np.asarray(a[0]), np.asarray(c[0]))
    assert np.asarray(a[2]).any()  # episodes ended and reset within the rollout


def test_vmap_over_worlds_equals_a_loop_over_them(stacked):
    names, twin, params, run = stacked
    batched = run(params, jax.random.key(3))
    one = jax.jit(lambda p, k: _rollout(twin, p, k))
    for i, name in enumerate(names):
        alone = one(envs.twin_params(name, max_episode_steps=50), jax.random.key(3))
        for x, y in zip(jax.tree.leaves(alone), jax.tree.leaves(batched)):
            np.testing.assert_allclose(np.asarray(y)[i], np.asarray(x), atol=1e-5, rtol=1e-6)


def test_auto_reset_starts_a_new_episode_and_keeps_the_last_observation():
    twin, params = envs.make_twin("open", auto_reset=True, max_episode_steps=3)
    obs0, st = twin.reset(jax.random.key(0), params)
    for k in range(3):
        obs, st, r, te, tr, info = twin.step(jax.random.key(k), st, jnp.array([1.0, 1.0]), params)
    assert bool(tr) and int(st.time) == 0
    np.testing.assert_allclose(np.asarray(obs), np.asarray(obs0))  # the world's start again
    assert float(info["final_observation"][0]) > float(obs0[0])


# -- differentiable ------------------------------------------------------------------------
def test_gradient_of_a_200_step_return_matches_central_differences():
    with jax.enable_x64(True):
        twin, params = envs.make_twin(wide_open(), dtype=jnp.float64)
        low, high = twin.observation_bounds(params)

        def ret(gains):
            _, st = twin.reset(jax.random.key(0), params)
            obs = twin._observe(st.position, st.velocity, st.goal, params)

            def one(carry, _):
                obs, st = carry
                x = (obs - 0.5 * (low + high)) / (0.5 * (high - low))
                a = jnp.tanh(gains[:, :-1] @ x + gains[:, -1])
                obs, st, r, *_ = twin.step(None, st, a, params)
                return (obs, st), r

            return jnp.sum(jax.lax.scan(one, (obs, st), None, length=200)[1])

        gains = jax.random.normal(jax.random.key(1), (2, 7), jnp.float64) * 0.5
        g = jax.grad(ret)(gains)
        direction = jax.random.normal(jax.random.key(2), gains.shape, jnp.float64)
        eps = 1e-5
        fd_ = (ret(gains + eps * direction) - ret(gains - eps * direction)) / (2 * eps)
        assert float(jnp.sum(g * direction)) == pytest.approx(float(fd_), rel=1e-6, abs=1e-9)
        assert float(jnp.abs(g).max()) > 1e-3  # the return depends on the gains


# -- bad input -----------------------------------------------------------------------------
@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: envs.twin_params("open", goal_tolerance=0), "goal_tolerance"),
        (lambda: envs.twin_params("open", max_episode_steps=0), "max_episode_steps"),
        (lambda: envs.twin_params([]), "no worlds"),
        (
            lambda: envs.twin_params("open", robot=envs.RobotParams(max_speed=100.0)),
            "tunnel|pass through",
        ),
        (lambda: envs.PointNavTwin(n_rays=-1), "n_rays"),
        (
            lambda: envs.PointNavTwin.from_env(envs.PotentialNavEnv("open", field="harmonic")),
            "additive",
        ),
    ],
)
def test_bad_input_is_refused_with_its_name(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_step_batch_moves_as_vmap_of_step_with_contacts_only_where_there_can_be_contact():
    """Random starts and actions on cluttered (few envs near anything: the gathered
    sub-batches), then every env pressed into one corner (more than a quarter: every env
    solves): the same contacts, flags and rewards, positions to rounding."""
    twin, params = envs.make_twin("cluttered", random_start=True)
    n = 256
    _, start = jax.vmap(twin.reset, (0, None))(jax.random.split(jax.random.key(0), n), params)
    corner = start._replace(position=jnp.tile(jnp.asarray([0.15, 0.15]), (n, 1)))

    @jax.jit
    def both(state, actions):
        def one(carry, a):
            sa, sb = carry
            oa, sa, ra, ta, ua, ia = twin.step_batch(None, sa, a, params)
            ob, sb, rb, tb, ub, ib = jax.vmap(twin.step, (None, 0, 0, None))(None, sb, a, params)
            return (sa, sb), ((oa, ra, ta, ua, ia["contact"]), (ob, rb, tb, ub, ib["contact"]))

        return jax.lax.scan(one, (state, state), actions)

    rng = np.random.default_rng(0)
    for state, acts in (
        (start, rng.uniform(-1, 1, (60, n, 2))),
        (corner, np.tile([-1.0, -1.0], (20, n, 1))),
    ):
        (sa, sb), (a, b) = both(state, jnp.asarray(acts, start.position.dtype))
        contact = np.asarray(a[4])
        assert 0 < contact.mean() and np.array_equal(contact, np.asarray(b[4]))
        for x, y in zip(a[2:4], b[2:4]):
            np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
        np.testing.assert_allclose(np.asarray(a[0]), np.asarray(b[0]), atol=1e-4)
        np.testing.assert_allclose(np.asarray(a[1]), np.asarray(b[1]), atol=1e-4)
        np.testing.assert_allclose(np.asarray(sa.position), np.asarray(sb.position), atol=1e-4)
