"""One scenario table: every planner of the comparison on a MovingAI scenario file's pairs.

A scenario file (``.scen``) lists start-goal cells on one map, in buckets of similar
optimal octile length. :func:`bench` reads it and its map (:func:`worlds.read_scen`),
builds the map's obstacles once, and runs every planner of
:func:`potnav.jobs.planners.compare_planners` on the chosen pairs (``buckets``, at most
``pairs`` per bucket), measured the same way as there. The pairs are grouped by goal: each
goal's fields (the additive, navigation, harmonic and wavefront fields, and CHOMP's and the
notes' starting paths) are built once and serve all of its pairs, which descend in one
batch. Per planner and per bucket it reports:

* ``success_rate``: the share of pairs with a collision-free path to the goal within the
  time budget per plan;
* ``exact_ratio``: mean path length over the exact any-angle shortest path's
  (:func:`worlds.shortest_path`, built once per map), over the successes;
* ``octile_ratio``: mean path length over the file's optimal octile length (in metres: times
  the cell size), over the successes; any-angle paths are shorter than octile ones, so this
  is below 1 for a good planner;
* ``min_clearance`` (m) and ``plan_seconds`` (mean wall time per plan, compilation
  excluded; ``compile_seconds`` says what it cost).

What the goal's grouping gives: a new goal is a new grid field (harmonic and wavefront are
solved again), while the additive and navigation fields take the goal as a traced number of
the compiled world, so their descent programs compile once per map and every further goal
runs the compiled program (``compile_seconds`` of the later goals is about zero). The
goals are not batched into one call: a batch of descents shares one field.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from potnav import figures, worlds
from potnav.jobs.common import writing
from potnav.jobs.planners import PLANNERS, TIME_BUDGET, path_measures, run_planner
from potnav.worlds.checks import ParameterError, integer, one_of, positive
from potnav.writers import save_figure, slug, write_csv, write_json

__all__ = ["bench", "BENCH_COLUMNS", "PAIR_COLUMNS", "GRID_CELLS"]

#: The table's columns (per planner, and per planner and bucket).
BENCH_COLUMNS = [
    "planner",
    "bucket",
    "pairs",
    "success_rate",
    "exact_ratio",
    "octile_ratio",
    "min_clearance",
    "plan_seconds",
    "compile_seconds",
]
#: The columns of the per-pair table.
PAIR_COLUMNS = [
    "planner",
    "bucket",
    "start_x",
    "start_y",
    "goal_x",
    "goal_y",
    "octile",
    "exact",
    "success",
    "length",
    "clearance",
    "plan_seconds",
]
#: The grid fields' default spacing, in cells: a thirty-third of a cell (3 cm on 1 m
#: cells), where the wavefront descent is within 1% of the exact length on the shipped maps.
GRID_CELLS = 0.03


def _choose(problems, buckets, pairs):
    have = sorted({p.bucket for p in problems})
    if buckets is not None:
        buckets = [integer("bench", "buckets", b, 0) for b in buckets]
        missing = sorted(set(buckets) - set(have))
        if missing:
            raise ParameterError(
                f"bench.buckets {missing} are not in the file (its buckets: "
                f"{', '.join(map(str, have))})"
            )
        problems = [p for p in problems if p.bucket in set(buckets)]
    if pairs is not None:
        pairs = integer("bench", "pairs", pairs, 1)
        kept, count = [], {}
        for p in problems:
            if count.get(p.bucket, 0) < pairs:
                kept.append(p)
                count[p.bucket] = count.get(p.bucket, 0) + 1
        problems = kept
    if not problems:
        raise ParameterError("bench: no pair to run (the file lists none)")
    return problems


def _summarise(planner, bucket, idx, rec):
    ok = rec["success"][idx]
    nan = float("nan")
    lengths = rec["length"][idx][ok]

    def mean(v):
        return float(np.mean(v)) if len(v) else nan

    def over(ref):  # ratios over positive, finite lengths only (a pair of start = goal has 0)
        ref = ref[idx][ok]
        good = np.isfinite(ref) & (ref > 0)
        return mean(lengths[good] / ref[good])

    secs = rec["seconds"][idx]
    return {
        "planner": planner,
        "bucket": bucket,
        "pairs": int(len(idx)),
        "success_rate": float(np.mean(ok)) if len(idx) else nan,
        "exact_ratio": over(rec["exact"]),
        "octile_ratio": over(rec["octile"]),
        "min_clearance": float(np.min(rec["clearance"][idx][ok])) if ok.any() else nan,
        "plan_seconds": mean(secs[np.isfinite(secs)]),
        "compile_seconds": float(np.sum(rec["compile"][idx])),
    }


def bench(
    scen,
    *,
    planners=PLANNERS,
    buckets=None,
    pairs: int | None = None,
    time_budget: float = 1.0,
    grid_resolution: float | None = None,
    cell_size: float = 1.0,
    robot_radius: float | None = None,
    n_waypoints: int = 48,
    seed: int = 0,
    out_dir=None,
    svg: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> dict:
    """Every planner of ``planners`` on the pairs of the scenario file ``scen`` (see the
    module docstring); ``grid_resolution`` defaults to :data:`GRID_CELLS` cells. Writes
    ``bench.csv`` (per planner, then per planner and bucket), ``bench_pairs.csv``,
    ``bench.json`` and ``bench_<map>_bucket<k>.png`` per bucket (success, and path length
    over the exact, against the pairs' optimal octile length)."""
    planners = tuple(planners)
    if not planners:
        raise ParameterError(f"bench.planners must name at least one of {PLANNERS}, got ()")
    for p in planners:
        one_of("bench", "planners", p, PLANNERS)
    budget = positive("bench", "time_budget", time_budget, lo=TIME_BUDGET[0], hi=TIME_BUDGET[1])
    cell = positive("bench", "cell_size", cell_size)
    grid, problems = worlds.read_scen(scen, cell_size=cell)
    problems = _choose(problems, buckets, pairs)
    res = (
        cell * GRID_CELLS
        if grid_resolution is None
        else positive("bench", "grid_resolution", grid_resolution)
    )
    base = grid.world(problems[0].start, problems[0].goal, robot_radius=robot_radius)
    try:
        graph = worlds.VisibilityGraph(base)
        no_exact = None
    except ParameterError as e:  # too many corners: no exact length to divide by
        graph, no_exact = None, str(e)
    # Enough steps of 2 cm to walk round the map three times.
    max_steps = int(math.ceil(3 * (grid.width + grid.height) * cell / 0.02))
    n = len(problems)
    starts = np.array([grid.centre(*p.start) for p in problems])
    goals = np.array([grid.centre(*p.goal) for p in problems])
    octile = np.array([p.optimal * cell for p in problems])
    exact_paths = [graph.shortest_path(s, g) for s, g in zip(starts, goals)] if graph else []
    exact = np.array([sp.length for sp in exact_paths]) if graph else np.full(n, np.nan)
    records: dict[str, dict[str, Any]] = {
        p: {
            "success": np.zeros(n, bool),
            "length": np.full(n, np.nan),
            "clearance": np.full(n, np.nan),
            "seconds": np.full(n, np.nan),
            "compile": np.zeros(n),
            "exact": exact,
            "octile": octile,
        }
        for p in planners
    }
    by_goal: dict = {}
    for i, p in enumerate(problems):
        by_goal.setdefault(p.goal, []).append(i)
    missing = set()
    steps = len(by_goal) * len(planners)
    done = 0
    for goal_cell, idx in by_goal.items():
        idx = np.asarray(idx)
        world = worlds.validate(
            base.replace(start=tuple(starts[idx[0]]), goal=tuple(goals[idx[0]])), grid.name
        )
        for planner in planners:
            try:
                out = run_planner(
                    world,
                    planner,
                    starts[idx],
                    budget=budget,
                    seed=seed,
                    n_waypoints=n_waypoints,
                    grid_resolution=res,
                    max_steps=max_steps,
                )
            except ParameterError as e:  # the planner cannot run on this goal: no success
                records[planner].setdefault("failed", str(e))
                out = ([None] * len(idx), np.zeros(len(idx), bool), float("nan"), 0.0)
            if out is None:
                missing.add(planner)
                out = ([None] * len(idx), np.zeros(len(idx), bool), float("nan"), 0.0)
            paths, ok, per_plan, comp = out
            rec = records[planner]
            rec["success"][idx] = ok
            meas = path_measures(world, paths, ok)
            rec["length"][idx], rec["clearance"][idx] = meas[0], meas[1]
            rec["seconds"][idx] = per_plan
            rec["compile"][idx[0]] = comp
            done += 1
            if progress is not None:
                progress(done, steps)
    bucket_of = np.array([p.bucket for p in problems])
    rows, bucket_rows = [], []
    for planner in planners:
        rec = records[planner]
        row = _summarise(planner, "all", np.arange(n), rec)
        if planner in missing:
            row["missing"] = "ompl cannot be imported here"
        if "failed" in rec:
            row["failed"] = rec["failed"]
        rows.append(row)
        for b in sorted(set(bucket_of)):
            bucket_rows.append(_summarise(planner, int(b), np.flatnonzero(bucket_of == b), rec))
    pair_rows = [
        [
            planner,
            int(bucket_of[i]),
            *map(float, starts[i]),
            *map(float, goals[i]),
            float(octile[i]),
            float(exact[i]),
            bool(records[planner]["success"][i]),
            float(records[planner]["length"][i]),
            float(records[planner]["clearance"][i]),
            float(records[planner]["seconds"][i]),
        ]
        for planner in planners
        for i in range(n)
    ]
    summary = {
        "scenario": str(scen),
        "map": grid.name,
        "width": grid.width,
        "height": grid.height,
        "cell_size": cell,
        "robot_radius": base.robot_radius,
        "grid_resolution": res,
        "time_budget": budget,
        "pairs": n,
        "goals": len(by_goal),
        "buckets": sorted(int(b) for b in set(bucket_of)),
        "exact_tolerance": float(
            max(
                [(sp.length - sp.lower) / sp.length for sp in exact_paths if 0 < sp.length < np.inf]
                or [0.0]
            )
        ),
        "planners": rows,
        "by_bucket": bucket_rows,
        "by_pair": [dict(zip(PAIR_COLUMNS, r)) for r in pair_rows],
    }
    if no_exact is not None:
        summary["no_exact_length"] = no_exact
    with writing(out_dir) as out:
        if not out:
            summary["files"] = []
            return summary
        table = [[r[c] for c in BENCH_COLUMNS] for r in rows + bucket_rows]
        files = [write_csv(out / "bench.csv", BENCH_COLUMNS, table)]
        files.append(write_csv(out / "bench_pairs.csv", PAIR_COLUMNS, pair_rows))
        for b in summary["buckets"]:
            sel = np.flatnonzero(bucket_of == b)
            fig = figures.bench_figure(
                f"{grid.name}, bucket {b}",
                planners,
                octile[sel],
                {p: records[p]["success"][sel] for p in planners},
                {p: records[p]["length"][sel] / exact[sel] for p in planners},
            )
            files += save_figure(fig, out, f"bench_{slug(grid.name)}_bucket{b}", svg)
        summary["files"] = files + [write_json(out / "bench.json", dict(summary, files=files))]
    return summary
