"""The Pymunk point robot and the Gymnasium environment: the laws of the physics, the
Gymnasium contract, determinism, and a soak of random driving that nothing may tunnel
through (checked independently with shapely)."""

import copy
import math
import pickle
import subprocess
import sys
import warnings

import gymnasium
import numpy as np
import pytest
import shapely
from gymnasium.utils.env_checker import check_env

from potnav import envs, fields, worlds
from potnav.envs import PointRobot, PotentialNavEnv, RobotParams, convex_pieces

BUILT_IN = worlds.names()
RANDOM = ["random:1", "random:2", "random:3"]


# -- the simulation ---------------------------------------------------------------------
@pytest.mark.parametrize("name", BUILT_IN + RANDOM)
def test_convex_pieces_tile_every_polygon_exactly(name):
    w = worlds.resolve(name)
    for o in w.obstacles:
        if o.is_circle:
            continue
        pieces = [shapely.Polygon(p) for p in convex_pieces(o.shape)]
        for p in pieces:
            assert p.is_valid and abs(p.convex_hull.area - p.area) <= 1e-9 * p.area
            assert shapely.geometry.polygon.orient(p).equals(p)  # counter-clockwise
        union = shapely.union_all(pieces)
        assert union.symmetric_difference(o.shape).area <= 1e-9 * o.shape.area
        assert sum(p.area for p in pieces) == pytest.approx(o.shape.area, rel=1e-9)  # no overlap


@pytest.mark.parametrize(
    "kw, message",
    [
        (dict(max_speed=15.0), "could pass through a wall"),
        (dict(dt=0.2, substeps=2), "could pass through a wall"),
        (dict(max_force=50.0, mass=0.1), "within one substep"),
        (dict(mass=0.0), "RobotParams.mass must be positive and finite"),
        (dict(max_force=float("nan")), "RobotParams.max_force must be positive and finite"),
        (dict(dt=float("inf")), "RobotParams.dt must be positive and finite"),
        (dict(substeps=0), "RobotParams.substeps must be an integer >= 1"),
        (dict(substeps=2.5), "RobotParams.substeps must be an integer >= 1"),
    ],
)
def test_robot_params_that_could_tunnel_or_are_not_numbers_are_refused(kw, message):
    with pytest.raises(ValueError, match=message):
        PointRobot("open", RobotParams(**kw))


def test_terminal_speed_is_max_speed_and_never_exceeded():
    # v <- g v + (F/m) h per substep: from rest under the largest force the speed rises
    # monotonically to exactly max_speed, the closed form (1 - g^n) max_speed after n substeps.
    p = RobotParams()
    robot = PointRobot("open", p, position=(0.5, 0.5))
    g = p.drag
    for k in range(1, 60):
        robot.step([p.max_force, p.max_force])
        n = k * p.substeps
        vx, vy = robot.velocity
        assert vx == pytest.approx((1 - g**n) * p.max_speed, rel=1e-12)
        assert vx == vy and vx <= p.max_speed
    assert robot.velocity[0] == pytest.approx(p.max_speed, rel=1e-3)
    # Forces are clipped per axis to max_force: a huge command does not go faster.
    fast = PointRobot("open", p, position=(0.5, 0.5))
    for _ in range(30):
        fast.step([1e6, 0.0])
    assert fast.velocity[0] <= p.max_speed


def test_driving_into_a_wall_records_a_contact_and_stays_out():
    w = worlds.load("u_trap")
    robot = PointRobot(w)
    for _ in range(200):  # 10 s at full force into the cup, against its inner back wall x = 5.4
        robot.step([5.0, 0.0])
        assert robot.clearance() > -0.1 * w.robot_radius
    assert robot.touching and robot.contacts
    c = robot.contacts[0]
    assert c.obstacle == "u" and c.end_time is None and 0 <= c.depth < 0.1 * w.robot_radius
    assert robot.position[0] == pytest.approx(5.4 - w.robot_radius, abs=0.1 * w.robot_radius)
    for _ in range(40):
        robot.step([-5.0, 0.0])
    assert not robot.touching and c.end_time is not None and c.end_time > c.start_time
    for _ in range(400):  # into the left wall
        robot.step([-5.0, 0.0])
    assert robot.contacts[-1].obstacle == "wall"


