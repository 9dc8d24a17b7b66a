"""Benchmark maps and exact shortest paths: the MovingAI, Shortest Path Lab and OMPL.app
readers, the exact any-angle shortest path, and the scenario table."""

import math

import numpy as np
import pytest
import shapely
from shapely.geometry import LineString, box

from potnav import cli, fields, pipeline, worlds
from potnav import navigation as nav
from potnav.jobs.compare import COMPARE_DESCENT
from potnav.worlds import gridgen
from potnav.worlds.shortest import QUAD_SEGS

FILES = worlds.map_files()
SCENS = sorted(k for k in FILES if k.endswith(".scen"))
MAPS = sorted(k for k in FILES if k.endswith(".map"))


def _disk_world(robot=0.1):
    return worlds.World(
        name="disk",
        bounds=(-6.0, -4.0, 6.0, 4.0),
        start=(-4.0, 0.0),
        goal=(4.0, 0.0),
        obstacles=(worlds.Obstacle("c", worlds.Circle((0.0, 0.0), 2.0)),),
        robot_radius=robot,
    )


def _around_disk(R, a):
    """Tangent-arc-tangent from (-a, 0) to (a, 0) round a disk of radius R at the origin."""
    t = math.sqrt(a * a - R * R)
    return 2 * t + R * (math.pi - 2 * math.acos(R / a))


# -- the readers ----------------------------------------------------------------------------
def test_the_shipped_files_are_what_the_generator_writes(tmp_path):
    """The shipped maps, scenarios and polygon map are gridgen.write_shipped's output."""
    for f in gridgen.write_shipped(tmp_path):
        assert f.read_text() == FILES[f.name].read_text(), f.name


@pytest.mark.parametrize("name", MAPS)
def test_maps_and_scenarios_round_trip(name, tmp_path):
    g = worlds.read_map(FILES[name])
    back = worlds.read_map(worlds.write_map(g, tmp_path / name))
    assert back.rows == g.rows and back.name == g.name
    grid, problems = worlds.read_scen(FILES[name + ".scen"])
    again = worlds.parse_scen(worlds.write_scen(tmp_path / "x.scen", problems).read_text())
    assert [p._replace(line=0) for p in again] == [p._replace(line=0) for p in problems]
    # The world's obstacles, written as a polygon map and read back, are the same polygons.
    w = grid.world()
    if all(not o.shape.interiors for o in w.obstacles):
        p = worlds.read_poly(worlds.write_poly(w, tmp_path / "w.poly"), start=w.start, goal=w.goal)
        assert len(p.obstacles) == len(w.obstacles)
        for a, b in zip(p.obstacles, w.obstacles):
            assert a.shape.equals(b.shape)


def test_a_polygon_map_round_trips_exactly(tmp_path):
    w = worlds.random_world(7, 10, kinds=("box", "rotated", "polygon", "l_shape"))
    p = worlds.read_poly(worlds.write_poly(w, tmp_path / "w.poly"), start=w.start, goal=w.goal)
    assert p.bounds == w.bounds and len(p.obstacles) == len(w.obstacles)
    for a, b in zip(p.obstacles, w.obstacles):
        assert a.shape.equals(b.shape)
        assert sorted(a.shape.exterior.coords[:-1]) == sorted(b.shape.exterior.coords[:-1])
    shipped = worlds.resolve(FILES["polygons-16.poly"])
    assert len(shipped.obstacles) == 16 and shipped.robot_radius == 0.0


def _random_grids():
    rng = np.random.default_rng(11)
    for k in range(12):
        h, w = rng.integers(1, 14, 2)
        yield worlds.GridMap(
            f"r{k}",
            tuple("".join(rng.choice(list(".@GSOTW"), int(w))) for _ in range(int(h))),
        )


@pytest.mark.parametrize("tile", [3, 16])
def test_free_space_is_the_union_of_the_passable_cells(tile):
    """Shapely areas to 1e-9 and the same connected components (a pinch where two free
    cells meet at a corner connects nothing), for the shipped maps and seeded random grids
    of every character, cut into tiles of 3 and of 16 cells."""
    grids = [worlds.read_map(FILES[m]) for m in MAPS] + list(_random_grids())
    for g in grids:
        ok = g.passable
        H, W = ok.shape
        blocked = worlds.blocked_polygons(~ok, 1.0, tile)
        frame = box(0, 0, W, H)
        free = frame.difference(shapely.union_all(blocked)) if blocked else frame
        ys, xs = np.nonzero(ok)
        cells = shapely.union_all(shapely.box(xs, H - 1 - ys, xs + 1, H - ys)) if len(xs) else None
        if cells is None:
            assert free.area < 1e-9
            continue
        assert free.symmetric_difference(cells).area < 1e-9, g.name
        assert abs(sum(p.area for p in blocked) - (~ok).sum()) < 1e-9  # the pieces do not overlap
        parts = [p for p in shapely.get_parts(free.buffer(-1e-6)) if p.area > 0]
        assert len(parts) == g.components()[1], g.name


