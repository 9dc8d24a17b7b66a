"""MovingAI grid maps and scenarios: the benchmark sets of grid path planning, read exactly.

The **map** format (``.map``; Sturtevant, *Benchmarks for Grid-Based Pathfinding*, 2012)::

    type octile
    height H
    width W
    map
    <H rows of W characters>

A cell is passable when it is ``.`` (ground), ``G`` (ground) or ``S`` (swamp: passable, at a
cost the octile optima ignore). ``@`` and ``O`` (out of bounds), ``T`` (trees) and ``W``
(water) are blocked: water is passable only for a robot that swims, and potnav's is a
ground robot. Cell ``(x, y)`` counts columns from the left and rows from the top (the
upper left is ``(0, 0)``); in metres it is the square
``[x c, (x + 1) c] x [(H - 1 - y) c, (H - y) c]`` of side ``c = cell_size``: the y axis is
flipped, so that north stays up in every plot, and the world's bounds are
``(0, 0, W c, H c)``.

The **scenario** format (``.scen``): a first line ``version 1`` (or ``version 1.0``), then one
problem per line, 9 fields separated by tabs: bucket, map, map width, map height, start x,
start y, goal x, goal y and the optimal octile length (moves of 1 along an axis, of
:math:`\\sqrt 2` diagonally, never cutting a blocked cell's corner: a diagonal move needs
both cells beside it passable). Starts and goals are cell centres.

**The conversion keeps every wall where it is.** The blocked cells become polygons by a
union of exact squares: each row's runs of blocked cells are boxes with integer corners
(exact in floating point), cut at the edges of square tiles of :data:`TILE` cells and
unioned tile by tile (shapely's ``union_all``), and only collinear vertices are removed
(``simplify(0)``, which moves nothing). Holes inside a tile are kept. The tiles bound the
size of an obstacle (one obstacle spanning a whole map would be near every point, and the
fields' near-obstacle grid indexes obstacles); the cuts lie inside blocked space, so the
union of the obstacles is exactly the set of blocked cells, and the free space is exactly
the union of the passable ones. The corners are scaled by ``cell_size`` last.

The robot is a disk of radius ``cell_size / 4`` unless told otherwise: its centre stays
``c / 4`` from a wall along a corridor one cell wide and ``c / sqrt 2 - c / 4`` from the
corner a diagonal move passes, so every octile path is feasible for it.

Bad files raise :class:`worlds.WorldError`, one line that names the file, the line and the
problem; a file is read in one pass with its size bounded, so none can hang the reader. A
map becomes a world only if it makes at most :data:`MAX_MAP_BOXES` boxes (counted first,
in one pass over the cells): every layer then handles each of its obstacles, so a
checkerboard of a million cells would take minutes and gigabytes before any field could
refuse it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Sequence
from importlib import resources
from pathlib import Path
from typing import NamedTuple

import numpy as np
import scipy.ndimage
import shapely

from potnav.worlds.checks import show
from potnav.worlds.io import MAX_NAME_LENGTH, Where, WorldError, read_text, validate
from potnav.worlds.model import Obstacle, World

__all__ = [
    "GridMap",
    "Scenario",
    "PASSABLE",
    "BLOCKED",
    "TILE",
    "MAX_MAP_SIDE",
    "MAX_MAP_BOXES",
    "parse_map",
    "read_map",
    "write_map",
    "map_world",
    "blocked_polygons",
    "count_boxes",
    "parse_scen",
    "read_scen",
    "write_scen",
    "octile_length",
    "map_files",
]

#: The characters of a passable cell.
PASSABLE = ".GS"
#: The characters of a blocked cell (``W``, water, is blocked for a ground robot).
BLOCKED = "@OTW"
#: The side of the tiles that cut the blocked cells' union into obstacles, cells.
TILE = 4
#: The most cells along a side of a map (the largest MovingAI maps have 1,024 and more).
MAX_MAP_SIDE = 8192
#: The most boxes (a row's run of blocked cells within a tile) a map may make to become a
#: world: each is an obstacle, or part of one, for every layer (about 4 s to build here; a
#: 447 x 447 checkerboard, or a MovingAI 512 x 512 random map of 20% blocked cells, about
#: 45,000 boxes).
MAX_MAP_BOXES = 100_000

_OCTILE_DIGITS = 8


@dataclasses.dataclass(frozen=True)
class GridMap:
    """A MovingAI grid map: its ``rows`` as in the file (``height`` strings of ``width``
    characters, the top row first), ``name`` and ``cell_size`` (metres per cell)."""

    name: str
    rows: tuple[str, ...]
    cell_size: float = 1.0

    @property
    def height(self) -> int:
        return len(self.rows)

    @property
    def width(self) -> int:
        return len(self.rows[0]) if self.rows else 0

    @property
    def passable(self) -> np.ndarray:
        """``[height, width]`` bool, True where the cell is passable (row 0 is the top)."""
        chars = np.frombuffer("".join(self.rows).encode("ascii"), np.uint8)
        ok = np.isin(chars, np.frombuffer(PASSABLE.encode(), np.uint8))
        return ok.reshape(self.height, self.width)

    def centre(self, x: int, y: int) -> tuple[float, float]:
        """The centre of cell ``(x, y)`` in metres (y flipped: row 0 is the top)."""
        c = self.cell_size
        return ((x + 0.5) * c, (self.height - y - 0.5) * c)

    def components(self) -> tuple[np.ndarray, int]:
        """The passable cells' connected components (4-neighbours: cells that share only
        a corner are not connected, for octile moves and for a robot of any size):
        ``(labels [height, width], count)``, label 0 for blocked cells."""
        labels, n = scipy.ndimage.label(self.passable)
        return labels, int(n)

    def world(
        self,
        start: tuple[int, int] | None = None,
        goal: tuple[int, int] | None = None,
        *,
        robot_radius: float | None = None,
        tile: int = TILE,
        source: str | None = None,
    ) -> World:
        """The map as a :class:`World` (see the module docstring), with the robot at the
        centre of cell ``start`` and the goal at cell ``goal``'s (default: the first and
        the last passable cell, in reading order, of the largest component); ``source``
        names the map in errors (default its name)."""
        c = self.cell_size
        r = c / 4 if robot_radius is None else float(robot_radius)
        where = Where(source or self.name)
        if start is None or goal is None:
            labels, n = self.components()
            if n == 0:
                raise where.error("the map has no passable cell")
            largest = 1 + int(np.argmax(np.bincount(labels.ravel())[1:]))
            ys, xs = np.nonzero(labels == largest)
            first, last = (int(xs[0]), int(ys[0])), (int(xs[-1]), int(ys[-1]))
            start = first if start is None else start
            goal = last if goal is None else goal
        ok = self.passable
        boxes = count_boxes(~ok, tile)
        if boxes > MAX_MAP_BOXES:
            raise where.error(
                f"{self.width} x {self.height} cells make {boxes:,} obstacle boxes (runs of "
                f"blocked cells in a row of a tile), at most {MAX_MAP_BOXES:,}: a map this "
                "fragmented is too large to become a world"
            )
        for label, (x, y) in (("start", start), ("goal", goal)):
            if not (0 <= x < self.width and 0 <= y < self.height):
                raise where.error(
                    f"{label} cell ({x}, {y}) is off the map ({self.width} x {self.height})"
                )
            if not ok[y, x]:
                raise where.error(f"{label} cell ({x}, {y}) is blocked ({self.rows[y][x]!r})")
        obstacles = tuple(
            Obstacle(f"b{i}", p) for i, p in enumerate(blocked_polygons(~ok, c, tile))
        )
        world = World(
            name=self.name,
            description=f"MovingAI map {self.name} ({self.width} x {self.height} cells of {c:g} m)",
            bounds=(0.0, 0.0, self.width * c, self.height * c),
            start=self.centre(*start),
            goal=self.centre(*goal),
            obstacles=obstacles,
            robot_radius=r,
        )
        return validate(world, source or self.name)


def _run_edges(blocked: np.ndarray, tile: int):
    """Where the runs of blocked cells per row and tile column start (+1) and end (-1):
    ``[H, tiles, tile + 1]`` (a run starts where a cell is blocked and the one before it,
    in the same tile, is not; it ends after its last cell)."""
    H, W = blocked.shape
    nt = -(-W // tile)
    pad = np.zeros((H, nt * tile), bool)
    pad[:, :W] = blocked
    edge = np.zeros((H, nt, tile + 2), np.int8)
    edge[:, :, 1:-1] = pad.reshape(H, nt, tile)
    return np.diff(edge, axis=2)


def count_boxes(blocked: np.ndarray, tile: int = TILE) -> int:
    """How many boxes :func:`blocked_polygons` unions for ``blocked`` (one pass, no
    geometry): what :data:`MAX_MAP_BOXES` bounds."""
    blocked = np.asarray(blocked, bool)
    tile = int(tile) if tile else max(blocked.shape)
    return int(np.count_nonzero(_run_edges(blocked, tile) == 1)) if blocked.any() else 0


def blocked_polygons(blocked: np.ndarray, cell_size: float = 1.0, tile: int = TILE) -> list:
    """The union of the ``blocked`` cells (``[H, W]`` bool, row 0 the top) as shapely
    polygons, cut at tiles of ``tile`` cells (see the module docstring), in metres."""
    blocked = np.asarray(blocked, bool)
    H, W = blocked.shape
    if not blocked.any():
        return []
    tile = int(tile) if tile else max(H, W)
    nt = -(-W // tile)
    d = _run_edges(blocked, tile)
    r0, c0, x0 = np.nonzero(d == 1)
    _, _, x1 = np.nonzero(d == -1)
    x0, x1 = x0 + c0 * tile, x1 + c0 * tile
    y0 = H - 1 - r0
    key = (r0 // tile) * nt + c0
    boxes = shapely.box(x0, y0, x1, y0 + 1)
    order = np.argsort(key, kind="stable")
    key, boxes = key[order], boxes[order]
    cuts = np.flatnonzero(np.diff(key)) + 1
    parts = shapely.get_parts(np.asarray([shapely.union_all(g) for g in np.split(boxes, cuts)]))
    parts = shapely.simplify(parts, 0.0)
    if cell_size != 1.0:
        parts = shapely.transform(parts, lambda xy: xy * float(cell_size))
    return [p for p in parts if not p.is_empty]


def _line_error(where: Where, line: int, problem: str) -> WorldError:
    return where.error(f"line {line}: {problem}")


def _header_value(where, lines, i, key) -> int:
    if i >= len(lines):
        raise _line_error(where, i + 1, f"expected '{key} N', the file ends")
    words = lines[i].split()
    if len(words) != 2 or words[0] != key:
        raise _line_error(where, i + 1, f"expected '{key} N', got {show(lines[i])}")
    try:
        n = int(words[1])
    except ValueError:
        raise _line_error(where, i + 1, f"{key} must be an integer, got {show(words[1])}") from None
    if not 1 <= n <= MAX_MAP_SIDE:
        raise _line_error(where, i + 1, f"{key} must be in [1, {MAX_MAP_SIDE}], got {n}")
    return n


def parse_map(text: str, source: str = "<map>", *, name: str = "map", cell_size: float = 1.0):
    """A :class:`GridMap` from the text of a ``.map`` file (``source`` names it in
    errors)."""
    where = Where(source)
    if not (isinstance(cell_size, (int, float)) and math.isfinite(cell_size) and cell_size > 0):
        raise where.error(f"cell_size must be positive and finite, got {show(cell_size)}")
    lines = text.removeprefix("\ufeff").split("\n")
    lines = [ln[:-1] if ln.endswith("\r") else ln for ln in lines]
    while lines and lines[-1] == "":  # (blank lines at the end are no rows)
        lines.pop()
    if not lines or lines[0].split() != ["type", "octile"]:
        got = show(lines[0]) if lines else "an empty file"
        raise _line_error(where, 1, f"expected 'type octile', got {got}")
    height = _header_value(where, lines, 1, "height")
    width = _header_value(where, lines, 2, "width")
    if len(lines) < 4 or lines[3].strip() != "map":
        got = f"got {show(lines[3])}" if len(lines) > 3 else "the file ends"
        raise _line_error(where, 4, f"expected 'map', {got}")
    rows = lines[4:]
    if len(rows) != height:
        raise _line_error(
            where, 5 + min(len(rows), height), f"{len(rows)} rows, the height is {height}"
        )
    allowed = PASSABLE + BLOCKED
    known = set(allowed)
    for y, row in enumerate(rows):
        if len(row) != width:
            raise _line_error(
                where, 5 + y, f"row {y} has {len(row)} characters, the width is {width}"
            )
        if not set(row) <= known:
            x = next(i for i, ch in enumerate(row) if ch not in allowed)
            raise _line_error(
                where,
                5 + y,
                f"column {x + 1}: unknown character {row[x]!r} (passable: "
                f"{' '.join(PASSABLE)}; blocked: {' '.join(BLOCKED)})",
            )
    return GridMap(name, tuple(rows), float(cell_size))


def _stem_name(path: Path) -> str:
    name = path.stem[:MAX_NAME_LENGTH] or "map"
    return "".join(ch if ch.isprintable() and ch not in "/\\" else "_" for ch in name)


def read_map(path, *, cell_size: float = 1.0) -> GridMap:
    """Reads a MovingAI ``.map`` file (see the module docstring) as a :class:`GridMap`
    named after the file.

    >>> from potnav import worlds
    >>> g = worlds.read_map(worlds.map_files()["maze-26-4.map"])
    >>> g.width, g.height, bool(g.passable[0, 0])
    (26, 26, False)
    """
    path = Path(path)
    where = Where(str(path))
    return parse_map(read_text(path, where), str(path), name=_stem_name(path), cell_size=cell_size)


def write_map(grid: GridMap, path) -> Path:
    """Writes ``grid`` as a ``.map`` file; ``read_map(path)`` gives back its rows."""
    path = Path(path)
    head = f"type octile\nheight {grid.height}\nwidth {grid.width}\nmap\n"
    path.write_text(head + "".join(row + "\n" for row in grid.rows))
    return path


def map_world(
    source, *, cell_size: float = 1.0, robot_radius: float | None = None, tile: int = TILE
) -> World:
    """The :class:`World` of a ``.map`` file or a :class:`GridMap` (start and goal as
    :meth:`GridMap.world`)."""
    if isinstance(source, GridMap):
        return source.world(robot_radius=robot_radius, tile=tile)
    grid = read_map(source, cell_size=cell_size)
    return grid.world(robot_radius=robot_radius, tile=tile, source=str(source))


class Scenario(NamedTuple):
    """One problem of a ``.scen`` file: its ``bucket``, ``map`` (as the file names it), the
    map's ``width`` and ``height``, the ``start`` and ``goal`` cells ``(x, y)``, the
    ``optimal`` octile length (cells) and the ``line`` it was read from."""

    bucket: int
    map: str
    width: int
    height: int
    start: tuple[int, int]
    goal: tuple[int, int]
    optimal: float
    line: int = 0


def parse_scen(text: str, source: str = "<scen>", grid: GridMap | None = None) -> list[Scenario]:
    """The problems of a ``.scen`` file's text; with ``grid``, each is checked against it
    (its size, and cells on the map and passable)."""
    where = Where(source)
    lines = text.removeprefix("\ufeff").split("\n")
    lines = [ln[:-1] if ln.endswith("\r") else ln for ln in lines]
    if not lines or lines[0].split() not in (["version", "1"], ["version", "1.0"]):
        got = show(lines[0]) if lines else "an empty file"
        raise _line_error(where, 1, f"expected 'version 1', got {got}")
    ok = grid.passable if grid is not None else None
    out = []
    for k, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        fields = line.split("\t")
        if len(fields) != 9:
            raise _line_error(
                where,
                k,
                f"{len(fields)} tab-separated fields, a problem has 9 (bucket, map, "
                "width, height, start x, start y, goal x, goal y, optimal length)",
            )
        names = ("bucket", "map width", "map height", "start x", "start y", "goal x", "goal y")
        ints = []
        for label, value in zip(names, [fields[0], *fields[2:8]]):
            try:
                ints.append(int(value))
            except ValueError:
                raise _line_error(
                    where, k, f"{label} must be an integer, got {show(value)}"
                ) from None
        try:
            optimal = float(fields[8])
        except ValueError:
            raise _line_error(
                where, k, f"the optimal length must be a number, got {show(fields[8])}"
            ) from None
        if not (math.isfinite(optimal) and optimal >= 0):
            raise _line_error(
                where, k, f"the optimal length must be finite and >= 0, got {show(fields[8])}"
            )
        bucket, width, height, sx, sy, gx, gy = ints
        s = Scenario(bucket, fields[1], width, height, (sx, sy), (gx, gy), optimal, k)
        if grid is not None:
            _check_against(where, s, grid, ok)
        else:
            for label, (x, y) in (("start", s.start), ("goal", s.goal)):
                if not (0 <= x < width and 0 <= y < height):
                    raise _line_error(
                        where, k, f"{label} ({x}, {y}) is off the map ({width} x {height})"
                    )
        out.append(s)
    return out


def _check_against(where, s: Scenario, grid: GridMap, ok) -> None:
    if (s.width, s.height) != (grid.width, grid.height):
        raise _line_error(
            where,
            s.line,
            f"the map size {s.width} x {s.height} differs from {grid.name}'s "
            f"{grid.width} x {grid.height}",
        )
    for label, (x, y) in (("start", s.start), ("goal", s.goal)):
        if not (0 <= x < grid.width and 0 <= y < grid.height):
            raise _line_error(
                where, s.line, f"{label} ({x}, {y}) is off the map ({grid.width} x {grid.height})"
            )
        if not ok[y, x]:
            raise _line_error(
                where, s.line, f"{label} ({x}, {y}) is a blocked cell ({grid.rows[y][x]!r})"
            )


def read_scen(path, grid: GridMap | None = None, *, cell_size: float = 1.0):
    """Reads a ``.scen`` file and its map: ``(grid, scenarios)``. The map is ``grid`` or
    the file the first problem names, looked for beside the scenario file (by its base
    name: MovingAI's files name the map with a folder of theirs); every problem is checked
    against it.

    >>> from potnav import worlds
    >>> grid, problems = worlds.read_scen(worlds.map_files()["maze-26-4.map.scen"])
    >>> grid.name, len(problems), problems[-1].optimal
    ('maze-26-4', 6, 42.07106781)
    """
    path = Path(path)
    where = Where(str(path))
    text = read_text(path, where)
    problems = parse_scen(text, str(path))
    if grid is None:
        if not problems:
            raise where.error("no problem in the file, so no map to read")
        grid = read_map(_find_map(path, problems[0].map, where), cell_size=cell_size)
    ok = grid.passable
    for s in problems:
        if Path(s.map).name != Path(problems[0].map).name:
            raise _line_error(
                where,
                s.line,
                f"map {show(s.map)} differs from the first problem's "
                f"{show(problems[0].map)} (one map per scenario file)",
            )
        _check_against(where, s, grid, ok)
    return grid, problems


def _find_map(path: Path, name: str, where: Where) -> Path:
    for candidate in (path.parent / Path(name).name,):  # beside it: by its base name
        try:
            if candidate.is_file():
                return candidate
        except OSError:
            continue
    raise where.error(f"the map {show(name)} is not beside the scenario file in {path.parent}")


def write_scen(path, scenarios: Iterable[Scenario]) -> Path:
    """Writes ``scenarios`` as a ``.scen`` file (``version 1``; optimal lengths to 8
    decimals, as MovingAI's own files give them)."""
    path = Path(path)
    lines = ["version 1"]
    for s in scenarios:
        lines.append(
            "\t".join(
                map(
                    str,
                    (s.bucket, s.map, s.width, s.height, *s.start, *s.goal),
                )
            )
            + f"\t{s.optimal:.{_OCTILE_DIGITS}f}"
        )
    path.write_text("\n".join(lines) + "\n")
    return path


def octile_length(path: Sequence[tuple[int, int]]) -> float:
    """The octile length of a path of cells: 1 per axis move, sqrt 2 per diagonal one."""
    p = np.asarray(path, int)
    if len(p) < 2:
        return 0.0
    d = np.abs(np.diff(p, axis=0))
    diag = np.minimum(d[:, 0], d[:, 1])
    return float(np.sum(d.max(axis=1) - diag) + math.sqrt(2) * np.sum(diag))


def map_files() -> dict[str, Path]:
    """The benchmark files potnav ships, by file name: MovingAI maps (``.map``) and their
    scenarios (``.map.scen``), polygon maps (``.poly``), and OMPL.app problems
    (``ompl/*.cfg``, with their transcribed obstacles ``ompl/*.json``).

    >>> from potnav import worlds
    >>> sorted(worlds.map_files())[:2]
    ['maze-26-4.map', 'maze-26-4.map.scen']
    """
    root = Path(str(resources.files("potnav.worlds") / "maps"))
    return {
        str(p.relative_to(root)): p
        for p in sorted(root.rglob("*"))
        if p.is_file() and p.suffix in (".map", ".scen", ".poly", ".cfg", ".json")
    }
