"""The pipeline as Python functions: keyword arguments in, summaries out.

Each function runs one job of the ``potnav`` CLI (``field``, ``plan``, ``run``, ``sweep``,
``minima``, ``compare``, ``demo``; ``compare --planners`` is :func:`compare_planners`,
``compare --worlds`` :func:`compare_worlds`, from :mod:`potnav.comparison`) and returns its summary, a dict of plain values and NumPy arrays
(what ``--json`` prints). With ``out_dir`` it also writes the job's files there, all of them
or none (see :class:`potnav.writers.Output`); without it, it only computes. Bad input raises
:class:`worlds.ParameterError` or :class:`worlds.WorldError` with a one-line message.

The numbers are the library's own objects: ``params`` a :class:`fields.FieldParams`,
``spec`` a :class:`fields.FieldSpec`, ``descent`` a :class:`navigation.DescentParams`,
``config`` a :class:`navigation.DescentConfig`, ``timing`` a :class:`Timing`. ``kind`` picks
the field (one of :data:`fields.KINDS`; ``None``: the additive field of ``params`` and
``spec``), with its own options ``kappa`` (navigation) and ``grid_resolution`` (harmonic and
wavefront, metres); ``params`` and ``spec`` belong to the additive kinds only.

>>> from potnav import pipeline
>>> s = pipeline.plan("open")
>>> s["status"], s["limits"]["within"]
('REACHED', True)
"""

from __future__ import annotations

import contextlib
import dataclasses
from typing import Callable, Optional

import numpy as np

import fields
import navigation as nav
import worlds
from potnav import figures, plots
from potnav.comparison import compare_planners, compare_worlds
from potnav.writers import Output, save_figure, slug, write_csv, write_json
from worlds.checks import ParameterError, boolean, integer, one_of, positive, show

__all__ = ["Timing", "load_world", "starts", "worlds_table", "build_field", "field", "plan",
           "run", "sweep", "minima", "compare", "compare_planners", "compare_worlds",
           "kappa_sweep", "demo", "SWEEP_KAPPAS",
           "COMPARE_DESCENT", "COMPARE_CONFIG", "MAX_SAMPLES", "SWEEP_STEP_SIZES", "SWEEP_INFLUENCES",
           "FAILURES", "START_MARGIN", "STYLES", "arm", "arm_cspace", "ARM_EXAMPLES", "ARM_DESCENT", "ARM_CONFIG"]

#: The most rows ``trajectory.csv`` may get (duration / ``sample_dt``).
MAX_SAMPLES = 10_000_000
#: The default axes of a sweep: ``(lo, hi, n)`` of step sizes and influence distances (m).
SWEEP_STEP_SIZES = (0.005, 0.2, 8)
SWEEP_INFLUENCES = (0.2, 2.0, 8)
#: ... and of kappas, for a navigation function.
SWEEP_KAPPAS = (1.0, 15.0, 8)
#: The outcomes other than success, as the summaries name their shares.
FAILURES = ("local_minimum", "oscillation", "collision", "max_steps", "diverged")
#: The styles of a field figure.
STYLES = ("contour", "heatmap")
#: The least clearance of a random start, metres.
START_MARGIN = 0.05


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
    shortcut: Optional[float] = None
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
    def corner_mode(self) -> Optional[str]:
        """How the arc-length profiles take corners (None for ``"topp"``, which shapes its own)."""
        return None if self.profile == "topp" else self.corners

    @property
    def jerk(self) -> Optional[float]:
        """The jerk limit the profile uses (None unless ``"scurve"``)."""
        return self.j_max if self.profile == "scurve" else None


def load_world(world, start=None, goal=None) -> worlds.World:
    """A :class:`worlds.World` from a ``World``, a built-in name, a world file or
    ``"random:SEED"`` (:func:`worlds.resolve`), with its start and goal replaced when given
    (and the result validated)."""
    w = world if isinstance(world, worlds.World) else worlds.resolve(world)
    changes = {k: tuple(v) for k, v in (("start", start), ("goal", goal)) if v is not None}
    return worlds.validate(w.replace(**changes), f"{w.name} (start/goal)") if changes else w


def starts(world: worlds.World, n: int, seed: int, radius: Optional[float] = None) -> np.ndarray:
    """The world's start and ``n - 1`` seeded random free starts (within ``radius`` metres
    of it, or anywhere), each with the robot at least :data:`START_MARGIN` clear."""
    return worlds.sample_free(world, n, np.random.default_rng(seed), margin=START_MARGIN,
                              include_start=True, radius=radius)


def _writing(out_dir):
    """The job's :class:`Output` (all files or none), or, without ``out_dir``, nothing to
    write into (``None``)."""
    return Output(out_dir) if out_dir is not None else contextlib.nullcontext()


def worlds_table() -> dict:
    """Every built-in world: name, number of obstacles, ``expect`` and description."""
    rows = []
    for name in worlds.names():
        w = worlds.load(name)
        rows.append({"name": name, "obstacles": len(w.obstacles), "expect": w.expect,
                     "description": w.description})
    return {"worlds": rows}


def _descent_paths(field_, starts_, descent, config, key=None):
    """Paths (trimmed to their steps) and outcome names of a batch of descents."""
    r = nav.descend_batch(field_, starts_, descent, config, key)
    n, path, status = np.asarray(r.n_steps), np.asarray(r.path), np.asarray(r.status)
    return [path[i, : n[i] + 1] for i in range(len(n))], [nav.Status(int(s)).name for s in status]


def _minima_rows(atlas):
    return [{"kind": p.kind, "x": float(p.position[0]), "y": float(p.position[1]),
             "potential": float(p.potential), "basin_fraction": float(p.basin_fraction),
             "eigenvalues": [float(e) for e in p.eigenvalues], "n_starts": int(p.n_starts),
             "gradient_norm": float(p.gradient_norm), "against": p.against}
            for p in atlas.points]


def build_field(world, *, kind: Optional[str] = None,
                params: fields.FieldParams = fields.FieldParams(),
                spec: fields.FieldSpec = fields.FieldSpec(), kappa: Optional[float] = None,
                grid_resolution: Optional[float] = None):
    """The field of ``kind`` on ``world`` (see the module docstring): ``None`` is the
    additive field of ``params`` and ``spec``; ``"khatib"`` and ``"gnron"`` the same with
    that repulsion; the others take their own options and refuse ``params`` and ``spec``
    that are not the defaults (they would not be used)."""
    if kind is None:
        kind = spec.repulsive if spec.repulsive in ("khatib", "gnron") else None
        if kind is None:  # another registered repulsive form: the additive field itself
            if kappa is not None or grid_resolution is not None:
                one_of("build_field", "kind", kind, fields.KINDS)
            return fields.Field(world, params, spec)
    one_of("build_field", "kind", kind, fields.KINDS)
    if kind in ("khatib", "gnron"):
        return fields.make_field(kind, world, params=params,
                                 spec=dataclasses.replace(spec, repulsive=kind), kappa=kappa,
                                 resolution=grid_resolution)
    for name, value, default in (("params", params, fields.FieldParams()),
                                 ("spec", spec, fields.FieldSpec())):
        if value != default:
            raise ParameterError(f"build_field.{name} must be the default for the {kind} "
                                 f"field (it has its own options), got {value}")
    return fields.make_field(kind, world, kappa=kappa, resolution=grid_resolution)


