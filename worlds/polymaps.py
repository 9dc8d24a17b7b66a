"""The Shortest Path Lab's polygon maps (``.poly``), read and written exactly.

The format (the any-angle benchmarks of Harabor, Grastien, Cui and Shen)::

    polygon 1
    <number of enclosures> <number of obstacles>
    n x1 y1 x2 y2 ... xn yn        (one polygon per line: the enclosures, then the obstacles)

The two counts may also stand on lines of their own. Coordinates have y up. An enclosure
runs counter-clockwise and bounds free space; an obstacle runs clockwise. potnav's world
is the enclosures' bounding box: what of it no enclosure covers is an obstacle (the
complement, one obstacle per part), and each obstacle polygon is one. A ring that runs the
wrong way is refused, not reversed: the orientation is how the file says which side is
free. The file names no start, goal or robot: the robot is a point unless told otherwise,
and the start and goal default to the free points nearest the lower left and the upper
right corner, a fiftieth of the box's smaller side clear of every wall (less where the
corridors are narrower).
"""

from __future__ import annotations

import math
from pathlib import Path

import shapely
from shapely.geometry import Point, Polygon, box

from potnav.worlds.checks import show
from potnav.worlds.io import MAX_COORD, MAX_NAME_LENGTH, Where, WorldError, read_text, validate
from potnav.worlds.model import Obstacle, World

__all__ = ["parse_poly", "read_poly", "write_poly"]

#: The most vertices of one polygon line.
MAX_VERTICES = 1_000_000


def _err(where: Where, line: int, problem: str) -> WorldError:
    return where.error(f"line {line}: {problem}")


def _ring(where, k, line, kind):
    words = line.split()
    try:
        n = int(words[0])
    except (ValueError, IndexError):
        raise _err(
            where, k, f"a polygon line starts with its vertex count, got {show(line)}"
        ) from None
    if not 3 <= n <= MAX_VERTICES:
        raise _err(where, k, f"a polygon has 3 to {MAX_VERTICES} vertices, got {n}")
    if len(words) != 2 * n + 1:
        raise _err(
            where, k, f"{n} vertices need {2 * n} coordinates, the line has {len(words) - 1}"
        )
    try:
        xy = [float(v) for v in words[1:]]
    except ValueError:
        bad = next(v for v in words[1:] if not _is_float(v))
        raise _err(where, k, f"a coordinate must be a number, got {show(bad)}") from None
    if not all(math.isfinite(v) and abs(v) <= MAX_COORD for v in xy):
        raise _err(where, k, f"coordinates must be finite, |value| <= {MAX_COORD:g}")
    pts = list(zip(xy[0::2], xy[1::2]))
    poly = Polygon(pts)
    reason = shapely.is_valid_reason(poly)
    if reason != "Valid Geometry":
        raise _err(where, k, f"the {kind} is not a valid polygon ({reason})")
    ccw = poly.exterior.is_ccw
    if kind == "enclosure" and not ccw:
        raise _err(where, k, "an enclosure must run counter-clockwise (it runs clockwise)")
    if kind == "obstacle" and ccw:
        raise _err(where, k, "an obstacle must run clockwise (it runs counter-clockwise)")
    return poly


def _is_float(v: str) -> bool:
    try:
        float(v)
    except ValueError:
        return False
    return True