def test_cells_are_placed_with_y_flipped_and_walls_kept():
    g = worlds.parse_map("type octile\nheight 3\nwidth 4\nmap\n@...\n.S.W\n..T.\n", name="m")
    assert g.centre(0, 0) == (0.5, 2.5) and g.centre(3, 2) == (3.5, 0.5)
    w = g.world(start=(1, 0), goal=(0, 2), robot_radius=0.2)
    assert w.bounds == (0.0, 0.0, 4.0, 3.0) and w.start == (1.5, 2.5) and w.goal == (0.5, 0.5)
    polys = shapely.union_all([o.shape for o in w.obstacles])
    want = shapely.union_all([box(0, 2, 1, 3), box(3, 1, 4, 2), box(2, 0, 3, 1)])
    assert polys.symmetric_difference(want).area == 0
    # A blocked ring round a free cell is one polygon with a hole; the cell size scales it.
    ring = worlds.parse_map("type octile\nheight 3\nwidth 3\nmap\n@@@\n@.@\n@@@\n", cell_size=0.5)
    (hole,) = worlds.blocked_polygons(~ring.passable, ring.cell_size)
    assert len(hole.interiors) == 1 and hole.area == pytest.approx(8 * 0.25, abs=1e-12)
    assert ring.world().robot_radius == 0.125  # a quarter cell


def test_a_large_map_becomes_tiled_polygons_with_the_exact_area():
    g = gridgen.random_map(256, 0.3, seed=1)
    polys = worlds.blocked_polygons(~g.passable)
    assert abs(sum(p.area for p in polys) - (~g.passable).sum()) < 1e-9
    assert max(max(p.bounds[2] - p.bounds[0], p.bounds[3] - p.bounds[1]) for p in polys) <= 16


@pytest.mark.parametrize("scen", SCENS)
def test_octile_optima_agree_between_a_star_and_dijkstra(scen):
    grid, problems = worlds.read_scen(FILES[scen])
    for p in problems:
        a, cells = worlds.octile_astar(grid, p.start, p.goal)
        d = worlds.octile_distances(grid, p.goal)[p.start[1], p.start[0]]
        assert a == pytest.approx(d, abs=1e-9) and round(a, 8) == p.optimal
        assert cells[0] == p.start and cells[-1] == p.goal
        assert nav_free(grid, cells)


def nav_free(grid, cells):
    """Every cell of an octile path is passable and no diagonal cuts a blocked corner."""
    ok = grid.passable
    for (x0, y0), (x1, y1) in zip(cells, cells[1:]):
        if not ok[y1, x1] or max(abs(x1 - x0), abs(y1 - y0)) != 1:
            return False
        if x1 != x0 and y1 != y0 and not (ok[y0, x1] and ok[y1, x0]):
            return False
    return True


