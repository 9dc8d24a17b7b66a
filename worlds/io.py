"""Reading, writing and validating worlds: the JSON world format and GeoJSON input.

The JSON world format (units are metres)::

    {"name": "u_trap", "description": "...", "expect": "local_minimum",
     "bounds": [0, 0, 10, 10], "robot_radius": 0.1, "start": [1.5, 5.0], "goal": [9.0, 5.0],
     "obstacles": [
       {"id": "u", "polygon": [[4, 3], [6, 3], [6, 7], [4, 7]], "holes": [[[4.5, 4], ...]]},
       {"id": "post", "circle": {"center": [2, 2], "radius": 0.5}},
       {"id": "slab", "wkt": "POLYGON ((7 1, 8 1, 8 2, 7 2, 7 1))"}]}

Instead of ``bounds``, ``"workspace": {"circle": {"center": [x, y], "radius": R}}`` makes the
free space a disk (its bounding box becomes the bounds): a sphere world.

A GeoJSON ``FeatureCollection`` is read too: ``Polygon`` features are obstacles, ``Point``
features with a ``radius`` property are circles, ``Point`` features with ``"role": "start"``
or ``"goal"`` place the robot; ``bbox`` gives the bounds, and a top-level ``properties``
member carries ``name``, ``description``, ``expect`` and ``robot_radius``.

Validation is strict and never repairs: every problem raises :class:`WorldError`, one line
that names the source, the obstacle and the problem.
"""

from __future__ import annotations

import json
import math
import os
import re
import stat
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from shapely.geometry import Polygon

from potnav.worlds.checks import show
from potnav.worlds.model import EXPECTATIONS, Circle, Obstacle, World

__all__ = [
    "WorldError",
    "load",
    "save",
    "names",
    "from_dict",
    "to_dict",
    "validate",
    "MAX_COORD",
    "MAX_FILE_BYTES",
    "MAX_NAME_LENGTH",
    "read_text",
    "Where",
]

#: Largest coordinate magnitude accepted, metres: far beyond any sensible world, and small
#: enough that float32 arithmetic on it stays finite (descent itself needs float64 for
#: coordinates beyond about 1 km: it refuses coarser float32 worlds with the reason).
MAX_COORD = 1.0e6
#: The largest world file read, bytes: a world of a million vertices is far smaller.
MAX_FILE_BYTES = 64 << 20
#: The longest world name: names become parts of output file names.
MAX_NAME_LENGTH = 100
#: The most digits of an integer in a world file (beyond float64's range anyway).
_MAX_DIGITS = 400

_WORLD_KEYS = {
    "name",
    "description",
    "expect",
    "bounds",
    "workspace",
    "robot_radius",
    "start",
    "goal",
    "obstacles",
}
_OBSTACLE_KEYS = {"id", "polygon", "holes", "circle", "wkt"}
_CIRCLE_KEYS = {"center", "radius"}
_GEOJSON_KEYS = {"type", "features", "bbox", "properties"}
_GEOJSON_PROPERTIES = {"name", "description", "expect", "robot_radius", "bounds"}


class WorldError(ValueError):
    """A world that cannot be used, with a one-line message naming source, obstacle, problem."""


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


class Where:
    """Builds one-line messages ``source: [obstacle 'id': ]problem``."""

    def __init__(self, source: str, obstacle: str | None = None):
        self.source, self.obstacle = source, obstacle

    def at(self, obstacle: str) -> Where:
        return Where(self.source, obstacle)

    def error(self, problem: str) -> WorldError:
        head = f"{self.source}: " + (f"obstacle {show(self.obstacle)}: " if self.obstacle else "")
        return WorldError(_one_line(head + problem))


def _number(value: Any, what: str, where: Where) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise where.error(f"{what} must be a number, got {show(value)}")
    try:
        x = float(value)
    except OverflowError:  # an integer beyond float64
        x = math.inf
    if not math.isfinite(x) and isinstance(value, float):
        raise where.error(f"{what} must be finite, got {value!r}")
    if not abs(x) <= MAX_COORD:
        raise where.error(f"{what} = {show(value)} is out of range (|value| <= {MAX_COORD:g} m)")
    return x


