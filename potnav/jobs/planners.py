"""One comparison of every planner on the same worlds, measured the same way.

Planners (:data:`PLANNERS`): gradient descent on the additive (Khatib) field, plain and with
random-walk escapes (fixed steps, the defaults of :class:`navigation.DescentParams`), and on
the navigation, harmonic and wavefront fields (normalised steps of 2 cm); CHOMP from the
straight line and from the plain descent's path (48 waypoints); the notes' constrained optimisation
(from the wavefront descent's path: it needs a path in the right homotopy, and SLSQP keeps
it feasible); OMPL's RRT, RRT-Connect, RRT* and PRM.

Per planner, over seeded start-goal pairs (the world's start and random free starts, all to
the world's goal: the fields are built for one goal):

* ``success_rate``: the share of pairs with a collision-free path from start to goal (exact
  segment test) found within the time budget per plan;
* ``path_ratio``: mean path length over the exact any-angle shortest path's
  (:func:`worlds.shortest_path`, feasible and within a few parts in 10^4 of the exact, so a
  ratio below 1 is at most that), over the successes;
* ``min_clearance``: the least clearance over the successes' paths (m);
* ``smoothness``: the mean integral of squared acceleration, m²/s³, of the path timed by
  :func:`navigation.time_parameterise` (trapezoidal, corners blended, ``v_max`` = ``a_max``
  = 0.5) over the successes: what a robot following it feels;
* ``plan_seconds``: mean wall time per plan, compilation excluded (the batched JAX
  planners run once to compile, then are timed on the same batch; their time per plan is
  the batch's over the pairs); ``compile_seconds`` says what compilation cost.

The time budget is the same for all: OMPL gets it per plan, and a JAX planner whose time per
plan exceeds it counts no success.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable

import numpy as np

from potnav import fields, figures, worlds
from potnav import navigation as nav
from potnav.jobs.common import load_world, shortest_lengths, writing
from potnav.jobs.compare import COMPARE_CONFIG, COMPARE_DESCENT
from potnav.worlds.checks import ParameterError, integer, one_of, positive
from potnav.writers import save_figure, slug, write_csv, write_json

__all__ = [
    "PLANNERS",
    "JAX_PLANNERS",
    "COLUMNS",
    "compare_planners",
    "compare_worlds",
    "RANDOM_WORLDS",
    "TIME_BUDGET",
    "smoothness",
    "run_planner",
    "path_measures",
]

JAX_PLANNERS = (
    "descent",
    "descent_escapes",
    "descent_navigation",
    "descent_harmonic",
    "descent_wavefront",
    "chomp_line",
    "chomp_descent",
    "notes",
)
PLANNERS = JAX_PLANNERS + tuple(nav.sampling.PLANNERS)
#: The table's columns.
COLUMNS = [
    "planner",
    "success_rate",
    "path_ratio",
    "min_clearance",
    "smoothness",
    "plan_seconds",
    "compile_seconds",
]
#: The range of the time budget per plan, s.
TIME_BUDGET = (1e-3, 3600.0)
#: How many seeded random worlds ``--worlds all`` adds to the built-ins.
RANDOM_WORLDS = 20

#: The additive field's descents: its own fixed steps (a normalised step of fixed length
#: oscillates across a minimum, which would be labelled OSCILLATION and never escaped).
_KHATIB = nav.DescentParams()
_KHATIB_PLAIN = nav.DescentConfig(max_steps=20000)
_ESCAPES = nav.DescentConfig(max_steps=20000, escapes=8)
#: The other kinds' are :func:`potnav.jobs.compare.compare`'s (COMPARE_DESCENT and
#: COMPARE_CONFIG): steps of 2 cm (their gradients differ in scale by orders of magnitude).
_FIELDS = {
    "descent": "khatib",
    "descent_escapes": "khatib",
    "descent_navigation": "navigation",
    "descent_harmonic": "harmonic",
    "descent_wavefront": "wavefront",
}


def smoothness(path, v_max: float = 0.5, a_max: float = 0.5) -> float:
    """The integral of squared acceleration (m²/s³) of ``path`` timed by the trapezoidal
    profile with blended corners."""
    return nav.time_parameterise(
        np.asarray(path, float), v_max=v_max, a_max=a_max, profile="trapezoidal", corners="blend"
    ).acceleration_integral()


def _pairs(world, n, seed):
    starts = worlds.sample_free(
        world,
        n,
        np.random.default_rng(seed),
        margin=0.05,
        include_start=True,
        away_from=world.goal,
        min_distance=1.0,
    )
    return starts


def _timed(fn):
    """``fn()`` twice: the first compiles; returns the second's result, its time and the
    first's extra time."""
    t0 = time.perf_counter()
    fn()
    first = time.perf_counter() - t0
    t0 = time.perf_counter()
    out = fn()
    second = time.perf_counter() - t0
    return out, second, max(first - second, 0.0)


