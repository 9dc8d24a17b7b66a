"""Field kinds behind one protocol: navigation functions on a true sphere world, harmonic and
wavefront grid fields, the disk workspace, every consumer on every kind, and bad input."""

from __future__ import annotations

import json
import math
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import shapely

from potnav import cli, envs, fields, pipeline, worlds
from potnav import navigation as nav
from potnav.navigation.planning import descent_queue
from potnav.worlds.checks import ParameterError

#: kappa above the threshold the atlas reports on sphere_world (6 at 31 x 31 starts).
KAPPA_CLEAN = 8.0


@pytest.fixture(scope="module")
def kinds():
    """One field of every kind on u_trap (the grid fields built once, shared)."""
    w = worlds.load("u_trap")
    return {k: fields.make_field(k, w) for k in fields.KINDS}


# -- the disk workspace --------------------------------------------------------------------
def test_sphere_world_is_a_disk_workspace_with_round_obstacles_only():
    w = worlds.load("sphere_world")
    assert w.workspace == worlds.Circle((5.0, 5.0), 4.8)
    assert w.bounds == pytest.approx((0.2, 0.2, 9.8, 9.8))  # the disk's bounding box
    assert all(o.is_circle for o in w.obstacles)
    d = worlds.to_dict(w)
    assert "bounds" not in d and d["workspace"] == {"circle": {"center": [5.0, 5.0], "radius": 4.8}}
    assert worlds.from_dict(json.loads(json.dumps(d))) == w


def test_disk_workspace_clearance_matches_shapely_in_fields_worlds_and_pymunk():
    """The wall is the circle: fields' clearance, worlds.clearances and the Pymunk robot's
    agree with shapely's exact distance (Pymunk's chords to 0.4 mm)."""
    w = worlds.load("sphere_world")
    rng = np.random.default_rng(0)
    q = rng.uniform(0.2, 9.8, (400, 2))
    ring = shapely.Point(5, 5).buffer(4.8, quad_segs=4096).exterior
    ref = (
        np.array(
            [
                min(
                    shapely.distance(ring, shapely.Point(p))
                    * (1 if np.hypot(*(p - 5)) < 4.8 else -1),
                    *(o.distance(p) for o in w.obstacles),
                )
                for p in q
            ]
        )
        - w.robot_radius
    )
    got = np.asarray(fields.clearance(jnp.asarray(q, jnp.float32), fields.compile_world(w)))
    np.testing.assert_allclose(got, ref, atol=2e-5)
    free = ref > 0
    np.testing.assert_allclose(worlds.clearances(w, q)[free], ref[free], atol=2e-5)
    robot = envs.PointRobot(w)
    pym = np.array([robot.clearance(p) for p in q[free]])
    np.testing.assert_allclose(pym, ref[free], atol=4e-4)
    assert np.all(pym >= ref[free] - 1e-9)  # the chords are outside the circle


@pytest.mark.parametrize(
    "change, message",
    [
        (dict(start=[9.9, 5.0]), "start (9.9, 5) is outside the disk workspace"),
        (dict(goal=[5.0, 9.75]), "goal (5, 9.75) is outside the disk workspace"),
        (
            dict(obstacles=[{"id": "far", "circle": {"center": [9.0, 5.0], "radius": 0.9}}]),
            "obstacle 'far': lies outside the disk workspace",
        ),
        (
            dict(obstacles=[{"id": "sq", "polygon": [[9, 4], [10, 4], [10, 5], [9, 5]]}]),
            "obstacle 'sq': lies outside the disk workspace",
        ),
        (
            dict(workspace={"circle": {"center": [5, 5], "radius": -1}}),
            "workspace circle radius must be positive",
        ),
        (dict(workspace={"disk": {}}), "workspace must be an object"),
        (dict(bounds=[0, 0, 10, 10]), "give the free space once"),
    ],
)
def test_disk_workspace_validation_names_the_problem(change, message):
    d = worlds.to_dict(worlds.load("sphere_world"))
    d.update(change)
    with pytest.raises(worlds.WorldError, match=re.escape(message)):
        worlds.from_dict(d, "w.json")