def _point(value: Any, what: str, where: Where) -> tuple[float, float]:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise where.error(f"{what} must be a pair [x, y], got {show(value)}")
    return (_number(value[0], f"{what} x", where), _number(value[1], f"{what} y", where))


def _ring(value: Any, what: str, where: Where) -> list[tuple[float, float]]:
    if not isinstance(value, (list, tuple)):
        raise where.error(f"{what} must be a list of [x, y] vertices, got {show(value)}")
    pts = [_point(v, f"{what} vertex {i}", where) for i, v in enumerate(value)]
    distinct = len(set(pts))
    if distinct < 3:
        raise where.error(f"{what} has {distinct} distinct vertices, at least 3 are needed")
    return pts


_REASON = re.compile(r"^(.*?)\s*\[\s*(\S+)\s+(\S+)\s*\]\s*$")


def _check_polygon(poly: Polygon, where: Where) -> Polygon:
    if poly.is_empty:
        raise where.error("empty geometry")
    reason = shapely.is_valid_reason(poly)
    if reason != "Valid Geometry":
        m = _REASON.match(reason)
        if m:
            reason = f"{m.group(1)} at ({float(m.group(2)):g}, {float(m.group(3)):g})"
        raise where.error(reason)
    return poly


def _circle(c: Any, what: str, where: Where) -> Circle:
    """``{"center": [x, y], "radius": r}`` as a :class:`Circle` (``what`` names it)."""
    if not isinstance(c, dict):
        raise where.error(f"{what} must be an object {{center, radius}}, got {show(c)}")
    unknown = sorted(set(c) - _CIRCLE_KEYS)
    if unknown or set(c) != _CIRCLE_KEYS:
        raise where.error(
            f"{what} needs exactly the keys 'center' and 'radius', got "
            f"{', '.join(map(show, sorted(c)[:5])) or 'none'}"
        )
    center = _point(c["center"], f"{what} center", where)
    radius = _number(c["radius"], f"{what} radius", where)
    if radius <= 0:
        raise where.error(f"{what} radius must be positive, got {show(c['radius'])}")
    return Circle(center, radius)


def _workspace(w: Any, where: Where) -> Circle:
    """``{"circle": {"center": [x, y], "radius": R}}``: a disk workspace."""
    if not isinstance(w, dict) or set(w) != {"circle"}:
        raise where.error(
            'workspace must be an object {"circle": {"center": [x, y], '
            f'"radius": R}}, got {show(w)}'
        )
    return _circle(w["circle"], "workspace circle", where)


def disk_bounds(disk: Circle) -> tuple[float, float, float, float]:
    """The bounding box ``(xmin, ymin, xmax, ymax)`` of a disk workspace: its bounds."""
    (cx, cy), r = disk.center, disk.radius
    return (cx - r, cy - r, cx + r, cy + r)


def _obstacle(spec: Any, index: int, where: Where) -> Obstacle:
    if not isinstance(spec, dict):
        raise where.error(f"obstacle {index} must be an object, got {show(spec)}")
    oid = spec.get("id")
    if not isinstance(oid, str) or not oid.strip():
        raise where.error(f"obstacle {index} needs a non-empty string 'id', got {show(oid)}")
    where = where.at(oid)
    unknown = sorted(set(spec) - _OBSTACLE_KEYS)
    if unknown:
        raise where.error(
            f"unknown key(s) {', '.join(map(show, unknown[:5]))} "
            f"(allowed: {', '.join(sorted(_OBSTACLE_KEYS))})"
        )
    kinds = [k for k in ("polygon", "circle", "wkt") if k in spec]
    if len(kinds) != 1:
        raise where.error(
            "needs exactly one of 'polygon', 'circle', 'wkt', got "
            + (", ".join(kinds) if kinds else "none")
        )
    kind = kinds[0]
    if "holes" in spec and kind != "polygon":
        raise where.error("'holes' goes with 'polygon' only")
    if kind == "circle":
        return Obstacle(oid, _circle(spec["circle"], "circle", where))
    if kind == "wkt":
        text = spec["wkt"]
        if not isinstance(text, str):
            raise where.error(f"wkt must be a string, got {show(text)}")
        try:
            geom = shapely.from_wkt(text)
        except Exception as e:  # shapely raises its own GEOSException types
            raise where.error(f"unreadable WKT: {e}") from e
        if geom.geom_type != "Polygon":
            raise where.error(f"wkt must be a POLYGON, got {geom.geom_type}")
        if geom.is_empty:
            raise where.error("empty geometry")
        if geom.has_z:
            raise where.error("wkt must be 2-D, got Z coordinates")
        # Route the coordinates through the same checks as a polygon given as a list.
        shell = [list(c) for c in geom.exterior.coords]
        holes = [[list(c) for c in r.coords] for r in geom.interiors]
        return _polygon_obstacle(oid, shell, holes, where)
    holes = spec.get("holes", [])
    if not isinstance(holes, (list, tuple)):
        raise where.error(f"holes must be a list of rings, got {show(holes)}")
    return _polygon_obstacle(oid, spec["polygon"], holes, where)


