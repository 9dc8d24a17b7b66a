"""What a MovingAI map of 64², 256² and 512² cells costs, from its file to descent.

For a generated maze (corridors one cell wide) and random blocks (20%) of each size, written
as a ``.map`` file and read back: the load time (parse, the tiled union of blocked cells,
validation) and the polygons it gives, the field's compile time (the padded arrays) and the
near-obstacle grid's build time, the wavefront's build time at 0.25 m (where memory allows),
and descent steps per second on the additive field (1,024 seeded free starts, 200 fixed
steps each, timed after a run that compiles). Then checkerboards (every other cell
blocked, one box per blocked cell: the most fragmented map of its size) up to and beyond
``worlds.maps.MAX_MAP_BOXES``: the load time, or how soon one too large is refused. Run:
``python benchmarks/maps.py`` (``--checkers`` for the second table alone).
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

sys.path[0] = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

import numpy as np

from potnav import fields, worlds
from potnav import navigation as nav
from potnav.fields import near

SIDES = (64, 256, 512)
#: The wavefront is built (at 0.25 m) on the maps this many cells wide or less: its 48
#: neighbours' segment tests take minutes beyond.
WAVE_SIDE = 64
STARTS = 1024
STEPS = 200


def _maps(side):
    k = side - 1 if side % 2 == 0 else side  # a maze's side is odd
    return [
        worlds.maze_map(k, 1, seed=0, name=f"maze-{k}"),
        worlds.random_map(side, 0.2, seed=0, name=f"random-{side}-20"),
    ]


def row(grid, folder):
    path = worlds.write_map(grid, Path(folder) / f"{grid.name}.map")
    t = time.perf_counter()
    w = worlds.map_world(path)
    load = time.perf_counter() - t
    edges = sum(
        len(r.coords) - 1 for o in w.obstacles for r in [o.shape.exterior, *o.shape.interiors]
    )
    t = time.perf_counter()
    cw0 = fields.compile_world(w, near=False)
    compile_s = time.perf_counter() - t
    t = time.perf_counter()
    g = near.build_near(cw0, fields.compiled.default_reach(w.robot_radius))
    grid_s = time.perf_counter() - t
    cw = cw0._replace(near=g)
    wave = f"{'-':>8s}"
    if grid.width <= WAVE_SIDE:
        t = time.perf_counter()
        fields.wavefront(cw, 0.25)
        wave = f"{time.perf_counter() - t:8.2f}"
    f = fields.Field(cw)
    starts = worlds.sample_free(w, STARTS, np.random.default_rng(0), margin=0.05)
    config = nav.DescentConfig(max_steps=STEPS)
    params = nav.DescentParams(step_size=0.01)
    np.asarray(nav.descend_batch(f, starts, params, config).n_steps)  # compiles
    t = time.perf_counter()
    r = nav.descend_batch(f, starts, params, config)
    steps = int(np.sum(np.asarray(r.n_steps)))
    rate = steps / (time.perf_counter() - t)
    return (
        f"{grid.name:14s} {grid.width * grid.height:9d} {load:8.2f} {len(w.obstacles):8d} "
        f"{edges:8d} {compile_s:8.2f} {grid_s:8.2f} {wave} {rate / 1e6:9.3f}"
    )


#: The checkerboards' sides: the last two make 99,905 boxes (the most a map may) and
#: 524,288 (refused).
CHECKER_SIDES = (128, 256, 447, 1024)


def checkers(folder):
    from potnav.worlds import maps

    print(f"\n{'checkerboard':14s} {'cells':>9s} {'boxes':>8s} {'load [s]':>8s}  answer")
    for n in CHECKER_SIDES:
        rows = ("".join("@" if (x + y) % 2 else "." for x in range(n)) for y in range(n))
        path = Path(folder) / f"checker-{n}.map"
        path.write_text(f"type octile\nheight {n}\nwidth {n}\nmap\n" + "\n".join(rows) + "\n")
        boxes = maps.count_boxes(~worlds.read_map(path).passable)
        t = time.perf_counter()
        try:
            w = worlds.map_world(path)
            answer = f"{len(w.obstacles):,} obstacles"
        except worlds.WorldError:
            answer = "refused in one line"
        print(f"{path.stem:14s} {n * n:9d} {boxes:8d} {time.perf_counter() - t:8.2f}  {answer}")


def main():
    if "--checkers" in sys.argv:
        with tempfile.TemporaryDirectory() as folder:
            checkers(folder)
        return
    print(
        f"{'map':14s} {'cells':>9s} {'load [s]':>8s} {'polygons':>8s} {'edges':>8s} "
        f"{'arrays':>8s} {'grid [s]':>8s} {'wave [s]':>8s} {'M steps/s':>9s}"
    )
    with tempfile.TemporaryDirectory() as folder:
        for side in SIDES:
            for grid in _maps(side):
                print(row(grid, folder), flush=True)
        checkers(folder)


if __name__ == "__main__":
    main()
