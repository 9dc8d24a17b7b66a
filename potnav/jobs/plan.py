"""The planning jobs: a world's field, a plan and its timing, its execution, a sweep over
step size and influence distance, and the minima atlas."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from potnav import fields, figures, plots
from potnav import navigation as nav
from potnav.jobs.common import (
    MAX_SAMPLES,
    build_field,
    descent_paths,
    field_summary,
    kind_args,
    load_world,
    minima_rows,
    random_starts,
    writing,
)
from potnav.worlds.checks import ParameterError, boolean, integer, one_of, positive
from potnav.writers import save_figure, slug, write_csv, write_json

__all__ = [
    "Timing",
    "field",
    "plan",
    "run",
    "sweep",
    "minima",
    "plan_and_time",
    "time_path",
    "sweep_shares",
    "SWEEP_STEP_SIZES",
    "SWEEP_INFLUENCES",
    "SWEEP_KAPPAS",
    "FAILURES",
    "STYLES",
]

#: The default axes of a sweep: ``(lo, hi, n)`` of step sizes and influence distances (m).
SWEEP_STEP_SIZES = (0.005, 0.2, 8)
SWEEP_INFLUENCES = (0.2, 2.0, 8)
#: ... and of kappas, for a navigation function.
SWEEP_KAPPAS = (1.0, 15.0, 8)
#: The outcomes other than success, as the summaries name their shares.
FAILURES = ("local_minimum", "oscillation", "collision", "max_steps", "diverged")
#: The styles of a field figure.
STYLES = ("contour", "heatmap")


@dataclasses.dataclass(frozen=True)
class Timing:
    """How a descent path is timed (see :func:`navigation.time_parameterise`).

    Attributes:
      profile: one of :data:`navigation.PROFILES`.
      v_max, a_max: speed (m/s) and acceleration (m/s²) limits.
      j_max: jerk limit of the S-curve, m/s³ (used by ``"scurve"`` only).
      simplify: path simplification tolerance, m, never cutting into an obstacle.
      shortcut: straight shortcuts keeping the robot this many metres clear (None: none).
      sample_dt: time step of ``trajectory.csv``, s.
      corners: how the arc-length profiles take corners, ``"blend"`` or ``"stop"`` (see
        :func:`navigation.time_parameterise`; ``"topp"`` ignores it).
    """

    profile: str = "topp"
    v_max: float = 0.5
    a_max: float = 0.5
    j_max: float = 2.0
    simplify: float = 0.02
    shortcut: float | None = None
    sample_dt: float = 0.05
    corners: str = "blend"

    def __post_init__(self):
        one_of("Timing", "profile", self.profile, nav.PROFILES)
        one_of("Timing", "corners", self.corners, nav.CORNERS)
        for name in ("v_max", "a_max", "j_max", "simplify", "sample_dt"):
            positive("Timing", name, getattr(self, name))
        if self.shortcut is not None:
            positive("Timing", "shortcut", self.shortcut, zero=True)

    @property
    def corner_mode(self) -> str | None:
        """How the arc-length profiles take corners (None for ``"topp"``, which shapes its own)."""
        return None if self.profile == "topp" else self.corners

    @property
    def jerk(self) -> float | None:
        """The jerk limit the profile uses (None unless ``"scurve"``)."""
        return self.j_max if self.profile == "scurve" else None


def field(
    world,
    *,
    params: fields.FieldParams = fields.FieldParams(),
    spec: fields.FieldSpec = fields.FieldSpec(),
    kind: str | None = None,
    kappa: float | None = None,
    grid_resolution: float | None = None,
    part: str = "total",
    resolution: int = 200,
    style: str = "contour",
    paths: int = 0,
    atlas: bool = False,
    atlas_resolution: int = 31,
    descent: nav.DescentParams = nav.DescentParams(),
    config: nav.DescentConfig = nav.DescentConfig(),
    seed: int = 0,
    out_dir=None,
    svg: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> dict:
    """A world's potential (``part``) on a grid, optionally with the minima atlas (``atlas``,
    on an ``atlas_resolution``² grid of starts) and
    descent paths from ``paths`` starts (the world's and ``paths - 1`` random ones); writes
    ``field_<world>_<part>.png``. ``progress(done, total)`` hears of the atlas's descents."""
    world = load_world(world)
    one_of("field", "style", style, STYLES)
    paths = integer("field", "paths", paths, 0)
    f = build_field(world, **kind_args(kind, kappa, grid_resolution, params, spec))
    with writing(out_dir) as out:
        fig, ax, grid = figures.field_figure(world, f, part, resolution, style)
        summary = {
            "world": world.name,
            "field": field_summary(f),
            "part": part,
            "grid": [len(grid.x), len(grid.y)],
            "potential_min": float(grid.value.min()),
            "potential_max": float(grid.value.max()),
        }
        if boolean("field", "atlas", atlas):
            found = nav.find_minima(f, resolution=atlas_resolution, progress=progress)
            plots.draw_basins(ax, found)
            summary["critical_points"] = minima_rows(found)
        if paths:
            p, names = descent_paths(
                f,
                random_starts(world, paths, seed),
                descent,
                dataclasses.replace(config, escapes=0),
            )
            plots.draw_paths(ax, p, names)
            summary["outcomes"] = {k: names.count(k) for k in sorted(set(names))}
        stem = f"field_{slug(world.name)}_{part}"
        if out:
            summary["files"] = save_figure(fig, out, stem, svg)
        else:
            import matplotlib.pyplot as plt

            plt.close(fig)
            summary["files"] = []
    return summary


def time_path(world, path, timing):
    """A descent path's timing (``timing``; the timed curve kept clear of ``world`` unless
    the path itself is not) and its limit report: ``(trajectory, limits)``."""
    kw = dict(
        v_max=timing.v_max,
        a_max=timing.a_max,
        j_max=timing.jerk,
        profile=timing.profile,
        corners=timing.corner_mode,
        simplify=timing.simplify,
        shortcut=timing.shortcut,
    )
    try:  # with the world, the timed curve is guaranteed clear ...
        tr = nav.time_parameterise(path, world=world, **kw)
    except nav.PathNotClear:  # ... unless the descent's own path is not (a collision)
        tr = nav.time_parameterise(path, **dict(kw, shortcut=None))
    clearance, where, clear = nav.trajectory_clearance(tr, world)
    clear = bool(tr.info.get("clear", clear))
    rep = tr.limits()
    within = bool(rep.within(timing.v_max, timing.a_max, timing.jerk, rtol=1e-6))
    limits = {
        "v_max": timing.v_max,
        "a_max": timing.a_max,
        "peak_velocity": rep.v,
        "peak_acceleration": rep.a,
        "peak_jerk": rep.j,
        "within": within,
        "clearance": clearance,
        "clear": clear,
        "closest_at": where,
        "feasible": within and clear,
    }
    return tr, limits


def plan_and_time(world, f, descent, config, seed, timing):
    """The descent from the world's start and its timing: ``(result, path, trajectory,
    summary)``."""
    import jax

    r = nav.descend(f, world.start, descent, config, jax.random.key(seed))
    path = np.asarray(r.path, float)[: int(r.n_steps) + 1]
    tr, limits = time_path(world, path, timing)
    summary = {
        "world": world.name,
        "field": field_summary(f),
        "status": r.outcome.name,
        "reached": r.outcome == nav.Status.REACHED,
        "n_steps": int(r.n_steps),
        "path_length": float(r.path_length),
        "min_clearance": float(r.min_clearance),
        "n_escapes": int(r.n_escapes),
        "oscillation_period": int(r.oscillation_period),
        "final_position": np.asarray(r.final_position, float),
        "start": world.start,
        "goal": world.goal,
        "method": config.method,
        "step_size": descent.step_size,
        "profile": timing.profile,
        "corners": timing.corner_mode,
        "simplify": timing.simplify,
        "shortcut": timing.shortcut,
        "duration": tr.duration,
        "path_points_timed": len(tr.info["path"]),
        "limits": limits,
    }
    return r, path, tr, summary


def _plan_files(out, world, f, path, tr, summary, timing, svg):
    """path.csv, trajectory.csv (every ``timing.sample_dt`` s) and plan.png."""
    dt = timing.sample_dt
    if tr.duration / dt > MAX_SAMPLES:
        raise ParameterError(
            f"Timing.sample_dt = {dt:g} s gives {tr.duration / dt:.3g} rows "
            f"of trajectory.csv for the {tr.duration:.3g} s trajectory, more "
            f"than {MAX_SAMPLES:,}; raise it"
        )
    files = [
        write_csv(
            out / "path.csv", ["step", "x", "y"], [(i, x, y) for i, (x, y) in enumerate(path)]
        )
    ]
    t = np.arange(0.0, tr.duration + 1e-12, dt)
    if len(t) == 0 or t[-1] < tr.duration:
        t = np.append(t, tr.duration)
    s = tr.sample(t)
    files.append(
        write_csv(
            out / "trajectory.csv",
            ["t", "x", "y", "vx", "vy", "ax", "ay"],
            np.column_stack([t, s.q, s.qd, s.qdd]).tolist(),
        )
    )
    return files + save_figure(figures.plan_figure(world, f, path, tr, summary), out, "plan", svg)


def plan(
    world,
    *,
    start=None,
    goal=None,
    params: fields.FieldParams = fields.FieldParams(),
    kind: str | None = None,
    kappa: float | None = None,
    grid_resolution: float | None = None,
    spec: fields.FieldSpec = fields.FieldSpec(),
    descent: nav.DescentParams = nav.DescentParams(),
    config: nav.DescentConfig = nav.DescentConfig(),
    seed: int = 0,
    timing: Timing = Timing(),
    out_dir=None,
    svg: bool = False,
) -> dict:
    """Gradient descent from the world's start (or ``start``), then a timing law along the
    path; writes ``path.csv``, ``trajectory.csv``, ``plan.json`` and ``plan.png``."""
    world = load_world(world, start, goal)
    f = build_field(world, **kind_args(kind, kappa, grid_resolution, params, spec))
    with writing(out_dir) as out:
        r, path, tr, summary = plan_and_time(world, f, descent, config, seed, timing)
        if out:
            files = _plan_files(out, world, f, path, tr, summary, timing, svg)
            summary["files"] = files + [write_json(out / "plan.json", dict(summary, files=files))]
        else:
            summary["files"] = []
    return summary


def run(
    world,
    *,
    start=None,
    goal=None,
    params: fields.FieldParams = fields.FieldParams(),
    kind: str | None = None,
    kappa: float | None = None,
    grid_resolution: float | None = None,
    spec: fields.FieldSpec = fields.FieldSpec(),
    descent: nav.DescentParams = nav.DescentParams(),
    config: nav.DescentConfig = nav.DescentConfig(),
    seed: int = 0,
    timing: Timing = Timing(),
    goal_tolerance: float = 0.1,
    gif: bool = False,
    out_dir=None,
    svg: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> dict:
    """:func:`plan`, then execution on the Pymunk point robot with a PD plus feed-forward
    tracker; adds ``execution.csv``, ``run.png``, ``run.json`` (and ``run.gif``).
    ``progress(done, total)`` follows the execution's control ticks."""
    from potnav import envs

    world = load_world(world, start, goal)
    f = build_field(world, **kind_args(kind, kappa, grid_resolution, params, spec))
    with writing(out_dir) as out:
        r, path, tr, summary = plan_and_time(world, f, descent, config, seed, timing)
        try:
            ex = envs.execute(world, tr, goal_tolerance=goal_tolerance, progress=progress)
        except ParameterError as e:  # say which of the caller's numbers made it so long
            raise ParameterError(
                f"run: {e} (the path of {summary['path_length']:.3g} m timed "
                f"under v_max = {timing.v_max:g} m/s, a_max = {timing.a_max:g} "
                "m/s²)"
            ) from None
        summary.update(
            {
                "reached_goal": ex.reached_goal,
                "final_distance": ex.final_distance,
                "tracking": {
                    "max_error": ex.max_error,
                    "rms_error": ex.rms_error,
                    "saturated_ticks": ex.saturated,
                    "ticks": len(ex.t),
                },
                "contacts": [
                    {
                        "obstacle": c.obstacle,
                        "start_time": c.start_time,
                        "end_time": c.end_time,
                        "position": c.position,
                        "depth": c.depth,
                    }
                    for c in ex.contacts
                ],
            }
        )
        if not out:
            summary["files"] = []
            return summary
        files = _plan_files(out, world, f, path, tr, summary, timing, svg)
        files.append(
            write_csv(
                out / "execution.csv",
                ["t", "x", "y", "vx", "vy", "x_desired", "y_desired", "error", "fx", "fy"],
                np.column_stack(
                    [ex.t, ex.position, ex.velocity, ex.desired_position, ex.error, ex.force]
                ).tolist(),
            )
        )
        files += save_figure(figures.run_figure(world, f, tr, ex), out, "run", svg)
        if boolean("run", "gif", gif):
            files.append(figures.animation(out / "run.gif", world, ex))
        summary["files"] = files + [write_json(out / "run.json", dict(summary, files=files))]
    return summary


def sweep_shares(
    world, f, step_sizes, values, n_starts, start_radius, config, seed, progress, checkpoint=None
):
    import jax

    res = nav.sweep(
        f,
        random_starts(world, n_starts, seed, start_radius),
        step_sizes,
        values,
        config,
        key=jax.random.key(seed),
        progress=progress,
        checkpoint=checkpoint,
    )
    shares = {name: res.share(getattr(nav.Status, name.upper())) for name in FAILURES}
    return res, shares


def sweep(
    world,
    *,
    step_sizes=np.linspace(*SWEEP_STEP_SIZES[:2], SWEEP_STEP_SIZES[2]),
    values=None,
    kind: str | None = None,
    kappa: float | None = None,
    grid_resolution: float | None = None,
    starts: int = 32,
    start_radius: float | None = None,
    params: fields.FieldParams = fields.FieldParams(),
    spec: fields.FieldSpec = fields.FieldSpec(),
    config: nav.DescentConfig = nav.DescentConfig(safeguard=False, record_path=False),
    seed: int = 0,
    out_dir=None,
    svg: bool = False,
    progress: Callable[[int, int], None] | None = None,
    checkpoint=None,
) -> dict:
    """Batched descents from ``starts`` starts (the world's and ``starts - 1`` random ones,
    within ``start_radius`` of it) for every step size and influence distance; writes
    ``sweep.csv`` (one row per cell), ``sweep.json`` and ``sweep.png``. The safeguard is off
    by default, so that too-large steps show their collisions. With ``checkpoint`` (a
    directory) finished chunks are kept there and a rerun resumes (:func:`navigation.sweep`).

    The second axis is the field's swept parameter: influence distances (default
    :data:`SWEEP_INFLUENCES`) of the additive field, kappas (default :data:`SWEEP_KAPPAS`)
    of a navigation function; a grid field has none (``values`` must be ``None``)."""
    world = load_world(world)
    f = build_field(world, **kind_args(kind, kappa, grid_resolution, params, spec))
    if values is None and f.swept is not None:
        lo, hi, n = SWEEP_KAPPAS if f.swept == "kappa" else SWEEP_INFLUENCES
        values = np.linspace(lo, hi, n)
    with writing(out_dir) as out:
        res, shares = sweep_shares(
            world, f, step_sizes, values, starts, start_radius, config, seed, progress, checkpoint
        )
        diverged = [
            {
                "step_size": float(res.step_sizes[i]),
                "value": float(res.values[j]),
                "share": float(shares["diverged"][i, j]),
            }
            for i, j in zip(*np.nonzero(shares["diverged"]))
        ]
        best = np.unravel_index(np.argmax(res.success_rate), res.success_rate.shape)
        summary = {
            "world": world.name,
            "field": field_summary(f),
            "parameter": res.parameter,
            "step_sizes": res.step_sizes,
            "values": res.values,
            "starts": int(res.status.shape[-1]),
            "method": config.method,
            "safeguard": config.safeguard,
            "max_steps": config.max_steps,
            "success_rate": res.success_rate,
            "mean_steps": res.mean_steps,
            "mean_path_length": res.mean_path_length,
            "shares": shares,
            "best": {
                "step_size": float(res.step_sizes[best[0]]),
                "value": float(res.values[best[1]]),
                "success_rate": float(res.success_rate[best]),
            },
            "diverged_cells": diverged,
            "runs": int(res.status.size),
            "outcomes": {s.name.lower(): int(np.sum(res.status == s)) for s in nav.Status},
        }
        if not out:
            summary["files"] = []
            return summary
        rows = []
        for i, s in enumerate(res.step_sizes):
            for j, r in enumerate(res.values):
                rows.append(
                    [
                        float(s),
                        float(r),
                        res.status.shape[-1],
                        res.success_rate[i, j],
                        res.mean_steps[i, j],
                        res.mean_path_length[i, j],
                    ]
                    + [shares[k][i, j] for k in shares]
                )
        column = {"rho0": "influence", None: "none"}.get(res.parameter, res.parameter)
        files = [
            write_csv(
                out / "sweep.csv",
                ["step_size", column, "runs", "success_rate", "mean_steps", "mean_path_length"]
                + list(shares),
                rows,
            )
        ]
        files += save_figure(figures.sweep_figure(world, res, shares), out, "sweep", svg)
        summary["files"] = files + [write_json(out / "sweep.json", dict(summary, files=files))]
    return summary


def minima(
    world,
    *,
    resolution: int = 31,
    params: fields.FieldParams = fields.FieldParams(),
    spec: fields.FieldSpec = fields.FieldSpec(),
    kind: str | None = None,
    kappa: float | None = None,
    grid_resolution: float | None = None,
    descent: nav.DescentParams = nav.DescentParams(),
    config: nav.DescentConfig = nav.DescentConfig(max_steps=2000, record_path=False),
    out_dir=None,
    svg: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> dict:
    """The minima atlas: descents from a ``resolution`` x ``resolution`` grid of starts,
    their end points clustered and classified by the Hessian; writes ``minima.csv``,
    ``minima.json`` and ``minima_<world>.png``. ``progress(done, total)`` hears of the
    descents as they finish."""
    world = load_world(world)
    f = build_field(world, **kind_args(kind, kappa, grid_resolution, params, spec))
    with writing(out_dir) as out:
        atlas = nav.find_minima(
            f,
            resolution=resolution,
            params=descent,
            config=dataclasses.replace(config, escapes=0, record_path=False),
            progress=progress,
        )
        rows = minima_rows(atlas)
        summary = {
            "world": world.name,
            "field": field_summary(f),
            "resolution": resolution,
            "critical_points": rows,
            "gradient_scale": float(atlas.gradient_scale),
            "no_basin_share": float(np.mean((atlas.labels < 0)[atlas.free])),
        }
        if not out:
            summary["files"] = []
            return summary
        files = [
            write_csv(
                out / "minima.csv",
                [
                    "kind",
                    "x",
                    "y",
                    "potential",
                    "basin_fraction",
                    "eigenvalue_1",
                    "eigenvalue_2",
                    "n_starts",
                    "gradient_norm",
                    "against",
                ],
                [
                    [
                        r["kind"],
                        r["x"],
                        r["y"],
                        r["potential"],
                        r["basin_fraction"],
                        *r["eigenvalues"],
                        r["n_starts"],
                        r["gradient_norm"],
                        r["against"],
                    ]
                    for r in rows
                ],
            )
        ]
        files += save_figure(
            figures.minima_figure(world, f, atlas), out, f"minima_{slug(world.name)}", svg
        )
        summary["files"] = files + [write_json(out / "minima.json", dict(summary, files=files))]
    return summary


#: The descent that :func:`compare` gives every field: steps of a fixed length (the fields'