MAP = "type octile\nheight 2\nwidth 3\nmap\n...\n.@.\n"
SCEN_OK = "version 1\n0\tm.map\t3\t2\t0\t0\t2\t1\t3.00000000\n"
BAD_FILES = [
    ("m.map", "type grid\nheight 2\nwidth 3\nmap\n...\n...\n", "line 1: expected 'type octile'"),
    ("m.map", "type octile\nheight x\nwidth 3\nmap\n...\n...\n", "line 2: height must be"),
    ("m.map", "type octile\nheight 2\nwidth 3\nmaps\n...\n...\n", "line 4: expected 'map'"),
    ("m.map", "type octile\nheight 2\nwidth 3\nmap\n...\n....\n", "line 6: row 1 has 4"),
    ("m.map", "type octile\nheight 2\nwidth 3\nmap\n...\n.x.\n", "line 6: column 2: unknown"),
    ("m.map", "type octile\nheight 3\nwidth 3\nmap\n...\n...\n", "line 7: 2 rows, the height is 3"),
    ("m.map", "type octile\nheight 99999\nwidth 3\nmap\n", "line 2: height must be in"),
    ("m.map", "", "line 1: expected 'type octile', got an empty file"),
    ("s.scen", "version 2\n", "line 1: expected 'version 1'"),
    ("s.scen", "version 1\n0\tm.map\t3\t2\t0\t0\t2\t1\n", "line 2: 8 tab-separated fields"),
    ("s.scen", "version 1\n0\tm.map\t3\t2\t0\t0\t1\t1\t2.0\n", "line 2: goal (1, 1) is a blocked"),
    (
        "s.scen",
        "version 1\n0\tm.map\t3\t2\t0\t0\t5\t1\t2.0\n",
        "line 2: goal (5, 1) is off the map",
    ),
    (
        "s.scen",
        "version 1\n0\tm.map\t4\t2\t0\t0\t2\t1\t2.0\n",
        "line 2: the map size 4 x 2 differs",
    ),
    (
        "s.scen",
        "version 1\n0\tm.map\t3\t2\ta\t0\t2\t1\t2.0\n",
        "line 2: start x must be an integer",
    ),
    (
        "s.scen",
        "version 1\n0\tnone.map\t3\t2\t0\t0\t2\t1\t2.0\n",
        "the map 'none.map' is not beside",
    ),
    ("p.poly", "poly 1\n1 0\n", "line 1: expected 'polygon 1'"),
    ("p.poly", "polygon 1\n1 1\n4 0 0 1 0 1 1 0 1\n", "line 3: the header counts 1 enclosure(s)"),
    ("p.poly", "polygon 1\n1 0\n4 0 0 0 1 1 1 1 0\n", "line 3: an enclosure must run counter"),
    ("p.poly", "polygon 1\n1 0\n4 0 0 1 0 1 1\n", "line 3: 4 vertices need 8 coordinates"),
    ("p.poly", "polygon 1\n1 0\n4 0 0 1 0 1 1 0 q\n", "line 3: a coordinate must be a number"),
    (
        "p.poly",
        "polygon 1\n1 1\n4 0 0 9 0 9 9 0 9\n4 1 1 2 1 2 2 1 2\n",
        "line 4: an obstacle must",
    ),
    ("c.cfg", "[problem]\nstart.x = 1\n", "[problem] has no start.y"),
    ("c.cfg", "not ini\n", "not an OMPL.app problem file"),
    (
        "c.cfg",
        "[problem]\nworld = w.dae\nstart.x=1\nstart.y=1\ngoal.x=2\ngoal.y=2\nvolume.min.x=0\n"
        "volume.min.y=0\nvolume.max.x=9\nvolume.max.y=9\n",
        "its obstacles are read from w.json beside the .cfg, which is missing",
    ),
    (
        "c.cfg",
        "[problem]\nstart.x=1\nstart.y=1\ngoal.x=20\ngoal.y=2\nvolume.min.x=0\n"
        "volume.min.y=0\nvolume.max.x=9\nvolume.max.y=9\n",
        "the goal (20, 2) is outside the volume",
    ),
]