def _polygon_obstacle(oid: str, shell: Any, holes: Any, where: Where) -> Obstacle:
    shell = _ring(shell, "polygon", where)
    holes = [_ring(h, f"hole {i}", where) for i, h in enumerate(holes)]
    try:
        poly = Polygon(shell, holes)
    except Exception as e:
        raise where.error(f"cannot build polygon: {e}") from e
    return Obstacle(oid, _check_polygon(poly, where))


def from_dict(data: Any, source: str = "<dict>") -> World:
    """Builds and validates a :class:`World` from a world-format dict.

    Raises:
      WorldError: naming ``source``, the obstacle (if any) and the problem.
    """
    where = Where(source)
    if not isinstance(data, dict):
        raise where.error(f"a world must be a JSON object, got {type(data).__name__}")
    unknown = sorted(set(data) - _WORLD_KEYS)
    if unknown:
        raise where.error(
            f"unknown key(s) {', '.join(map(show, unknown[:5]))} "
            f"(allowed: {', '.join(sorted(_WORLD_KEYS))})"
        )
    for key in ("name", "start", "goal"):
        if key not in data:
            raise where.error(f"missing key {key!r}")
    if ("bounds" in data) == ("workspace" in data):
        raise where.error(
            "give the free space once: 'bounds' (a rectangle) or 'workspace' (a disk), not both"
            if "bounds" in data
            else "missing key 'bounds' (or 'workspace', a disk)"
        )
    name = _check_name(data["name"], where)
    description = data.get("description", "")
    if not isinstance(description, str):
        raise where.error(f"description must be a string, got {show(description)}")
    expect = data.get("expect", "")
    if not isinstance(expect, str):
        raise where.error(f"expect must be a string, got {show(expect)}")
    workspace = None
    if "workspace" in data:
        workspace = _workspace(data["workspace"], where)
        bounds = disk_bounds(workspace)
    else:
        b = data["bounds"]
        if not isinstance(b, (list, tuple)) or len(b) != 4:
            raise where.error(f"bounds must be [xmin, ymin, xmax, ymax], got {show(b)}")
        bounds = tuple(_number(v, f"bounds[{i}]", where) for i, v in enumerate(b))
    radius = _number(data.get("robot_radius", 0.0), "robot_radius", where)
    obstacles = data.get("obstacles", [])
    if not isinstance(obstacles, (list, tuple)):
        raise where.error(f"obstacles must be a list, got {type(obstacles).__name__}")
    world = World(
        name=name,
        description=description,
        expect=expect,
        bounds=bounds,
        robot_radius=radius,
        start=_point(data["start"], "start", where),
        goal=_point(data["goal"], "goal", where),
        obstacles=tuple(_obstacle(o, i, where) for i, o in enumerate(obstacles)),
        workspace=workspace,
    )
    return validate(world, source)


