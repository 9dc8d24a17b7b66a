"""Regressions of issues 10 and 28: wrong answers, hangs and escapes found by trying to break
potnav.

Each test drives a user-facing entry point (the CLI in-process or in a subprocess, or a
library call) and checks the exit code or exception type, that the message is one line
naming the problem, and that nothing was written where nothing should be.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import shapely

from potnav import arms, cli, envs, fields, worlds
from potnav import navigation as nav
from potnav.envs.simulation import PointRobot, convex_pieces
from potnav.navigation.planning import descent_queue

#: Seconds after which one call counts as hung (SIGALRM ends the test with a traceback): a
#: hang guard, never a time budget.
HANG_GUARD = 120


def _fails(capsys, argv, *words):
    """``potnav argv`` exits 2 with one line on stderr containing ``words``."""
    code = cli.main(argv)
    err = capsys.readouterr().err
    assert code == 2, (argv, code, err)
    assert err.count("\n") == 1 and "Traceback" not in err and "internal error" not in err, err
    for w in words:
        assert w in err, (w, err)
    return err


def _files(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*") if p.is_file()}


# -- 1. every command writes into --out-dir, by default out/ ---------------------------------
def test_commands_write_into_out_by_default_and_demo_into_figures(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert cli.main(["plan", "open", "--quiet"]) == 0
    assert {p.split(os.sep)[0] for p in _files(tmp_path)} == {"out"}
    assert not (tmp_path / "figures").exists()
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    defaults = {name: p.get_default("out_dir") for name, p in sub.choices.items()}
    assert defaults.pop("cache") is None  # (it writes no files)
    assert defaults.pop("demo") == "figures" and set(defaults.values()) == {"out"}


# -- 2. min_clearance is the exact clearance of the path, segments included ------------------
def _path_clearance(world: worlds.World, path: np.ndarray) -> float:
    """Exact (shapely, float64) least clearance of the polyline: obstacles by segment
    distance, the walls at the points (the box is convex)."""
    segs = [
        shapely.LineString([a, b]) if np.any(a != b) else shapely.Point(a)
        for a, b in zip(path[:-1], path[1:])
    ] or [shapely.Point(path[0])]
    xmin, ymin, xmax, ymax = world.bounds
    best = float(
        np.min([path[:, 0] - xmin, xmax - path[:, 0], path[:, 1] - ymin, ymax - path[:, 1]])
    )
    for o in world.obstacles:
        if o.is_circle:
            d = shapely.distance(shapely.Point(o.shape.center), segs) - o.shape.radius
        else:
            d = shapely.distance(o.shape, segs)
        best = min(best, float(np.min(d)))
    return best - world.robot_radius


def test_min_clearance_of_a_long_step_past_a_pin_is_the_segments():
    # Steps of 1 m along y = 5 (the pin barely repels) pass 0.2 m from a 1 cm pin at
    # x = 4.5, between two points 0.54 m from it.
    pin = worlds.from_dict(
        {
            "name": "pin",
            "bounds": [0, 0, 10, 10],
            "robot_radius": 0.1,
            "start": [1.0, 5.0],
            "goal": [9.0, 5.0],
            "obstacles": [{"id": "pin", "circle": {"center": [4.5, 5.2], "radius": 0.01}}],
        }
    )
    field = fields.Field(pin, fields.FieldParams(eta=1e-6))
    r = nav.descend(
        field,
        pin.start,
        nav.DescentParams(step_size=1.0),
        nav.DescentConfig(method="normalised", safeguard=False, max_steps=50),
    )
    path = np.asarray(r.path, float)[: int(r.n_steps) + 1]
    exact = _path_clearance(pin, path)
    point_only = float(np.min(np.asarray(field.clearance(path))))
    assert r.outcome == nav.Status.REACHED and exact == pytest.approx(0.09, abs=1e-4)
    assert point_only - exact > 0.3  # the case: the points stay far, a segment passes close
    assert float(r.min_clearance) == pytest.approx(exact, abs=2e-5)


@pytest.mark.parametrize(
    "name, method, step", [("u_trap", "fixed", 0.05), ("cluttered", "normalised", 0.2)]
)
def test_min_clearance_is_exact_on_random_descents(name, method, step):
    w = worlds.load(name)
    field = fields.Field(w)
    rng = np.random.default_rng(3)
    q = worlds.sample_free(w, 24, rng, margin=0.1)
    r = nav.descend_batch(
        field, q, nav.DescentParams(step_size=step), nav.DescentConfig(method=method, max_steps=300)
    )
    for i in range(len(q)):
        path = np.asarray(r.path[i], float)[: int(r.n_steps[i]) + 1]
        assert float(r.min_clearance[i]) == pytest.approx(_path_clearance(w, path), abs=5e-5), i


# -- 3. a goal near a corner: a smooth field, and its minimum labelled as what it is --------
CORNER = worlds.World(
    name="corner",
    bounds=(0.0, 0.0, 10.0, 10.0),
    start=(1.0, 1.0),
    goal=(9.0, 9.0),
    robot_radius=0.1,
)


def test_walls_repel_each_on_its_own_so_the_field_is_smooth_at_a_corner():
    field = fields.Field(CORNER)

    # Across the corner's diagonal the gradient is continuous: its change over a distance
    # 2e shrinks with e (with one wall term it jumped by 13, the repulsion's slope, x sqrt 2).
    def jump(e):
        a, b = np.asarray(field.gradient([[9.5 + e, 9.5 - e], [9.5 - e, 9.5 + e]]))
        assert np.allclose(a, b[::-1], rtol=1e-6)  # mirror images
        return np.linalg.norm(a - b)

    assert jump(1e-4) < 0.05 and jump(1e-4) < 0.2 * jump(1e-3)
    # Each wall is one Khatib term: at (9.5, 9.5) both walls are 0.4 m from the robot.
    p = field.params
    k = 0.5 * p.eta * (1 / 0.4 - 1 / p.rho0) ** 2
    rep = float(np.asarray(field.repulsive([[9.5, 9.5]]))[0])
    assert rep == pytest.approx(2 * k, rel=1e-5)


@pytest.mark.slow  # make test's budget: the longest, covered in part by cheaper tests
def test_descents_to_a_goal_near_a_corner_settle_and_the_atlas_names_the_minimum():
    field = fields.Field(CORNER)
    atlas = nav.find_minima(field, resolution=15)  # 225 descents from a grid of starts
    status = atlas.status[atlas.free]
    assert not np.any(status == nav.Status.OSCILLATION)
    assert np.all((status == nav.Status.LOCAL_MINIMUM) | (status == nav.Status.REACHED))
    assert np.mean((atlas.labels < 0)[atlas.free]) < 0.02
    (minimum,) = atlas.of_kind("local_minimum")
    # The walls push the minimum 0.076 m off the goal, beyond the goal tolerance (0.05 m).
    off = np.linalg.norm(minimum.position - np.asarray(CORNER.goal))
    assert 0.05 < off < 0.1 and minimum.basin_fraction > 0.9
    assert np.all(minimum.eigenvalues > 0)


def test_an_obstacle_named_wall_is_one_obstacle_to_the_env():
    w = worlds.from_dict(
        {
            "name": "l",
            "bounds": [0, 0, 10, 10],
            "robot_radius": 0.1,
            "start": [1, 1],
            "goal": [9, 9],
            "obstacles": [
                {"id": "wall", "polygon": [[4, 4], [6, 4], [6, 5], [5, 5], [5, 6], [4, 6]]}
            ],
        }
    )
    env = envs.PotentialNavEnv(w)
    env.reset(seed=0)
    q = [5.4, 5.4]  # near both pieces of the L
    np.testing.assert_allclose(
        env.field_gradient(q), np.asarray(fields.Field(w).gradient([q]))[0], rtol=1e-4, atol=1e-4
    )


def test_memory_budget_from_the_environment_is_checked(monkeypatch):
    monkeypatch.setenv("POTNAV_MEMORY_BUDGET", "inf")
    with pytest.raises(ValueError, match="POTNAV_MEMORY_BUDGET must be a number of bytes"):
        fields.memory_budget()


def test_a_geojson_file_whose_stem_is_no_name_gets_a_default(tmp_path):
    data = {
        "type": "FeatureCollection",
        "bbox": [0, 0, 10, 10],
        "features": [
            {
                "type": "Feature",
                "properties": {"role": r},
                "geometry": {"type": "Point", "coordinates": c},
            }
            for r, c in (("start", [1, 1]), ("goal", [9, 9]))
        ],
    }
    path = tmp_path / ("x" * 120 + ".geojson")
    path.write_text(json.dumps(data))
    assert worlds.load(path).name == "world"


def test_the_env_gradient_sees_each_wall_as_fields_does():
    env = envs.PotentialNavEnv(CORNER)
    env.reset(seed=0)
    field = fields.Field(CORNER)
    for q in ([9.5, 9.5], [9.7, 9.2], [0.4, 0.6], [9.6, 0.5], [5.0, 9.8]):
        np.testing.assert_allclose(
            env.field_gradient(q), np.asarray(field.gradient([q]))[0], rtol=1e-4, atol=1e-4
        )


# -- 4. motion that float32 cannot represent is not counted --------------------------------
def test_a_world_too_large_for_float32_is_refused_with_the_reason():
    w = worlds.World(
        name="huge",
        bounds=(-1e6, -1e6, 1e6, 1e6),
        start=(0.0, 0.0),
        goal=(5.0, 5.0),
        robot_radius=0.1,
    )
    with pytest.raises(
        ValueError, match=r"1e\+06 m, where float32 numbers are 0\.0625 m apart.*float64"
    ):
        nav.descend(fields.Field(w), w.start, nav.DescentParams(step_size=0.01))


def test_steps_lost_to_rounding_are_a_stall_not_motion():
    # Near x = 500 m float32 numbers are 6.1e-5 m apart (accepted); a step of ~1e-8 m is lost.
    w = worlds.World(
        name="far",
        bounds=(500.0, 500.0, 510.0, 510.0),
        start=(501.0, 501.0),
        goal=(509.0, 509.0),
        robot_radius=0.1,
    )
    r = nav.descend(fields.Field(w), w.start, nav.DescentParams(step_size=1e-9))
    path = np.asarray(r.path)[: int(r.n_steps) + 1]
    assert r.outcome == nav.Status.LOCAL_MINIMUM
    assert float(r.path_length) == 0.0 and len(np.unique(path, axis=0)) == 1


@pytest.mark.parametrize(
    "make, words",
    [
        (
            lambda: nav.DescentParams(step_size=1e-300).validate(np.float32),
            "DescentParams.step_size must be computable in float32",
        ),
        (
            lambda: fields.FieldParams(zeta=1e300).validate(np.float32),
            "FieldParams.zeta must be computable in float32",
        ),
        (
            lambda: nav.descend(fields.Field("open"), [1, 1], nav.DescentParams(step_size=1e-300)),
            "float32",
        ),
    ],
)
def test_numbers_float32_cannot_hold_are_refused(make, words):
    with pytest.raises(ValueError, match=words.replace("+", r"\+")):
        make()


# -- 5. world files that are not regular files, or too large --------------------------------
def test_fifo_device_and_oversized_files_are_refused_at_once(tmp_path):
    fifo = tmp_path / "w.json"
    os.mkfifo(fifo)
    big = tmp_path / "big.json"
    with open(big, "wb") as f:
        f.truncate(worlds.MAX_FILE_BYTES + 1)  # sparse: no disk is spent
    code = (
        "import sys\nfrom potnav import worlds\n"
        "for p in sys.argv[1:]:\n"
        "    try: worlds.load(p)\n"
        "    except worlds.WorldError as e: print(e)\n"
    )
    p = subprocess.run(
        [sys.executable, "-c", code, str(fifo), "/dev/zero", str(big), str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    lines = p.stdout.splitlines()
    assert p.returncode == 0 and len(lines) == 4, (p.stdout, p.stderr)
    assert "a FIFO, not a regular file" in lines[0] and "a device" in lines[1]
    assert "larger than 64 MiB" in lines[2] and "a folder" in lines[3]
    p = subprocess.run(
        [sys.executable, "-m", "potnav.cli", "field", str(fifo), "--out-dir", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "FIFO" in p.stderr
    assert not (tmp_path / "o").exists()


# -- 6. the convex decomposition is near-linear ----------------------------------------------
def _star(n, seed=0):
    rng = np.random.default_rng(seed)
    a = np.sort(rng.uniform(0, 2 * np.pi, n))
    r = 3 + 1.5 * rng.uniform(0, 1, n)
    return shapely.Polygon(np.c_[5 + r * np.cos(a), 5 + r * np.sin(a)])


def _is_convex_ccw(vertices):
    v = np.asarray(vertices)
    e = np.roll(v, -1, axis=0) - v
    cross = e[:, 0] * np.roll(e, -1, axis=0)[:, 1] - e[:, 1] * np.roll(e, -1, axis=0)[:, 0]
    return np.all(cross >= -1e-12)


def test_a_5000_vertex_star_splits_into_convex_pieces_that_tile_it():
    star = _star(5000)
    assert star.is_valid
    signal.alarm(HANG_GUARD)  # a hang guard: cubic before, 800 vertices took over a minute
    try:
        pieces = convex_pieces(star)
    finally:
        signal.alarm(0)
    polys = [shapely.Polygon(p) for p in pieces]
    assert all(_is_convex_ccw(p) for p in pieces)
    assert sum(p.area for p in polys) == pytest.approx(star.area, rel=1e-12)
    assert shapely.union_all(polys).symmetric_difference(star).area < 1e-9 * star.area
    assert len(pieces) <= 5000 - 2  # no more pieces than a triangulation has


def test_a_robot_is_built_in_a_2000_vertex_star_world():
    star = _star(2000, seed=1)
    w = worlds.World(
        name="star",
        bounds=(0.0, 0.0, 10.0, 10.0),
        start=(0.3, 0.3),
        goal=(9.7, 9.7),
        robot_radius=0.1,
        obstacles=(worlds.Obstacle("star", star),),
    )
    robot = PointRobot(worlds.validate(w))
    assert robot.clearance() == pytest.approx(
        worlds.validate(w).signed_distance(w.start) - 0.1, abs=1e-9
    )


# -- 7. memory follows the steps taken; what cannot fit is refused by name ------------------
def test_a_huge_max_steps_records_only_the_steps_taken(tmp_path, capsys):
    r = nav.descend(fields.Field("open"), [1.5, 8.5], config=nav.DescentConfig(max_steps=10**9))
    assert r.outcome == nav.Status.REACHED and r.path.shape[0] <= descent_queue.PATH_FIRST_ROWS
    assert (
        cli.main(
            ["plan", "open", "--max-steps", "1000000000", "--out-dir", str(tmp_path), "--quiet"]
        )
        == 0
    )
    rows = (tmp_path / "path.csv").read_text().splitlines()
    assert len(rows) == 1 + 1 + json.loads((tmp_path / "plan.json").read_text())["n_steps"]


@pytest.mark.slow  # make test's budget: the longest, covered in part by cheaper tests
def test_paths_longer_than_the_first_try_are_run_again_complete(monkeypatch):
    field = fields.Field("open")
    q = np.array([[1.5, 1.5], [2.0, 8.0], [8.0, 8.0]])
    slow, cfg = nav.DescentParams(step_size=0.002), nav.DescentConfig(max_steps=6000)
    full = nav.descend_batch(field, q, slow, cfg)
    monkeypatch.setattr(descent_queue, "PATH_FIRST_ROWS", 8)  # the first try: 1024 rows
    again = nav.descend_batch(field, q, slow, cfg)
    n = int(np.max(full.n_steps))
    assert 1024 < n < again.path.shape[1] == 1 << n.bit_length() < 6001
    np.testing.assert_array_equal(
        np.asarray(again.path)[:, : n + 1], np.asarray(full.path)[:, : n + 1]
    )
    np.testing.assert_array_equal(np.asarray(again.status), np.asarray(full.status))


def test_what_does_not_fit_in_memory_is_refused_naming_the_input(monkeypatch, tmp_path, capsys):
    monkeypatch.setenv("POTNAV_MEMORY_BUDGET", str(50 << 20))
    with pytest.raises(
        ValueError, match=r"descend: the kept paths of 4096 descent\(s\).*max_steps = 100000"
    ):
        nav.descend_batch(
            fields.Field("open"),
            np.full((4096, 2), 5.0),
            config=nav.DescentConfig(max_steps=100_000),
        )
    with pytest.raises(ValueError, match=r"sweep: 1000 step sizes x 1000 influence distances"):
        nav.sweep(
            fields.Field("open"),
            [[1.0, 1.0]],
            np.linspace(0.01, 0.1, 1000),
            np.linspace(0.1, 1, 1000),
        )
    with pytest.raises(
        ValueError, match=r"potential_grid: a grid of 2000 x 2000 points \(resolution = 2000\)"
    ):
        fields.potential_grid("open", resolution=2000)
    with pytest.raises(ValueError, match=r"find_minima: a grid of 1001 x 1001"):
        nav.find_minima(fields.Field("open"), resolution=1001)
    _fails(
        capsys,
        ["field", "open", "--resolution", "2000", "--out-dir", str(tmp_path / "o")],
        "resolution = 2000",
        "one call may use",
    )
    assert not (tmp_path / "o").exists()


# -- 8. bad input of every kind: one line, exit 2 / ValueError, nothing half-written ---------
_BASE = {"name": "w", "bounds": [0, 0, 10, 10], "start": [1, 1], "goal": [9, 9]}
BAD_FILES = [
    (
        "huge_int.json",
        json.dumps(_BASE).replace('"goal"', '"robot_radius": 1%s, "goal"' % ("0" * 400)),
        "integer of 401 digits",
    ),
    (
        "long_int.json",
        json.dumps(_BASE).replace('"goal"', '"robot_radius": %s, "goal"' % ("7" * 5000)),
        "integer of 5000 digits",
    ),
    ("nested.json", "[" * 100_000 + "]" * 100_000, "nested too deeply"),
    (
        "props.geojson",
        json.dumps(
            {
                "type": "FeatureCollection",
                "bbox": [0, 0, 10, 10],
                "features": [
                    {
                        "type": "Feature",
                        "properties": [["radius", 1]],
                        "geometry": {"type": "Point", "coordinates": [5, 5]},
                    }
                ],
            }
        ),
        "'properties' must be an object",
    ),
    (
        "dup.json",
        '{"name": "a", "name": "b", "bounds": [0, 0, 10, 10], "start": [1, 1], "goal": [9, 9]}',
        "duplicate key 'name'",
    ),
    ("big_coord.json", json.dumps(dict(_BASE, robot_radius=10**300)), "out of range"),
]


@pytest.mark.parametrize("fname, text, words", BAD_FILES, ids=[b[0] for b in BAD_FILES])
def test_bad_world_files_raise_one_line_world_errors(fname, text, words, tmp_path, capsys):
    path = tmp_path / fname
    path.write_text(text)
    with pytest.raises(worlds.WorldError) as e:
        worlds.load(path)
    assert words in str(e.value) and "\n" not in str(e.value) and str(path) in str(e.value)
    _fails(capsys, ["field", str(path), "--out-dir", str(tmp_path / "o")], words)
    assert not (tmp_path / "o").exists()


BAD_OPTIONS = [
    (["plan", "open", "--seed", str(2**64)], "--seed must be an integer from 0 to 4294967295"),
    (["sweep", "open", "--starts", str(10**12)], "--starts must be an integer from 1 to 100000"),
    (["sweep", "open", "--step-size", "0.01:0.1:100000000"], "N must be at most 1000"),
    (
        ["field", "open", "--resolution", str(10**6)],
        "--resolution must be an integer from 2 to 2000",
    ),
    (["plan", "open", "--sample-dt", "1e-300"], "--sample-dt must be from 1e-06 to 1e+06"),
    (["plan", "open", "--sample-dt", "1e-6"], "rows of trajectory.csv"),
    (["plan", "open", "--v-max", "1e-300"], "--v-max must be from 1e-06"),
    (["plan", "open", "--profile", "scurve", "--j-max", "1e-300"], "--j-max must be from 1e-06"),
    (
        ["plan", "open", "--v-max", "1e300", "--a-max", "1e300"],
        "--v-max must be from 1e-06 to 1e+06",
    ),
    (["plan", "open", "--step-size", "1e300"], "--step-size must be from 1e-09 to 1e+06"),
    (["plan", "open", "--step-size", "1e-300"], "--step-size must be from 1e-09"),
    (["plan", "open", "--max-steps", str(2**40)], "--max-steps must be an integer from 1 to"),
    (["plan", "open", "--escapes", "64"], "--escapes must be an integer from 0 to 20"),
    (["plan", "open", "--start", "1e300,1"], "--start must be finite"),
    # Issue 28: 69.7 M control ticks (hours, or a MemoryError), refused naming the limits.
    (["run", "open", "--max-steps", "200", "--v-max", "1e-5", "--a-max", "1e-5"], "control ticks"),
    (["train", "open", "--envs", "1000000", "--steps", "64"], "ppo.train: the rollout"),
    (["sweep", "open", "--checkpoint", ""], "--checkpoint must name a folder"),
]


@pytest.mark.parametrize("argv, words", BAD_OPTIONS)
def test_bad_options_exit_2_with_one_line_and_write_nothing(argv, words, tmp_path, capsys):
    _fails(capsys, argv + ["--out-dir", str(tmp_path / "o")], words)
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    "call, words",
    [
        (
            lambda: nav.cubic(0.0, 1.0, 1e300),
            "cubic.duration must be positive and finite, from 1e-06 to 1e+06, got 1e+300",
        ),
        (
            lambda: nav.cubic(0.0, 1.0, 1e-300),
            "cubic.duration must be positive and finite, from 1e-06 to 1e+06, got 1e-300",
        ),
        (
            lambda: nav.quintic(0.0, 1.0, 1e-300),
            "quintic.duration must be positive and finite, from",
        ),
        (
            lambda: nav.trapezoidal(0.0, 1.0, 1e-300),
            "trapezoidal.duration must be positive and finite, from",
        ),
        (
            lambda: nav.trapezoidal(0.0, 1.0, v_max=1e-300, a_max=1.0),
            "trapezoidal.v_max must be positive and finite, from",
        ),
        (
            lambda: nav.scurve(0.0, 1.0, v_max=1.0, a_max=1.0, j_max=1e-300),
            "scurve.j_max must be positive and finite, from",
        ),
        (lambda: nav.cubic(0.0, 1e300, 1.0), "cubic.qf must be of magnitude at most 1e+09"),
        (
            lambda: nav.time_parameterise([[0.0, 0.0], [1.0, 0.0]], v_max=1e-300, a_max=1.0),
            "time_parameterise.v_max must be positive and finite, from",
        ),
        (
            lambda: nav.time_parameterise(
                [[0.0, 0.0], [1e6, 0.0]], v_max=1e-6, a_max=1e-6, profile="quintic"
            ),
            "would take",
        ),
        (
            lambda: envs.PotentialNavEnv("random:-5"),
            "random_world.seed must be an integer >= 0, got -5",
        ),
        (
            lambda: nav.sweep(fields.Field("open"), [[1.0, 1.0]], [1e-50], [1.0]),
            "sweep.step_sizes must be computable in float32",
        ),
        (
            lambda: nav.DescentConfig(escapes=2**40),
            "DescentConfig.escapes must be an integer from 0 to 2147483646",
        ),
        (lambda: nav.DescentConfig(escapes=10**9), "the last random walk"),
        (lambda: nav.DescentConfig(escapes=25), "the last random walk"),
        (
            lambda: nav.time_parameterise(np.full((1000, 2), np.nan), v_max=1.0, a_max=1.0),
            "time_parameterise.path must be finite, got 2000 non-finite value(s), the first at index (0, 0)",
        ),
        # Issue 28: sizes that would take hours or tens of GB, refused before anything is built.
        (
            lambda: nav.chomp(
                "open", [[1.5, 1.5], [8.5, 8.5]], config=nav.ChompConfig(n_waypoints=100_000)
            ),
            "smoothness metric",
        ),
        (
            lambda: envs.execute_arm(
                "open",
                arms.planar_2r(1.0, base=(5.0, 5.0)),
                arms.joint_trajectory([0.0, 0.3], [1.0, 1.2], profile="quintic", duration=1e6),
            ),
            "control ticks",
        ),
        (
            lambda: envs.make_twin("open", max_episode_steps=2**31),
            "max_episode_steps must be an integer from 1 to 2147483647",
        ),
        (
            lambda: envs.PotentialNavEnv("open", max_episode_steps=10**12),
            "max_episode_steps must be an integer from 1 to 1000000",
        ),
    ],
)
def test_library_calls_refuse_out_of_range_numbers_by_name(call, words):
    with pytest.raises(ValueError) as e:
        call()
    assert words in str(e.value) and "\n" not in str(e.value), str(e.value)


def test_a_path_shorter_than_timing_resolves_holds_still():
    tr = nav.time_parameterise([[0.0, 0.0], [1e-300, 0.0]], v_max=1.0, a_max=1.0)
    assert tr.duration == 0.0 and np.asarray(tr.info["path"]).tolist() == [[0.0, 0.0]]
    tr = nav.time_parameterise(
        [[0.0, 0.0], [1e-12, 0.0], [1.0, 0.0]], v_max=1.0, a_max=1.0, profile="trapezoidal"
    )
    assert tr.duration == pytest.approx(2.0) and len(tr.info["path"]) == 2


def test_output_folder_problems_exit_2_and_leave_nothing(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    _fails(capsys, ["plan", "open", "--out-dir", "x" * 300], "cannot create output folder")
    # A failure after the folders were made removes them, '..' or not.
    _fails(
        capsys,
        ["plan", "open", "--sample-dt", "1e-6", "--out-dir", "new/../made/deeper"],
        "rows of trajectory.csv",
    )
    (tmp_path / "o" / "plan.png").mkdir(parents=True)  # a folder where a file goes
    _fails(capsys, ["plan", "open", "--out-dir", "o"], "exists and is not a file")
    assert _files(tmp_path) == set() and sorted(os.listdir(tmp_path)) == ["o"]
    assert os.listdir(tmp_path / "o") == ["plan.png"]


# -- 9. output file names never come from unsanitised input ---------------------------------
def test_no_command_writes_outside_out_dir(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    w = worlds.load("open").replace(name="my world: *?<>|..")
    worlds.save(w, tmp_path / "w.json")
    before = _files(tmp_path)
    out = tmp_path / "deep" / "out"
    for argv in (
        ["field", "w.json", "--resolution", "20"],
        ["plan", "w.json"],
        ["minima", "w.json", "--resolution", "5"],
    ):  # (sweep: fixed file names)
        assert cli.main(argv + ["--out-dir", str(out), "--quiet"]) == 0, capsys.readouterr().err
    written = _files(tmp_path) - before
    assert written and all(p.startswith(os.path.join("deep", "out") + os.sep) for p in written)
    assert all(os.sep not in p[len("deep/out/") :] for p in written)  # no staging left behind
    assert "field_my_world_total.png" in {Path(p).name for p in written}


def test_names_with_path_separators_are_refused_and_out_dir_must_be_named(tmp_path, capsys):
    for name in ("a/../../../escaped", "..", "a\\b", "tab\there", "x" * 101):
        with pytest.raises(worlds.WorldError, match="name"):
            worlds.validate(worlds.load("open").replace(name=name))
    _fails(capsys, ["plan", "open", "--out-dir", ""], "--out-dir must name a folder")


# -- 10. the robot never sinks into corners nor squeezes through a narrower gap -------------
def _wedge(angle_deg):
    """A pocket opening to the left whose inside corner is ``angle_deg`` degrees."""
    a = np.radians(angle_deg) / 2
    tip, L = (3.0, 2.0), 2.0
    up, dn = (
        (tip[0] - L * np.cos(a), tip[1] + L * np.sin(a)),
        (tip[0] - L * np.cos(a), tip[1] - L * np.sin(a)),
    )
    poly = [list(dn), [dn[0], 0.2], [3.5, 0.2], [3.5, 3.8], [up[0], 3.8], list(up), list(tip)]
    return worlds.from_dict(
        {
            "name": "wedge",
            "bounds": [0, 0, 4, 4],
            "robot_radius": 0.1,
            "start": [0.5, 2.0],
            "goal": [0.3, 3.7],
            "obstacles": [{"id": "v", "polygon": poly}],
        }
    )


def _pushed(world, start, force, steps):
    robot = PointRobot(world)
    robot.reset(start)
    worst = 0.0
    for k in range(steps):
        robot.step((force[0], force[1] + 0.3 * np.sin(0.01 * k)))
        worst = max(worst, -robot.clearance(robot.position))
    return worst / world.robot_radius, robot


@pytest.mark.parametrize("angle", [5, 10, 45, 90])
def test_full_force_into_an_acute_corner_overlaps_under_1_percent(angle):
    worst, _ = _pushed(_wedge(angle), (1.0, 2.0), (5.0, 0.0), 4000)
    assert worst < 0.01, worst


def test_full_force_into_the_world_corners_overlaps_under_1_percent():
    w = worlds.World(
        name="box", bounds=(0.0, 0.0, 2.0, 2.0), start=(1.0, 1.0), goal=(1.5, 1.5), robot_radius=0.1
    )
    for force, start in [((5, 5), (1.5, 1.5)), ((-5, -5), (0.5, 0.5)), ((5, -5), (1.5, 0.5))]:
        assert _pushed(w, start, force, 2000)[0] < 0.01


def test_a_gap_narrower_than_the_robot_holds_it():
    gap = worlds.from_dict(
        {
            "name": "gap",
            "bounds": [0, 0, 4, 4],
            "robot_radius": 0.1,
            "start": [1, 2],
            "goal": [3, 2],
            "obstacles": [
                {"id": "lo", "polygon": [[1.9, 0], [2.1, 0], [2.1, 1.9005], [1.9, 1.9005]]},
                {"id": "hi", "polygon": [[1.9, 2.0995], [2.1, 2.0995], [2.1, 4], [1.9, 4]]},
            ],
        }
    )
    _, robot = _pushed(gap, (1.5, 2.0), (5.0, 0.0), 3000)  # the gap is 0.199 m, the robot 0.2 m
    assert robot.position[0] < 1.9


@pytest.mark.slow
@pytest.mark.parametrize("angle", [2, 5, 20])
def test_a_100k_step_push_into_a_corner_overlaps_under_1_percent(angle):
    worst, _ = _pushed(_wedge(angle), (1.0, 2.0), (5.0, 0.0), 100_000)
    assert worst < 0.01, worst


# -- must hold: a fuzz test of world files ---------------------------------------------------
def _mutations(n, seed):
    """``n`` seeded random mutations of the built-in worlds' files: deleted keys, wrong
    types, huge and tiny numbers, nested structures, random bytes."""
    rng = np.random.default_rng(seed)
    texts = [
        (Path(worlds.__file__).parent / "library" / f"{n}.json").read_text() for n in worlds.names()
    ]
    odd = [
        None,
        True,
        "x",
        "",
        [],
        {},
        [[[]]],
        {"a": {"b": [1]}},
        0,
        -1,
        1e300,
        -1e300,
        1e-300,
        10**30,
        float("nan"),
        "NaN",
        [1, 2, 3],
        [[0, 0]],
        "POLYGON ((0 0, 1 0, 1 1, 0 0))",
    ]

    def mutate(node, depth=0):
        if isinstance(node, dict) and node:
            k = list(node)[rng.integers(len(node))]
            op = rng.integers(4)
            if op == 0:
                del node[k]
            elif op == 1:
                node[k] = odd[rng.integers(len(odd))]
            elif op == 2:
                node[str(rng.integers(1e6))] = odd[rng.integers(len(odd))]
            else:
                node[k] = mutate(node[k], depth + 1)
            return node
        if isinstance(node, list) and node:
            i = int(rng.integers(len(node)))
            op = rng.integers(3)
            if op == 0:
                del node[i]
            elif op == 1:
                node[i] = mutate(node[i], depth + 1)
            else:
                node.insert(i, odd[rng.integers(len(odd))])
            return node
        if isinstance(node, (int, float)) and not isinstance(node, bool):
            return [node * 10.0 ** rng.integers(-300, 300), -node, node + 1e-9, [node], str(node)][
                rng.integers(5)
            ]
        return odd[rng.integers(len(odd))]

    for _ in range(n):
        text = texts[rng.integers(len(texts))]
        kind = rng.integers(10)
        if kind < 6:
            data = json.loads(text)
            for _ in range(int(rng.integers(1, 4))):
                data = mutate(data)
            yield json.dumps(data).encode()
        elif kind < 8:  # bytes flipped, deleted or inserted
            b = bytearray(text.encode())
            for _ in range(int(rng.integers(1, 6))):
                i = int(rng.integers(len(b)))
                b[i] = int(rng.integers(256))
            yield bytes(b)
        elif kind == 8:  # truncated
            yield text.encode()[: int(rng.integers(len(text)))]
        else:  # random bytes, or a deep structure
            yield (
                rng.bytes(int(rng.integers(1, 200)))
                if rng.integers(2)
                else (b"[" * int(rng.integers(100, 200_000)))
                + b"1"
                + b"]" * int(rng.integers(0, 3))
            )


def test_500_mutated_world_files_load_or_raise_world_error_and_never_hang(tmp_path):
    path = tmp_path / "m.json"
    outcomes = {"loaded": 0, "refused": 0}
    for i, blob in enumerate(_mutations(500, seed=2026)):
        path.write_bytes(blob)
        # A hang guard, not a time budget: a load takes milliseconds, even on a loaded machine.
        signal.alarm(HANG_GUARD)
        try:
            w = worlds.load(path)
            assert worlds.validate(w) is w
            outcomes["loaded"] += 1
        except worlds.WorldError as e:
            assert "\n" not in str(e) and len(str(e)) < 600, (i, str(e)[:200])
            outcomes["refused"] += 1
        finally:
            signal.alarm(0)
    assert outcomes["refused"] > 300 and outcomes["loaded"] > 0, outcomes


# -- must hold: every numeric option, at every odd value, exits 0 or 2 -----------------------
ODD_VALUES = ["0", "-1", "nan", "inf", "1e-300", "1e300", str(2**64)]
#: Cheap settings for the runs an odd value does not stop (0 is valid for some options).
CHEAP = {
    "bench": [
        str(worlds.map_files()["maze-26-4.map.scen"]),
        "--planners",
        "rrt_connect",
        "--buckets",
        "0",
        "--pairs",
        "1",
    ],
    "field": ["open", "--resolution", "20"],
    "plan": ["open", "--max-steps", "200"],
    "run": ["open", "--max-steps", "200"],
    "sweep": [
        "open",
        "--starts",
        "2",
        "--step-size",
        "0.01:0.02:2",
        "--influence",
        "0.5:1:2",
        "--max-steps",
        "50",
    ],
    "minima": ["open", "--resolution", "5"],
    # (the server is not started: the test stands in for it, after the options are checked)
    "explore": ["open", "--no-browser"],
    "demo": [],
    "worlds": [],
    "train": ["open", "--steps", "64", "--envs", "2", "--max-episode-steps", "5"],
    "evaluate": ["/nonexistent/policy.npz"],
    "arm": ["--segments", "2"],
    "compare": [
        "open",
        "--starts",
        "2",
        "--atlas-resolution",
        "3",
        "--kinds",
        "khatib",
        "navigation",
        "wavefront",
    ],
}


def _numeric_options():
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    for name, p in sub.choices.items():
        for a in p._actions:
            if a.option_strings and a.type is not None and a.choices is None:
                yield name, a.option_strings[0]


def _with(base, option, value):
    argv = list(base)
    if option in argv:
        i = argv.index(option)
        del argv[i : i + 2]
    return argv + [option, value]


def test_every_numeric_option_at_every_odd_value_exits_0_or_2(tmp_path, capsys, monkeypatch):
    from potnav.explore import server

    served = []
    monkeypatch.setattr(server, "serve", lambda world, out_dir, **kw: served.append(kw))
    options = sorted(set(_numeric_options()))
    assert len(options) > 30
    seen = {0: 0, 2: 0}
    for command, option in options:
        for value in ODD_VALUES:
            if command == "demo" and value == "0" and option == "--seed":
                continue  # the whole gallery at its default seed: test_cli runs it
            argv = (
                [command]
                + _with(CHEAP[command], option, value)
                + ["--out-dir", str(tmp_path / "o")]
            )
            code = cli.main(argv)
            err = capsys.readouterr().err
            assert code in (0, 2), (argv, code, err)
            assert "Traceback" not in err and (code == 0 or err.count("\n") == 1), (argv, err)
            seen[code] += 1
    assert seen[0] >= 5 and seen[2] > 200, seen
    assert served and all(kw["browser"] is False for kw in served)