@pytest.mark.parametrize("fname, text, words", BAD_FILES)
def test_bad_map_files_get_one_line_errors_that_name_the_line(fname, text, words, tmp_path, capsys):
    (tmp_path / "m.map").write_text(MAP)
    path = tmp_path / fname
    path.write_text(text)
    with pytest.raises(worlds.WorldError) as e:
        if fname.endswith(".scen"):
            worlds.read_scen(path)
        elif fname.endswith(".cfg") and "world =" not in text and "volume" in text:
            worlds.read_cfg(path, obstacles="open")
        else:
            worlds.resolve(path)
    msg = str(e.value)
    assert words in msg and "\n" not in msg and msg.startswith(str(path)), msg
    # The CLI: exit 2, one line.
    command = ["bench", str(path)] if fname.endswith(".scen") else ["field", str(path)]
    if fname.endswith(".cfg") and "world =" not in text and "volume" in text:
        return  # (the CLI reads a .cfg's obstacles from beside it only)
    assert cli.main([*command, "--out-dir", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert words in err and err.count("\n") == 1


def test_a_scenario_names_its_map_and_sizes():
    grid = worlds.parse_map(MAP, name="m")
    (s,) = worlds.parse_scen(SCEN_OK, grid=grid)
    assert s.start == (0, 0) and s.goal == (2, 1) and s.optimal == 3.0  # no corner cutting
    assert worlds.octile_astar(grid, s.start, s.goal)[0] == pytest.approx(s.optimal, abs=1e-8)


# -- OMPL.app problems ---------------------------------------------------------------------
def test_ompl_app_problems_read_their_start_goal_and_transcribed_obstacles():
    bug = worlds.resolve(FILES["ompl/BugTrap_planar.cfg"])
    assert bug.name == "BugTrap" and bug.start == (7.02, -12.0) and bug.goal == (-36.98, -10.0)
    assert bug.bounds == (-50.0, -50.0, 50.0, 50.0) and bug.robot_radius == 2.8
    (trap,) = bug.obstacles
    assert trap.shape.area == pytest.approx(510.0) and "omplapp" in bug.description
    maze = worlds.resolve(FILES["ompl/Maze_planar.cfg"])
    assert maze.goal == (41.01, -0.15) and len(maze.obstacles) == 16
    # Both are solvable for the disk that holds the robot, the trap's way out long.
    assert worlds.shortest_path(bug).length > 2 * math.dist(bug.start, bug.goal)
    assert worlds.shortest_path(maze).reachable


# -- exact shortest paths ---------------------------------------------------------------------
def test_shortest_path_round_one_disk_is_tangent_arc_tangent():
    w = _disk_world()
    exact = _around_disk(2.1, 4.0)
    assert exact == pytest.approx(9.1302, abs=1e-4)
    for q in (16, 64):
        sp = worlds.shortest_path(w, quad_segs=q)
        assert sp.lower <= exact <= sp.length
        assert sp.length - sp.lower < 3 * (math.pi / (2 * q)) ** 2 * 2.1
    sp = worlds.shortest_path(w)
    assert np.allclose(sp.path[[0, -1]], [w.start, w.goal])
    # The path keeps the robot off the disk (by shapely).
    assert LineString(sp.path).distance(shapely.Point(0, 0)) >= 2.1 - 1e-9


def test_shortest_path_round_one_box_and_in_the_open():
    w = worlds.World(
        name="box",
        bounds=(0, 0, 10, 10),
        start=(1.0, 5.0),
        goal=(9.0, 5.0),
        obstacles=(worlds.Obstacle("b", box(4, 3, 6, 7)),),
        robot_radius=0.2,
    )
    # Tangent to the robot-grown corner (4, 7), along the top, and down again.
    D = math.hypot(3, 2)
    turn = math.atan2(2, 3) + math.asin(0.2 / D)
    exact = 2 * (math.sqrt(D * D - 0.04) + 0.2 * turn) + 2.0
    sp = worlds.shortest_path(w)
    assert sp.lower <= exact <= sp.length and sp.length - sp.lower < 1e-3
    assert worlds.shortest_path("open").length == pytest.approx(math.dist((1.5, 1.5), (8.5, 8.5)))
    cut = worlds.World(
        name="cut",
        bounds=(0, 0, 10, 10),
        start=(1.0, 5.0),
        goal=(9.0, 5.0),
        obstacles=(worlds.Obstacle("wall", box(4, 0, 5, 10)),),
    )
    sp = worlds.shortest_path(cut)
    assert not sp.reachable and sp.length == math.inf and len(sp.path) == 0


def test_shortest_path_never_exceeds_the_wavefront():
    """A wavefront node's distance is a free grid path's length: never below the exact."""
    w = worlds.load("u_trap")
    wf = fields.wavefront(w)
    g = worlds.VisibilityGraph(w)
    starts = worlds.sample_free(w, 24, np.random.default_rng(3), margin=0.1)
    h = wf.spec.resolution
    for s in starts:
        exact = g.shortest_path(s)
        grid_value = float(wf.potential(s)) - min(math.dist(s, w.goal), 2 * h)
        assert exact.lower <= exact.length <= grid_value + h * math.sqrt(2), s


def test_wavefront_descent_round_one_disk_is_within_2_percent_of_the_geodesic():
    w = _disk_world()
    r = nav.descend(fields.wavefront(w), w.start, COMPARE_DESCENT, pipeline.COMPARE_CONFIG)
    assert r.status == nav.Status.REACHED
    p = np.asarray(r.path)[: int(r.n_steps) + 1]
    length = np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)) + math.dist(p[-1], w.goal)
    assert _around_disk(2.1, 4.0) <= length < 1.02 * _around_disk(2.1, 4.0)


@pytest.mark.parametrize(
    "scen, buckets",
    [("maze-26-4.map.scen", [9, 10])]
    + [pytest.param(s, None, marks=pytest.mark.slow) for s in SCENS],
)
def test_wavefront_descent_on_the_shipped_scenarios_is_within_1_percent_of_exact(scen, buckets):
    """Every pair reached; within 1% above the exact any-angle length and never below its
    lower bound; the exact length at most the octile optimum (make test: the maze's two
    longest pairs; make test-all: every pair of every shipped file)."""
    s = pipeline.bench(
        FILES[scen], planners=("descent_wavefront",), buckets=buckets, time_budget=60.0
    )
    assert s["pairs"] == (2 if buckets else 6)
    for p in s["by_pair"]:
        assert p["success"], p
        assert p["exact"] <= p["octile"] + 1e-8  # (the file's optima have 8 decimals)
        assert p["exact"] * (1 - s["exact_tolerance"]) <= p["length"] <= 1.01 * p["exact"], p


