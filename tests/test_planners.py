"""Trajectory optimisation (CHOMP, the notes' formulation), OMPL's sampling baselines, and the
comparison of every planner."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from potnav import fields, pipeline, worlds
from potnav import navigation as nav
from potnav.navigation.planning import sampling
from potnav.navigation.planning import trajopt as chomp_mod
from potnav.worlds import ParameterError


def _clear_by_shapely(world, path, tol=1e-6):
    """The polyline keeps the robot's radius from every obstacle and inside the bounds."""
    line = shapely.LineString(np.asarray(path, float))
    for o in world.obstacles:
        shape = o.shape.to_shapely() if hasattr(o.shape, "to_shapely") else o.shape
        if line.distance(shape) < world.robot_radius - tol:
            return False
    xmin, ymin, xmax, ymax = world.bounds
    p = np.asarray(path)
    r = world.robot_radius
    return bool(
        np.all(p[:, 0] >= xmin + r - tol)
        and np.all(p[:, 0] <= xmax - r + tol)
        and np.all(p[:, 1] >= ymin + r - tol)
        and np.all(p[:, 1] <= ymax - r + tol)
    )


# -- CHOMP --------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def chomp_runs():
    """One compiled call: u_trap from the straight line through the cup (defaults), and a
    wavy path along the bottom, far from everything, with strong smoothness and a small step."""
    w = worlds.load("u_trap")
    line = nav.straight_line(w.start, w.goal, 48)
    t = np.linspace(0, 1, 50)
    wavy = np.column_stack([1 + 8 * t, 1.2 + 0.3 * np.sin(6 * np.pi * t) * np.sin(np.pi * t)])
    params = nav.ChompParams(eta=np.array([1.0, 4.0]), lam=np.array([1e-4, 1.0]))
    return w, nav.chomp(w, [line, wavy], params)


def test_chomp_on_u_trap_from_the_straight_line_ends_collision_free(chomp_runs):
    w, r = chomp_runs
    line = nav.straight_line(w.start, w.goal, 48)
    assert not _clear_by_shapely(w, line), "the straight line goes through the cup"
    assert int(r.status[0]) in (nav.OptStatus.CONVERGED, nav.OptStatus.NOT_CONVERGED)
    assert int(r.iterations[0]) <= nav.ChompConfig().iterations
    assert _clear_by_shapely(w, r.path[0])
    np.testing.assert_array_equal(r.path[0][[0, -1]], line[[0, -1]])  # the ends stay put
    assert r.min_clearance[0] > 0


def test_chomp_smoothness_decreases_monotonically_for_a_small_step(chomp_runs):
    _, r = chomp_runs
    k = int(r.iterations[1])
    s = r.smoothness_cost[1][: k + 1]
    assert k >= 5 and np.all(np.isfinite(s))
    assert np.all(np.diff(s) <= 1e-6 * s[0]), "the smoothness never rises"
    assert s[-1] < 0.05 * s[0]
    assert np.all(r.obstacle_cost[1][: k + 1] == 0), "the path stays beyond epsilon"
    assert np.all(np.isnan(r.cost[1][k + 1 :]))


def test_chomp_covariant_update_is_the_gradient_preconditioned_by_a_inverse():
    """In float64: the update is -(1/eta) A^-1 grad U, to a dense solve's precision."""
    import jax

    w = worlds.load("u_trap")
    config = nav.ChompConfig(n_waypoints=20, velocity_weight=0.5)
    rng = np.random.default_rng(3)
    full = nav.straight_line(w.start, w.goal, 20)
    full[1:-1] += rng.normal(0, 0.2, (20, 2))
    params = nav.ChompParams(eta=2.5, lam=0.01)
    a = chomp_mod.smoothness_metric(config)
    with jax.enable_x64(True):
        cw = fields.compile_world(w, dtype=np.float64)
        grad = np.asarray(chomp_mod.chomp_gradient(cw, full, params, config))
        _, inv, _ = chomp_mod.metric_factors(20, 0.5, 1.0)
        step = np.asarray(chomp_mod.chomp_step(cw, full, params, config, inv))
        got = float(chomp_mod.smoothness_terms(jax.numpy.asarray(full), config)[0])
    assert grad.dtype == np.float64 and np.abs(grad).max() > 0
    dense = -np.linalg.solve(a, grad) / 2.5
    np.testing.assert_allclose(step, dense, rtol=1e-9, atol=1e-12 * np.abs(dense).max())
    # A is the finite-difference metric: ½ξᵀAξ + ξᵀb + c is the smoothness of the path.
    dt = 1 / 21
    d1, d2 = np.diff(full, axis=0), np.diff(full, n=2, axis=0)
    want = 0.5 * (0.5 * np.sum(d1**2) / dt + np.sum(d2**2) / dt**3)
    assert got == pytest.approx(want, rel=1e-10)
    np.testing.assert_allclose(a, a.T)
    assert np.all(np.linalg.eigvalsh(a) > 0)