def _check_name(name: Any, where: Where) -> str:
    """A name is part of output file names: no path separator, no control character, not
    ``.`` or ``..``, at most :data:`MAX_NAME_LENGTH` characters."""
    if not isinstance(name, str) or not name.strip():
        raise where.error(f"name must be a non-empty string, got {show(name)}")
    if len(name) > MAX_NAME_LENGTH:
        raise where.error(f"name is {len(name)} characters long, at most {MAX_NAME_LENGTH}")
    bad = sorted({c for c in name if c in "/\\" or ord(c) < 32 or ord(c) == 127})
    if bad or name.strip() in (".", ".."):
        raise where.error(
            f"name {show(name)} may not contain a path separator or a control "
            "character, nor be '.' or '..' (names become file names)"
        )
    return name


def validate(world: World, source: str | None = None) -> World:
    """Checks a :class:`World` built in code as strictly as one read from a file.

    Returns the world unchanged; raises :class:`WorldError` on the first problem.
    """
    named = isinstance(world.name, str) and 0 < len(world.name) <= MAX_NAME_LENGTH
    where = Where(source or (world.name if named else "<world>"))
    _check_name(world.name, where)
    if not isinstance(world.bounds, (list, tuple)) or len(world.bounds) != 4:
        raise where.error(f"bounds must be (xmin, ymin, xmax, ymax), got {show(world.bounds)}")
    xmin, ymin, xmax, ymax = world.bounds
    for i, v in enumerate(world.bounds):
        _number(v, f"bounds[{i}]", where)
    if not (xmin < xmax and ymin < ymax):
        raise where.error(f"bounds {list(world.bounds)} must satisfy xmin < xmax and ymin < ymax")
    r = _number(world.robot_radius, "robot_radius", where)
    if r < 0:
        raise where.error(f"robot_radius must be >= 0, got {r!r}")
    if 2 * r >= min(xmax - xmin, ymax - ymin):
        raise where.error(f"robot_radius {r!r} does not fit in the bounds")
    disk = world.workspace
    if disk is not None:
        if not isinstance(disk, Circle):
            raise where.error(f"workspace must be a Circle or None, got {type(disk).__name__}")
        _point(disk.center, "workspace center", where)
        if not _number(disk.radius, "workspace radius", where) > 0:
            raise where.error(f"workspace radius must be positive, got {disk.radius!r}")
        if tuple(map(float, world.bounds)) != disk_bounds(disk):
            raise where.error(
                f"bounds {list(world.bounds)} must be the disk workspace's "
                f"bounding box {list(disk_bounds(disk))}"
            )
    if world.expect and world.expect not in EXPECTATIONS:
        raise where.error(f"unknown expect {show(world.expect)} (known: {', '.join(EXPECTATIONS)})")
    # The polygons' shapes and vertices are checked together (shapely's vectorised calls:
    # a map's thousands of boxes), then every obstacle in order: the first whose own
    # checks fail is checked alone, for its message.
    suspect = _suspect_polygons(world.obstacles)
    seen = set()
    for k, o in enumerate(world.obstacles):
        if not isinstance(o, Obstacle):
            raise where.error(f"obstacles must be Obstacle instances, got {type(o).__name__}")
        if o.id in seen:
            raise where.at(o.id).error("duplicate id")
        seen.add(o.id)
        if o.is_circle:
            _point(o.shape.center, "circle center", where.at(o.id))
            if not _number(o.shape.radius, "circle radius", where.at(o.id)) > 0:
                raise where.at(o.id).error(
                    f"circle radius must be positive, got {o.shape.radius!r}"
                )
        elif isinstance(o.shape, Polygon):
            if suspect[k]:
                _check_polygon(o.shape, where.at(o.id))
                for ring in [o.shape.exterior, *o.shape.interiors]:
                    for c in ring.coords:
                        _point(c, "polygon vertex", where.at(o.id))
        else:
            raise where.at(o.id).error(
                f"shape must be a Polygon or Circle, got {type(o.shape).__name__}"
            )
        if disk is not None:
            _check_inside(o, disk, where.at(o.id))
    for label, q in (("start", world.start), ("goal", world.goal)):
        x, y = _point(q, label, where)
        if disk is not None:
            if world.wall_distance((x, y)) <= r:
                (cx, cy), r0 = disk.center, disk.radius
                raise where.error(
                    f"{label} ({x:g}, {y:g}) is outside the disk workspace "
                    f"(centre ({cx:g}, {cy:g}), radius {r0:g}) shrunk by the "
                    f"robot radius {r:g}"
                )
        elif min(x - xmin, xmax - x, y - ymin, ymax - y) <= r:
            raise where.error(
                f"{label} ({x:g}, {y:g}) is outside the bounds "
                f"{list(world.bounds)} shrunk by the robot radius {r:g}"
            )
        inside = _obstacle_distances(world.obstacles, (x, y)) <= r
        if inside.any():
            o = world.obstacles[int(np.argmax(inside))]
            raise where.at(o.id).error(
                f"{label} ({x:g}, {y:g}) is inside the obstacle inflated by the robot radius {r:g}"
            )
    return world