def test_rrt_connect_paths_on_a_shipped_map_are_collision_free_by_shapely():
    grid, problems = worlds.read_scen(FILES["random-24-20.map.scen"])
    w = grid.world()
    blocked = shapely.union_all([o.shape for o in w.obstacles])
    for p in problems[-2:]:
        r = nav.sampling.plan(
            w, grid.centre(*p.start), grid.centre(*p.goal), planner="rrt_connect", time_budget=2.0
        )
        assert r.solved
        line = LineString(r.path)
        assert line.distance(blocked) >= w.robot_radius - 1e-9
        assert box(*w.bounds).buffer(-w.robot_radius + 1e-9).covers(line)


def test_bench_reports_every_planner_per_bucket_and_writes_its_files(tmp_path, capsys):
    scen = FILES["rooms-25.map.scen"]
    _, problems = worlds.read_scen(scen)
    buckets = sorted({p.bucket for p in problems})[:2]
    argv = ["bench", str(scen), "--planners", "descent", "rrt_connect", "--buckets"]
    argv += [str(b) for b in buckets] + ["--pairs", "1", "--out-dir", str(tmp_path), "--json"]
    assert cli.main(argv) == 0
    import json

    s = json.loads(capsys.readouterr().out)
    assert s["pairs"] == 2 and s["buckets"] == buckets and s["map"] == "rooms-25"
    assert [r["planner"] for r in s["planners"]] == ["descent", "rrt_connect"]
    assert len(s["by_bucket"]) == 4 and len(s["by_pair"]) == 4
    rrt = next(r for r in s["planners"] if r["planner"] == "rrt_connect")
    assert rrt["success_rate"] == 1.0 and rrt["exact_ratio"] >= 1 - s["exact_tolerance"]
    assert rrt["octile_ratio"] < rrt["exact_ratio"] + 1e-9  # octile paths are never shorter
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == sorted(
        ["bench.csv", "bench_pairs.csv", "bench.json"]
        + [f"bench_rooms-25_bucket{b}.png" for b in buckets]
    )
    rows = (tmp_path / "bench.csv").read_text().splitlines()
    assert rows[0].startswith("planner,bucket,pairs,success_rate") and len(rows) == 1 + 2 + 4
    with pytest.raises(worlds.ParameterError, match="not in the file"):
        pipeline.bench(scen, planners=("descent",), buckets=[999])


# -- what review found ------------------------------------------------------------------------
def test_the_wavefront_has_no_minimum_beside_a_wall_thinner_than_its_spacing():
    """A ring node beside a 1 cm wall is valued through free segments only: not from the
    nodes across the wall, nearer the goal (which made a minimum against the wall)."""
    w = worlds.World(
        name="thin",
        bounds=(0, 0, 4, 4),
        start=(1.0, 1.0),
        goal=(3.0, 1.0),
        obstacles=(worlds.Obstacle("w", box(1.962, 0, 1.972, 3.5)),),
        robot_radius=0.001,
    )
    wf = fields.wavefront(w)
    r = nav.descend_batch(
        wf, np.array([(1.0, 1.0), (1.9, 1.0), (1.5, 2.0)]), COMPARE_DESCENT, pipeline.COMPARE_CONFIG
    )
    assert np.all(np.asarray(r.status) == nav.Status.REACHED)


def test_shortest_paths_keep_the_radius_at_corners_of_any_angle_and_start_beside_walls():
    """Feasible by shapely round seeded triangles (corners of every angle), and a start
    the robot fits at within 0.2% of its radius of a wall is still joined to the goal."""
    rng = np.random.default_rng(5)
    for _ in range(12):
        c = rng.uniform(3, 7, 2)
        tri = shapely.Polygon(c + rng.uniform(-1.5, 1.5, (3, 2))).convex_hull
        if tri.area < 0.3:
            continue
        w = worlds.World(
            name="tri",
            bounds=(0, 0, 10, 10),
            start=(0.8, 5.0),
            goal=(9.2, 5.0),
            obstacles=(worlds.Obstacle("t", tri),),
            robot_radius=0.5,
        )
        if worlds.clearances(w, np.array([w.start, w.goal])).min() <= 0:
            continue
        sp = worlds.shortest_path(w, quad_segs=4)
        assert LineString(sp.path).distance(tri) >= 0.5 - 1e-9
        assert sp.lower <= sp.length
    corridor = worlds.World(
        name="corridor",
        bounds=(0, 0, 10, 1),
        start=(1.0, 0.5),
        goal=(9.0, 0.5),
        robot_radius=0.4995,
    )
    sp = worlds.shortest_path(corridor)
    assert sp.reachable and sp.length == pytest.approx(8.0)