def test_clearance_is_shapely_signed_distance_minus_the_radius():
    rng = np.random.default_rng(3)
    for name in ["cluttered", "sphere_world", "goal_near_obstacle", "random:2"]:
        w = worlds.resolve(name)
        robot = PointRobot(w)
        pts = rng.uniform(w.bounds[:2], w.bounds[2:], (200, 2))
        for q in pts:
            ref = w.signed_distance(q)
            if ref > 0:  # the robot's centre in free space (pieces are exact outside)
                # (A disk workspace's wall is 256 chords: exact to 0.4 mm.)
                tol = 1e-9 if w.workspace is None else 4e-4
                assert robot.clearance(q) == pytest.approx(ref - w.robot_radius, abs=tol)


# -- the env: Gymnasium's contract ----------------------------------------------------------
@pytest.mark.parametrize(
    "kw",
    [
        dict(),
        dict(gradient_obs=True, n_rays=8),
        dict(render_mode="rgb_array", render_field=True),
        dict(world="random:5", random_start=True, random_goal=True),
    ],
)
def test_check_env_passes_without_a_warning(kw):
    kw = dict(dict(world="u_trap"), **kw)
    env = gymnasium.make(envs.ENV_ID, **kw)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    # Gymnasium's checker's warnings and potnav's own count; a library's notice of its own
    # dependency's deprecation does not (matplotlib 3.9, the lowest we support, warns of
    # pyparsing 3.3's renames when it draws text).
    caught = [
        w
        for w in caught
        if not (
            issubclass(w.category, DeprecationWarning)
            and "site-packages" in w.filename
            and "gymnasium" not in w.filename
        )
    ]
    assert not caught, [str(w.message) for w in caught]


@pytest.mark.parametrize("name", BUILT_IN)
def test_make_works_for_every_built_in_world(name):
    env = gymnasium.make(envs.ENV_ID, world=name)
    obs, info = env.reset(seed=0)
    w = worlds.load(name)
    assert env.observation_space.contains(obs)
    np.testing.assert_array_equal(info["position"], w.start)
    assert info["distance_to_goal"] == pytest.approx(math.dist(w.start, w.goal))
    assert info["clearance"] == pytest.approx(
        w.signed_distance(w.start) - w.robot_radius, abs=1e-9 if w.workspace is None else 4e-4
    )
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert env.observation_space.contains(obs) and isinstance(reward, float)
    assert env.spec.max_episode_steps == 1000


def test_world_from_a_file_a_world_object_and_a_random_seed(tmp_path):
    w = worlds.load("maze")
    worlds.save(w, tmp_path / "maze.json")
    a = PotentialNavEnv(tmp_path / "maze.json").reset(seed=0)[0]
    b = PotentialNavEnv(w).reset(seed=0)[0]
    np.testing.assert_array_equal(a, b)
    r1, r2 = PotentialNavEnv("random:4"), PotentialNavEnv("random:4")
    assert r1.world == r2.world and r1.world != PotentialNavEnv("random:5").world
    with pytest.raises(ValueError, match="'random:x': a random world is 'random:SEED'"):
        PotentialNavEnv("random:x")
    with pytest.raises(worlds.WorldError):
        PotentialNavEnv("no_such_world")


