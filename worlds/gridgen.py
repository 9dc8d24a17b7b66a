"""Grid maps that potnav writes itself, their octile optima, and the shipped benchmark set.

Nothing can be downloaded where potnav is tested, so the benchmark maps it ships are made
here, seeded, in MovingAI's exact formats (:mod:`worlds.maps`): a maze, rooms with doors and
random blocks, each with a scenario file whose optimal lengths come from an octile A*
(:func:`octile_astar`: 8 moves, diagonals of sqrt 2 that never cut a blocked cell's corner,
the octile distance as the heuristic). :func:`octile_distances` computes the same lengths
another way (SciPy's Dijkstra on the cell graph, all cells at once), which the tests hold
the A* to. :func:`write_shipped` writes the whole set again; the files under
``worlds/maps`` are its output, and a test checks that they still are.
"""

from __future__ import annotations

import heapq
import math
from pathlib import Path

import numpy as np
import scipy.sparse
import scipy.sparse.csgraph

from potnav.worlds.checks import ParameterError, integer, interval
from potnav.worlds.generate import random_world
from potnav.worlds.maps import GridMap, Scenario, write_map, write_scen
from potnav.worlds.polymaps import write_poly

__all__ = [
    "maze_map",
    "rooms_map",
    "random_map",
    "octile_astar",
    "octile_distances",
    "make_scenarios",
    "write_shipped",
    "SHIPPED",
    "SHIPPED_POLY",
]

_MOVES = [(dx, dy) for dx in (-1, 0, 1) for dy in (-1, 0, 1) if dx or dy]
_SQRT2 = math.sqrt(2.0)


def _grid(name: str, passable: np.ndarray) -> GridMap:
    rows = tuple("".join("." if ok else "@" for ok in row) for row in passable)
    return GridMap(name, rows)


def maze_map(side: int, corridor: int = 1, seed: int = 0, *, name: str | None = None) -> GridMap:
    """A perfect maze (a recursive backtracker's, seeded: one path between any two cells)
    of corridors ``corridor`` cells wide between walls one cell thick, on a ``side`` x
    ``side`` map; ``side - 1`` must be a multiple of ``corridor + 1``, with at least two
    maze cells along a side."""
    side = integer("maze_map", "side", side, 3, 8192)
    corridor = integer("maze_map", "corridor", corridor, 1, side)
    pitch = corridor + 1
    k = (side - 1) // pitch
    if k < 2 or k * pitch + 1 != side:
        raise ParameterError(
            f"maze_map.side must be k * (corridor + 1) + 1 with k >= 2, got side={side}, "
            f"corridor={corridor}"
        )
    rng = np.random.default_rng(seed)
    ok = np.zeros((side, side), bool)

    def room(i, j):
        ok[1 + i * pitch : 1 + i * pitch + corridor, 1 + j * pitch : 1 + j * pitch + corridor] = (
            True
        )

    seen = np.zeros((k, k), bool)
    stack = [(0, 0)]
    seen[0, 0] = True
    room(0, 0)
    while stack:
        i, j = stack[-1]
        nb = [
            (i + di, j + dj)
            for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1))
            if 0 <= i + di < k and 0 <= j + dj < k and not seen[i + di, j + dj]
        ]
        if not nb:
            stack.pop()
            continue
        a, b = nb[int(rng.integers(len(nb)))]
        seen[a, b] = True
        room(a, b)
        # Open the wall between the two maze cells.
        r0, r1 = sorted((1 + i * pitch, 1 + a * pitch))
        c0, c1 = sorted((1 + j * pitch, 1 + b * pitch))
        ok[r0 : r1 + corridor, c0 : c1 + corridor] = True
        stack.append((a, b))
    return _grid(name or f"maze-{side}-{corridor}", ok)


def rooms_map(
    side: int, room: int = 6, door: int = 1, seed: int = 0, *, name: str | None = None
) -> GridMap:
    """Square rooms of ``room - 1`` cells inside walls one cell thick, each wall between
    two rooms with one door ``door`` cells wide (seeded), on a ``side`` x ``side`` map."""
    side = integer("rooms_map", "side", side, 5, 8192)
    room = integer("rooms_map", "room", room, 3, side)
    door = integer("rooms_map", "door", door, 1, room - 1)
    rng = np.random.default_rng(seed)
    ok = np.ones((side, side), bool)
    ok[::room, :] = False
    ok[:, ::room] = False
    ok[-1, :] = ok[:, -1] = False
    for w in range(room, side - 1, room):  # the walls, each split by the crossing walls
        for lo in range(0, side - 1, room):
            hi = min(lo + room, side - 1)
            if hi - lo - 1 < door:
                continue
            at = int(rng.integers(lo + 1, hi - door + 1))
            ok[w, at : at + door] = True  # a door in the horizontal wall at row w
            at = int(rng.integers(lo + 1, hi - door + 1))
            ok[at : at + door, w] = True  # and in the vertical wall at column w
    return _grid(name or f"rooms-{side}", ok)


def random_map(
    side: int, density: float = 0.2, seed: int = 0, *, name: str | None = None
) -> GridMap:
    """Cells blocked at random with probability ``density`` (seeded) on a ``side`` x
    ``side`` map, as MovingAI's random maps are."""
    side = integer("random_map", "side", side, 2, 8192)
    density = interval("random_map", "density", density, 0.0, 1.0, closed="[)")
    rng = np.random.default_rng(seed)
    ok = rng.random((side, side)) >= density
    return _grid(name or f"random-{side}-{round(100 * density)}", ok)