def _descent(world, planner, starts, grid_resolution, max_steps):
    kind = _FIELDS[planner]
    f = fields.make_field(
        kind, world, resolution=grid_resolution if kind in fields.GRID_KINDS else None
    )
    params, config = (
        (_KHATIB, _ESCAPES)
        if planner == "descent_escapes"
        else (_KHATIB, _KHATIB_PLAIN)
        if planner == "descent"
        else (COMPARE_DESCENT, COMPARE_CONFIG)
    )
    if max_steps is not None:
        config = dataclasses.replace(config, max_steps=max(config.max_steps, max_steps))
    import jax

    r, secs, comp = _timed(lambda: nav.descend_batch(f, starts, params, config, jax.random.key(0)))
    ok = np.asarray(r.status) == nav.Status.REACHED
    paths = [np.asarray(r.path[i])[: int(r.n_steps[i]) + 1] for i in range(len(starts))]
    # A descent that reached the goal stopped within its tolerance of it: the path ends with
    # the straight step there, so that its length is the whole way (and can be compared).
    goal = np.asarray(world.goal, float)
    paths = [np.vstack([p, goal]) if good else p for p, good in zip(paths, ok)]
    return paths, ok, secs, comp


def _chomp(world, planner, starts, n_waypoints):
    goal = np.asarray(world.goal, float)
    if planner == "chomp_line":
        inits = [nav.straight_line(s, goal, n_waypoints) for s in starts]
    else:
        f = fields.make_field("khatib", world)
        r = nav.descend_batch(f, starts, _KHATIB, _KHATIB_PLAIN)
        inits = []
        for i in range(len(starts)):
            p = np.asarray(r.path[i])[: int(r.n_steps[i]) + 1]
            inits.append(p if np.linalg.norm(p[-1] - goal) < 1e-9 else np.vstack([p, goal]))
    config = nav.ChompConfig(n_waypoints=n_waypoints)
    r, secs, comp = _timed(lambda: nav.chomp(world, inits, config=config))
    ok = np.asarray(r.min_clearance) > 0
    return [np.asarray(p) for p in r.path], ok, secs, comp


def _notes(world, starts, n_waypoints, grid_resolution, max_steps):
    wf = fields.make_field("wavefront", world, resolution=grid_resolution)
    config = COMPARE_CONFIG
    if max_steps is not None:
        config = dataclasses.replace(config, max_steps=max(config.max_steps, max_steps))
    r = nav.descend_batch(wf, starts, COMPARE_DESCENT, config)
    paths, ok, total, first = [], [], 0.0, None
    for i in range(len(starts)):
        p = np.asarray(r.path[i])[: int(r.n_steps[i]) + 1]
        if np.linalg.norm(p[-1] - np.asarray(world.goal)) > 1e-9:
            p = np.vstack([p, world.goal])
        t0 = time.perf_counter()
        res = nav.notes_optimise(world, p, n_waypoints=min(n_waypoints, 32))
        dt = time.perf_counter() - t0
        if first is None:  # the first compiles: time it again
            t0 = time.perf_counter()
            res = nav.notes_optimise(world, p, n_waypoints=min(n_waypoints, 32))
            first, dt = dt, time.perf_counter() - t0
        total += dt
        paths.append(res.path)
        ok.append(res.min_clearance > 0 and res.violation <= 1e-4)
    return paths, np.asarray(ok), total, max(first - total / len(starts), 0.0)


def _ompl(world, planner, starts, budget, seed):
    if not nav.sampling.available():
        return None
    paths, ok, total = [], [], 0.0
    for i, s in enumerate(starts):
        r = nav.sampling.plan(
            world, s, world.goal, planner=planner, time_budget=budget, seed=seed + i
        )
        total += r.planning_time
        paths.append(r.path)
        ok.append(r.solved and r.min_clearance > 0)
    return paths, np.asarray(ok), total, 0.0


def run_planner(
    world,
    planner,
    starts,
    *,
    budget,
    seed=0,
    n_waypoints=48,
    grid_resolution=None,
    max_steps=None,
):
    """``planner`` (one of :data:`PLANNERS`) from every start to ``world``'s goal:
    ``(paths, ok, plan_seconds, compile_seconds)``, or ``None`` when OMPL cannot be
    imported. ``ok`` says which paths reach the goal collision-free within the budget (a
    JAX planner slower than ``budget`` per plan counts none); ``plan_seconds`` is per plan.
    The fields are built once for the goal; ``grid_resolution`` is the grid fields',
    ``max_steps`` the least step budget of the descents (for worlds larger than the
    built-in ones)."""
    if planner in _FIELDS:
        out = _descent(world, planner, starts, grid_resolution, max_steps)
    elif planner.startswith("chomp"):
        out = _chomp(world, planner, starts, n_waypoints)
    elif planner == "notes":
        out = _notes(world, starts, n_waypoints, grid_resolution, max_steps)
    else:
        out = _ompl(world, planner, starts, budget, seed)
        if out is None:
            return None
    paths, ok, secs, comp = out
    per_plan = secs / len(starts)
    if planner in JAX_PLANNERS and per_plan > budget:
        ok = np.zeros_like(ok)
    return paths, np.asarray(ok, bool), per_plan, comp