def field_summary(f) -> dict:
    """What a summary says of its field: its kind and that kind's numbers."""
    out = {"kind": f.kind}
    if isinstance(f, fields.NavigationFunction):
        out["kappa"] = float(np.max(np.asarray(f.params.kappa)))
    elif isinstance(f, fields.GridField):
        out.update(resolution=f.spec.resolution, build_seconds=f.build_seconds,
                   flat_nodes=f.n_flat)
    return out


def _kind_args(kind, kappa, grid_resolution, params, spec):
    return dict(kind=kind, params=params, spec=spec, kappa=kappa, grid_resolution=grid_resolution)


def field(world, *, params: fields.FieldParams = fields.FieldParams(),
          spec: fields.FieldSpec = fields.FieldSpec(), kind: Optional[str] = None,
          kappa: Optional[float] = None, grid_resolution: Optional[float] = None,
          part: str = "total",
          resolution: int = 200, style: str = "contour", paths: int = 0, minima: bool = False,
          minima_resolution: int = 31, descent: nav.DescentParams = nav.DescentParams(),
          config: nav.DescentConfig = nav.DescentConfig(), seed: int = 0,
          out_dir=None, svg: bool = False,
          progress: Optional[Callable[[int, int], None]] = None) -> dict:
    """A world's potential (``part``) on a grid, optionally with the minima atlas and
    descent paths from ``paths`` starts (the world's and ``paths - 1`` random ones); writes
    ``field_<world>_<part>.png``. ``progress(done, total)`` hears of the atlas's descents."""
    world = load_world(world)
    one_of("field", "style", style, STYLES)
    paths = integer("field", "paths", paths, 0)
    f = build_field(world, **_kind_args(kind, kappa, grid_resolution, params, spec))
    with _writing(out_dir) as out:
        fig, ax, grid = figures.field_figure(world, f, part, resolution, style)
        summary = {"world": world.name, "field": field_summary(f), "part": part,
                   "grid": [len(grid.x), len(grid.y)],
                   "potential_min": float(grid.value.min()),
                   "potential_max": float(grid.value.max())}
        if boolean("field", "minima", minima):
            atlas = nav.find_minima(f, resolution=minima_resolution, progress=progress)
            plots.draw_basins(ax, atlas)
            summary["critical_points"] = _minima_rows(atlas)
        if paths:
            p, names = _descent_paths(f, starts(world, paths, seed), descent,
                                      dataclasses.replace(config, escapes=0))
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


def _plan(world, f, descent, config, seed, timing):
    """The descent from the world's start and its timing: ``(result, path, trajectory,
    summary)``."""
    import jax
    r = nav.descend(f, world.start, descent, config, jax.random.key(seed))
    path = np.asarray(r.path, float)[: int(r.n_steps) + 1]
    kw = dict(v_max=timing.v_max, a_max=timing.a_max, j_max=timing.jerk, profile=timing.profile,
              corners=timing.corner_mode, simplify=timing.simplify, shortcut=timing.shortcut)
    try:  # with the world, the timed curve is guaranteed clear ...
        tr = nav.time_parameterise(path, world=world, **kw)
    except nav.PathNotClear:  # ... unless the descent's own path is not (a collision)
        tr = nav.time_parameterise(path, **dict(kw, shortcut=None))
    clearance, where, clear = nav.trajectory_clearance(tr, world)
    clear = bool(tr.info.get("clear", clear))
    rep = tr.limits()
    within = bool(rep.within(timing.v_max, timing.a_max, timing.jerk, rtol=1e-6))
    limits = {"v_max": timing.v_max, "a_max": timing.a_max,
              "peak_velocity": rep.v, "peak_acceleration": rep.a, "peak_jerk": rep.j,
              "within": within, "clearance": clearance, "clear": clear,
              "closest_at": where, "feasible": within and clear}
    summary = {"world": world.name, "field": field_summary(f), "status": r.outcome.name,
               "reached": r.outcome == nav.Status.REACHED, "n_steps": int(r.n_steps),
               "path_length": float(r.path_length), "min_clearance": float(r.min_clearance),
               "n_escapes": int(r.n_escapes), "oscillation_period": int(r.oscillation_period),
               "final_position": np.asarray(r.final_position, float), "start": world.start,
               "goal": world.goal, "method": config.method, "step_size": descent.step_size,
               "profile": timing.profile, "corners": timing.corner_mode,
               "simplify": timing.simplify, "shortcut": timing.shortcut, "duration": tr.duration,
               "path_points_timed": len(tr.info["path"]), "limits": limits}
    return r, path, tr, summary


def _plan_files(out, world, f, path, tr, summary, timing, svg):
    """path.csv, trajectory.csv (every ``timing.sample_dt`` s) and plan.png."""
    dt = timing.sample_dt
    if tr.duration / dt > MAX_SAMPLES:
        raise ParameterError(f"Timing.sample_dt = {dt:g} s gives {tr.duration / dt:.3g} rows "
                             f"of trajectory.csv for the {tr.duration:.3g} s trajectory, more "
                             f"than {MAX_SAMPLES:,}; raise it")
    files = [write_csv(out / "path.csv", ["step", "x", "y"],
                       [(i, x, y) for i, (x, y) in enumerate(path)])]
    t = np.arange(0.0, tr.duration + 1e-12, dt)
    if len(t) == 0 or t[-1] < tr.duration:
        t = np.append(t, tr.duration)
    s = tr.sample(t)
    files.append(write_csv(out / "trajectory.csv", ["t", "x", "y", "vx", "vy", "ax", "ay"],
                           np.column_stack([t, s.q, s.qd, s.qdd]).tolist()))
    return files + save_figure(figures.plan_figure(world, f, path, tr, summary), out, "plan", svg)


def plan(world, *, start=None, goal=None, params: fields.FieldParams = fields.FieldParams(),
         kind: Optional[str] = None, kappa: Optional[float] = None,
         grid_resolution: Optional[float] = None,
         spec: fields.FieldSpec = fields.FieldSpec(),
         descent: nav.DescentParams = nav.DescentParams(),
         config: nav.DescentConfig = nav.DescentConfig(), seed: int = 0,
         timing: Timing = Timing(), out_dir=None, svg: bool = False) -> dict:
    """Gradient descent from the world's start (or ``start``), then a timing law along the
    path; writes ``path.csv``, ``trajectory.csv``, ``plan.json`` and ``plan.png``."""
    world = load_world(world, start, goal)
    f = build_field(world, **_kind_args(kind, kappa, grid_resolution, params, spec))
    with _writing(out_dir) as out:
        r, path, tr, summary = _plan(world, f, descent, config, seed, timing)
        if out:
            files = _plan_files(out, world, f, path, tr, summary, timing, svg)
            summary["files"] = files + [write_json(out / "plan.json", dict(summary, files=files))]
        else:
            summary["files"] = []
    return summary