def octile_astar(grid: GridMap, start, goal):
    """The octile shortest path from cell ``start`` to cell ``goal`` (``(x, y)``) by A*:
    ``(length, cells)``, or ``(inf, [])`` when the goal cannot be reached."""
    ok = grid.passable
    H, W = ok.shape
    sx, sy = start
    gx, gy = goal

    def h(x, y):
        dx, dy = abs(x - gx), abs(y - gy)
        return max(dx, dy) + (_SQRT2 - 1.0) * min(dx, dy)

    best = {(sx, sy): 0.0}
    parent: dict = {}
    heap = [(h(sx, sy), 0.0, sx, sy)]
    done = set()
    while heap:
        _, g, x, y = heapq.heappop(heap)
        if (x, y) in done:
            continue
        done.add((x, y))
        if (x, y) == (gx, gy):
            cells = [(x, y)]
            while cells[-1] in parent:
                cells.append(parent[cells[-1]])
            return g, cells[::-1]
        for dx, dy in _MOVES:
            u, v = x + dx, y + dy
            if not (0 <= u < W and 0 <= v < H) or not ok[v, u]:
                continue
            if dx and dy and not (ok[y, u] and ok[v, x]):
                continue  # no corner cutting
            ng = g + (_SQRT2 if dx and dy else 1.0)
            if ng < best.get((u, v), math.inf):
                best[(u, v)] = ng
                parent[(u, v)] = (x, y)
                heapq.heappush(heap, (ng + h(u, v), ng, u, v))
    return math.inf, []


def octile_distances(grid: GridMap, goal) -> np.ndarray:
    """The octile length from every cell to cell ``goal`` (``[height, width]``, inf where
    blocked or cut off), by SciPy's Dijkstra on the cell graph: the check on
    :func:`octile_astar`."""
    ok = grid.passable
    H, W = ok.shape
    idx = np.arange(H * W).reshape(H, W)
    rows, cols, wts = [], [], []
    for dx, dy in _MOVES:
        if (dy, dx) < (0, 0):
            continue
        ys, xs = np.nonzero(ok)
        u, v = xs + dx, ys + dy
        inside = (u >= 0) & (u < W) & (v >= 0) & (v < H)
        xs, ys, u, v = xs[inside], ys[inside], u[inside], v[inside]
        keep = ok[v, u]
        if dx and dy:
            keep &= ok[ys, u] & ok[v, xs]
        rows.append(idx[ys[keep], xs[keep]])
        cols.append(idx[v[keep], u[keep]])
        wts.append(np.full(int(keep.sum()), _SQRT2 if dx and dy else 1.0))
    g = scipy.sparse.csr_matrix(
        (np.concatenate(wts), (np.concatenate(rows), np.concatenate(cols))), shape=(H * W, H * W)
    )
    d = scipy.sparse.csgraph.dijkstra(g, directed=False, indices=idx[goal[1], goal[0]])
    return d.reshape(H, W)


def make_scenarios(grid: GridMap, n: int, seed: int = 0, *, map_name: str | None = None):
    """``n`` seeded problems between distinct cells of the largest component, with A*'s
    octile optima, sorted by bucket (MovingAI's: ``floor(optimal / 4)``)."""
    n = integer("make_scenarios", "n", n, 1, 100_000)
    rng = np.random.default_rng(seed)
    labels, count = grid.components()
    if count == 0:
        raise ParameterError(f"make_scenarios: map {grid.name!r} has no passable cell")
    largest = 1 + int(np.argmax(np.bincount(labels.ravel())[1:]))
    ys, xs = np.nonzero(labels == largest)
    if len(xs) < 2:
        raise ParameterError(f"make_scenarios: map {grid.name!r} has fewer than 2 connected cells")
    out = []
    for _ in range(n):
        a, b = rng.choice(len(xs), 2, replace=False)
        s, g = (int(xs[a]), int(ys[a])), (int(xs[b]), int(ys[b]))
        length, _ = octile_astar(grid, s, g)
        out.append(
            Scenario(
                int(length // 4),
                map_name or f"{grid.name}.map",
                grid.width,
                grid.height,
                s,
                g,
                round(length, 8),
            )
        )
    return sorted(out, key=lambda s: s.bucket)


#: The shipped maps: (file stem, builder, problems in its scenario file).
SHIPPED = (
    ("maze-26-4", lambda: maze_map(26, 4, seed=3), 6),
    ("rooms-25", lambda: rooms_map(25, 6, 2, seed=2), 6),
    ("random-24-20", lambda: random_map(24, 0.2, seed=5), 6),
)


#: The shipped polygon map: (file stem, seed of its random world of 16 polygons).
SHIPPED_POLY = ("polygons-16", 4)


def write_shipped(folder) -> list[Path]:
    """Writes the shipped maps and their scenario files (:data:`SHIPPED`) and the polygon
    map (:data:`SHIPPED_POLY`) into ``folder``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    stem, seed = SHIPPED_POLY
    w = random_world(seed, 16, kinds=("box", "rotated", "polygon", "l_shape"), name=stem)
    files = [write_poly(w, folder / f"{stem}.poly")]
    for stem, build, n in SHIPPED:
        grid = build()
        grid = GridMap(stem, grid.rows, grid.cell_size)
        files.append(write_map(grid, folder / f"{stem}.map"))
        files.append(write_scen(folder / f"{stem}.map.scen", make_scenarios(grid, n, seed=1)))
    return files