def test_chomp_obstacle_cost_is_the_papers():
    eps = 0.3
    d = np.array([-0.5, -1e-9, 0.0, 0.1, 0.3, 0.31, 2.0])
    want = np.where(d < 0, -d + eps / 2, np.where(d <= eps, (d - eps) ** 2 / (2 * eps), 0.0))
    np.testing.assert_allclose(
        np.asarray(chomp_mod.obstacle_cost(d, eps)), want, rtol=1e-6, atol=1e-7
    )


def test_resample_keeps_the_ends_and_spaces_the_points_equally():
    p = np.array([[0.0, 0.0], [1.0, 0.0], [7.0, 0.0]])
    r = nav.resample(p, 5)
    assert r.shape == (7, 2)
    np.testing.assert_array_equal(r[[0, -1]], p[[0, -1]])
    np.testing.assert_allclose(np.diff(r[:, 0]), 7 / 6, rtol=1e-12)
    bent = nav.resample([[0.0, 0.0], [3.0, 0.0], [3.0, 4.0]], 6)  # arc length 7, corner kept
    np.testing.assert_allclose(bent[3], [3.0, 0.0], atol=1e-12)


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: nav.ChompConfig(n_waypoints=0), "n_waypoints"),
        (lambda: nav.ChompConfig(velocity_weight=0, acceleration_weight=0), "both 0"),
        (
            lambda: nav.chomp("u_trap", nav.straight_line((5.7, 5.0), (8.5, 5.0), 8)),
            "start .* in collision",
        ),
        (
            lambda: nav.chomp(
                "u_trap", nav.straight_line((1.5, 5.0), (8.5, 5.0), 8), nav.ChompParams(eta=-1.0)
            ),
            "eta",
        ),
        (lambda: nav.resample([[0.0, 0.0]], 4), r"M >= 2"),
        (
            lambda: nav.notes_optimise("u_trap", [[1.5, 5.0], [8.5, 5.0]], n_waypoints=0),
            "n_waypoints",
        ),
        (lambda: nav.notes_optimise("u_trap", [[5.7, 5.0], [8.5, 5.0]]), "start .* in collision"),
        (lambda: sampling.plan("u_trap", planner="rrt", time_budget=0.0), "time_budget"),
        (lambda: sampling.plan("u_trap", planner="rrt", time_budget=-1.0), "time_budget"),
        (lambda: sampling.plan("u_trap", (5.7, 5.0), (8.5, 5.0)), "start .* in collision"),
        (lambda: sampling.plan("u_trap", planner="est"), "planner"),
        (lambda: pipeline.compare_planners("u_trap", time_budget=0), "time_budget"),
        (lambda: pipeline.compare_planners("u_trap", planners=()), "at least one"),
    ],
)
def test_bad_input_gets_a_one_line_error(call, match):
    with pytest.raises(ParameterError, match=match) as e:
        call()
    assert "\n" not in str(e.value)