def _around(p, q, rho):
    """The exact shortest length from ``p`` to ``q`` round one disk of radius ``rho`` at the
    origin: the segment when it is clear, else tangent-arc-tangent."""
    p, q = np.asarray(p, float), np.asarray(q, float)
    if LineString([p, q]).distance(shapely.Point(0, 0)) >= rho:
        return math.dist(p, q)
    a, b = np.linalg.norm(p), np.linalg.norm(q)
    angle = math.acos(np.clip(p @ q / (a * b), -1.0, 1.0))
    tangents = math.sqrt(a * a - rho * rho) + math.sqrt(b * b - rho * rho)
    return tangents + rho * (angle - math.acos(rho / a) - math.acos(rho / b))


def test_shortest_paths_from_a_hair_off_a_circle_are_bracketed():
    """400 seeded pairs round a circle (R = 1 m, robot 0.1 m), each end between 1e-7 m and
    2 m off the grown circle (inside the sliver its polygons leave, down to rounding):
    every pair is reachable, the exact tangent-arc-tangent length lies in [lower, length],
    and the path keeps the robot off the circle (issue 42: 105 of 400 were unreachable)."""
    w = worlds.from_dict(
        {
            "name": "c",
            "bounds": [-5, -5, 5, 5],
            "robot_radius": 0.1,
            "start": [-4, 0],
            "goal": [4, 0],
            "obstacles": [{"id": "c", "circle": {"center": [0, 0], "radius": 1.0}}],
        }
    )
    g = worlds.VisibilityGraph(w)
    rng = np.random.default_rng(0)
    gaps = []
    for _ in range(400):
        a = rng.uniform(0, 2 * np.pi, 2)
        d = 1.1 + rng.choice([1e-7, 1e-4, 5e-4, 1e-3, 3e-3, 0.5, 2.0], 2)
        p, q = (d[k] * np.array([math.cos(a[k]), math.sin(a[k])]) for k in (0, 1))
        sp = g.shortest_path(p, q)
        exact = _around(p, q, 1.1)
        assert sp.reachable and sp.lower - 1e-12 <= exact <= sp.length + 1e-12, (p, q, sp)
        assert LineString(sp.path).distance(shapely.Point(0, 0)) >= 1.1 - 1e-12 or len(sp.path) < 2
        gaps.append(sp.length - sp.lower)
    # The chords' gap: rho (1/cos(theta/2) - 1) per radian wrapped, twice, at most pi.
    theta = math.pi / (2 * QUAD_SEGS)
    assert 0 < max(gaps) <= 1.1 * math.pi * theta**2 / 4