def run(world, *, start=None, goal=None, params: fields.FieldParams = fields.FieldParams(),
        kind: Optional[str] = None, kappa: Optional[float] = None,
        grid_resolution: Optional[float] = None,
        spec: fields.FieldSpec = fields.FieldSpec(),
        descent: nav.DescentParams = nav.DescentParams(),
        config: nav.DescentConfig = nav.DescentConfig(), seed: int = 0,
        timing: Timing = Timing(), goal_tolerance: float = 0.1, gif: bool = False,
        out_dir=None, svg: bool = False, progress: Optional[Callable[[int, int], None]] = None) -> dict:
    """:func:`plan`, then execution on the Pymunk point robot with a PD plus feed-forward
    tracker; adds ``execution.csv``, ``run.png``, ``run.json`` (and ``run.gif``).
    ``progress(done, total)`` follows the execution's control ticks."""
    import envs
    world = load_world(world, start, goal)
    f = build_field(world, **_kind_args(kind, kappa, grid_resolution, params, spec))
    with _writing(out_dir) as out:
        r, path, tr, summary = _plan(world, f, descent, config, seed, timing)
        try:
            ex = envs.execute(world, tr, goal_tolerance=goal_tolerance, progress=progress)
        except ParameterError as e:  # say which of the caller's numbers made it so long
            raise ParameterError(f"run: {e} (the path of {summary['path_length']:.3g} m timed "
                                 f"under v_max = {timing.v_max:g} m/s, a_max = {timing.a_max:g} "
                                 "m/s²)") from None
        summary.update({
            "reached_goal": ex.reached_goal, "final_distance": ex.final_distance,
            "tracking": {"max_error": ex.max_error, "rms_error": ex.rms_error,
                         "saturated_ticks": ex.saturated, "ticks": len(ex.t)},
            "contacts": [{"obstacle": c.obstacle, "start_time": c.start_time,
                          "end_time": c.end_time, "position": c.position, "depth": c.depth}
                         for c in ex.contacts]})
        if not out:
            summary["files"] = []
            return summary
        files = _plan_files(out, world, f, path, tr, summary, timing, svg)
        files.append(write_csv(out / "execution.csv",
                               ["t", "x", "y", "vx", "vy", "x_desired", "y_desired", "error", "fx", "fy"],
                               np.column_stack([ex.t, ex.position, ex.velocity, ex.desired_position,
                                                ex.error, ex.force]).tolist()))
        files += save_figure(figures.run_figure(world, f, tr, ex), out, "run", svg)
        if boolean("run", "gif", gif):
            files.append(figures.animation(out / "run.gif", world, ex))
        summary["files"] = files + [write_json(out / "run.json", dict(summary, files=files))]
    return summary


def _sweep(world, f, step_sizes, influences, n_starts, start_radius, config, seed, progress,
           checkpoint=None):
    import jax
    res = nav.sweep(f, starts(world, n_starts, seed, start_radius), step_sizes, influences,
                    config, key=jax.random.key(seed), progress=progress, checkpoint=checkpoint)
    shares = {name: res.share(getattr(nav.Status, name.upper())) for name in FAILURES}
    return res, shares


def sweep(world, *, step_sizes=np.linspace(*SWEEP_STEP_SIZES[:2], SWEEP_STEP_SIZES[2]),
          influences=None, kind: Optional[str] = None, kappa: Optional[float] = None,
          grid_resolution: Optional[float] = None,
          starts: int = 32, start_radius: Optional[float] = None,
          params: fields.FieldParams = fields.FieldParams(),
          spec: fields.FieldSpec = fields.FieldSpec(),
          config: nav.DescentConfig = nav.DescentConfig(safeguard=False, record_path=False),
          seed: int = 0, out_dir=None, svg: bool = False,
          progress: Optional[Callable[[int, int], None]] = None, checkpoint=None) -> dict:
    """Batched descents from ``starts`` starts (the world's and ``starts - 1`` random ones,
    within ``start_radius`` of it) for every step size and influence distance; writes
    ``sweep.csv`` (one row per cell), ``sweep.json`` and ``sweep.png``. The safeguard is off
    by default, so that too-large steps show their collisions. With ``checkpoint`` (a
    directory) finished chunks are kept there and a rerun resumes (:func:`navigation.sweep`).

    The second axis is the field's swept parameter: influence distances (default
    :data:`SWEEP_INFLUENCES`) of the additive field, kappas (default :data:`SWEEP_KAPPAS`)
    of a navigation function; a grid field has none (``influences`` must be ``None``)."""
    world = load_world(world)
    f = build_field(world, **_kind_args(kind, kappa, grid_resolution, params, spec))
    if influences is None and f.swept is not None:
        lo, hi, n = SWEEP_KAPPAS if f.swept == "kappa" else SWEEP_INFLUENCES
        influences = np.linspace(lo, hi, n)
    with _writing(out_dir) as out:
        res, shares = _sweep(world, f, step_sizes, influences, starts, start_radius, config,
                             seed, progress, checkpoint)
        diverged = [{"step_size": float(res.step_sizes[i]), "influence": float(res.influences[j]),
                     "share": float(shares["diverged"][i, j])}
                    for i, j in zip(*np.nonzero(shares["diverged"]))]
        best = np.unravel_index(np.argmax(res.success_rate), res.success_rate.shape)
        summary = {"world": world.name, "field": field_summary(f), "parameter": res.parameter,
                   "step_sizes": res.step_sizes, "influences": res.influences,
                   "starts": int(res.status.shape[-1]), "method": config.method,
                   "safeguard": config.safeguard, "max_steps": config.max_steps,
                   "success_rate": res.success_rate, "mean_steps": res.mean_steps,
                   "mean_path_length": res.mean_path_length, "shares": shares,
                   "best": {"step_size": float(res.step_sizes[best[0]]),
                            "influence": float(res.influences[best[1]]),
                            "success_rate": float(res.success_rate[best])},
                   "diverged_cells": diverged, "runs": int(res.status.size),
                   "outcomes": {s.name.lower(): int(np.sum(res.status == s)) for s in nav.Status}}
        if not out:
            summary["files"] = []
            return summary
        rows = []
        for i, s in enumerate(res.step_sizes):
            for j, r in enumerate(res.influences):
                rows.append([float(s), float(r), res.status.shape[-1], res.success_rate[i, j],
                             res.mean_steps[i, j], res.mean_path_length[i, j]]
                            + [shares[k][i, j] for k in shares])
        column = {"rho0": "influence", None: "none"}.get(res.parameter, res.parameter)
        files = [write_csv(out / "sweep.csv", ["step_size", column, "runs", "success_rate",
                                               "mean_steps", "mean_path_length"] + list(shares), rows)]
        files += save_figure(figures.sweep_figure(world, res, shares), out, "sweep", svg)
        summary["files"] = files + [write_json(out / "sweep.json", dict(summary, files=files))]
    return summary