def _clearance(cw, p):
    """The least clearance over the path's segments (exact), in one compiled call whose
    segment count is bucketed (the path's last segment repeated): paths of many lengths
    share a few programs, where an eager evaluation compiled its operations per length."""
    if len(p) < 2:
        p = np.vstack([p, p])
    a, b = p[:-1], p[1:]
    m = fields.bucket(len(a))
    a = np.vstack([a, np.repeat(a[-1:], m - len(a), 0)])
    b = np.vstack([b, np.repeat(b[-1:], m - len(b), 0)])
    dt = cw.bounds.dtype
    c = fields.distance.segment_clearance_jit(
        *(np.asarray(v, dt) for v in (a[:, 0], a[:, 1], b[:, 0], b[:, 1])), cw
    )
    return float(np.min(np.asarray(c)))


def path_measures(world, paths, ok):
    """The length, least clearance and smoothness (:func:`smoothness`) of each path that
    ``ok`` marks (NaN for the others)."""
    cw = fields.compile_world(world)
    out = np.full((3, len(paths)), np.nan)
    for i, (p, good) in enumerate(zip(paths, ok)):
        if not good:
            continue
        p = np.asarray(p, float)
        out[0, i] = float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)))
        out[1, i] = _clearance(cw, p)
        out[2, i] = smoothness(p)
    return out


def _row(world, planner, starts, budget, seed, n_waypoints, shortest):
    out = run_planner(world, planner, starts, budget=budget, seed=seed, n_waypoints=n_waypoints)
    if out is None:
        return {
            "planner": planner,
            "missing": "ompl cannot be imported here",
            **{c: float("nan") for c in COLUMNS[1:]},
            "succeeded": [],
        }, []
    paths, ok, per_plan, comp = out
    lengths, clear, smooth = path_measures(world, paths, ok)
    if shortest is None:
        ratio = np.array([])
    else:  # over positive, finite exact lengths only
        ref = shortest[ok]
        good = np.isfinite(ref) & (ref > 0)
        ratio = lengths[ok][good] / ref[good]
    nan = float("nan")
    row = {
        "planner": planner,
        "success_rate": float(np.mean(ok)),
        "path_ratio": float(ratio.mean()) if len(ratio) else nan,
        "min_clearance": float(np.min(clear[ok])) if ok.any() else nan,
        "smoothness": float(np.mean(smooth[ok])) if ok.any() else nan,
        "plan_seconds": per_plan,
        "compile_seconds": comp,
        "succeeded": [bool(g) for g in ok],
    }
    return row, [(p, bool(g)) for p, g in zip(paths, ok)]


def _failed_row(planner, n, why):
    """The row of a planner that could not run on the world: no success, and the reason."""
    nan = float("nan")
    return {
        "planner": planner,
        "success_rate": 0.0,
        "path_ratio": nan,
        "min_clearance": nan,
        "smoothness": nan,
        "plan_seconds": nan,
        "compile_seconds": nan,
        "succeeded": [False] * n,
        "failed": why,
    }


def _check(planners, pairs, time_budget, n_waypoints):
    planners = tuple(planners)
    if not planners:
        raise ParameterError(
            f"compare_planners.planners must name at least one of {PLANNERS}, got ()"
        )
    for p in planners:
        one_of("compare_planners", "planners", p, PLANNERS)
    return (
        planners,
        integer("compare_planners", "pairs", pairs, 1, 10_000),
        positive(
            "compare_planners", "time_budget", time_budget, lo=TIME_BUDGET[0], hi=TIME_BUDGET[1]
        ),
        integer("compare_planners", "n_waypoints", n_waypoints, 1, 1000),
    )