def _suspect_polygons(obstacles) -> np.ndarray:
    """``[n]`` bool: the polygon obstacles whose shape or vertices some check may refuse
    (empty, invalid, a vertex that is not a finite pair within :data:`MAX_COORD`), by
    shapely's vectorised calls; False for the rest (circles and other shapes are checked
    alone)."""
    out = np.zeros(len(obstacles), bool)
    k = np.array(
        [
            i
            for i, o in enumerate(obstacles)
            if isinstance(o, Obstacle) and isinstance(o.shape, Polygon)
        ],
        dtype=np.int64,
    )
    if not len(k):
        return out
    geoms = np.array([obstacles[i].shape for i in k], dtype=object)
    bad = shapely.is_empty(geoms) | ~shapely.is_valid(geoms) | shapely.has_z(geoms)
    xy, part = shapely.get_coordinates(geoms, return_index=True)
    off = ~np.all(np.isfinite(xy) & (np.abs(xy) <= MAX_COORD), axis=1)
    bad[np.unique(part[off])] = True
    out[k] = bad
    return out


def _obstacle_distances(obstacles, q) -> np.ndarray:
    """``[n]``: each obstacle's signed distance from ``q`` where the point is outside it,
    at most 0 inside (polygons by one vectorised shapely call)."""
    d = np.empty(len(obstacles))
    polys = [i for i, o in enumerate(obstacles) if not o.is_circle]
    if polys:
        d[polys] = shapely.distance(
            np.array([obstacles[i].shape for i in polys], dtype=object), shapely.Point(q)
        )
    for i, o in enumerate(obstacles):
        if o.is_circle:
            d[i] = o.distance(q)
    return d


def _check_inside(o: Obstacle, disk: Circle, where: Where) -> None:
    """An obstacle of a disk workspace lies inside the disk (the disk is convex: a polygon
    is inside when its vertices are)."""
    (cx, cy), r0 = disk.center, disk.radius
    if o.is_circle:
        (x, y), r = o.shape.center, o.shape.radius
        reach = math.hypot(x - cx, y - cy) + r
    else:
        reach = max(math.hypot(x - cx, y - cy) for x, y, *_ in o.shape.exterior.coords)
    if reach > r0:
        raise where.error(
            f"lies outside the disk workspace (centre ({cx:g}, {cy:g}), "
            f"radius {r0:g}): it reaches {reach:g} m from the centre"
        )


def to_dict(world: World) -> dict:
    """The world-format dict of ``world`` (polygons as vertex lists; exact round trip)."""
    obstacles = []
    for o in world.obstacles:
        if o.is_circle:
            obstacles.append(
                {"id": o.id, "circle": {"center": list(o.shape.center), "radius": o.shape.radius}}
            )
        else:
            entry = {"id": o.id, "polygon": [list(c) for c in o.shape.exterior.coords[:-1]]}
            if o.shape.interiors:
                entry["holes"] = [[list(c) for c in r.coords[:-1]] for r in o.shape.interiors]
            obstacles.append(entry)
    if world.workspace is not None:
        space = {
            "workspace": {
                "circle": {"center": list(world.workspace.center), "radius": world.workspace.radius}
            }
        }
    else:
        space = {"bounds": list(world.bounds)}
    return {
        "name": world.name,
        "description": world.description,
        "expect": world.expect,
        **space,
        "robot_radius": world.robot_radius,
        "start": list(world.start),
        "goal": list(world.goal),
        "obstacles": obstacles,
    }