# -- the notes' formulation ---------------------------------------------------------------------
def test_notes_optimisation_satisfies_its_constraints_on_cluttered_from_16_pairs():
    w = worlds.load("cluttered")
    pts = worlds.sample_free(w, 32, np.random.default_rng(0), margin=0.05)
    tol, delta = 1e-4, 0.05
    for i in range(16):
        s, g = pts[2 * i], pts[2 * i + 1]
        wf = fields.wavefront(w.replace(start=tuple(s), goal=tuple(g)), 0.05)
        d = nav.descend(
            wf,
            s,
            nav.DescentParams(step_size=0.05),
            nav.DescentConfig(method="normalised", max_steps=2000),
        )
        assert d.outcome == nav.Status.REACHED
        init = np.vstack([np.asarray(d.path)[: int(d.n_steps) + 1], g])
        r = nav.notes_optimise(w, init, delta=delta, tol=tol)
        assert r.violation < tol, (i, r.message)
        assert r.outcome == nav.OptStatus.CONVERGED, (i, r.message)
        np.testing.assert_array_equal(r.path[[0, -1]], init[[0, -1]])
        assert _clear_by_shapely(w, r.path)
        # Clearance >= delta on every segment, by shapely too (the robot's radius + delta).
        line = shapely.LineString(r.path)
        assert min(line.distance(o.shape) for o in w.obstacles) >= w.robot_radius + delta - tol
        # Never shorter than the exact shortest path at the clearance it keeps, and shorter
        # than the descent's path it started from when that path kept the clearance too
        # (the wavefront's margin is half a spacing, 2.5 cm, below delta).
        exact = worlds.shortest_path(
            w.replace(start=tuple(s), goal=tuple(g), robot_radius=w.robot_radius + delta - tol)
        )
        assert r.path_length >= exact.lower - 1e-6  # (the descent's ends are float32)
        init_clear = min(shapely.LineString(init).distance(o.shape) for o in w.obstacles)
        if init_clear >= w.robot_radius + delta:
            assert r.path_length <= np.sum(np.linalg.norm(np.diff(init, axis=0), axis=1)) + 1e-9


# -- OMPL ---------------------------------------------------------------------------------------
def _passage_worlds(slow_too):
    quick = ["u_trap", "bugtrap", "maze"]
    return [pytest.param(n, marks=() if n in quick else pytest.mark.slow) for n in worlds.names()]


@pytest.mark.parametrize("name", _passage_worlds(True))
def test_ompl_planners_return_collision_free_paths_on_every_builtin_world(name):
    w = worlds.load(name)
    solved = {}
    for p in sampling.PLANNERS:
        # The tree planners by iterations (the same work on any machine; the time budget a
        # hang guard), PRM by time (it grows on a thread of its own).
        budget = dict(time_budget=1.0) if p == "prm" else dict(time_budget=120.0, iterations=2000)
        r = sampling.plan(w, planner=p, seed=1, **budget)
        solved[p] = r.solved
        if r.solved:
            assert r.path.shape[1] == 2 and len(r.path) >= 2
            np.testing.assert_allclose(r.path[0], w.start)
            assert np.linalg.norm(r.path[-1] - np.asarray(w.goal)) <= 0.05 + 1e-9
            assert _clear_by_shapely(w, r.path), p
            assert r.min_clearance > 0
        else:
            assert r.path is None and np.isnan(r.path_length)
    # PRM's 1 s may not find the narrow channels on a loaded machine; a failure is reported
    # as one (above). The tree planners' iterations do the same work on any machine, and
    # RRT-Connect's 2000 find every passage.
    assert solved["rrt_connect"], solved


def test_ompl_reports_failure_not_a_path_when_the_goal_is_walled_off():
    wall = worlds.Obstacle("wall", shapely.Polygon([(5, 0), (5.3, 0), (5.3, 10), (5, 10)]))
    w = worlds.validate(
        worlds.load("open").replace(
            name="walled", obstacles=(wall,), start=(2.0, 5.0), goal=(8.0, 5.0)
        )
    )
    for p in sampling.PLANNERS:
        r = sampling.plan(w, planner=p, time_budget=0.2, seed=0)
        assert not r.solved and r.path is None, p
        assert "Exact" not in r.status


@pytest.mark.parametrize("planner", ["rrt_connect", "rrt_star"])
def test_ompl_tree_planners_repeat_a_seeded_plan_under_an_iteration_budget(planner):
    """An iteration budget (and a time budget that never binds: a hang guard) makes the work
    the machine's speed cannot change: RRT*, which spends its whole budget, repeats too."""
    a, b = (
        sampling.plan("cluttered", planner=planner, time_budget=120.0, iterations=400, seed=7)
        for _ in range(2)
    )
    assert a.solved and np.array_equal(a.path, b.path)