def test_shortest_paths_near_contact_and_through_a_passage_just_wider_than_the_robot():
    """Ends the robot fits at 1 mm inside a disk workspace's wall and 1 µm off a box's
    corner, with the goal in sight and out of it; a passage between straight walls 0.4 mm
    wider than the robot (the straight path, and one that turns in it); a pinch between two
    circles 10 µm wider (round parts: resolved with finer chords). Each is reachable, its
    bracket holds the exact length where it is known, and its path is free (shapely)."""

    def free(w, path):
        line = LineString(path)
        d = [
            line.distance(shapely.Point(o.shape.center)) - o.shape.radius
            if o.is_circle
            else line.distance(o.shape)
            for o in w.obstacles
        ]
        return min(d) >= w.robot_radius - 1e-12

    # The three: 0.5 mm off a circle, 1 mm inside a disk wall, 1 µm off a corner.
    given = {"name": "t", "robot_radius": 0.1, "start": [1.0, 5.0], "goal": [9.0, 5.0]}
    square = {"bounds": [0, 0, 10, 10]}
    a, d = 0.03, (0.1 + 1e-6) / math.sqrt(2)
    for extra, s, goal in (
        (
            dict(square, obstacles=[{"id": "c", "circle": {"center": [5, 5], "radius": 1.0}}]),
            (5 + 1.1005 * math.cos(a), 5 + 1.1005 * math.sin(a)),
            (5 + 3.5 * math.cos(a), 5 + 3.5 * math.sin(a)),
        ),
        (
            {"workspace": {"circle": {"center": [5, 5], "radius": 4.8}}},
            (5 + 4.699 * math.cos(0.5), 5 + 4.699 * math.sin(0.5)),
            (5.0, 5.0),
        ),
        (
            dict(square, obstacles=[{"id": "b", "polygon": [[4, 4], [6, 4], [6, 6], [4, 6]]}]),
            (6 + d, 6 + d),
            (9.0, 9.0),
        ),
    ):
        sp = worlds.shortest_path(worlds.from_dict({**given, **extra}), s, goal)
        assert sp.reachable and sp.lower == sp.length == math.dist(s, goal)
    disk = worlds.from_dict(
        {
            "name": "d",
            "robot_radius": 0.1,
            "start": [5, 0.6],
            "goal": [5, 9.4],
            "workspace": {"circle": {"center": [5, 5], "radius": 4.8}},
            "obstacles": [{"id": "c", "circle": {"center": [5, 5], "radius": 1.0}}],
        }
    )
    for a in np.linspace(0, 2 * np.pi, 7)[:-1]:
        s = (5 + 4.699 * math.cos(a), 5 + 4.699 * math.sin(a))
        for goal in ((5 + 2.5 * math.cos(a), 5 + 2.5 * math.sin(a)), (5, 9.5), (5, 0.5)):
            sp = worlds.shortest_path(disk, s, goal)
            assert sp.reachable and sp.lower <= sp.length < 1.01 * sp.lower and free(disk, sp.path)
            if LineString([s, goal]).distance(shapely.Point(5, 5)) >= 1.1:
                assert sp.length == sp.lower == math.dist(s, goal)
    box_world = worlds.from_dict(
        {
            "name": "b",
            "bounds": [0, 0, 10, 10],
            "robot_radius": 0.1,
            "start": [1, 1],
            "goal": [9, 9],
            "obstacles": [{"id": "b", "polygon": [[4, 4], [6, 4], [6, 6], [4, 6]]}],
        }
    )
    d = (0.1 + 1e-6) / math.sqrt(2)
    for s, goal in (((6 + d, 6 + d), (9, 9)), ((6 + d, 6 + d), (3, 7.5)), ((4 - d, 4 - d), (9, 5))):
        sp = worlds.shortest_path(box_world, s, goal)
        assert sp.reachable and sp.lower <= sp.length < 1.001 * sp.lower
        assert free(box_world, sp.path)
    gap = 0.2004
    walls = [
        {"id": "lo", "polygon": [[4.8, 0], [5.2, 0], [5.2, 5 - gap / 2], [4.8, 5 - gap / 2]]},
        {"id": "hi", "polygon": [[4.8, 5 + gap / 2], [5.2, 5 + gap / 2], [5.2, 10], [4.8, 10]]},
    ]
    passage = worlds.from_dict(
        {
            "name": "p",
            "bounds": [0, 0, 10, 10],
            "robot_radius": 0.1,
            "start": [1, 5],
            "goal": [9, 5],
            "obstacles": walls,
        }
    )
    sp = worlds.shortest_path(passage)
    assert sp.reachable and sp.lower <= 8.0 <= sp.length
    sp = worlds.shortest_path(passage, (1, 2), (9, 8))
    assert sp.reachable and sp.length - sp.lower < 1e-3 and free(passage, sp.path)
    assert np.all(np.abs(sp.path[(sp.path[:, 0] > 4.8) & (sp.path[:, 0] < 5.2), 1] - 5) <= 2e-4)
    c, t = np.array([5.0, 5.0]), 0.1234
    rot = np.array([[math.cos(t), -math.sin(t)], [math.sin(t), math.cos(t)]])
    pinch = worlds.from_dict(
        {
            "name": "pinch",
            "bounds": [0, 0, 10, 10],
            "robot_radius": 0.1,
            "start": (c + rot @ [-2, -4]).tolist(),
            "goal": (c + rot @ [2, 4]).tolist(),
            "obstacles": [
                {
                    "id": k,
                    "circle": {
                        "center": (c + rot @ [sign * (1.1 + 5e-6), 0]).tolist(),
                        "radius": 1.0,
                    },
                }
                for k, sign in (("a", -1), ("b", 1))
            ],
        }
    )
    sp = worlds.shortest_path(pinch)
    # Through the pinch (round both circles is 9.91 m), within a part in 10^4.
    assert sp.reachable and sp.length < 8.99 and sp.length - sp.lower < 1e-4 * sp.length
    assert free(pinch, sp.path)
    # A circle in a wall, 20 µm more than the robot between it and each of the wall's two
    # tilted faces: the only ways through, both closed by the default chords.
    s, c = math.sin(0.3), math.cos(0.3)
    gap = 1.0 + 0.2 + 2e-5

    def face(x, side):
        return 5 + side * (gap - (x - 5) * s) / c

    wall = worlds.from_dict(
        {
            "name": "wall",
            "bounds": [0, 0, 10, 10],
            "robot_radius": 0.1,
            "start": [1, 5],
            "goal": [9, 5],
            "obstacles": [
                {"id": "c", "circle": {"center": [5, 5], "radius": 1.0}},
                {
                    "id": "up",
                    "polygon": [[4.6, face(4.6, 1)], [5.4, face(5.4, 1)], [5.4, 10], [4.6, 10]],
                },
                {
                    "id": "lo",
                    "polygon": [[4.6, face(4.6, -1)], [4.6, 0], [5.4, 0], [5.4, face(5.4, -1)]],
                },
            ],
        }
    )
    sp = worlds.shortest_path(wall)
    assert sp.reachable and sp.length - sp.lower < 1e-5 and free(wall, sp.path)
    # A polygon that repeats a vertex keeps that corner (the path stays r from it).
    twice = worlds.from_dict(
        {
            "name": "twice",
            "bounds": [0, 0, 10, 10],
            "robot_radius": 0.1,
            "start": [6.5, 4],
            "goal": [4, 6.5],
            "obstacles": [{"id": "b", "polygon": [[4, 4], [6, 4], [6, 6], [6, 6], [4, 6]]}],
        }
    )
    sp = worlds.shortest_path(twice)
    assert free(twice, sp.path) and sp.lower <= sp.length < sp.lower + 1e-3