def compare_planners(
    world,
    *,
    planners=PLANNERS,
    pairs: int = 16,
    seed: int = 0,
    time_budget: float = 1.0,
    n_waypoints: int = 48,
    out_dir=None,
    svg: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> dict:
    """Every planner of ``planners`` on ``world`` over ``pairs`` seeded start-goal pairs (see
    the module docstring); writes ``planners.csv``, ``planners.json`` and
    ``planners_<world>.png`` (every planner's paths: green collision-free to the goal, red
    not)."""
    world = load_world(world)
    planners, n, budget, n_waypoints = _check(planners, pairs, time_budget, n_waypoints)
    starts = _pairs(world, n, seed)
    try:
        shortest = shortest_lengths(world, starts)
        cut = int(np.sum(~np.isfinite(shortest)))
        unmeasured = (
            f"{cut} of {len(starts)} starts have no free path to the goal (worlds.shortest_path)"
            if cut
            else None
        )
    except ParameterError as e:  # no shortest path to measure against (too many corners)
        shortest, unmeasured = None, str(e)
    with writing(out_dir) as out:
        rows, drawn = [], []
        for i, p in enumerate(planners):
            try:
                row, paths = _row(world, p, starts, budget, seed, n_waypoints, shortest)
            except ParameterError as e:  # this planner cannot run here: a row that says why
                row, paths = _failed_row(p, len(starts), str(e)), []
            rows.append(row)
            drawn.append(paths)
            if progress is not None:
                progress(i + 1, len(planners))
        summary = {
            "world": world.name,
            "pairs": n,
            "seed": seed,
            "time_budget": budget,
            "n_waypoints": n_waypoints,
            "reference": "exact any-angle (worlds.shortest_path)",
            "starts": starts,
            "goal": world.goal,
            "planners": rows,
        }
        if unmeasured is not None:
            summary["no_shortest_path"] = unmeasured
        if not out:
            summary["files"] = []
            return summary
        files = [write_csv(out / "planners.csv", COLUMNS, [[r[c] for c in COLUMNS] for r in rows])]
        files += save_figure(
            figures.planners_figure(world, rows, drawn), out, f"planners_{slug(world.name)}", svg
        )
        summary["files"] = files + [write_json(out / "planners.json", dict(summary, files=files))]
    return summary


def _all_worlds(n_random, seed):
    out = [worlds.load(n) for n in worlds.names()]
    for k in range(n_random):
        out.append(worlds.random_world(seed + k, 12, name=f"random_{seed + k}"))
    return out


def compare_worlds(
    world_list=None,
    *,
    planners=PLANNERS,
    pairs: int = 4,
    seed: int = 0,
    time_budget: float = 1.0,
    n_waypoints: int = 48,
    n_random: int = RANDOM_WORLDS,
    out_dir=None,
    progress: Callable[[int, int], None] | None = None,
) -> dict:
    """:func:`compare_planners` on many worlds (default: every built-in and ``n_random``
    seeded random worlds of 12 boxes), summarised in one table: per planner its success
    rate over all pairs, and the means of the other columns over the worlds it succeeded
    on; writes ``planners_all.csv`` and ``planners_all.json``."""
    if world_list is None:
        world_list = _all_worlds(integer("compare_worlds", "n_random", n_random, 0), seed)
    world_list = [load_world(w) for w in world_list]
    if not world_list:
        raise ParameterError("compare_worlds: no worlds given")
    seen = set()
    for w in world_list:
        if w.name in seen:
            raise ParameterError(
                f"compare_worlds: world {w.name!r} is listed twice; each world "
                "counts once in the table"
            )
        seen.add(w.name)
    planners, n, budget, n_waypoints = _check(planners, pairs, time_budget, n_waypoints)
    per_world = []
    for i, w in enumerate(world_list):
        s = compare_planners(
            w,
            planners=planners,
            pairs=n,
            seed=seed,
            time_budget=budget,
            n_waypoints=n_waypoints,
        )
        per_world.append({"world": w.name, "planners": s["planners"]})
        if progress is not None:
            progress(i + 1, len(world_list))
    rows = []
    for j, p in enumerate(planners):
        col = [pw["planners"][j] for pw in per_world]

        def mean(c):
            v = np.array([r[c] for r in col], float)
            v = v[np.isfinite(v)]
            return float(v.mean()) if len(v) else float("nan")

        rows.append(
            {
                "planner": p,
                "success_rate": mean("success_rate"),
                "path_ratio": mean("path_ratio"),
                "min_clearance": float(np.nanmin([r["min_clearance"] for r in col]))
                if any(np.isfinite(r["min_clearance"]) for r in col)
                else float("nan"),
                "smoothness": mean("smoothness"),
                "plan_seconds": mean("plan_seconds"),
                "compile_seconds": mean("compile_seconds"),
                "worlds_solved": int(sum(r["success_rate"] > 0 for r in col)),
            }
        )
    summary = {
        "worlds": [w.name for w in world_list],
        "pairs": n,
        "seed": seed,
        "time_budget": budget,
        "planners": rows,
        "per_world": per_world,
    }
    with writing(out_dir) as out:
        if not out:
            summary["files"] = []
            return summary
        cols = COLUMNS + ["worlds_solved"]
        files = [write_csv(out / "planners_all.csv", cols, [[r[c] for c in cols] for r in rows])]
        summary["files"] = files + [
            write_json(out / "planners_all.json", dict(summary, files=files))
        ]
    return summary