def _from_geojson(data: dict, where: Where, default_name: str) -> World:
    unknown = sorted(set(data) - _GEOJSON_KEYS)
    if unknown:
        raise where.error(
            f"unknown FeatureCollection key(s) {', '.join(map(show, unknown[:5]))} "
            f"(allowed: {', '.join(sorted(_GEOJSON_KEYS))})"
        )
    props = data.get("properties", {})
    if props is None:
        props = {}
    if not isinstance(props, dict):
        raise where.error("FeatureCollection 'properties' must be an object")
    unknown = sorted(set(props) - _GEOJSON_PROPERTIES)
    if unknown:
        raise where.error(
            f"unknown world propert(y/ies) {', '.join(map(show, unknown[:5]))} "
            f"(allowed: {', '.join(sorted(_GEOJSON_PROPERTIES))})"
        )
    out: dict[str, Any] = {"name": props.get("name", default_name), "obstacles": []}
    for key in ("description", "expect", "robot_radius"):
        if key in props:
            out[key] = props[key]
    if "bbox" in data and "bounds" in props:
        raise where.error("give the bounds once: 'bbox' or properties 'bounds', not both")
    if "bbox" in data or "bounds" in props:
        out["bounds"] = data["bbox"] if "bbox" in data else props["bounds"]
    features = data.get("features")
    if not isinstance(features, list):
        raise where.error("FeatureCollection needs a 'features' list")
    for i, f in enumerate(features):
        label = f"feature {i}"
        if not isinstance(f, dict) or f.get("type") != "Feature":
            raise where.error(f"{label} must be a GeoJSON Feature")
        fprops = f.get("properties", {})
        if fprops is None:
            fprops = {}
        if not isinstance(fprops, dict):
            raise where.error(
                f"{label}: 'properties' must be an object, got {type(fprops).__name__}"
            )
        fprops = dict(fprops)
        geom = f.get("geometry")
        if not isinstance(geom, dict):
            raise where.error(f"{label} has no geometry")
        gtype, coords = geom.get("type"), geom.get("coordinates")
        role = fprops.pop("role", None)
        fid = f.get("id", fprops.pop("id", None))
        if role in ("start", "goal"):
            if gtype != "Point":
                raise where.error(f"{label}: the {role} must be a Point, got {gtype}")
            if role in out:
                raise where.error(f"{label}: a second {role}")
            out[role] = coords
            continue
        if role is not None:
            raise where.error(f"{label}: unknown role {show(role)} (known: start, goal)")
        if fid is None:
            fid = f"f{i}"
        if isinstance(fid, bool) or not isinstance(fid, (str, int)):
            raise where.error(f"{label}: the id must be a string or an integer, got {show(fid)}")
        fid = str(fid)
        if gtype == "Polygon":
            if fprops:
                raise where.at(fid).error(
                    f"unknown propert(y/ies) {', '.join(map(show, sorted(fprops)[:5]))}"
                )
            if not isinstance(coords, list) or not coords:
                raise where.at(fid).error("Polygon needs at least one ring")
            for j, ring in enumerate(coords):
                if not isinstance(ring, list) or len(ring) < 1 or ring[0] != ring[-1]:
                    raise where.at(fid).error(
                        f"ring {j} is not closed (GeoJSON rings repeat their first position last)"
                    )
            out["obstacles"].append({"id": fid, "polygon": coords[0], "holes": coords[1:]})
        elif gtype == "Point":
            if set(fprops) != {"radius"}:
                raise where.at(fid).error(
                    "a Point obstacle needs exactly the property 'radius'"
                    " (or a 'role' of start or goal)"
                )
            out["obstacles"].append(
                {"id": fid, "circle": {"center": coords, "radius": fprops["radius"]}}
            )
        else:
            raise where.at(fid).error(
                f"unsupported geometry type {show(gtype)} (Polygon, or Point with a radius)"
            )
    return from_dict(out, where.source)


def _library():
    return resources.files("potnav.worlds") / "library"