def test_the_module_entry_point_resolves_without_an_import():
    code = (
        "import gymnasium; env = gymnasium.make('potnav.envs:potnav/PointNav-v0', world='open'); "
        "print(env.reset(seed=0)[0].shape)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "(6,)"


def test_observation_layout_and_bounds():
    env = PotentialNavEnv("cluttered", gradient_obs=True, n_rays=4, scan_range=1.5)
    obs, info = env.reset(seed=0, options={"start": (8.8, 8.8), "goal": (1.2, 1.2)})
    assert obs.dtype == np.float32 and obs.shape == (12,)
    np.testing.assert_allclose(obs[:6], [8.8, 8.8, 0, 0, -7.6, -7.6], atol=1e-6)
    g = -env.field_gradient((8.8, 8.8))
    np.testing.assert_allclose(obs[6:8], g * min(1.0, 10.0 / np.linalg.norm(g)), rtol=1e-6)
    space = env.observation_space
    np.testing.assert_array_equal(space.low[:6], [0, 0, -1.5, -1.5, -10, -10])
    np.testing.assert_array_equal(space.high[6:], [10, 10, 1.5, 1.5, 1.5, 1.5])
    assert np.all(np.isfinite(space.low)) and np.all(np.isfinite(space.high))


def test_field_gradient_is_the_fields_gradient():
    # The env's closed form from Pymunk's distances against jax.grad of fields' potential,
    # float32 reference: |difference| <= 2e-4 (1 + |gradient|), including overlapping points
    # and the goal itself (d = 0). All worlds stacked: one compilation per spec.
    import jax

    rng = np.random.default_rng(0)
    params = fields.FieldParams(rho0=1.0, goal_power=1.5)
    names = BUILT_IN + ["random:3"]
    stacked = fields.compile_worlds([worlds.resolve(n) for n in names])
    for spec in [
        fields.FieldSpec(),
        fields.FieldSpec("quadratic", "gnron"),
        fields.FieldSpec("conic", "khatib", walls=False),
    ]:
        envs_ = [PotentialNavEnv(n, field_params=params, field_spec=spec) for n in names]
        qs = []
        for env in envs_:
            w = env.world
            q = rng.uniform(w.bounds[:2], w.bounds[2:], (400, 2))
            qs.append(
                np.concatenate([q[[env.robot.clearance(p) > -0.05 for p in q]][:150], [w.goal]])
            )
        q = np.stack([x[-151:] for x in qs])
        ref = np.asarray(
            jax.vmap(fields.gradient, in_axes=(0, 0, None, None))(
                q.astype(np.float32), stacked, params, spec
            ),
            float,
        )
        for env, qi, ri in zip(envs_, q, ref):
            mine = np.array([env.field_gradient(p) for p in qi])
            err = np.linalg.norm(mine - ri, axis=1) / (1 + np.linalg.norm(ri, axis=1))
            assert err.max() <= 2e-4, (env.world.name, spec, qi[np.argmax(err)])


@pytest.fixture
def toy_forms(monkeypatch):
    """A contributor's new forms, registered the way fields.forms registers its own (and
    unregistered after the test): a quartic attraction and a cubic repulsion."""
    monkeypatch.setitem(fields.ATTRACTIVE_FORMS, "quartic", None)
    monkeypatch.setitem(fields.REPULSIVE_FORMS, "cubic", None)

    @fields.attractive_form("quartic")
    def quartic(dx, dy, p, xp):  # U = zeta d^4 / 4
        d2 = dx * dx + dy * dy
        return 0.25 * p.zeta * d2 * d2, (p.zeta * d2 * dx, p.zeta * d2 * dy)

    def cubic(rho, p, xp):  # k = eta (rho0 - rho)^3 / 3 within rho0, linear below rho_min
        rc = xp.clip(rho, p.rho_min, p.rho0)
        s = p.rho0 - rc
        slope = -p.eta * s * s
        return p.eta * s * s * s / 3.0 + slope * xp.minimum(rho - p.rho_min, 0.0), slope

    fields.repulsive_form("cubic", cubic)
    return fields.FieldSpec("quartic", "cubic")


def test_a_new_form_reaches_the_env_and_the_cli_with_no_second_edit(toy_forms, tmp_path):
    """The forms registered in fields alone: the env's per-step gradient is jax.grad of the
    field's potential (float32 reference, 2e-4 relative), goal-aware factor included; the
    CLI offers them."""
    from potnav import cli

    assert (
        cli.main(
            [
                "field",
                "open",
                "--attractive",
                "quartic",
                "--repulsive",
                "cubic",
                "--resolution",
                "12",
                "--out-dir",
                str(tmp_path),
                "--quiet",
            ]
        )
        == 0
    )
    import dataclasses

    rng = np.random.default_rng(2)
    params = fields.FieldParams(zeta=0.2, rho0=1.2, eta=2.0)
    for spec in (
        toy_forms,
        dataclasses.replace(toy_forms, repulsive="gnron"),
        dataclasses.replace(toy_forms, attractive="combined", repulsive="cubic"),
    ):
        env = PotentialNavEnv("cluttered", field_params=params, field_spec=spec)
        q = rng.uniform(0.2, 9.8, (300, 2))
        q = np.concatenate([q[[env.robot.clearance(p) > -0.05 for p in q]][:100], [env.world.goal]])
        ref = np.asarray(
            fields.gradient(q.astype(np.float32), fields.compile_world(env.world), params, spec),
            float,
        )
        mine = np.array([env.field_gradient(p) for p in q])
        err = np.linalg.norm(mine - ref, axis=1) / (1 + np.linalg.norm(ref, axis=1))
        assert err.max() <= 2e-4, (spec, q[np.argmax(err)])
        assert np.abs(ref).max() > 1.0  # the toy forms are not zero


def test_range_scan_matches_shapely_rays():
    env = PotentialNavEnv("cluttered", n_rays=16, scan_range=3.0)
    w = env.world
    obstacles = shapely.union_all(
        [o.geometry() for o in w.obstacles] + [shapely.box(*w.bounds).exterior]
    )
    circles = [o for o in w.obstacles if o.is_circle]
    assert not circles  # cluttered is all boxes: shapely's geometry is exact here
    rng = np.random.default_rng(1)
    n = 0
    while n < 25:
        q = rng.uniform(w.bounds[:2], w.bounds[2:])
        if env.robot.clearance(q) < 0.05:
            continue
        n += 1
        obs, _ = env.reset(options={"start": q})
        for k, r in enumerate(obs[6:]):
            a = 2 * np.pi * k / 16
            ray = shapely.LineString([q, q + 3.0 * np.array([np.cos(a), np.sin(a)])])
            hit = ray.intersection(obstacles)
            ref = 3.0 if hit.is_empty else shapely.Point(q).distance(hit)
            assert r == pytest.approx(ref, abs=1e-5)


def test_rewards_follow_the_documented_formula():
    env = PotentialNavEnv(
        "goal_near_obstacle",
        progress_weight=2.0,
        success_bonus=7.0,
        collision_penalty=3.0,
        control_cost=0.5,
        goal_tolerance=0.3,
    )
    rng = np.random.default_rng(2)
    obs, info = env.reset(seed=0)
    d_prev, seen = info["distance_to_goal"], set()
    for _ in range(3000):
        a = rng.uniform(-1.5, 1.5, 2) if rng.random() < 0.3 else -np.sign(obs[4:6]) * [-1, 1]
        obs, r, term, trunc, info = env.step(a)
        a = np.clip(a, -1, 1)
        d = info["distance_to_goal"]
        assert d == pytest.approx(math.dist(info["position"], env.goal), abs=1e-12)
        expect = (
            2.0 * (d_prev - d)
            + 7.0 * info["is_success"]
            - 3.0 * info["contact"]
            - 0.5 * float(a @ a)
        )
        assert r == pytest.approx(expect, abs=1e-12)
        seen.add((info["contact"], info["is_success"]))
        d_prev = d
        if term or trunc:
            assert term == info["is_success"]
            obs, info = env.reset()
            d_prev = info["distance_to_goal"]
    assert (True, False) in seen  # the formula was checked with contacts too


def test_actions_out_of_the_box_are_clipped_and_nan_raises():
    a, b = PotentialNavEnv("open"), PotentialNavEnv("open")
    a.reset(seed=0), b.reset(seed=0)
    oa, ra, *_ = a.step(np.array([7.0, -3.0], np.float32))
    ob, rb, *_ = b.step(np.array([1.0, -1.0], np.float32))
    np.testing.assert_array_equal(oa, ob)
    assert ra == rb
    with pytest.raises(ValueError, match="invalid: not finite"):
        a.step(np.array([np.nan, 0.0]))
    with pytest.raises(ValueError, match="invalid: the action is a pair"):
        a.step([1.0, 0.0, 0.0])


def test_episode_end_success_collision_and_truncation():
    env = PotentialNavEnv("open", max_episode_steps=5)
    env.reset(seed=0, options={"start": (8.45, 8.5)})
    *_, term, trunc, info = env.step([0.0, 0.0])
    assert term and info["is_success"] and not trunc
    env.reset(seed=0)
    flags = [env.step([0.0, 0.0])[3] for _ in range(5)]
    assert flags == [False] * 4 + [True]
    env = PotentialNavEnv("open", terminate_on_collision=True, max_episode_steps=None)
    env.reset(seed=0, options={"start": (0.3, 5.0)})
    for k in range(200):
        _, r, term, trunc, info = env.step([-1.0, 0.0])
        if term:
            break
    assert term and info["contact"] and not info["is_success"] and r < 0
    # Under gymnasium.make, the TimeLimit wrapper truncates, at make's max_episode_steps.
    env = gymnasium.make(envs.ENV_ID, world="open", max_episode_steps=3)
    env.reset(seed=0)
    assert [env.step([0.0, 0.0])[3] for _ in range(3)] == [False, False, True]
    env = gymnasium.make(envs.ENV_ID, world="open", max_episode_steps=1500)
    env.reset(seed=0)
    assert not any(env.step([0.0, 0.0])[3] for _ in range(1200))


def test_reset_options_and_their_errors():
    env = PotentialNavEnv("u_trap")
    obs, info = env.reset(options={"start": [2.0, 2.0], "goal": (8.0, 8.0)})
    np.testing.assert_allclose(obs[:6], [2, 2, 0, 0, 6, 6])
    assert env.goal == (8.0, 8.0)
    # The goal stays for the episode only: a plain reset goes back to the world's.
    obs, info = env.reset()
    np.testing.assert_allclose(obs[4:6], np.subtract(env.world.goal, env.world.start))
    for options, message in [
        ({"start": (4.5, 3.2)}, r"options\['start'\] \(4.5, 3.2\): the robot would overlap"),
        ({"goal": (11.0, 5.0)}, r"options\['goal'\] \(11, 5\) is outside the bounds"),
        ({"goal": (1.0, np.nan)}, r"options\['goal'\] must be a finite point"),
        ({"start": "here"}, r"options\['start'\] must be a"),
        ({"begin": (1, 1)}, r"unknown options \['begin'\]"),
    ]:
        with pytest.raises(ValueError, match=message):
            env.reset(options=options)


def test_random_starts_and_goals_come_from_np_random():
    env = PotentialNavEnv("cluttered", random_start=True, random_goal=True)
    starts = []
    for seed in range(20):
        obs, info = env.reset(seed=seed)
        assert info["clearance"] >= env.world.robot_radius
        assert info["distance_to_goal"] >= 1.0
        assert env.world.signed_distance(env.goal) >= 2 * env.world.robot_radius
        starts.append(tuple(info["position"]))
    assert len(set(starts)) == 20
    again = PotentialNavEnv("cluttered", random_start=True, random_goal=True)
    np.testing.assert_array_equal(again.reset(seed=7)[1]["position"], starts[7])


@pytest.mark.parametrize(
    "kw, message",
    [
        (dict(n_rays=-1), "PotentialNavEnv.n_rays must be an integer from 0 to 1024"),
        (dict(scan_range=0.0), "PotentialNavEnv.scan_range must be positive and finite"),
        (
            dict(goal_tolerance=float("nan")),
            "PotentialNavEnv.goal_tolerance must be positive and finite",
        ),
        (dict(control_cost=float("inf")), "PotentialNavEnv.control_cost must be finite"),
        (
            dict(max_episode_steps=0),
            "PotentialNavEnv.max_episode_steps must be an integer from 1 to 1000000",
        ),
        (dict(render_mode="human"), "PotentialNavEnv.render_mode must be one of"),
        (dict(render_size=8), "PotentialNavEnv.render_size must be an integer from 16 to 4096"),
        (dict(field_params=fields.FieldParams(rho0=-1.0)), "FieldParams.rho0 must be positive"),
        (dict(robot=RobotParams(max_speed=20.0)), "could pass through a wall"),
    ],
)
def test_bad_arguments_are_refused_with_a_message(kw, message):
    with pytest.raises(ValueError, match=message):
        PotentialNavEnv("open", **kw)


def test_render_is_an_rgb_picture_of_the_robot_and_the_goal():
    env = PotentialNavEnv("u_trap", render_mode="rgb_array", render_size=200)
    env.reset(seed=0)
    img = env.render()
    assert img.shape == (200, 200, 3) and img.dtype == np.uint8
    # World (1.5, 5) -> pixel (row 100, col 30): the robot; (8.5, 5): the goal; the cup grey.
    assert tuple(img[99, 30]) == (30, 90, 200)
    assert tuple(img[99, 170]) == (40, 160, 60)
    assert tuple(img[99, 115]) == (89, 89, 96) and tuple(img[5, 5]) == (255, 255, 255)
    env.step([1.0, 0.0])
    assert env.render() is not img
    with pytest.warns(UserWarning, match="without a render_mode"):
        assert PotentialNavEnv("open").render() is None
    field = PotentialNavEnv("u_trap", render_mode="rgb_array", render_field=True).render()
    assert len(np.unique(field.reshape(-1, 3), axis=0)) > 50


# -- determinism -----------------------------------------------------------------------------
def _rollout(env, actions, reset_seed=None):
    out = []
    if reset_seed is not None:
        out.append(env.reset(seed=reset_seed))
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append((obs, r, term, trunc, info))
        if term or trunc:
            out.append(env.reset())
    return out


def _assert_identical(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b):
        assert len(x) == len(y)
        for u, v in zip(x, y):
            if isinstance(u, dict):
                assert u.keys() == v.keys()
                for k in u:
                    np.testing.assert_array_equal(u[k], v[k])
            else:
                np.testing.assert_array_equal(u, v)


KW = dict(
    world="maze",
    gradient_obs=True,
    n_rays=8,
    random_start=True,
    random_goal=True,
    max_episode_steps=400,
)


def _actions(seed, n):
    rng = np.random.default_rng(seed)
    hold = np.repeat(rng.choice([-1.0, 1.0], (n // 20 + 1, 2)), 20, axis=0)[:n]
    return np.where(rng.random((n, 1)) < 0.5, hold, rng.uniform(-1, 1, (n, 2))).astype(np.float32)


def test_same_seed_gives_bit_identical_episodes():
    acts = _actions(0, 1000)
    _assert_identical(
        _rollout(PotentialNavEnv(**KW), acts, 11), _rollout(PotentialNavEnv(**KW), acts, 11)
    )


def test_a_pickled_copy_continues_bit_identically():
    acts = _actions(1, 1100)
    env = PotentialNavEnv(**KW)
    _rollout(env, acts[:100], 3)
    _rollout(env, np.tile(np.float32([-1, -1]), (150, 1)))  # pressed against something
    assert env.robot.touching  # so the copy must carry Pymunk's contact state too
    for clone in (pickle.loads(pickle.dumps(env)), copy.deepcopy(env)):
        twin = pickle.loads(pickle.dumps(env))
        _assert_identical(_rollout(twin, acts[100:]), _rollout(clone, acts[100:]))
    _assert_identical(
        _rollout(pickle.loads(pickle.dumps(env)), acts[100:]), _rollout(env, acts[100:])
    )
    fresh = pickle.loads(pickle.dumps(PotentialNavEnv(**KW)))
    _assert_identical(
        _rollout(fresh, acts[:1000], 5), _rollout(PotentialNavEnv(**KW), acts[:1000], 5)
    )


# -- vector envs and wrappers ---------------------------------------------------------------
def test_vector_env_and_standard_wrappers():
    vec = gymnasium.make_vec(
        envs.ENV_ID, num_envs=3, vectorization_mode="sync", world="u_trap", random_start=True
    )
    obs, info = vec.reset(seed=0)
    assert obs.shape == (3, 6) and len(set(map(tuple, obs[:, :2]))) == 3
    policy = envs.GradientPolicy(vec)
    for _ in range(5):
        obs, r, term, trunc, info = vec.step(policy(obs))
    assert obs.shape == (3, 6) and r.shape == (3,) and info["position"].shape == (3, 2)
    # Async workers, spawned (this process runs JAX, which must not be forked).
    avec = gymnasium.make_vec(
        envs.ENV_ID,
        num_envs=3,
        vectorization_mode="async",
        vector_kwargs={"context": "spawn"},
        world="u_trap",
        random_start=True,
    )
    try:
        aobs, _ = avec.reset(seed=0)
        np.testing.assert_array_equal(aobs, vec.reset(seed=0)[0])
        for _ in range(5):
            a = policy(aobs)
            aobs, *_ = avec.step(a)
            obs, *_ = vec.step(a)
        np.testing.assert_array_equal(aobs, obs)
    finally:
        avec.close()
    env = gymnasium.wrappers.RecordEpisodeStatistics(
        gymnasium.wrappers.NormalizeObservation(
            gymnasium.make(envs.ENV_ID, world="open", max_episode_steps=20)
        )
    )
    env.reset(seed=0)
    for _ in range(20):
        *_, term, trunc, info = env.step(env.action_space.sample())
    assert trunc and info["episode"]["l"] == 20


# -- soak --------------------------------------------------------------------------------------
def _soak(name, n_steps, seed, **kw):
    env = PotentialNavEnv(name, random_start=True, max_episode_steps=1000, **kw)
    w, space = env.world, env.observation_space
    r = w.robot_radius
    vmax = env.robot.params.max_speed
    acts = _actions(seed, n_steps)
    rng = np.random.default_rng(seed)
    corners = rng.random(n_steps) < 0.1
    acts[corners] = rng.choice([-1.0, 1.0], (int(corners.sum()), 2))
    obs, info = env.reset(seed=seed)
    segments, positions, observations = [], [info["position"]], [obs]
    prev = info["position"]
    for a in acts:
        obs, _, term, trunc, info = env.step(a)
        p = info["position"]
        assert np.hypot(*info["velocity"]) <= math.sqrt(2) * vmax * (1 + 1e-9)
        segments.append((prev, p))
        positions.append(p)
        observations.append(obs)
        prev = p
        if term or trunc:
            obs, info = env.reset()
            prev = info["position"]
            positions.append(prev)
            observations.append(obs)
    observations = np.array(observations)
    assert np.all(np.isfinite(observations))
    assert np.all(observations >= space.low) and np.all(observations <= space.high)
    # Independently of Pymunk: no segment between successive positions crosses an obstacle,
    # and no position is nearer an obstacle or wall than 90% of the radius.
    lines = shapely.linestrings(np.array(segments))
    pts = np.array(positions)
    xmin, ymin, xmax, ymax = w.bounds
    wall = np.min([pts[:, 0] - xmin, xmax - pts[:, 0], pts[:, 1] - ymin, ymax - pts[:, 1]], axis=0)
    # The contact tolerance: under 1% of the radius (envs.simulation.OVERLAP_TRIGGER).
    assert wall.min() > 0.99 * r, f"{name}: {r - wall.min():.4g} m into the wall"
    for o in w.obstacles:
        if o.is_circle:
            c = np.asarray(o.shape.center)
            d = np.linalg.norm(pts - c, axis=1) - o.shape.radius
            seg = np.array(segments)
            # the nearest point of each segment to the centre
            ab = seg[:, 1] - seg[:, 0]
            t = np.clip(
                np.einsum("ij,ij->i", c - seg[:, 0], ab)
                / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300),
                0,
                1,
            )
            crossing = np.linalg.norm(seg[:, 0] + t[:, None] * ab - c, axis=1) < o.shape.radius
        else:
            shapely.prepare(o.shape)
            d = shapely.distance(o.shape, shapely.points(pts))
            crossing = shapely.intersects(o.shape, lines)
        assert not crossing.any(), f"{name}: a step crossed obstacle {o.id!r}"
        assert d.min() > 0.99 * r, f"{name}: {r - d.min():.4g} m into obstacle {o.id!r}"
    return len(segments)


SOAK_WORLDS = BUILT_IN + ["random:11", "random:12", "random:13", "random:14"]


@pytest.mark.parametrize("n", [60_000, pytest.param(200_000, marks=pytest.mark.slow)])
def test_soak_random_steps_never_tunnel(n):
    per_world = n // len(SOAK_WORLDS) + 1
    total = 0
    for i, name in enumerate(SOAK_WORLDS):
        kw = dict(gradient_obs=True, n_rays=4) if i % 3 == 0 else {}
        total += _soak(name, per_world, seed=100 + i, **kw)
    assert total >= n


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(20, 30))
def test_soak_more_random_worlds(seed):
    _soak(f"random:{seed}", 50_000, seed=seed, gradient_obs=True)