def test_a_map_too_fragmented_to_become_a_world_is_refused_before_the_work(tmp_path, capsys):
    """A 1024 x 1024 checkerboard (1 MB, within every limit of the reader) would be half a
    million obstacles: every command refuses it in one line, from the count of its boxes,
    before any geometry (issue 42: 90 s and 0.9 GB to read, 214 s for potnav field)."""
    n = 1024
    rows = ("".join("@" if (x + y) % 2 else "." for x in range(n)) for y in range(n))
    path = tmp_path / "checker.map"
    path.write_text(f"type octile\nheight {n}\nwidth {n}\nmap\n" + "\n".join(rows) + "\n")
    assert worlds.read_map(path).width == n  # the reader takes it
    message = (
        f"{path}: 1024 x 1024 cells make 524,288 obstacle boxes (runs of blocked cells in a "
        "row of a tile), at most 100,000: a map this fragmented is too large to become a world"
    )
    with pytest.raises(worlds.WorldError) as info:
        worlds.resolve(str(path))
    assert str(info.value) == message
    assert cli.main(["field", str(path), "--out-dir", str(tmp_path / "out")]) == 2
    assert capsys.readouterr().err.strip() == f"potnav: {message}"


def test_the_box_count_is_the_boxes_the_union_is_made_of():
    """count_boxes counts, cell by cell, what blocked_polygons unions: per row, the runs of
    blocked cells within each tile (an independent count in Python)."""
    from potnav.worlds import maps

    rng = np.random.default_rng(3)
    for h, w, tile in ((7, 9, 4), (16, 16, 4), (5, 13, 0), (12, 10, 3)):
        blocked = rng.random((h, w)) < 0.45
        t = tile or max(h, w)
        runs = 0
        for row in blocked:
            for lo in range(0, w, t):
                cells = list(row[lo : lo + t])
                runs += sum(1 for i, b in enumerate(cells) if b and (i == 0 or not cells[i - 1]))
        assert maps.count_boxes(blocked, tile) == runs
        union = shapely.union_all(maps.blocked_polygons(blocked, 1.0, tile))
        assert union.area == blocked.sum()


def test_files_with_a_bom_crlf_and_version_1_0_read_and_a_zero_length_pair_is_benched(tmp_path):
    g = worlds.parse_map("\ufefftype octile\r\nheight 1\r\nwidth 3\r\nmap\r\n...\r\n\r\n")
    assert g.rows == ("...",)
    (tmp_path / "c.map").write_text("type octile\nheight 1\nwidth 3\nmap\n...\n")
    scen = tmp_path / "c.scen"
    scen.write_text("version 1.0\n0\tc.map\t3\t1\t1\t0\t1\t0\t0\n0\tc.map\t3\t1\t0\t0\t2\t0\t2\n")
    s = pipeline.bench(scen, planners=("rrt_connect",), robot_radius=0.2, time_budget=5.0)
    (row,) = s["planners"]
    assert s["pairs"] == 2 and row["success_rate"] == 1.0
    assert row["exact_ratio"] == pytest.approx(1.0, abs=1e-3)  # the pair of length 0 left out