def names() -> list[str]:
    """The names of the built-in worlds, sorted."""
    return sorted(p.name[:-5] for p in _library().iterdir() if p.name.endswith(".json"))


class _Refused(Exception):
    """A JSON construct a world file may not hold (raised from the decoder's hooks)."""


def _unique_keys(pairs):
    out = {}
    for k, v in pairs:
        if k in out:
            raise _Refused(f"duplicate key {show(k)} (each key once)")
        out[k] = v
    return out


def _integer(text: str):
    if len(text.lstrip("-")) > _MAX_DIGITS:
        raise _Refused(f"an integer of {len(text.lstrip('-'))} digits (at most {_MAX_DIGITS})")
    return int(text)


def _read_json(text: str, where: Where) -> Any:
    try:
        return json.loads(
            text,
            parse_constant=lambda c: float(c),
            parse_int=_integer,
            object_pairs_hook=_unique_keys,
        )
    except json.JSONDecodeError as e:
        raise where.error(f"not valid JSON: {e.msg} at line {e.lineno} column {e.colno}") from e
    except _Refused as e:
        raise where.error(f"not a world file: {e}") from None
    except RecursionError:
        raise where.error("not a world file: JSON nested too deeply") from None


def read_text(path: Path, where) -> str:
    """The text of a regular file of at most :data:`MAX_FILE_BYTES`: a FIFO, a device or a
    folder is refused before it is opened (a FIFO blocks, ``/dev/zero`` never ends)."""
    try:
        mode = os.stat(path).st_mode
        if not stat.S_ISREG(mode):
            kind = (
                "a folder"
                if stat.S_ISDIR(mode)
                else "a FIFO"
                if stat.S_ISFIFO(mode)
                else "a device"
                if stat.S_ISCHR(mode) or stat.S_ISBLK(mode)
                else "a socket"
                if stat.S_ISSOCK(mode)
                else "not a regular file"
            )
            raise where.error(f"cannot read: {kind}, not a regular file")
        with open(path, "rb") as f:
            raw = f.read(MAX_FILE_BYTES + 1)
    except OSError as e:
        raise where.error(f"cannot read: {e.strerror or e}") from e
    if len(raw) > MAX_FILE_BYTES:
        raise where.error(
            f"cannot read: larger than {MAX_FILE_BYTES >> 20} MiB, the most a world file may be"
        )
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise where.error(f"cannot read: not UTF-8 text ({e.reason} at byte {e.start})") from e


def load(source: str | Path | World) -> World:
    """Loads a world: a built-in name, a ``.json`` world file or a GeoJSON file.

    Args:
      source: a name from :func:`names`, a path, or a :class:`World` (validated and returned).

    Returns:
      The validated :class:`World`.

    Raises:
      WorldError: one line naming the file, the obstacle and the problem.

    Examples:
      >>> from potnav import worlds
      >>> w = worlds.load("u_trap")
      >>> w.expect
      'local_minimum'
    """
    if isinstance(source, World):
        return validate(source)
    text_source = str(source)
    if isinstance(source, str) and source in names():
        where = Where(source)
        text = (_library() / f"{source}.json").read_text()
        return from_dict(_read_json(text, where), source)
    path = Path(source)
    where = Where(text_source)
    try:
        exists = path.exists()
    except OSError as e:  # e.g. a name too long for the file system
        raise where.error(f"cannot read: {e.strerror or e}") from e
    if not exists:
        raise WorldError(
            f"{text_source}: no such built-in world or file (built-in: {', '.join(names())})"
        )
    data = _read_json(read_text(path, where), where)
    if isinstance(data, dict) and data.get("type") == "FeatureCollection":
        stem = path.stem  # the default name: the file's, when it is a valid name
        try:
            _check_name(stem, where)
        except WorldError:
            stem = "world"
        return _from_geojson(data, where, stem)
    return from_dict(data, text_source)


def save(world: World, path: str | Path) -> Path:
    """Writes ``world`` as a JSON world file; ``load(path) == world``."""
    path = Path(path)
    validate(world, str(path))
    path.write_text(json.dumps(to_dict(world), indent=1) + "\n")
    return path