def minima(world, *, resolution: int = 31, params: fields.FieldParams = fields.FieldParams(),
           spec: fields.FieldSpec = fields.FieldSpec(), kind: Optional[str] = None,
           kappa: Optional[float] = None, grid_resolution: Optional[float] = None,
           descent: nav.DescentParams = nav.DescentParams(),
           config: nav.DescentConfig = nav.DescentConfig(max_steps=2000, record_path=False),
           out_dir=None, svg: bool = False,
           progress: Optional[Callable[[int, int], None]] = None) -> dict:
    """The minima atlas: descents from a ``resolution`` x ``resolution`` grid of starts,
    their end points clustered and classified by the Hessian; writes ``minima.csv``,
    ``minima.json`` and ``minima_<world>.png``. ``progress(done, total)`` hears of the
    descents as they finish."""
    world = load_world(world)
    f = build_field(world, **_kind_args(kind, kappa, grid_resolution, params, spec))
    with _writing(out_dir) as out:
        atlas = nav.find_minima(f, resolution=resolution, params=descent,
                                config=dataclasses.replace(config, escapes=0, record_path=False),
                                progress=progress)
        rows = _minima_rows(atlas)
        summary = {"world": world.name, "field": field_summary(f), "resolution": resolution,
                   "critical_points": rows, "gradient_scale": float(atlas.gradient_scale),
                   "no_basin_share": float(np.mean((atlas.labels < 0)[atlas.free]))}
        if not out:
            summary["files"] = []
            return summary
        files = [write_csv(out / "minima.csv", ["kind", "x", "y", "potential", "basin_fraction",
                                                "eigenvalue_1", "eigenvalue_2", "n_starts",
                                                "gradient_norm", "against"],
                           [[r["kind"], r["x"], r["y"], r["potential"], r["basin_fraction"],
                             *r["eigenvalues"], r["n_starts"], r["gradient_norm"], r["against"]]
                            for r in rows])]
        files += save_figure(figures.minima_figure(world, f, atlas), out,
                             f"minima_{slug(world.name)}", svg)
        summary["files"] = files + [write_json(out / "minima.json", dict(summary, files=files))]
    return summary


#: The descent that :func:`compare` gives every field: steps of a fixed length (the fields'
#: gradients differ in scale by orders of magnitude; a normalised step compares their
#: directions), the safeguard on.
COMPARE_DESCENT = nav.DescentParams(step_size=0.02)
COMPARE_CONFIG = nav.DescentConfig(method="normalized", max_steps=4000)


def _compare_kind(world, kind, kappa, grid_resolution, pts, descent, config, atlas_resolution,
                  reference):
    """One row of :func:`compare`, and the field and descents for the figure."""
    import time
    t0 = time.perf_counter()
    f = build_field(world, kind=kind, kappa=kappa if kind == "navigation" else None,
                    grid_resolution=grid_resolution if kind in fields.GRID_KINDS else None)
    build = time.perf_counter() - t0
    atlas = nav.find_minima(f, resolution=atlas_resolution)
    t0 = time.perf_counter()
    r = nav.descend_batch(f, pts, descent, config)
    status = np.asarray(r.status)
    descend_seconds = time.perf_counter() - t0
    ok = status == nav.Status.REACHED
    shortest = np.asarray(reference.potential(pts), float) - np.minimum(
        np.linalg.norm(pts - np.asarray(world.goal), axis=1), 2 * reference.spec.resolution)
    ratio = np.asarray(r.path_length, float)[ok] / np.maximum(shortest[ok], 1e-9)
    row = {"field": kind, "local_minima": len(atlas.of_kind("local_minimum")),
           "saddles": len(atlas.of_kind("saddle")), "stalls": len(atlas.of_kind("stall")),
           "success_rate": float(ok.mean()),
           "outcomes": {st.name.lower(): int(np.sum(status == st)) for st in nav.Status},
           "mean_path_ratio": float(ratio.mean()) if len(ratio) else float("nan"),
           "build_seconds": build, "descent_seconds": descend_seconds,
           **{k: v for k, v in field_summary(f).items() if k != "kind"}}
    return row, f, r


def compare(world, *, kinds=fields.KINDS, starts: int = 256, seed: int = 0,
            kappa: Optional[float] = None, grid_resolution: Optional[float] = None,
            descent: nav.DescentParams = COMPARE_DESCENT,
            config: nav.DescentConfig = COMPARE_CONFIG, atlas_resolution: int = 31,
            reference_resolution: float = 0.02, paths: int = 12, out_dir=None,
            svg: bool = False, progress: Optional[Callable[[int, int], None]] = None) -> dict:
    """Every field kind on one world, side by side: the local minima the atlas finds, the
    success rate of descents from ``starts`` seeded free starts, their mean path length
    relative to the shortest collision-free path (a wavefront at ``reference_resolution``
    metres), and the build and descent times (wall clock, compilation included); writes
    ``compare.csv``, ``compare.json`` and ``compare_<world>.png`` (every field with ``paths``
    of the descents). ``progress(done, total)`` hears of each kind as it is done."""
    world = load_world(world)
    kinds = tuple(kinds)
    if not kinds:
        raise ParameterError("compare.kinds must name at least one of fields.KINDS, got ()")
    for k in kinds:
        one_of("compare", "kinds", k, fields.KINDS)
    if kappa is not None and "navigation" not in kinds:
        raise ParameterError(f"compare.kappa is for the navigation field, which kinds {kinds} "
                             "does not include")
    if grid_resolution is not None and not set(kinds) & set(fields.GRID_KINDS):
        raise ParameterError(f"compare.grid_resolution is for the grid fields, which kinds "
                             f"{kinds} does not include")
    n = integer("compare", "starts", starts, 1, 100_000)
    paths = integer("compare", "paths", paths, 0, n)
    pts = worlds.sample_free(world, n, np.random.default_rng(seed), margin=START_MARGIN)
    reference = fields.wavefront(world, reference_resolution)
    config = dataclasses.replace(config, escapes=0)
    with _writing(out_dir) as out:
        rows, drawn = [], []
        for i, kind in enumerate(kinds):
            row, f, r = _compare_kind(world, kind, kappa, grid_resolution, pts, descent, config,
                                      atlas_resolution, reference)
            rows.append(row)
            drawn.append((kind, f, r))
            if progress is not None:
                progress(i + 1, len(kinds))
        summary = {"world": world.name, "starts": n, "seed": seed, "method": config.method,
                   "step_size": float(descent.step_size), "max_steps": config.max_steps,
                   "reference_resolution": reference_resolution, "fields": rows}
        if not out:
            summary["files"] = []
            return summary
        cols = ["field", "local_minima", "saddles", "stalls", "success_rate", "mean_path_ratio",
                "build_seconds", "descent_seconds"]
        files = [write_csv(out / "compare.csv", cols, [[r[c] for c in cols] for r in rows])]
        files += save_figure(figures.compare_figure(world, drawn, rows, paths), out,
                             f"compare_{slug(world.name)}", svg)
        summary["files"] = files + [write_json(out / "compare.json", dict(summary, files=files))]
    return summary