def test_prm_takes_no_iteration_budget():
    with pytest.raises(ParameterError, match="prm takes no iteration budget"):
        sampling.plan("cluttered", planner="prm", iterations=100)


# -- the comparison -----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def compared():
    # A budget that never binds (a JAX planner slower than it counts no success): these
    # tests check the columns, not the machine's speed.
    kw = dict(
        planners=("descent", "chomp_line", "rrt_connect"),
        pairs=3,
        seed=2,
        time_budget=60.0,
    )
    return pipeline.compare_planners("u_trap", **kw), pipeline.compare_planners("u_trap", **kw)


def test_compare_rows_repeat_bit_for_bit_for_the_jax_planners(compared):
    a, b = compared
    np.testing.assert_array_equal(a["starts"], b["starts"])
    for ra, rb in zip(a["planners"], b["planners"]):
        if ra["planner"] in pipeline.JAX_PLANNERS:
            for c in ("success_rate", "path_ratio", "min_clearance", "smoothness", "succeeded"):
                assert ra[c] == rb[c] or (np.isnan(ra[c]) and np.isnan(rb[c])), (ra["planner"], c)


def test_compare_columns_by_hand_for_descent(compared):
    s, _ = compared
    row = next(r for r in s["planners"] if r["planner"] == "descent")
    w = worlds.load("u_trap")
    starts = s["starts"]
    r = nav.descend_batch(
        fields.make_field("khatib", w),
        starts,
        nav.DescentParams(),
        nav.DescentConfig(max_steps=20000),
    )
    ok = np.asarray(r.status) == nav.Status.REACHED
    assert row["succeeded"] == ok.tolist()
    assert row["success_rate"] == pytest.approx(ok.mean())
    lengths, clear = [], []
    for i in np.flatnonzero(ok):
        # The path ends with the step from within the goal's tolerance to the goal.
        line = shapely.LineString(
            np.vstack([np.asarray(r.path[i])[: int(r.n_steps[i]) + 1], w.goal])
        )
        lengths.append(line.length)
        walls = min(line.distance(shapely.box(*w.bounds).exterior), np.inf)
        clear.append(min([line.distance(o.shape) for o in w.obstacles] + [walls]) - w.robot_radius)
    shortest = [worlds.shortest_path(w, q).length for q in starts[ok]]
    assert row["path_ratio"] == pytest.approx(np.mean(np.array(lengths) / shortest), rel=1e-5)
    assert row["path_ratio"] >= 1 - 1e-3  # over the exact any-angle length: never below it
    assert row["min_clearance"] == pytest.approx(min(clear), abs=1e-5)
    assert row["plan_seconds"] > 0 and row["smoothness"] > 0


def test_compare_worlds_summarises_every_world_in_one_table(tmp_path):
    s = pipeline.compare_worlds(
        ["open", "bugtrap"], planners=("rrt_connect",), pairs=1, out_dir=tmp_path
    )
    assert s["worlds"] == ["open", "bugtrap"]
    row = s["planners"][0]
    per = [pw["planners"][0]["success_rate"] for pw in s["per_world"]]
    assert row["success_rate"] == pytest.approx(np.mean(per))
    assert (tmp_path / "planners_all.csv").read_text().splitlines()[0].startswith("planner,")


def test_bugtrap_traps_descent_and_its_exit_is_the_narrow_channel():
    w = worlds.load("bugtrap")
    r = nav.descend(fields.Field(w), w.start)
    assert r.outcome == nav.Status.LOCAL_MINIMUM
    trap = w.obstacles[0].shape
    assert trap.convex_hull.contains(shapely.Point(r.final_position))
    # One way out, and a narrow one: the robot's free space is connected, but a robot
    # 0.26 m in radius (the channel is 0.5 m wide) is shut inside.
    for radius, pieces in ((w.robot_radius, 1), (0.26, 2)):
        free = shapely.box(*w.bounds).buffer(-radius).difference(trap.buffer(radius))
        n = len(free.geoms) if hasattr(free, "geoms") else 1
        assert n == pieces, (radius, n)