def test_the_robot_stays_inside_the_disk_workspace():
    """Pushed outwards at full force for 4 s, the robot stops at the circle (within 1 mm)."""
    w = worlds.load("sphere_world")
    robot = envs.PointRobot(w, position=(8.0, 8.0))
    for _ in range(80):
        robot.step((1.0, 1.0))
    x, y = robot.position
    assert math.hypot(x - 5, y - 5) <= 4.8 - w.robot_radius + 1e-3
    assert robot.touched


# -- navigation functions -------------------------------------------------------------------
def test_sphere_world_atlas_has_spurious_minima_at_kappa_1_and_none_above_the_threshold():
    """The paper's claim on a true sphere world: kappa = 1 has spurious minima; at kappa = 8
    (above the threshold 6 that the atlas reports) there are none, and descent from every
    free start of the grid reaches the goal."""
    low = nav.find_minima(fields.navigation_function("sphere_world", kappa=1.0), resolution=21)
    assert len(low.of_kind("local_minimum")) >= 1
    high = nav.find_minima(
        fields.navigation_function("sphere_world", kappa=KAPPA_CLEAN), resolution=21
    )
    assert [p.kind for p in high.points] == ["goal"]
    assert np.all(high.status[high.free] == nav.Status.REACHED)


def test_descents_pressed_against_an_obstacle_are_stalls_not_saddles(tmp_path, capsys):
    """Issue 28: above kappa_max = d / (2 rho_min) (about 180 on sphere_world: d = 3.58 m
    behind the disk at (6.2, 3.4)) the descents that come round an obstacle are pressed
    against it, where the gradient is as large as anywhere: the atlas calls them stalls
    against an obstacle, never saddles; the table, the summary and the JSON say so. Below
    the limit every start reaches. (21 x 21 starts: the compilation of the test above.)"""
    below = nav.find_minima(fields.navigation_function("sphere_world", kappa=150.0), resolution=21)
    assert [p.kind for p in below.points] == ["goal"]
    assert np.all(below.status[below.free] == nav.Status.REACHED)
    assert (
        cli.main(
            [
                "minima",
                "sphere_world",
                "--field",
                "navigation",
                "--kappa",
                "1e6",
                "--resolution",
                "21",
                "--out-dir",
                str(tmp_path),
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "against obstacle" in out and out.splitlines()[0].split()[-2:] == ["U|", "against"]
    s = json.loads((tmp_path / "minima.json").read_text())
    kinds = [p["kind"] for p in s["critical_points"]]
    assert "saddle" not in kinds and "local_minimum" not in kinds and kinds.count("goal") == 1
    stalls = [p for p in s["critical_points"] if p["kind"] == "stall"]
    assert stalls and {p["against"] for p in stalls} == {"obstacle"}
    assert all(p["gradient_norm"] > 0.1 * s["gradient_scale"] for p in stalls)
    assert 0.3 < sum(p["basin_fraction"] for p in stalls) < 0.5  # 40%: descent has failed
    assert (tmp_path / "minima_sphere_world.png").stat().st_size > 1000


@pytest.mark.parametrize("kappa", [1.0, 3.0, 8.0, 20.0, 50.0])
def test_navigation_descent_works_in_float32_for_every_kappa(kappa):
    """Where phi itself rounds to 1 (most of the free space at large kappa), the descent
    form keeps a finite, non-zero gradient that points the way: descent reaches the goal."""
    nf = fields.navigation_function("sphere_world", kappa=kappa)
    x = np.linspace(0.3, 9.7, 60)
    q = np.stack(np.meshgrid(x, x), -1).reshape(-1, 2).astype(np.float32)
    free = np.asarray(nf.clearance(q)) > 0.05
    phi = np.asarray(nf.potential(q, "phi"))
    g = np.asarray(nf.gradient(q))
    assert np.all(np.isfinite(g)) and np.all(np.linalg.norm(g[free], axis=1) > 0)
    if kappa >= 8:
        assert np.mean(phi[free] == 1.0) > 0.5  # phi is flat in float32 ...
    # (At kappa = 1 the world's start lies in a spurious minimum's basin: start nearer.)
    start = (1.6, 4.0) if kappa >= 3 else (7.5, 6.5)
    r = nav.descend(
        nf,
        start,
        nav.DescentParams(step_size=0.02),
        nav.DescentConfig(method="normalised", max_steps=3000),
    )
    assert r.outcome == nav.Status.REACHED  # ... the descent form is not


def test_navigation_phi_is_the_formula_on_circles():
    """phi = gamma / (gamma^kappa + beta)^(1/kappa), beta = beta0 prod beta_i with the paper's
    sphere-world obstacle functions, normalised by beta at the goal (float64 reference)."""
    w = worlds.load("sphere_world")
    nf = fields.navigation_function(w, kappa=2.5)
    q = np.array([[2.0, 6.0], [7.0, 5.0], [5.0, 2.0]])
    r = w.robot_radius

    def beta(p):
        b = (4.8 - r) ** 2 - np.sum((p - 5.0) ** 2)
        for o in w.obstacles:
            b *= np.sum((p - np.asarray(o.shape.center)) ** 2) - (o.shape.radius + r) ** 2
        return b

    g = np.asarray(w.goal)
    ref = [
        np.sum((p - g) ** 2) / (np.sum((p - g) ** 2) ** 2.5 + beta(p) / beta(g)) ** (1 / 2.5)
        for p in q
    ]
    np.testing.assert_allclose(np.asarray(nf.potential(q, "phi")), ref, rtol=2e-5)
    u = np.asarray(nf.potential(q))
    np.testing.assert_allclose(u, -np.log1p(-np.asarray(ref)), rtol=1e-4)


# -- grid fields ----------------------------------------------------------------------------
def test_wavefront_is_euclidean_in_open_and_tangent_arc_tangent_round_a_disk():
    """The geodesic distance to about 1% at the default resolution: straight lines in open,
    and round a single disk the tangent-arc-tangent length (the robot-inflated disk plus the
    wavefront's margin)."""
    wf = fields.wavefront("open")
    rng = np.random.default_rng(1)
    q = rng.uniform(0.3, 9.7, (500, 2))
    d = np.linalg.norm(q - np.asarray(wf.goal), axis=1)
    far = d > 0.5
    got = np.asarray(wf.potential(q)) - np.minimum(d, 2 * wf.spec.resolution)
    assert np.max(np.abs(got[far] - d[far]) / d[far]) < 0.01

    disk = worlds.World(
        name="disk",
        bounds=(0, 0, 10, 10),
        start=(1.0, 5.0),
        goal=(9.0, 5.0),
        obstacles=(worlds.Obstacle("c", worlds.Circle((5.0, 5.0), 1.0)),),
        robot_radius=0.1,
    )
    wf = fields.wavefront(disk)
    R = 1.0 + 0.1 + fields.grid_fields.MARGIN * wf.spec.resolution

    def around(p):  # from p to the goal behind the disk (p and goal on the axis y = 5)
        a, b = np.linalg.norm(p - 5.0), 4.0
        ta, tb = math.sqrt(a * a - R * R), math.sqrt(b * b - R * R)
        arc = math.pi - math.acos(R / a) - math.acos(R / b)
        return ta + tb + R * arc

    for x in (1.0, 2.0, 3.0):
        p = np.array([x, 5.0])
        d = float(wf.potential(p)) - 2 * wf.spec.resolution  # minus the goal's cone
        assert abs(d - around(p)) / around(p) < 0.01, x


@pytest.mark.parametrize(
    "kind, name",
    [
        (k, n)
        if (k, n) in (("harmonic", "u_trap"), ("wavefront", "maze"))
        else pytest.param(k, n, marks=pytest.mark.slow)
        for k in fields.GRID_KINDS
        for n in worlds.names()
    ],
)
def test_grid_fields_have_no_spurious_minimum_and_every_free_start_reaches(kind, name):
    """On every built-in world (harmonic on u_trap and wavefront on maze in make test): the
    atlas finds only the goal, and 64 seeded free starts all reach it (normalised steps and
    fixed steps)."""
    w = worlds.load(name)
    f = fields.make_field(kind, w)
    assert f.n_flat == 0
    atlas = nav.find_minima(
        f,
        resolution=21,
        params=nav.DescentParams(step_size=0.02),
        config=nav.DescentConfig(method="normalised", max_steps=3000, record_path=False),
    )
    assert [p.kind for p in atlas.points] == ["goal"]
    starts = worlds.sample_free(w, 64, np.random.default_rng(3))
    for params, config in (
        (
            nav.DescentParams(step_size=0.02),
            nav.DescentConfig(method="normalised", max_steps=3000, record_path=False),
        ),
        (nav.DescentParams(step_size=0.01), nav.DescentConfig(max_steps=4000, record_path=False)),
    ):
        r = nav.descend_batch(f, starts, params, config)
        assert np.all(np.asarray(r.status) == nav.Status.REACHED), np.bincount(np.asarray(r.status))


def test_harmonic_decays_exponentially_in_a_corridor_and_is_stored_unflattened():
    """In a corridor of width w the harmonic 1 - u decays as exp(-pi x / w): its log, which
    the field stores, falls linearly at slope pi / w (to 5%), where u itself is 1 in float32."""
    w = worlds.World(
        name="strip", bounds=(0, 0, 12, 1.2), start=(11.0, 0.6), goal=(0.6, 0.6), robot_radius=0.1
    )
    h = fields.harmonic(w, resolution=0.02)
    x = np.linspace(4.0, 10.0, 7)
    u = np.asarray(h.potential(np.stack([x, np.full_like(x, 0.6)], -1)))
    slope = np.polyfit(x, u, 1)[0]
    width = 1.2 - 2 * 0.1  # the free strip of the robot's centre
    assert abs(slope - math.pi / width) / (math.pi / width) < 0.05
    assert np.float32(1.0 - np.exp(-u[-1])) == 1.0  # u itself would be a flat 1 there
    assert h.n_flat == 0


# -- no NaN, anywhere ----------------------------------------------------------------------
def _awkward_points(w, f):
    pts = [np.asarray(w.goal), np.asarray(w.start)]
    for o in w.obstacles:
        if o.is_circle:
            c = np.asarray(o.shape.center)
            pts += [c, c + [o.shape.radius, 0], c + [o.shape.radius + w.robot_radius, 0]]
        else:
            v = np.asarray(o.shape.exterior.coords)
            pts += list(v) + list(0.5 * (v[1:] + v[:-1])) + [np.asarray(o.shape.centroid.coords[0])]
    xmin, ymin, xmax, ymax = w.bounds
    pts += [np.array([xmin, ymin]), np.array([xmax, ymax]), np.array([xmin - 1, ymax + 1])]
    if isinstance(f, fields.GridField):
        h, o = f.spec.resolution, np.asarray(f.grid.origin)
        pts += [o + h * np.array([i, j]) for i in (0, 3, 17) for j in (0, 5, 11)]
    return np.asarray(pts, np.float32)


@pytest.mark.parametrize("kind", fields.KINDS)
def test_no_nan_or_inf_at_vertices_edges_inside_obstacles_goal_and_grid_corners(kinds, kind):
    f = kinds[kind]
    w = worlds.load("u_trap")
    q = _awkward_points(w, f)
    assert np.all(np.isfinite(np.asarray(f.potential(q))))
    assert np.all(np.isfinite(np.asarray(f.gradient(q))))
    inside = np.asarray([[5.0, 3.15], [4.2, 6.85]], np.float32)  # in the U's walls
    g = np.asarray(f.gradient(inside))
    out = np.asarray([[0.0, -1.0], [0.0, 1.0]])  # the nearest way out of each wall
    assert np.all(np.sum(-g * out, axis=1) > 0), g


@pytest.mark.parametrize("kappa", [1.0, 50.0])
def test_navigation_function_has_no_nan_at_awkward_points_up_to_kappa_50(kappa):
    for name in ("sphere_world", "u_trap"):
        nf = fields.navigation_function(name, kappa=kappa)
        q = _awkward_points(worlds.load(name), nf)
        for part in ("total", "phi"):
            assert np.all(np.isfinite(np.asarray(nf.potential(q, part))))
            assert np.all(np.isfinite(np.asarray(nf.gradient(q, part))))


# -- every consumer on every kind ----------------------------------------------------------
@pytest.mark.parametrize(
    "kind",
    [
        k if k in fields.GRID_KINDS else pytest.param(k, marks=pytest.mark.slow)
        for k in fields.KINDS
    ],
)
def test_every_consumer_works_on_every_kind(kinds, kind):
    """descend, descend_batch, sweep, find_minima, potential_grid, the env's gradient
    observation and GradientPolicy, on one field of each kind (the grid kinds in make test;
    the additive kinds, which every other module runs through these consumers, and the
    navigation function, which test_cli_field_option_on_every_command and the tests above
    run through most of them, under make test-all)."""
    f = kinds[kind]
    w = worlds.load("u_trap")
    p, c = nav.DescentParams(step_size=0.02), nav.DescentConfig(method="normalised", max_steps=600)
    starts = np.array([[8.0, 8.0], [8.0, 2.0], [2.0, 1.0]])
    one = nav.descend(f, starts[0], p, c)
    batch = nav.descend_batch(f, starts, p, c)
    assert int(one.status) == int(batch.status[0]) == nav.Status.REACHED
    np.testing.assert_allclose(
        np.asarray(batch.final_position[0]), np.asarray(one.final_position), atol=1e-5
    )
    values = {"rho0": [0.5, 1.0], "kappa": [2.0, 8.0], None: None}[f.swept]
    s = nav.sweep(
        f,
        starts,
        [0.01, 0.02],
        values,
        nav.DescentConfig(method="normalised", max_steps=600, record_path=False),
    )
    assert s.status.shape == (2, 1 if values is None else 2, 3) and s.parameter == f.swept
    atlas = nav.find_minima(f, resolution=7)
    assert atlas.labels.shape == (7, 7) and any(pt.kind == "goal" for pt in atlas.points)
    grid = fields.potential_grid(f, resolution=12)
    assert np.all(np.isfinite(grid.value)) and grid.gradient.shape == (12, 12, 2)
    np.testing.assert_allclose(
        grid.gradient[3, 4], np.asarray(f.gradient([grid.x[4], grid.y[3]])), rtol=1e-5, atol=1e-6
    )
    env = envs.PotentialNavEnv(w, field=f, gradient_obs=True, gradient_cap=1e6)
    obs, _ = env.reset(seed=0)
    g = np.asarray(f.gradient(np.asarray(w.start, np.float32)))
    np.testing.assert_allclose(obs[6:8], -g, rtol=1e-5, atol=1e-6)
    policy = envs.GradientPolicy(env)
    a = policy(obs)
    assert a.shape == (2,) and np.all(np.abs(a) <= 1)
    assert np.sign(a[0]) == np.sign(-g[0]) or abs(g[0]) < 1e-6


def test_the_env_takes_a_kind_by_name_and_a_grid_field_follows_a_new_goal():
    env = envs.PotentialNavEnv("open", field="wavefront", gradient_obs=True)
    obs, _ = env.reset(seed=0, options={"goal": (2.0, 2.0)})
    f = env.kind_field()
    assert np.allclose(np.asarray(f.goal), (2.0, 2.0))
    q = np.asarray(obs[:2], float)
    expect = (q - 2.0) / np.linalg.norm(q - 2.0)  # the geodesic in open is the straight line
    g = -obs[6:8] / np.linalg.norm(obs[6:8])
    assert np.dot(g, expect) > 0.99
    with pytest.raises(ParameterError, match="PotentialNavEnv.field must be one of"):
        envs.PotentialNavEnv("open", field="potential")


# -- the CLI and the pipeline --------------------------------------------------------------
@pytest.mark.parametrize(
    "command, extra, kind",
    [
        ("field", ["--resolution", "30"], "wavefront"),
        ("plan", ["--method", "normalised", "--step-size", "0.02"], "navigation"),
        ("minima", ["--resolution", "5"], "wavefront"),
        (
            "sweep",
            ["--starts", "2", "--step-size", "0.01:0.02:2", "--max-steps", "100"],
            "navigation",
        ),
        pytest.param("field", ["--resolution", "30"], "navigation", marks=pytest.mark.slow),
        pytest.param(
            "plan",
            ["--method", "normalised", "--step-size", "0.02"],
            "wavefront",
            marks=pytest.mark.slow,
        ),
        pytest.param("minima", ["--resolution", "5"], "navigation", marks=pytest.mark.slow),
        pytest.param(
            "sweep",
            ["--starts", "2", "--step-size", "0.01:0.02:2", "--max-steps", "100"],
            "wavefront",
            marks=pytest.mark.slow,
        ),
    ],
)
def test_cli_field_option_on_every_command(tmp_path, capsys, command, extra, kind):
    out = tmp_path / command
    argv = [command, "open", "--field", kind, *extra, "--out-dir", str(out), "--json"]
    if kind == "wavefront":
        argv += ["--grid-resolution", "0.1"]
    assert cli.main(argv) == 0, capsys.readouterr().err
    s = json.loads(capsys.readouterr().out)
    assert s["field"]["kind"] == kind
    if command == "sweep":
        assert s["parameter"] == ("kappa" if kind == "navigation" else None)


def test_cli_run_with_a_grid_field_executes(tmp_path, capsys):
    assert (
        cli.main(
            [
                "run",
                "open",
                "--field",
                "harmonic",
                "--grid-resolution",
                "0.1",
                "--method",
                "normalised",
                "--step-size",
                "0.02",
                "--max-steps",
                "2000",
                "--out-dir",
                str(tmp_path),
                "--json",
            ]
        )
        == 0
    )
    s = json.loads(capsys.readouterr().out)
    assert s["status"] == "REACHED" and s["reached_goal"]


@pytest.mark.slow  # make test's budget: the longest, covered in part by cheaper tests
def test_compare_on_the_cli_as_the_readme_gives_it(tmp_path, capsys):
    """The README's line: Khatib's field has u_trap's minimum, the wavefront none."""
    assert (
        cli.main(
            [
                "compare",
                "u_trap",
                "--kinds",
                "khatib",
                "wavefront",
                "--starts",
                "16",
                "--atlas-resolution",
                "9",
                "--out-dir",
                str(tmp_path),
                "--json",
            ]
        )
        == 0
    )
    c = json.loads(capsys.readouterr().out)
    rows = {r["field"]: r for r in c["fields"]}
    assert rows["wavefront"]["local_minima"] == 0 and rows["wavefront"]["success_rate"] == 1.0
    assert rows["khatib"]["local_minima"] == 1
    # (Over the exact any-angle length, bracketed to a few parts in 10^4: never below 1 by
    # more than that.)
    assert 1 - 1e-3 <= rows["wavefront"]["mean_path_ratio"] < 1.05
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "compare.csv",
        "compare.json",
        "compare_u_trap.png",
    ]


@pytest.mark.slow
def test_compare_from_python_equals_the_cli_table(tmp_path, capsys):
    kw = dict(kinds=("khatib", "wavefront"), starts=16, atlas_resolution=9)
    s = pipeline.compare("u_trap", **kw)
    assert (
        cli.main(
            [
                "compare",
                "u_trap",
                "--kinds",
                "khatib",
                "wavefront",
                "--starts",
                "16",
                "--atlas-resolution",
                "9",
                "--out-dir",
                str(tmp_path),
                "--json",
            ]
        )
        == 0
    )
    c = json.loads(capsys.readouterr().out)
    for a, b in zip(s["fields"], c["fields"]):
        assert a["local_minima"] == b["local_minima"] and a["success_rate"] == b["success_rate"]
        assert a["mean_path_ratio"] == b["mean_path_ratio"]


@pytest.mark.slow  # make test's budget: the longest, covered in part by cheaper tests
def test_kappa_sweep_reports_the_threshold():
    ks = pipeline.kappa_sweep("sphere_world", kappas=(1, 8), resolution=15)
    assert ks["rows"][0]["local_minima"] >= 1
    assert ks["threshold"] is not None and ks["threshold"] <= KAPPA_CLEAN


# -- bad input -----------------------------------------------------------------------------
@pytest.mark.parametrize(
    "make, message",
    [
        (
            lambda: fields.navigation_function("u_trap", kappa=0.0),
            r"navigation_function.kappa must be positive",
        ),
        (
            lambda: fields.navigation_function("u_trap", kappa=float("nan")),
            r"navigation_function.kappa must be positive",
        ),
        (lambda: fields.harmonic("u_trap", resolution=1.0), r"harmonic.resolution must be at most"),
        (
            lambda: fields.wavefront("u_trap", resolution=-0.1),
            r"wavefront.resolution must be positive",
        ),
        (
            lambda: fields.wavefront("u_trap", goal=(20.0, 5.0)),
            r"wavefront.goal must be on the grid",
        ),
        (
            lambda: fields.harmonic("u_trap", goal=(5.0, 3.3)),
            r"harmonic.goal must be in free space",
        ),
        (
            lambda: fields.make_field("khatib", "u_trap", kappa=2.0),
            r"make_field.kappa must be None",
        ),
        (
            lambda: fields.make_field("navigation", "u_trap", resolution=0.1),
            r"make_field.resolution must be None",
        ),
        (
            lambda: pipeline.build_field(
                "open", kind="harmonic", params=fields.FieldParams(eta=2.0)
            ),
            r"build_field.params must be the default",
        ),
    ],
)
def test_bad_input_is_one_line_naming_the_parameter(make, message):
    with pytest.raises(ParameterError, match=message) as e:
        make()
    assert "\n" not in str(e.value)


def test_a_grid_too_fine_for_memory_is_refused(monkeypatch):
    monkeypatch.setenv("POTNAV_MEMORY_BUDGET", str(50 << 20))
    with pytest.raises(ParameterError, match="wavefront: a grid of .* nodes .resolution = 0.005 m"):
        fields.wavefront("open", resolution=0.005)


def test_a_passage_the_grid_cannot_resolve_is_refused():
    """A 0.3 m gap for a 0.1 m robot: open at 0.02 m, closed to a grid of 0.15 m."""
    wall = [
        worlds.Obstacle("a", shapely.box(4.9, 0.0, 5.1, 4.85)),
        worlds.Obstacle("b", shapely.box(4.9, 5.15, 5.1, 10.0)),
    ]
    w = worlds.World(
        name="slit",
        bounds=(0, 0, 10, 10),
        start=(2.0, 5.0),
        goal=(8.0, 5.0),
        obstacles=tuple(wall),
        robot_radius=0.1,
    )
    assert fields.harmonic(w, resolution=0.02).n_flat == 0
    with pytest.raises(ParameterError, match="harmonic.resolution must be fine enough"):
        fields.harmonic(w, resolution=0.15)


def _sealed_ring(start):
    """A goal sealed inside a ring of 5 mm wall, for a 1 cm robot on a 0.05 m grid: free
    nodes lie on both sides of the wall one spacing apart (issue 28)."""
    c = shapely.Point(2.0, 2.0)
    ring = c.buffer(0.5, quad_segs=8).difference(c.buffer(0.495, quad_segs=8))
    return worlds.World(
        name="ring",
        bounds=(0, 0, 4, 4),
        start=start,
        goal=(2.0, 2.0),
        obstacles=(worlds.Obstacle("ring", ring),),
        robot_radius=0.01,
    )


def test_the_harmonic_stencil_does_not_connect_across_a_thin_wall(tmp_path, capsys):
    """Every stencil edge's segment is tested as the wavefront's are: the nodes outside the
    ring are cut off from the goal (flat, counted), and a start out there is refused, by
    the library and by potnav plan (exit 2), in the wavefront's words."""
    h = fields.harmonic(_sealed_ring((2.2, 2.1)), resolution=0.05)
    free, flat = np.asarray(h.grid.free), np.asarray(h.grid.flat)
    o, s = np.asarray(h.grid.origin), float(h.grid.spacing)
    ny, nx = free.shape
    X, Y = np.meshgrid(o[0] + s * np.arange(nx), o[1] + s * np.arange(ny))
    outside = np.hypot(X - 2.0, Y - 2.0) > 0.5
    np.testing.assert_array_equal(flat, free & outside)
    np.testing.assert_array_equal(np.asarray(h.grid.cut), free & outside)  # cut off, all
    assert h.n_flat == int((free & outside).sum()) > 5000
    w = _sealed_ring((0.5, 0.5))
    refusal = "resolution must be fine enough that the start's free grid node connects"
    for kind in fields.GRID_KINDS:
        with pytest.raises(ParameterError, match=f"{kind}.{refusal}"):
            fields.make_field(kind, w, resolution=0.05)
    worlds.save(w, tmp_path / "ring.json")
    assert (
        cli.main(
            [
                "plan",
                "--world-file",
                str(tmp_path / "ring.json"),
                "--field",
                "harmonic",
                "--grid-resolution",
                "0.05",
                "--out-dir",
                str(tmp_path / "out"),
            ]
        )
        == 2
    )
    assert f"harmonic.{refusal}" in capsys.readouterr().err


def test_starts_cut_off_from_the_goal_are_labelled_so_and_none_collides():
    """From every free cell of a random map, on both grid kinds: CUT_OFF exactly where the
    map's own components (4-neighbour cells: a corner is no passage for the robot) part the
    start from the goal, REACHED everywhere else. With the starts' cut-off marks removed,
    the filled potential presses those descents into a wall, by safeguarded steps shrinking
    to the coordinates' rounding: they stall there (LOCAL_MINIMUM), and none is a COLLISION
    (issue 42: 2 of 104 were, as float32 rounded the creeping robot onto the wall)."""
    import dataclasses

    g = worlds.random_map(16, 0.4, seed=2)
    w = g.world()
    labels, _ = g.components()
    ys, xs = np.nonzero(g.passable)
    starts = np.array([g.centre(x, y) for x, y in zip(xs, ys)])
    goal_cell = labels[g.height - 1 - int(w.goal[1]), int(w.goal[0])]
    apart = labels[ys, xs] != goal_cell
    assert apart.sum() == 104
    params = nav.DescentParams(step_size=0.02)
    config = nav.DescentConfig(method="normalised", max_steps=8000)
    Status = nav.Status
    for kind in fields.GRID_KINDS:
        f = fields.make_field(kind, w, resolution=0.1)
        status = np.asarray(nav.descend_batch(f, starts, params, config).status)
        np.testing.assert_array_equal(status == Status.CUT_OFF, apart)
        assert np.all(status[~apart] == Status.REACHED)
        # (a large batch is judged in chunks, the last one short: the same marks)
        chunked = descent_queue.cut_off(f, jnp.asarray(starts.T, f.world.bounds.dtype), chunk=64)
        np.testing.assert_array_equal(np.asarray(chunked), apart)
        if kind == "wavefront":
            blind = dataclasses.replace(f, grid=f.grid._replace(cut=jnp.zeros_like(f.grid.cut)))
            r = nav.descend_batch(blind, starts[apart], params, config)
            status = np.asarray(r.status)
            assert not np.any(status == Status.COLLISION) and np.all(
                np.asarray(r.min_clearance) > 0
            )
            assert np.mean(status == Status.LOCAL_MINIMUM) > 0.9
            final = np.asarray(r.final_position, np.float64)
            assert min(w.signed_distance(q) for q in final) > w.robot_radius


def test_the_grid_field_is_a_pytree_reused_by_descents_and_rebuilt_for_a_new_goal():
    wf = fields.wavefront("open", resolution=0.1)
    leaves = jax.tree_util.tree_leaves(wf)
    assert any(getattr(x, "shape", ()) == wf.grid.values.shape for x in leaves)
    moved = wf.with_goal((3.0, 3.0))
    assert moved.build_seconds > 0 and not np.allclose(
        np.asarray(moved.grid.values), np.asarray(wf.grid.values)
    )
    assert float(moved.potential([3.0, 3.0])) < 1e-6


# -- goals are checked as the world checks its own (issue 28, item 6) -----------------------
@pytest.mark.parametrize(
    "goal, why",
    [
        ([math.nan, 1.0], "finite point"),
        ([1.0, math.inf], "finite point"),
        ([1.0, 2.0, 3.0], "finite point"),
        ([5.7, 5.0], "free space"),  # inside the cup's wall
        ([20.0, 5.0], "free space|on the grid"),
    ],
)
def test_every_kind_refuses_a_goal_that_is_not_free(kinds, goal, why):
    """Before, ``with_goal([nan, 1])`` then ``descend`` was REACHED after 0 steps with U =
    NaN, and a goal inside an obstacle gave U = 0 everywhere near it."""
    for kind, f in kinds.items():
        with pytest.raises(ParameterError, match=why) as e:
            f.with_goal(goal)
        assert "goal" in str(e.value) and "\n" not in str(e.value), kind


def test_a_goal_outside_a_disk_workspace_is_refused_and_a_free_one_taken():
    f = fields.make_field("navigation", "sphere_world")
    with pytest.raises(ParameterError, match="not in free space"):
        f.with_goal([0.5, 0.5])  # inside the bounding box, outside the disk
    g = f.with_goal([7.0, 5.0])
    assert g.goal.tolist() == [7.0, 5.0]
    r = nav.descend(g, [5.0, 8.5])
    assert r.outcome == nav.Status.REACHED and np.isfinite(float(r.final_potential))
    assert np.hypot(*(np.asarray(r.final_position) - [7.0, 5.0])) < 0.05