def kappa_sweep(world="sphere_world", kappas=(1, 2, 3, 4, 5, 6, 8, 10, 12, 16),
                resolution: int = 31) -> dict:
    """The minima atlas of the navigation function for every ``kappa``: the local minima
    and the share of grid starts that reach the goal, and the smallest kappa from which on
    the atlas finds no spurious minimum and every free start reaches the goal."""
    world = load_world(world)
    rows = []
    for k in kappas:
        atlas = nav.find_minima(fields.navigation_function(world, kappa=float(k)),
                                resolution=resolution)
        free = atlas.free
        rows.append({"kappa": float(k), "local_minima": len(atlas.of_kind("local_minimum")),
                     "saddles": len(atlas.of_kind("saddle")),
                     "stalls": len(atlas.of_kind("stall")),
                     "reached": float(np.mean(atlas.status[free] == nav.Status.REACHED))})
    clean = [r["local_minima"] == 0 and r["reached"] == 1.0 for r in rows]
    threshold = next((rows[i]["kappa"] for i in range(len(rows)) if all(clean[i:])), None)
    return {"world": world.name, "resolution": resolution, "rows": rows, "threshold": threshold}


#: How many figures :func:`demo` draws (it says each as it is done).
DEMO_FIGURES = 11


def demo(*, params: fields.FieldParams = fields.FieldParams(),
         spec: fields.FieldSpec = fields.FieldSpec(), seed: int = 0, out_dir="figures",
         say: Optional[Callable[[str], None]] = None) -> dict:
    """The gallery: every world's field; u_trap's minimum and basins; corridor's
    oscillation; a sweep of narrow_gap; a timed plan; an executed escape from u_trap; the
    four field kinds side by side on u_trap and maze; the notes' 2-DOF arm in joint and task
    space; the C-space of a 2R arm with its spurious minimum; the kappa sweep on sphere_world.
    ``say(message)`` hears of each figure as it is done."""
    import envs
    say = say or (lambda message: None)
    with Output(out_dir) as out:
        files = []
        items = [(w, fields.Field(w, params, spec)) for w in map(worlds.load, worlds.names())]
        files += save_figure(figures.worlds_figure(items), out, "worlds", dpi=70)
        say("the fields of the built-in worlds")

        w = worlds.load("u_trap")
        f = fields.Field(w, params, spec)
        atlas = nav.find_minima(f, resolution=31)
        paths = _descent_paths(f, starts(w, 12, seed), nav.DescentParams(), nav.DescentConfig())
        files += save_figure(figures.minima_figure(w, f, atlas, paths), out, "u_trap_minima", dpi=80)
        say("u_trap's local minimum and basins")

        w = worlds.load("corridor")
        f = fields.Field(w, params, spec)
        runs = [(step, nav.descend(f, (1.0, 5.3), nav.DescentParams(step_size=step)))
                for step in (0.2, 0.01)]
        files += save_figure(figures.oscillation_figure(w, f, runs), out, "corridor_oscillation",
                             dpi=80)
        say("corridor's oscillation")

        w = worlds.load("narrow_gap")
        res, shares = _sweep(w, fields.Field(w, params, spec), np.geomspace(0.005, 0.3, 8),
                             np.linspace(0.1, 1.5, 8), 16, 1.0,
                             nav.DescentConfig(safeguard=False, record_path=False), seed, None)
        files += save_figure(figures.sweep_figure(w, res, shares), out, "sweep_narrow_gap", dpi=80)
        say("a sweep of narrow_gap")

        config = nav.DescentConfig(max_steps=2000)
        w = worlds.load("corridor").replace(start=(1.0, 5.3))
        f = fields.Field(w, params, spec)
        _, path, tr, summary = _plan(w, f, nav.DescentParams(), config, seed, Timing())
        files += save_figure(figures.plan_figure(w, f, path, tr, summary), out, "trajectory")
        say("a timed plan on corridor")

        w = worlds.load("u_trap")
        f = fields.Field(w, params, spec)
        _, path, tr, summary = _plan(w, f, nav.DescentParams(),
                                     nav.DescentConfig(max_steps=20000, escapes=8), seed,
                                     Timing(shortcut=0.05))
        ex = envs.execute(w, tr)
        trapped = np.asarray(nav.descend(f, w.start).final_position)  # plain descent's minimum
        files += save_figure(figures.escape_figure(w, f, path, tr, ex, trapped, summary), out,
                             "run_u_trap", dpi=80)
        say("an executed escape from u_trap")

        for name in ("u_trap", "maze"):
            w = worlds.load(name)
            pts = worlds.sample_free(w, 64, np.random.default_rng(seed), margin=START_MARGIN)
            reference = fields.wavefront(w, 0.05)
            drawn, rows = [], []
            for kind in ("khatib", "navigation", "harmonic", "wavefront"):
                row, f, r = _compare_kind(w, kind, None, None, pts, COMPARE_DESCENT,
                                          COMPARE_CONFIG, 21, reference)
                rows.append(row)
                drawn.append((kind, f, r))
            files += save_figure(figures.compare_figure(w, drawn, rows, 12), out,
                                 f"compare_{name}", dpi=70)
            say(f"the four fields side by side on {name}")

        import arms
        from potnav import arm_figures
        a = arms.model("2r")
        lim = {"v_max": 10.0}
        _, schemes, _, _ = _arm_schemes(a, np.array(ARM_EXAMPLES["2r"][0]), np.array(ARM_EXAMPLES["2r"][1]),
                                        "linear", lim, 5)
        files += save_figure(arm_figures.arm_comparison_figure(a, schemes), out, "arm_2R", dpi=70)
        say("the notes' 2-DOF arm: joint space against task space")

        w, a, s0, fp = arms.arm_world("arm_post")
        f, atlas, runs, _ = _arm_cspace_run(w, a, [np.asarray(s0, float), np.array([0.0, -0.3])], fp, 31,
                                            1.0, 2.0, None)
        files += save_figure(arm_figures.arm_cspace_figure(w, a, f, atlas, runs, _cspace_grid(f, 121)), out,
                             "cspace_arm_post", dpi=80)
        say("the C-space of a 2R arm: a spurious minimum, and a descent that reaches")

        ks = kappa_sweep("sphere_world", resolution=21)
        files += save_figure(figures.kappa_figure(ks, fields.navigation_function(
            "sphere_world", kappa=ks["threshold"] or 8.0)), out, "kappa_sphere_world", dpi=80)
        say(f"the kappa sweep on sphere_world (no spurious minimum from kappa = {ks['threshold']})")
    return {"files": files}


# -- learning: train on the JAX twin, judge in the Pymunk env ------------------------------
#: The env options a trained policy remembers (its observation layout and its episodes).
POLICY_OPTIONS = ("gradient_obs", "n_rays", "scan_range", "goal_tolerance", "collision_penalty",
                  "max_episode_steps")


