"""worlds: the built-in library, file formats, strict validation and round trips."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from potnav import worlds
from potnav.worlds import Circle, Obstacle, World, WorldError

BAD = Path(__file__).parent / "bad_worlds"

DESIGN_WORLDS = {
    "open",
    "u_trap",
    "narrow_gap",
    "corridor",
    "goal_near_obstacle",
    "saddle",
    "cluttered",
    "maze",
    "sphere_world",
    "bugtrap",
}


def test_builtin_names_include_every_world_of_the_design():
    assert DESIGN_WORLDS <= set(worlds.names())


@pytest.mark.parametrize("name", sorted(worlds.names()))
def test_builtin_world_loads_with_description_and_expectation(name):
    w = worlds.load(name)
    assert w.name == name
    assert len(w.description) > 40
    assert w.expect in worlds.EXPECTATIONS
    assert worlds.validate(w) is w


def test_cluttered_is_the_seeded_generator_output_with_20_boxes_and_80_edges():
    shipped = worlds.load("cluttered")
    assert shipped == worlds.cluttered(worlds.CLUTTERED_SEED)
    assert len(shipped.obstacles) == 20
    assert sum(len(o.shape.exterior.coords) - 1 for o in shipped.obstacles) == 80


def test_random_world_is_a_function_of_its_seed():
    kinds = ("box", "rotated", "circle", "polygon", "l_shape")
    a = worlds.random_world(7, 12, kinds=kinds)
    assert a == worlds.random_world(7, 12, kinds=kinds)
    assert a != worlds.random_world(8, 12, kinds=kinds)


def test_non_convex_polygon_with_hole_and_wkt_and_circle_load(tmp_path):
    data = {
        "name": "mix",
        "bounds": [0, 0, 10, 10],
        "robot_radius": 0.1,
        "start": [1, 1],
        "goal": [9, 9],
        "obstacles": [
            {
                "id": "u",
                "polygon": [
                    [4, 3],
                    [6, 3],
                    [6, 7],
                    [4, 7],
                    [4, 6.4],
                    [5.4, 6.4],
                    [5.4, 3.6],
                    [4, 3.6],
                ],
            },
            {
                "id": "ring",
                "polygon": [[1, 6], [3, 6], [3, 8], [1, 8]],
                "holes": [[[1.5, 6.5], [2.5, 6.5], [2.5, 7.5], [1.5, 7.5]]],
            },
            {"id": "post", "circle": {"center": [2, 3], "radius": 0.5}},
            {"id": "slab", "wkt": "POLYGON ((7 1, 8 1, 8 2, 7 2, 7 1))"},
        ],
    }
    path = tmp_path / "mix.json"
    path.write_text(json.dumps(data))
    w = worlds.load(path)
    assert [o.id for o in w.obstacles] == ["u", "ring", "post", "slab"]
    assert not w.obstacle("u").shape.equals(w.obstacle("u").shape.convex_hull)
    assert len(w.obstacle("ring").shape.interiors) == 1
    assert w.obstacle("post").shape == Circle((2.0, 3.0), 0.5)
    assert w.obstacle("slab").shape.equals(shapely.box(7, 1, 8, 2))
    # The hole is free space: the inside of the ring is not inside the obstacle.
    assert w.obstacle("ring").distance((2.0, 7.0)) == pytest.approx(0.5)
    assert w.obstacle("ring").distance((1.2, 7.0)) == pytest.approx(-0.2)


def test_geojson_feature_collection_reads_as_the_same_world(tmp_path):
    ref = worlds.load("u_trap")
    shell = [list(c) for c in ref.obstacles[0].shape.exterior.coords]
    data = {
        "type": "FeatureCollection",
        "bbox": list(ref.bounds),
        "properties": {
            "name": "u_trap",
            "description": ref.description,
            "expect": ref.expect,
            "robot_radius": ref.robot_radius,
        },
        "features": [
            {
                "type": "Feature",
                "id": "u",
                "properties": {},
                "geometry": {"type": "Polygon", "coordinates": [shell]},
            },
            {
                "type": "Feature",
                "properties": {"role": "start"},
                "geometry": {"type": "Point", "coordinates": list(ref.start)},
            },
            {
                "type": "Feature",
                "properties": {"role": "goal"},
                "geometry": {"type": "Point", "coordinates": list(ref.goal)},
            },
        ],
    }
    path = tmp_path / "u.geojson"
    path.write_text(json.dumps(data))
    assert worlds.load(path) == ref


def test_geojson_point_with_radius_is_a_circle(tmp_path):
    data = {
        "type": "FeatureCollection",
        "bbox": [0, 0, 10, 10],
        "features": [
            {
                "type": "Feature",
                "id": "post",
                "properties": {"radius": 1.5},
                "geometry": {"type": "Point", "coordinates": [5, 5]},
            },
            {
                "type": "Feature",
                "properties": {"role": "start"},
                "geometry": {"type": "Point", "coordinates": [1, 1]},
            },
            {
                "type": "Feature",
                "properties": {"role": "goal"},
                "geometry": {"type": "Point", "coordinates": [9, 9]},
            },
        ],
    }
    path = tmp_path / "c.geojson"
    path.write_text(json.dumps(data))
    w = worlds.load(path)
    assert w.name == "c" and w.obstacles == (Obstacle("post", Circle((5.0, 5.0), 1.5)),)


@pytest.mark.parametrize("name", sorted(worlds.names()))
def test_json_round_trip_of_builtin_world_is_identity(name, tmp_path):
    w = worlds.load(name)
    assert worlds.load(worlds.save(w, tmp_path / f"{name}.json")) == w


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    n=st.integers(0, 10),
    kinds=st.sets(st.sampled_from(["box", "rotated", "circle", "polygon", "l_shape"]), min_size=1),
)
def test_json_round_trip_of_random_world_is_identity(seed, n, kinds):
    w = worlds.random_world(seed, n, kinds=tuple(sorted(kinds)), gap=0.2)
    text = json.dumps(worlds.to_dict(w))
    assert worlds.from_dict(json.loads(text), "roundtrip") == w


# Every bad file, the words its one-line message must carry, and the obstacle it names.
BAD_TABLE = [
    ("unparseable.json", "not valid JSON", None),
    ("empty_file.json", "not valid JSON", None),
    ("not_an_object.json", "must be a JSON object", None),
    ("unknown_key.json", "unknown key(s) 'colour'", None),
    ("unknown_obstacle_key.json", "unknown key(s) 'height'", "o1"),
    ("two_vertices.json", "2 distinct vertices", "o1"),
    ("empty_polygon.json", "0 distinct vertices", "o1"),
    ("nan_coordinate.json", "must be finite", "o1"),
    ("infinite_coordinate.json", "goal y must be finite", None),
    ("huge_coordinate.json", "out of range", "o1"),
    ("string_coordinate.json", "must be a number", "o1"),
    ("boolean_coordinate.json", "start x must be a number", None),
    ("bow_tie.json", "Self-intersection at (4.5, 4.5)", "o3"),
    ("collinear_polygon.json", "Self-intersection", "flat"),
    ("hole_outside_shell.json", "Hole lies outside shell", "o1"),
    ("empty_wkt.json", "empty geometry", "o1"),
    ("bad_wkt.json", "unreadable WKT", "o1"),
    ("wkt_multipolygon.json", "wkt must be a POLYGON, got MultiPolygon", "o1"),
    ("negative_radius.json", "circle radius must be positive", "post"),
    ("zero_radius.json", "circle radius must be positive", "post"),
    ("circle_with_holes.json", "'holes' goes with 'polygon' only", "post"),
    ("two_shapes.json", "exactly one of", "o1"),
    ("missing_id.json", "needs a non-empty string 'id'", None),
    ("duplicate_ids.json", "duplicate id", "o1"),
    ("start_inside_obstacle.json", "start (1, 1) is inside the obstacle", "block"),
    ("goal_inside_inflated_obstacle.json", "inflated by the robot radius", "post"),
    ("start_out_of_bounds.json", "start (-1, 5) is outside the bounds", None),
    ("goal_out_of_bounds.json", "goal (9.95, 5) is outside the bounds", None),
    ("missing_start.json", "missing key 'start'", None),
    ("bad_bounds.json", "xmin < xmax", None),
    ("negative_robot_radius.json", "robot_radius must be >= 0", None),
    ("unknown_expect.json", "unknown expect 'flies'", None),
    ("unclosed_ring.geojson", "ring 0 is not closed", "ring"),
    ("linestring.geojson", "unsupported geometry type 'LineString'", "line"),
    ("no_bounds.geojson", "missing key 'bounds'", None),
]


def test_bad_corpus_is_complete():
    assert {f for f, _, _ in BAD_TABLE} == {p.name for p in BAD.iterdir()}
    assert len(BAD_TABLE) >= 20


@pytest.mark.parametrize("fname,words,obstacle", BAD_TABLE)
def test_bad_world_raises_one_line_world_error_naming_file_and_problem(fname, words, obstacle):
    path = BAD / fname
    with pytest.raises(WorldError) as info:
        worlds.load(path)
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith(str(path) + ": ")
    assert words in msg
    if obstacle is not None:
        assert f"obstacle {obstacle!r}: " in msg
    assert isinstance(info.value, ValueError)


def test_unknown_name_lists_the_builtins():
    with pytest.raises(WorldError, match=r"no_such_world: no such built-in world or file .*u_trap"):
        worlds.load("no_such_world")


def test_world_built_in_code_is_validated_as_strictly():
    w = World(
        "w",
        (0, 0, 10, 10),
        (5.0, 5.0),
        (9.0, 9.0),
        (Obstacle("o", Circle((5.0, 5.0), 1.0)),),
        robot_radius=0.1,
    )
    with pytest.raises(WorldError, match=r"w: obstacle 'o': start \(5, 5\) is inside"):
        worlds.validate(w)
    bad = shapely.Polygon([(4, 4), (5, 5), (5, 4), (4, 5)])
    with pytest.raises(WorldError, match=r"obstacle 'b': Self-intersection"):
        worlds.validate(World("w", (0, 0, 10, 10), (1.0, 1.0), (9.0, 9.0), (Obstacle("b", bad),)))


def test_validation_refuses_the_first_problem_in_obstacle_order():
    """The polygons are checked together (shapely's vectorised calls), yet the error is the
    one the first offending obstacle gives alone, as a world file's would be: a vertex
    with z, beyond range, NaN or an empty shape at obstacle 1 of 3, a duplicate id before
    a bad shape and after one, and the start inside a later obstacle than the goal."""
    box = lambda x, y: shapely.box(x, y, x + 1, y + 1)  # noqa: E731
    z = shapely.Polygon([(4, 4, 1), (5, 4, 1), (5, 5, 1)])
    with np.errstate(invalid="ignore"):
        nan = shapely.Polygon([(4, 4), (5, 4), (np.nan, 5)])
    cases = [
        ([("a", box(6, 6)), ("z", z), ("c", box(2, 6))], "'z': polygon vertex must be a pair"),
        ([("a", box(6, 6)), ("n", nan), ("c", box(2, 6))], "'n': Invalid Coordinate at (nan, 5)"),
        (
            [("a", box(6, 6)), ("far", shapely.box(4, 4, 5, 2e6)), ("c", box(2, 6))],
            "'far': polygon vertex y = 2000000.0 is out of range",
        ),
        ([("a", box(6, 6)), ("e", shapely.Polygon()), ("c", box(2, 6))], "'e': empty geometry"),
        ([("a", box(6, 6)), ("a", box(2, 6)), ("z", z)], "'a': duplicate id"),
        ([("z", z), ("a", box(6, 6)), ("a", box(2, 6))], "'z': polygon vertex must be a pair"),
        (
            [("a", box(6, 6)), ("goal", box(8.5, 8.5)), ("start", box(0.5, 0.5))],
            "'start': start (1, 1) is inside",
        ),
    ]
    for obstacles, message in cases:
        w = World(
            "w", (0, 0, 10, 10), (1.0, 1.0), (9.0, 9.0), tuple(Obstacle(*o) for o in obstacles)
        )
        with pytest.raises(WorldError) as info:
            worlds.validate(w)
        assert str(info.value).startswith(f"w: obstacle {message}"), (message, str(info.value))


def test_world_signed_distance_reference():
    w = worlds.load("saddle")
    assert w.signed_distance((5.0, 5.0)) == pytest.approx(-1.0)
    assert w.signed_distance((3.0, 5.0)) == pytest.approx(1.0)
    assert w.signed_distance((0.5, 9.0)) == pytest.approx(0.5)