def parse_poly(
    text: str,
    source: str = "<poly>",
    *,
    name: str = "poly",
    robot_radius: float = 0.0,
    start=None,
    goal=None,
) -> World:
    """The :class:`World` of a ``.poly`` file's text (see the module docstring)."""
    where = Where(source)
    lines = [(k, ln.strip()) for k, ln in enumerate(text.split("\n"), start=1)]
    lines = [(k, ln) for k, ln in lines if ln]
    if not lines or lines[0][1].split() != ["polygon", "1"]:
        got = show(lines[0][1]) if lines else "an empty file"
        raise _err(where, lines[0][0] if lines else 1, f"expected 'polygon 1', got {got}")
    counts: list[int] = []
    i = 1
    while len(counts) < 2 and i < len(lines):
        k, ln = lines[i]
        words = ln.split()
        if len(counts) + len(words) > 2:
            break
        try:
            counts += [int(w) for w in words]
        except ValueError:
            raise _err(
                where, k, f"expected the numbers of enclosures and obstacles, got {show(ln)}"
            ) from None
        i += 1
    if len(counts) != 2:
        k = lines[i][0] if i < len(lines) else lines[-1][0] + 1
        raise _err(where, k, "expected the numbers of enclosures and obstacles (two integers)")
    n_enc, n_obs = counts
    if n_enc < 1 or n_obs < 0:
        raise _err(
            where,
            lines[i - 1][0],
            f"at least one enclosure and no negative count, got {n_enc} {n_obs}",
        )
    body = lines[i:]
    if len(body) != n_enc + n_obs:
        k = body[-1][0] if body else lines[-1][0]
        raise _err(
            where,
            k,
            f"the header counts {n_enc} enclosure(s) and {n_obs} obstacle(s), "
            f"{n_enc + n_obs} polygons, but the file has {len(body)}",
        )
    enclosures = [_ring(where, k, ln, "enclosure") for k, ln in body[:n_enc]]
    obstacles = [_ring(where, k, ln, "obstacle") for k, ln in body[n_enc:]]
    inside = shapely.union_all(enclosures)
    xmin, ymin, xmax, ymax = inside.bounds
    frame = box(xmin, ymin, xmax, ymax)
    outside = [p for p in shapely.get_parts(frame.difference(inside)) if p.area > 0]
    shapes = [Polygon(p.exterior.coords, [h.coords for h in p.interiors]) for p in outside]
    shapes += obstacles
    obs = tuple(Obstacle(f"o{j}", p) for j, p in enumerate(shapes))
    r = float(robot_radius)
    if start is None or goal is None:
        free = inside.difference(shapely.union_all(obstacles)) if obstacles else inside
        side = min(xmax - xmin, ymax - ymin)
        for share in (50, 200, 1000, 10_000):  # narrow corridors: a smaller margin
            margin = r + side / share
            room = free.buffer(-margin)
            if not room.is_empty:
                break
        else:
            raise where.error(f"no free point {margin:g} m clear of every wall for a start")
        pick = lambda q: shapely.shortest_line(room, Point(q)).coords[0]
        start = pick((xmin, ymin)) if start is None else start
        goal = pick((xmax, ymax)) if goal is None else goal
    world = World(
        name=name,
        description=f"Polygon map {name} ({n_enc} enclosure(s), {n_obs} obstacle(s))",
        bounds=(xmin, ymin, xmax, ymax),
        start=(float(start[0]), float(start[1])),
        goal=(float(goal[0]), float(goal[1])),
        obstacles=obs,
        robot_radius=r,
    )
    return validate(world, source)


def read_poly(path, *, robot_radius: float = 0.0, start=None, goal=None) -> World:
    """Reads a ``.poly`` file as a :class:`World` named after the file."""
    path = Path(path)
    name = (path.stem[:MAX_NAME_LENGTH] or "poly").replace("\\", "_")
    return parse_poly(
        read_text(path, Where(str(path))),
        str(path),
        name=name,
        robot_radius=robot_radius,
        start=start,
        goal=goal,
    )


def write_poly(world: World, path) -> Path:
    """Writes ``world`` as a ``.poly`` file: its bounds as the one enclosure, each polygon
    obstacle clockwise. Circles, holes and disk workspaces have no ``.poly`` form and are
    refused; the start, the goal and the robot are not part of the format."""
    path = Path(path)
    where = Where(str(path))
    if world.workspace is not None:
        raise where.error("a disk workspace has no .poly form (an enclosure is a polygon)")
    xmin, ymin, xmax, ymax = world.bounds
    lines = [
        "polygon 1",
        f"1 {len(world.obstacles)}",
        _line([(xmin, ymin), (xmax, ymin), (xmax, ymax), (xmin, ymax)]),
    ]
    for o in world.obstacles:
        shape = o.shape
        if not isinstance(shape, Polygon):
            raise where.at(o.id).error("a circle has no .poly form (polygons only)")
        if shape.interiors:
            raise where.at(o.id).error("a polygon with holes has no .poly form")
        ring = list(shape.exterior.coords)[:-1]
        if shape.exterior.is_ccw:
            ring = ring[::-1]
        lines.append(_line(ring))
    path.write_text("\n".join(lines) + "\n")
    return path


def _line(ring) -> str:
    return " ".join([str(len(ring))] + [f"{float(v)!r}" for xy in ring for v in xy])