def train(world, *, steps: int = 20_000_000, num_envs: int = 512, gradient_obs: bool = False,
          n_rays: int = 0, scan_range: float = 2.0, goal_tolerance: float = 0.1,
          collision_penalty: float = 0.1, max_episode_steps: int = 400, seed: int = 0,
          config=None, resume=None, out_dir=None,
          svg: bool = False, progress: Optional[Callable] = None) -> dict:
    """Trains a PPO policy (:mod:`envs.ppo`) on the JAX twin of ``world``'s env, from
    random free starts to the world's goal. Writes ``policy.npz``, ``curve.csv`` (success
    rate and mean return of the episodes ended in each update, against env steps),
    ``learning_curve.png`` and ``train.json``. ``resume``: a saved policy (path or
    :class:`envs.ppo.LearnedPolicy`) to go on training from.

    The env's rewards are the Pymunk env's but for ``collision_penalty``, 0.1 here instead
    of its 1.0: at 1 per step of contact (twenty times the most progress a step can make)
    PPO learns to keep still near walls and reaches nothing on u_trap."""
    import time

    import envs
    from envs import ppo

    w = load_world(world)
    options = dict(gradient_obs=boolean("train", "gradient_obs", gradient_obs),
                   n_rays=integer("train", "n_rays", n_rays, 0, envs.MAX_RAYS),
                   scan_range=positive("train", "scan_range", scan_range),
                   goal_tolerance=positive("train", "goal_tolerance", goal_tolerance),
                   collision_penalty=positive("train", "collision_penalty", collision_penalty,
                                              zero=True),
                   max_episode_steps=integer("train", "max_episode_steps", max_episode_steps, 1,
                                             envs.MAX_EPISODE_STEPS))
    base = config if config is not None else ppo.PPOConfig()
    config = dataclasses.replace(base, total_steps=integer("train", "steps", steps, 1),
                                 num_envs=integer("train", "num_envs", num_envs, 1),
                                 seed=seed).validate()
    twin, params = envs.make_twin(w, random_start=True, auto_reset=True, seed=seed, **options)
    source = world if isinstance(world, str) else w.name
    t0 = time.perf_counter()
    init = None
    if resume is not None:
        init = resume if isinstance(resume, ppo.LearnedPolicy) else ppo.LearnedPolicy.load(resume)
    policy, curve = ppo.train(twin, params, config, progress=progress, init=init,
                              meta={"world": source, "options": options, "seed": seed,
                                    "resumed": init is not None})
    wall = time.perf_counter() - t0
    tail = [r for r in curve[-max(1, len(curve) // 10):] if r["episodes"]]
    summary = {"world": w.name, "steps": curve[-1]["steps"], "updates": len(curve),
               "num_envs": config.num_envs, "wall_time_s": wall,
               "steps_per_s": curve[-1]["steps"] / wall, "options": options,
               "final_success_rate": (sum(r["success_rate"] * r["episodes"] for r in tail)
                                      / sum(r["episodes"] for r in tail)) if tail else None,
               "config": dataclasses.asdict(config)}
    with _writing(out_dir) as out:
        if not out:
            summary["files"] = []
            summary["policy"] = policy
            return summary
        path = out / "policy.npz"
        policy.save(path.staged)
        files = [str(path), write_csv(out / "curve.csv", ["steps", "episodes", "success_rate", "return"],
                                      [(r["steps"], r["episodes"], r["success_rate"], r["return"])
                                       for r in curve])]
        files += save_figure(figures.learning_curve_figure(
            curve, f"PPO on the twin of {w.name}: {summary['steps']:,} steps, {wall:.0f} s"),
            out, "learning_curve", svg)
        summary["files"] = files + [write_json(out / "train.json", dict(summary, files=files))]
    summary["policy"] = policy
    return summary


def evaluate(policy, *, world=None, episodes: int = 100, seed: int = 0, baseline: bool = True,
             out_dir=None, svg: bool = False) -> dict:
    """Runs a saved policy (a path to ``policy.npz``, or an :class:`envs.ppo.LearnedPolicy`)
    in the Pymunk env from ``episodes`` seeded random free starts (the twin trained, the
    original judges), beside :class:`envs.GradientPolicy` on the same starts
    (``baseline``). ``world`` defaults to the one it was trained on. Writes
    ``evaluate.json`` and ``policies.png`` (the paths over the field)."""
    from gymnasium import spaces

    import envs
    from envs import ppo

    if not isinstance(policy, ppo.LearnedPolicy):
        policy = ppo.LearnedPolicy.load(policy)
    options = dict(policy.meta.get("options", {}))
    unknown = set(options) - set(POLICY_OPTIONS)
    if unknown:
        raise ParameterError(f"evaluate: the policy names unknown env options {sorted(unknown)}")
    if world is None:
        world = policy.meta.get("world")
        if world is None:
            raise ParameterError("evaluate: the policy does not say its world; give world=")
        # A file's word is taken only for what names no path: a path comes from the user.
        if world not in worlds.names() and not world.startswith("random:"):
            raise ParameterError(f"evaluate: the policy was trained on {show(world)}, which is not "
                                 "a built-in world or random:SEED; give the world file with world= "
                                 "(--world)")
    w = load_world(world)
    steps = options.pop("max_episode_steps", 1000)
    env = envs.PotentialNavEnv(w, random_start=True, max_episode_steps=steps, **options)
    box = env.observation_space
    box = box["observation"] if isinstance(box, spaces.Dict) else box
    if box.shape != policy.low.shape or not (np.array_equal(box.low, policy.low)
                                             and np.array_equal(box.high, policy.high)):
        raise ParameterError(
            f"evaluate: {w.name}'s observation box differs from the one the policy was trained on "
            f"(low {show(policy.low.tolist())}, high {show(policy.high.tolist())}; here low "
            f"{show(box.low.tolist())}, high {show(box.high.tolist())}): the policy scales its "
            "observations by its own box, so positions here would not mean what they meant in "
            "training; evaluate on a world with the training world's bounds")
    results = [("learned (PPO on the twin)", envs.evaluate_policy(
        env, policy, episodes, seed=seed, max_steps=steps, keep_paths=True))]
    if boolean("evaluate", "baseline", baseline):
        results.append(("GradientPolicy", envs.evaluate_policy(
            env, envs.GradientPolicy(env), episodes, seed=seed, max_steps=steps, keep_paths=True)))
    summary = {"world": w.name, "episodes": episodes, "seed": seed, "max_episode_steps": steps,
               "policies": [{"policy": n, **{k: v for k, v in r.items() if k not in ("paths", "success")}}
                            for n, r in results]}
    with _writing(out_dir) as out:
        if not out:
            summary["files"] = []
            return summary
        f = build_field(w)
        files = save_figure(figures.policies_figure(w, f, results), out, "policies", svg)
        summary["files"] = files + [write_json(out / "evaluate.json", dict(summary, files=files))]
    return summary


# -- arms ----------------------------------------------------------------------------

#: The notes' examples of each shipped arm: start and end joint angles, degrees (the lab
#: arm's are the notes' line from (9, 6, 10) to (3, 5, 8) in; the Puma's, two poses in front of it).
ARM_EXAMPLES = {"2r": ((20.0, 30.0), (40.0, 80.0)),
                "lab": ((56.31, 27.18, 104.7), (30.96, 18.9, 142.16)),
                "puma560": ((0.0, 45.0, -60.0, 0.0, -30.0, 0.0), (40.0, 20.0, -40.0, 20.0, -50.0, 30.0))}
#: The descent on an arm's C-space: backtracking (the C-space valleys are narrow: fixed
#: steps oscillate in them), rates in rad.
ARM_DESCENT = nav.DescentParams(step_size=0.5, stall_tolerance=1e-4, goal_tolerance=0.02)
ARM_CONFIG = nav.DescentConfig(method="armijo", max_steps=3000)


def _deg_points(owner, name, value, n):
    a = np.asarray(value, float) if value is not None else None
    if a is not None and (a.shape != (n,) or not np.all(np.isfinite(a))):
        raise ParameterError(f"{owner}: {name} must be {n} finite joint angles in degrees, got {value!r}")
    return a


def _arm_schemes(a, q0, q1, profile, lim, segments, progress=None):
    """The three schemes of :func:`arm` and its summary (no files)."""
    import arms as arms_
    schemes, table_rows = {}, []
    for name, normalised in (("non_normalised", False), ("normalised", True)):
        tr = arms_.joint_trajectory(q0, q1, profile=profile, normalised=normalised, **lim)
        ts = np.linspace(0.0, tr.duration, segments + 1)
        tf = np.linspace(0.0, tr.duration, 201)
        rep = tr.limits()
        schemes[name] = {"trajectory": tr, "duration": tr.duration, "times": ts,
                         "table": np.column_stack([ts, tr.sample(ts).q]),
                         "dense": (tf, arms_.joint_origins(a, np.radians(tr.sample(tf).q))),
                         "skeletons": arms_.joint_origins(a, np.radians(tr.sample(ts).q)),
                         "hand_path": arms_.joint_origins(a, np.radians(tr.sample(tf).q))[:, -1],
                         "arrival": tr.info["arrival"], "v_peak": rep.v, "a_peak": rep.a,
                         "jumps": len(rep.jumps)}
    T = schemes["normalised"]["duration"]
    longest = nav.timing.trajectory.POSITIVE_RANGE[1]
    if T > longest:  # the line takes the joints' time: say which of the user's numbers set it
        raise ParameterError(f"arm: under {', '.join(f'{k} = {v:g}' for k, v in lim.items())} the "
                             f"move takes {T:.4g} s, longer than the {longest:g} s a trajectory "
                             "may last; raise the limits")
    P = arms_.end_pose(a, np.radians(np.stack([q0, q1])))
    m = 2 if a.task == "xy" else 3
    from scipy.spatial.transform import Rotation
    rot = Rotation.from_matrix(P[:, :3, :3]).as_rotvec() if a.task == "pose" else None
    tt = arms_.task_trajectory(a, P[:, :m, 3], rotvecs=rot, profile=profile, duration=T, samples=segments + 1,
                               progress=progress,
                               seed=np.radians(q0))
    t_dense = np.linspace(0.0, T, 201)
    if tt.joint is not None:  # the joints between the samples, as the arm would move
        dense_q = tt.joint.sample(t_dense).q
    else:  # a sample failed: draw the IK of a fine sampling of the line instead
        dense_q = arms_.task_trajectory(a, P[:, :m, 3], rotvecs=rot, profile=profile, duration=T,
                                        samples=201, seed=np.radians(q0)).q
    problems = [{"kind": p.kind, "t": p.t, "index": p.index, "detail": p.detail} for p in tt.problems]
    text = ("the line is clear of the task-space problems" if not problems else
            "task-space problems: " + ", ".join(sorted({p["kind"] for p in problems})))
    q_task = np.degrees(tt.q)
    schemes["task_space"] = {"duration": T, "times": tt.times, "table": np.column_stack([tt.times, q_task]),
                             "dense": (t_dense, arms_.joint_origins(a, dense_q)),
                             "skeletons": arms_.joint_origins(a, tt.q),
                             "hand_path": arms_.joint_origins(a, dense_q)[:, -1], "problems_text": text}
    for sc in schemes.values():
        sc["line"] = (P[0, :3, 3], P[1, :3, 3])
    for name, sc in schemes.items():
        table_rows += [[name, *row] for row in sc["table"].tolist()]
    summary = {"arm": a.name, "description": a.description, "profile": profile, "segments": segments,
               "start_deg": q0.tolist(), "goal_deg": q1.tolist(),
               "non_normalised": {"duration": schemes["non_normalised"]["duration"],
                                  "arrival": schemes["non_normalised"]["arrival"].tolist(),
                                  "v_peak": schemes["non_normalised"]["v_peak"].tolist(),
                                  "samples_deg": schemes["non_normalised"]["table"].tolist()},
               "normalised": {"duration": T, "v_peak": schemes["normalised"]["v_peak"].tolist(),
                              "samples_deg": schemes["normalised"]["table"].tolist()},
               "task_space": {"duration": T, "samples_deg": schemes["task_space"]["table"].tolist(),
                              "ik_status": [arms_.IKStatus(s).name for s in tt.status],
                              "deviation_at_samples": float(np.max(tt.deviation)),
                              "deviation_between_samples": tt.deviation_between,
                              "joint_rate_peak_deg": (np.degrees(np.abs(tt.joint_rates).max(0))).tolist(),
                              "problems": problems}}
    return a, schemes, table_rows, summary


def arm(arm: str = "2r", *, start=None, goal=None, profile: str = "linear", v_max: float = 10.0,
        a_max: float = 20.0, j_max: float = 100.0, segments: int | None = None, gif: bool = False,
        out_dir=None, svg: bool = False, progress: Optional[Callable[[int, int], None]] = None) -> dict:
    """Joint space against task space for one arm and move (Niku sec. 5.4): every joint at
    its ``v_max`` (deg/s) stopping when it arrives (non-normalised), all joints together
    (normalised), and the hand along the straight line between the two poses in ``segments``
    equal-time segments, solved by IK at each sample, in the normalised move's duration.

    ``arm``: one of :data:`arms.MODELS`; ``start``, ``goal``: joint angles in degrees (the
    notes' examples by default, :data:`ARM_EXAMPLES`); ``profile`` one of
    :data:`arms.JOINT_PROFILES` with ``a_max`` (deg/s²) and ``j_max`` (deg/s³) as it needs.
    Writes ``arm.json``, ``joints.csv``, ``arm_<name>.png`` (and ``arm.gif``).
    ``progress(done, total)`` follows the line's IK, sample by sample.
    """
    import arms as arms_
    a = arms_.model(arm)
    one_of("arm", "profile", profile, arms_.JOINT_PROFILES)
    s0, s1 = ARM_EXAMPLES[arm]
    q0 = _deg_points("arm", "start", s0 if start is None else start, a.n)
    q1 = _deg_points("arm", "goal", s1 if goal is None else goal, a.n)
    segments = (5 if arm == "2r" else 10) if segments is None else integer("arm", "segments", segments, lo=1, hi=10_000)
    lim = dict(v_max=positive("arm", "v_max", v_max, lo=1e-6, hi=1e6),
               a_max=positive("arm", "a_max", a_max, lo=1e-6, hi=1e6),
               j_max=positive("arm", "j_max", j_max, lo=1e-6, hi=1e6))
    need = {"linear": ("v_max",), "scurve": ("v_max", "a_max", "j_max")}.get(profile, ("v_max", "a_max"))
    lim = {k: v for k, v in lim.items() if k in need}
    for name, q in (("start", q0), ("goal", q1)):
        lo, hi = np.degrees(a.qlim).T
        if np.any(q < lo - 1e-9) or np.any(q > hi + 1e-9):
            raise ParameterError(f"arm: {name} {q.tolist()} is outside the joint limits {np.round(np.degrees(a.qlim), 3).tolist()} deg")
    a, schemes, table_rows, summary = _arm_schemes(a, q0, q1, profile, lim, segments, progress)
    with _writing(out_dir) as out:
        if not out:
            summary["files"] = []
            return summary
        files = [write_csv(out / "joints.csv", ["scheme", "t"] + [f"q{i + 1}_deg" for i in range(a.n)], table_rows)]
        from potnav import arm_figures
        files += save_figure(arm_figures.arm_comparison_figure(a, schemes), out, f"arm_{slug(a.name)}", svg)
        if boolean("arm", "gif", gif):
            files.append(arm_figures.arm_animation(
                out / "arm.gif", a, {arm_figures.SCHEME_TITLES[k]: sc["dense"] for k, sc in schemes.items()}))
        summary["files"] = files + [write_json(out / "arm.json", dict(summary, files=files))]
    return summary


def _cspace_grid(f, resolution):
    import jax.numpy as jnp
    lo1, lo2, hi1, hi2 = (float(v) for v in np.asarray(f.world.bounds))
    t1, t2 = np.linspace(lo1, hi1, resolution), np.linspace(lo2, hi2, resolution)
    qq = np.stack(np.meshgrid(t1, t2), -1)
    q = jnp.asarray(qq.reshape(-1, 2), f.world.bounds.dtype)
    u = np.asarray(f.potential(q)).reshape(qq.shape[:2])
    free = np.asarray(f.arm_clearance(q)).reshape(qq.shape[:2]) > 0
    return {"theta1": t1, "theta2": t2, "potential": u, "free": free}


def _arm_cspace_run(w, a, starts_, params, resolution, v_max, a_max, progress):
    """The field, atlas, descents and execution of :func:`arm_cspace` (no files)."""
    import arms as arms_
    import envs
    f = arms_.arm_field(w, a, start=starts_[0], params=params)
    atlas = nav.find_minima(f, resolution=resolution, params=ARM_DESCENT,
                            config=dataclasses.replace(ARM_CONFIG, record_path=False), progress=progress)
    runs, colors = [], ["tab:red", "tab:cyan", "tab:orange"]
    for k, s in enumerate(starts_):
        r = nav.descend(f, s, ARM_DESCENT, ARM_CONFIG)
        path = np.asarray(r.path[: int(r.n_steps) + 1], float)
        runs.append({"start_deg": np.degrees(s).tolist(), "status": r.outcome.name, "n_steps": int(r.n_steps),
                     "end_deg": np.degrees(path[-1]).tolist(), "min_clearance_rad": float(r.min_clearance),
                     "path": path, "skeletons": arms_.joint_origins(a, path), "color": colors[k % 3]})
    reached = [r for r in runs if r["status"] == "REACHED"]
    execution = None
    if reached:
        tr = nav.time_parameterise(reached[0]["path"], v_max=v_max, a_max=a_max)
        ex = envs.execute_arm(w, a, tr)
        execution = {"duration": tr.duration, "max_error_rad": ex.max_error, "rms_error_rad": ex.rms_error,
                     "max_hand_error": ex.max_hand_error, "final_error_rad": ex.final_error,
                     "saturated_ticks": ex.saturated,
                     "contacts": [{"obstacle": c.obstacle, "start_time": c.start_time, "end_time": c.end_time,
                                   "position": c.position} for c in ex.contacts]}
    summary = {"world": w.name, "arm": a.description, "goal_deg": np.degrees(np.asarray(f.world.goal, float)).tolist(),
               "resolution": resolution, "critical_points": [
                   {**row, "theta1_deg": float(np.degrees(row["x"])), "theta2_deg": float(np.degrees(row["y"]))}
                   for row in _minima_rows(atlas)],
               "free_share": float(atlas.free.mean()),
               "descents": [{k: v for k, v in r.items() if k not in ("path", "skeletons", "color")} for r in runs],
               "execution": execution}
    return f, atlas, runs, summary


def arm_cspace(world: str = "arm_post", *, start=None, resolution: int = 31, grid: int = 121,
               v_max: float = 1.0, a_max: float = 2.0, gif: bool = False, out_dir=None, svg: bool = False,
               progress: Optional[Callable[[int, int], None]] = None) -> dict:
    """The C-space field of a planar arm in its world (one of :data:`arms.ARM_WORLDS`): the
    minima atlas on a ``resolution``² grid of starts, a descent from the scenario's start
    (a spurious minimum) and one from under the shoulder (it reaches), or from ``start``
    (degrees) alone; the reaching path timed (TOPP-RA, ``v_max`` rad/s, ``a_max`` rad/s²)
    and executed on the Pymunk arm. Writes ``arm_cspace.json`` and ``cspace_<world>.png``
    (and ``arm_cspace.gif``)."""
    import arms as arms_
    w, a, s0, params = arms_.arm_world(world)
    resolution = integer("arm_cspace", "resolution", resolution, lo=3, hi=301)
    grid = integer("arm_cspace", "grid", grid, lo=3, hi=1001)
    v_max = positive("arm_cspace", "v_max", v_max, lo=1e-6, hi=1e6)
    a_max = positive("arm_cspace", "a_max", a_max, lo=1e-6, hi=1e6)
    starts_ = ([np.asarray(s0, float), np.array([0.0, -0.3])] if start is None else
               [np.radians(_deg_points("arm_cspace", "start", start, 2))])
    f, atlas, runs, summary = _arm_cspace_run(w, a, starts_, params, resolution, v_max, a_max, progress)
    with _writing(out_dir) as out:
        if not out:
            summary["files"] = []
            return summary
        from potnav import arm_figures
        files = save_figure(arm_figures.arm_cspace_figure(w, a, f, atlas, runs, _cspace_grid(f, grid)), out,
                            f"cspace_{slug(w.name)}", svg)
        if boolean("arm_cspace", "gif", gif):
            tracks = {f"{k + 1}: {r['status'].lower().replace('_', ' ')}": (np.arange(len(r["path"])), r["skeletons"])
                      for k, r in enumerate(runs)}
            files.append(arm_figures.arm_animation(out / "arm_cspace.gif", a, tracks, world=w))
        summary["files"] = files + [write_json(out / "arm_cspace.json", dict(summary, files=files))]
    return summary
