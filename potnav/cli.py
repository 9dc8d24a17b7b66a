"""The ``potnav`` command line.

Every command writes its files under ``--out-dir`` and prints a short summary (``--json``:
the summary as JSON; ``--quiet``: nothing). Exit status: 0 on success, 2 on bad input (a
one-line message on stderr, no traceback), 1 on an internal error.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import re
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

EXIT_OK, EXIT_INTERNAL, EXIT_USAGE = 0, 1, 2


class UsageError(Exception):
    """Bad input from the user: reported in one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's own usage errors: one line, exit 2
        raise UsageError(f"{self.prog}: {message}")


# -- argument types -------------------------------------------------------------------------
#: The most steps of one descent (its counters are int32), and the most escapes.
MAX_STEPS, MAX_ESCAPES = 10**9, 20
#: The most rows trajectory.csv may get (duration / --sample-dt).
MAX_SAMPLES = 10_000_000
#: The range of the options that are lengths, gains, speeds, accelerations and times: wide
#: for any world in metres, narrow enough for float32 and for timing's polynomials.
LO, HI = 1e-6, 1e6


def _number(name, text, lo, hi, zero=False):
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}") from None
    if not (math.isfinite(v) and ((zero and v == 0) or lo <= v <= hi)):
        allowed = f"0 or from {lo:g} to {hi:g}" if zero else f"from {lo:g} to {hi:g}"
        raise argparse.ArgumentTypeError(f"{name} must be {allowed}, got {text!r}")
    return v


def _positive(name, zero=False, lo=LO, hi=HI):
    """A number in ``[lo, hi]`` (or 0, with ``zero``)."""
    return lambda text: _number(name, text, lo, hi, zero)


def _integer(name, lo, hi):
    def parse(text):
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be an integer, got {text!r}") from None
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"{name} must be an integer from {lo} to {hi}, "
                                             f"got {text!r}")
        return v
    return parse


def _point(name):
    def parse(text):
        try:
            x, y = (float(v) for v in text.split(","))
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be X,Y in metres, got {text!r}") from None
        if not (abs(x) <= HI and abs(y) <= HI):
            raise argparse.ArgumentTypeError(f"{name} must be finite, |X| and |Y| at most "
                                             f"{HI:g} m, got {text!r}")
        return (x, y)
    return parse


def _range(name, lo_limit=LO, hi_limit=HI, max_count=1000):
    """``LO:HI:N``: N values from LO to HI (LO < HI, N >= 2; or LO = HI with N = 1), each in
    ``[lo_limit, hi_limit]``, N at most ``max_count``."""
    def parse(text):
        parts = text.split(":")
        try:
            if len(parts) != 3:
                raise ValueError
            lo, hi, n = float(parts[0]), float(parts[1]), int(parts[2])
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{name} must be LO:HI:N (two numbers and a count), got {text!r}") from None
        if not (lo_limit <= lo <= hi_limit and lo_limit <= hi <= hi_limit):
            raise argparse.ArgumentTypeError(f"{name}: LO and HI must be from {lo_limit:g} to "
                                             f"{hi_limit:g}, got {text!r}")
        if n > max_count:
            raise argparse.ArgumentTypeError(f"{name}: N must be at most {max_count}, got {text!r}")
        if n < 1 or (n == 1 and lo != hi) or (n > 1 and not lo < hi):
            raise argparse.ArgumentTypeError(
                f"{name}: need LO < HI and N >= 2 (or LO = HI and N = 1), got {text!r}")
        return (lo, hi, n)
    return parse


def _values(spec, log):
    lo, hi, n = spec
    return np.geomspace(lo, hi, n) if log else np.linspace(lo, hi, n)


# -- shared pieces ---------------------------------------------------------------------------
class _Target(str):
    """The final path of an output file (what summaries report), with ``staged``: where it
    is written until the command has succeeded."""

    staged: Path


class _Output:
    """The output folder of a command. Files are written into a staging folder inside it
    and moved into place only when the whole command has succeeded (:meth:`commit`); on
    any failure (:meth:`discard`) nothing is left behind, not even a folder made for it.

    ``out / name`` gives the :class:`_Target` of a file; names are file names, never paths
    (a name with a separator would be a way out of the folder).
    """

    def __init__(self, path: str):
        if not path or not path.strip():
            raise UsageError("--out-dir must name a folder, got ''")
        self.dir = Path(os.path.normpath(path))  # lexically: 'new/../out' is 'out'
        try:
            missing, p = [], Path(os.path.abspath(self.dir))
            while not p.exists():
                missing.append(p)
                if p.parent == p:
                    break
                p = p.parent
            if p.exists() and not p.is_dir():
                raise UsageError(f"cannot use output folder {path!r}: {str(p)!r} is not a folder")
            self._made = []  # folders this command made, deepest last
            for d in reversed(missing):
                d.mkdir()
                self._made.append(d)
            if not os.access(self.dir, os.W_OK | os.X_OK):
                raise UsageError(f"output folder {path!r} is not writable")
            self._stage = Path(tempfile.mkdtemp(prefix=".potnav-partial-", dir=self.dir))
        except OSError as e:
            self._remove_made()
            raise UsageError(f"cannot create output folder {path!r}: {e.strerror or e}") from e
        except UsageError:
            self._remove_made()
            raise
        self._names: list[str] = []

    def __truediv__(self, name: str) -> _Target:
        if os.sep in name or (os.altsep and os.altsep in name) or name in ("", ".", ".."):
            raise ValueError(f"output file name {name!r} is not a plain file name")
        final = self.dir / name
        if final.exists() and not final.is_file():
            raise UsageError(f"cannot write {str(final)!r}: it exists and is not a file")
        target = _Target(str(final))
        target.staged = self._stage / name
        self._names.append(name)
        return target

    def commit(self) -> None:
        try:
            for name in self._names:
                staged = self._stage / name
                if staged.exists():
                    os.replace(staged, self.dir / name)
        except OSError as e:
            raise UsageError(f"cannot write into {str(self.dir)!r}: {e.strerror or e}") from e
        finally:
            shutil.rmtree(self._stage, ignore_errors=True)

    def discard(self) -> None:
        shutil.rmtree(self._stage, ignore_errors=True)
        self._remove_made()

    def _remove_made(self) -> None:
        for d in reversed(getattr(self, "_made", [])):
            try:
                d.rmdir()
            except OSError:
                break


def _out_dir(args) -> _Output:
    """The command's output folder; :func:`main` commits or discards it."""
    args.output = _Output(args.out_dir)
    return args.output


def _slug(name: str) -> str:
    """A world name as part of a file name: letters, digits, '.', '-' and '_' only."""
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("._") or "world"


def _load_world(source: str):
    import worlds
    try:
        return worlds.load(source)
    except worlds.WorldError as e:
        raise UsageError(str(e)) from e


def _world_of(args):
    """The world of a command: WORLD or --world-file (one of them), with --start/--goal."""
    import worlds
    given = [s for s in (args.world, args.world_file) if s is not None]
    if len(given) != 1:
        raise UsageError(f"potnav {args.command}: give a WORLD (a built-in name or a file) "
                         f"or --world-file, exactly one")
    world = _load_world(given[0])
    changes = {k: getattr(args, k) for k in ("start", "goal") if getattr(args, k, None) is not None}
    if changes:
        try:
            world = worlds.validate(world.replace(**changes), f"{world.name} (--start/--goal)")
        except worlds.WorldError as e:
            raise UsageError(str(e)) from e
    return world


def _setup(args):
    """The world (WORLD or --world-file, with --start/--goal), its field and the output
    folder: what every command that takes a world starts from."""
    world = _world_of(args)
    return world, _field_of(world, args), _out_dir(args)


def _user(fn, *a, **kw):
    """Calls the library; its argument checks (ValueError) are the user's bad input."""
    try:
        return fn(*a, **kw)
    except ValueError as e:
        raise UsageError(str(e)) from e


def _field_args(p, rho0=True):
    g = p.add_argument_group("field")
    g.add_argument("--zeta", type=_positive("--zeta"), default=1.0, help="attractive gain (default 1)")
    g.add_argument("--d-star", type=_positive("--d-star"), default=2.0,
                   help="quadratic-to-conic switch distance, m (default 2)")
    g.add_argument("--eta", type=_positive("--eta"), default=1.0, help="repulsive gain (default 1)")
    if rho0:  # (a sweep takes its influence distances from --influence)
        g.add_argument("--rho0", "--influence", dest="rho0", type=_positive("--rho0"), default=1.0,
                       help="influence distance Q*, m (default 1)")
    else:
        p.set_defaults(rho0=1.0)
    g.add_argument("--attractive", choices=("quadratic", "conic", "combined"), default="combined")
    g.add_argument("--repulsive", choices=("khatib", "gnron"), default="khatib")


def _field_of(world, args):
    import fields
    params = _user(lambda: fields.FieldParams(zeta=args.zeta, d_star=args.d_star, eta=args.eta,
                                              rho0=args.rho0).validate())
    return fields.Field(world, params, fields.FieldSpec(args.attractive, args.repulsive))


def _descent_args(p, *, escapes=True, step=0.01, max_steps=1000):
    g = p.add_argument_group("descent")
    g.add_argument("--method", choices=("fixed", "normalized", "armijo", "momentum"),
                   default="fixed", help="update rule (default fixed)")
    g.add_argument("--step-size", type=_positive("--step-size", lo=1e-9), default=step,
                   help=f"step size, m per unit gradient (default {step})")
    g.add_argument("--max-steps", type=_integer("--max-steps", 1, MAX_STEPS), default=max_steps,
                   help=f"steps per descent at most (default {max_steps})")
    if escapes:
        g.add_argument("--escapes", type=_integer("--escapes", 0, MAX_ESCAPES), default=0,
                       help="random-walk escapes from local minima (default 0: off)")
    g.add_argument("--no-safeguard", dest="safeguard", action="store_false",
                   help="do not cap steps by the clearance (exposes collisions)")


def _descent_of(args, **over):
    import navigation as nav
    cfg = dict(method=args.method, max_steps=args.max_steps, safeguard=args.safeguard,
               escapes=getattr(args, "escapes", 0))
    cfg.update(over)
    return (_user(nav.DescentParams, step_size=args.step_size),
            _user(nav.DescentConfig, **cfg))


def _timing_args(p):
    g = p.add_argument_group("timing")
    g.add_argument("--profile", choices=("topp", "trapezoidal", "scurve", "quintic"),
                   default="topp", help="timing law along the path (default topp)")
    g.add_argument("--v-max", type=_positive("--v-max"), default=0.5, help="speed limit, m/s (default 0.5)")
    g.add_argument("--a-max", type=_positive("--a-max"), default=0.5,
                   help="acceleration limit, m/s² (default 0.5)")
    g.add_argument("--j-max", type=_positive("--j-max"), default=2.0,
                   help="jerk limit of the S-curve, m/s³ (default 2)")
    g.add_argument("--simplify", type=_positive("--simplify"), default=0.02,
                   help="path simplification tolerance, m, never cutting into an obstacle "
                   "(default 0.02)")
    g.add_argument("--shortcut", type=_positive("--shortcut", zero=True), default=None,
                   help="cut loops and zig-zags by straight shortcuts that keep the robot this "
                   "many metres clear (e.g. 0.05; default: no shortcuts)")


def _figure(ncols=1, nrows=1, size=5.0, **kw):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(nrows, ncols, figsize=(size * ncols, size * nrows), squeeze=False, **kw)
    return plt, fig, axes


def _save(fig, out: _Output, stem: str, svg: bool = False, dpi: int = 100) -> list[str]:
    import matplotlib.pyplot as plt
    files = []
    for ext in ["png"] + (["svg"] if svg else []):
        path = out / f"{stem}.{ext}"
        fig.savefig(path.staged, dpi=dpi, bbox_inches="tight")
        files.append(str(path))
    plt.close(fig)
    return files


def _write_csv(path: _Target, header, rows) -> str:
    with open(path.staged, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(rows)
    return str(path)


def _jsonable(x):
    """NumPy to Python, NaN and inf to None (JSON has no NaN)."""
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (np.bool_, bool)):
        return bool(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None
    return x


def _write_json(path: _Target, summary) -> str:
    path.staged.write_text(json.dumps(_jsonable(summary), indent=1) + "\n")
    return str(path)


def _say(args, text):
    """The command's summary line, printed by :func:`main` once its files are in place."""
    if not args.json and not args.quiet:
        args.said = getattr(args, "said", []) + [text]


def _progress(args, what):
    """A progress bar on stderr, on a terminal only (and never with --quiet or --json)."""
    if args.quiet or args.json or not sys.stderr.isatty():
        return None

    def show(done, total):
        n = int(30 * done / max(total, 1))
        sys.stderr.write(f"\r{what} [{'#' * n}{'.' * (30 - n)}] {done}/{total}")
        if done >= total:
            sys.stderr.write("\n")
        sys.stderr.flush()
    return show


def _starts(world, n, seed, radius=None):
    """The world's start and ``n - 1`` seeded random starts (within ``radius`` metres of it,
    or anywhere) with the robot clear of everything by at least 0.05 m."""
    import fields
    cw = fields.compile_world(world)
    rng = np.random.default_rng(seed)
    xmin, ymin, xmax, ymax = world.bounds
    out = [np.asarray(world.start, float)]
    for _ in range(1000):
        if len(out) >= n:
            break
        q = rng.uniform((xmin, ymin), (xmax, ymax), (max(64, 4 * n), 2))
        if radius is not None:
            a = rng.uniform(0, 2 * np.pi, len(q))
            q = np.asarray(world.start) + radius * np.sqrt(rng.uniform(0, 1, len(q)))[:, None] \
                * np.stack([np.cos(a), np.sin(a)], axis=1)
        inside = np.all((q > (xmin, ymin)) & (q < (xmax, ymax)), axis=1)
        ok = inside & (np.asarray(fields.clearance(q.astype(np.float32), cw)) > 0.05)
        out += list(q[ok][: n - len(out)])
    if len(out) < n:
        raise UsageError(f"found only {len(out)} free starts of {n} (--start-radius {radius})")
    return np.array(out[:n])


def _draw_world_field(ax, world, field, part="total", resolution=160, style="contour"):
    import fields
    from potnav import plots
    grid = _user(fields.potential_grid, field.world, field.params, field.spec, resolution, part)
    if style == "heatmap":
        plots.draw_heatmap(ax, grid)
    else:
        plots.draw_field(ax, grid)
    plots.draw_world(ax, world, influence=float(field.params.rho0))
    ax.set_title(f"{world.name}: {part} potential", fontsize=10)
    return grid


def _status_name(s) -> str:
    import navigation as nav
    return nav.Status(int(s)).name


# -- the computations that commands and the demo share ----------------------------------------
def _descent_paths(field, starts, dparams, dconfig, key=None):
    """Paths and outcomes of a batch of descents (paths trimmed to their steps)."""
    import navigation as nav
    r = _user(nav.descend_batch, field, starts, dparams, dconfig, key)
    n, path, status = np.asarray(r.n_steps), np.asarray(r.path), np.asarray(r.status)
    return [path[i, : n[i] + 1] for i in range(len(n))], [_status_name(s) for s in status], r


def _plan(world, field, args):
    import jax
    import navigation as nav
    dparams, dconfig = _descent_of(args)
    r = _user(nav.descend, field, world.start, dparams, dconfig, jax.random.key(args.seed))
    path = np.asarray(r.path, float)[: int(r.n_steps) + 1]
    tr = _user(nav.time_parameterise, path, v_max=args.v_max, a_max=args.a_max,
               j_max=args.j_max if args.profile == "scurve" else None, profile=args.profile,
               simplify=args.simplify, shortcut=args.shortcut, world=world)
    rep = tr.limits()
    limits = {"v_max": args.v_max, "a_max": args.a_max,
              "peak_velocity": rep.v, "peak_acceleration": rep.a, "peak_jerk": rep.j,
              "within": bool(rep.within(args.v_max, args.a_max,
                                        args.j_max if args.profile == "scurve" else None,
                                        rtol=1e-6))}
    summary = {"world": world.name, "status": r.outcome.name,
               "reached": r.outcome == nav.Status.REACHED, "n_steps": int(r.n_steps),
               "path_length": float(r.path_length), "min_clearance": float(r.min_clearance),
               "n_escapes": int(r.n_escapes), "oscillation_period": int(r.oscillation_period),
               "final_position": np.asarray(r.final_position, float), "start": world.start,
               "goal": world.goal, "method": args.method, "step_size": args.step_size,
               "profile": args.profile, "simplify": args.simplify, "shortcut": args.shortcut,
               "duration": tr.duration,
               "path_points_timed": len(tr.info["path"]), "limits": limits}
    return r, path, tr, summary


def _plan_figure(world, field, path, tr, summary):
    """The path over the field beside position, velocity and acceleration against time."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from potnav import plots
    fig = plt.figure(figsize=(12, 5))
    gs = fig.add_gridspec(3, 2, width_ratios=(1.1, 1))
    ax = fig.add_subplot(gs[:, 0])
    _draw_world_field(ax, world, field, resolution=120)
    plots.draw_paths(ax, [path], [summary["status"]])
    timed = np.asarray(tr.info["path"])
    ax.plot(timed[:, 0], timed[:, 1], ".", color="white", ms=2)
    ax.set_title(f"{world.name}: {summary['status'].lower().replace('_', ' ')} in "
                 f"{summary['n_steps']} steps, {summary['path_length']:.2f} m", fontsize=10)
    taxes = [fig.add_subplot(gs[i, 1]) for i in range(3)]
    plots.draw_trajectory(taxes, tr)
    taxes[0].set_title(f"{summary['profile']}: {tr.duration:.1f} s", fontsize=10)
    fig.tight_layout()
    return fig


def _plan_files(out, world, field, path, tr, summary, args):
    """path.csv, trajectory.csv (every ``args.sample_dt`` s) and plan.png."""
    files = [_write_csv(out / "path.csv", ["step", "x", "y"],
                        [(i, x, y) for i, (x, y) in enumerate(path)])]
    if tr.duration / args.sample_dt > MAX_SAMPLES:
        raise UsageError(f"--sample-dt {args.sample_dt:g} s gives {tr.duration / args.sample_dt:.3g} "
                         f"rows of trajectory.csv for the {tr.duration:.3g} s trajectory, more "
                         f"than {MAX_SAMPLES:,}; raise --sample-dt")
    t = np.arange(0.0, tr.duration + 1e-12, args.sample_dt)
    if len(t) == 0 or t[-1] < tr.duration:
        t = np.append(t, tr.duration)
    s = tr.sample(t)
    files.append(_write_csv(out / "trajectory.csv", ["t", "x", "y", "vx", "vy", "ax", "ay"],
                            np.column_stack([t, s.q, s.qd, s.qdd]).tolist()))
    return files + _save(_plan_figure(world, field, path, tr, summary), out, "plan", args.svg)


def _sweep(world, field, args, progress=None):
    import jax
    import navigation as nav
    steps = _values(args.step_size_range, "step" in args.log)
    infl = _values(args.influence_range, "influence" in args.log)
    starts = _starts(world, args.starts, args.seed, args.start_radius)
    config = _user(nav.DescentConfig, method=args.method, max_steps=args.max_steps,
                   safeguard=args.safeguard, record_path=False)
    res = _user(nav.sweep, field, starts, steps, infl, config, key=jax.random.key(args.seed),
                progress=progress)
    shares = {name.lower(): res.share(getattr(nav.Status, name))
              for name in ("LOCAL_MINIMUM", "OSCILLATION", "COLLISION", "MAX_STEPS", "DIVERGED")}
    return res, shares


def _sweep_figure(world, res, shares):
    from potnav import plots
    plt, fig, axes = _figure(3, 2, size=3.6)
    panels = [(res.success_rate, "success rate", "Greens", 0, 1),
              (res.mean_path_length, "mean path length of successes [m]", "viridis", None, None),
              (shares["local_minimum"], "share: local minimum", "Reds", 0, 1),
              (shares["oscillation"], "share: oscillation", "Oranges", 0, 1),
              (shares["collision"], "share: collision", "Purples", 0, 1),
              (shares["max_steps"] + shares["diverged"], "share: max steps or diverged", "Greys", 0, 1)]
    for ax, (v, title, cmap, lo, hi) in zip(axes.flat, panels):
        im = plots.draw_sweep(ax, res, v, title=title, cmap=cmap, vmin=lo, vmax=hi)
        fig.colorbar(im, ax=ax, fraction=0.046)
    fig.suptitle(f"{world.name}: {res.status.shape[-1]} starts per cell", fontsize=11)
    fig.tight_layout()
    return fig


def _minima_figure(world, field, atlas, paths=None):
    from potnav import plots
    plt, fig, axes = _figure(1, 1, size=6.0)
    ax = axes[0, 0]
    _draw_world_field(ax, world, field, resolution=120)
    plots.draw_basins(ax, atlas)
    if paths is not None:
        plots.draw_paths(ax, *paths, legend=False)
    n_min = len(atlas.of_kind("local_minimum"))
    ax.set_title(f"{world.name}: {n_min} local minim{'um' if n_min == 1 else 'a'}, "
                 f"{len(atlas.of_kind('saddle'))} saddle(s); basins coloured", fontsize=10)
    return fig


def _minima_rows(atlas):
    return [{"kind": p.kind, "x": float(p.position[0]), "y": float(p.position[1]),
             "potential": float(p.potential), "basin_fraction": float(p.basin_fraction),
             "eigenvalues": [float(e) for e in p.eigenvalues], "n_starts": int(p.n_starts)}
            for p in atlas.points]


# -- commands ----------------------------------------------------------------------------------
def cmd_worlds(args):
    import worlds
    rows = []
    for name in worlds.names():
        w = worlds.load(name)
        rows.append({"name": name, "obstacles": len(w.obstacles), "expect": w.expect,
                     "description": w.description})
    if not args.json and not args.quiet:
        print(f"{'name':20s} {'obstacles':>9s}  {'expect':18s} description")
        for r in rows:
            desc = r["description"] if len(r["description"]) < 70 else r["description"][:67] + "..."
            print(f"{r['name']:20s} {r['obstacles']:9d}  {r['expect']:18s} {desc}")
    return {"worlds": rows}


def cmd_field(args):
    import navigation as nav
    from potnav import plots
    world, field, out = _setup(args)
    plt, fig, axes = _figure()
    ax = axes[0, 0]
    grid = _draw_world_field(ax, world, field, args.part, args.resolution, args.style)
    summary = {"world": world.name, "part": args.part,
               "potential_min": float(grid.value.min()), "potential_max": float(grid.value.max())}
    if args.minima:
        atlas = _user(nav.find_minima, field, resolution=args.minima_resolution)
        plots.draw_basins(ax, atlas)
        summary["critical_points"] = _minima_rows(atlas)
    if args.paths:
        dparams, dconfig = _descent_of(args, escapes=0)
        paths, names, _ = _descent_paths(field, _starts(world, args.paths, args.seed), dparams,
                                         dconfig)
        plots.draw_paths(ax, paths, names)
        summary["outcomes"] = {k: names.count(k) for k in sorted(set(names))}
    stem = f"field_{_slug(world.name)}_{args.part}"
    summary["files"] = _save(fig, out, stem, args.svg)
    _say(args, f"{world.name}: {args.part} potential on {len(grid.x)}x{len(grid.y)} points, "
         f"min {summary['potential_min']:.3g}, max {summary['potential_max']:.3g}"
         + (f"; {len(summary.get('critical_points', []))} critical points" if args.minima else "")
         + (f"; paths: {summary['outcomes']}" if args.paths else "")
         + "; wrote " + ", ".join(summary["files"]))
    return summary


def cmd_plan(args):
    world, field, out = _setup(args)
    r, path, tr, summary = _plan(world, field, args)
    files = _plan_files(out, world, field, path, tr, summary, args)
    summary["files"] = files + [_write_json(out / "plan.json", dict(summary, files=files))]
    _say(args, f"{world.name}: {summary['status']} after {summary['n_steps']} steps, "
         f"{summary['path_length']:.2f} m; {args.profile} {summary['duration']:.2f} s "
         f"(limits {'kept' if summary['limits']['within'] else 'EXCEEDED'}); wrote "
         + ", ".join(summary["files"]))
    return summary


def cmd_run(args):
    import envs
    from potnav import plots
    world, field, out = _setup(args)
    r, path, tr, summary = _plan(world, field, args)
    ex = _user(envs.execute, world, tr, goal_tolerance=args.goal_tolerance)
    summary.update({
        "reached_goal": ex.reached_goal, "final_distance": ex.final_distance,
        "tracking": {"max_error": ex.max_error, "rms_error": ex.rms_error,
                     "saturated_ticks": ex.saturated, "ticks": len(ex.t)},
        "contacts": [{"obstacle": c.obstacle, "start_time": c.start_time,
                      "end_time": c.end_time, "position": c.position, "depth": c.depth}
                     for c in ex.contacts]})
    files = _plan_files(out, world, field, path, tr, summary, args)
    files.append(_write_csv(out / "execution.csv",
                            ["t", "x", "y", "vx", "vy", "x_desired", "y_desired", "error", "fx", "fy"],
                            np.column_stack([ex.t, ex.position, ex.velocity, ex.desired_position,
                                             ex.error, ex.force]).tolist()))
    plt, fig, axes = _figure(2, 1, size=5.0, gridspec_kw={"width_ratios": (1.1, 1)})
    _draw_world_field(axes[0, 0], world, field, resolution=120)
    plots.draw_execution(axes[0, 0], ex, planned=tr.info["path"])
    axes[0, 0].set_title(f"{world.name}: executed ({'goal reached' if ex.reached_goal else 'goal missed'}"
                         f", {len(ex.contacts)} contacts)", fontsize=10)
    ax = axes[0, 1]
    ax.plot(ex.t, ex.error * 1000, lw=1)
    ax.axhline(0.05 * world.robot_radius * 1000, color="red", ls=":", label="5% of the radius")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("tracking error [mm]")
    ax.set_title(f"max {ex.max_error * 1000:.2f} mm, rms {ex.rms_error * 1000:.2f} mm", fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    ax.set_box_aspect(1)
    fig.tight_layout()
    files += _save(fig, out, "run", args.svg)
    if args.gif:
        files.append(_gif(out / "run.gif", world, ex))
    summary["files"] = files + [_write_json(out / "run.json", dict(summary, files=files))]
    _say(args, f"{world.name}: planned {summary['status']}, executed "
         f"{'to the goal' if ex.reached_goal else f'to {ex.final_distance:.2f} m from the goal'}; "
         f"tracking max {ex.max_error * 1000:.2f} mm, {len(ex.contacts)} contacts; wrote "
         + ", ".join(summary["files"]))
    return summary


def _gif(path, world, ex, frames=80):
    from matplotlib.animation import FuncAnimation, PillowWriter
    from matplotlib.patches import Circle
    from potnav import plots
    plt, fig, axes = _figure(1, 1, size=4.0)
    ax = axes[0, 0]
    plots.draw_world(ax, world)
    ax.plot(ex.desired_position[:, 0], ex.desired_position[:, 1], "--", color="grey", lw=1)
    trail, = ax.plot([], [], color="#1f77b4", lw=1.2)
    robot = ax.add_patch(Circle(ex.position[0], world.robot_radius, color="#1f77b4"))
    idx = np.unique(np.linspace(0, len(ex.t) - 1, frames).astype(int))

    def frame(k):
        i = idx[k]
        trail.set_data(ex.position[: i + 1, 0], ex.position[: i + 1, 1])
        robot.center = ex.position[i]
        ax.set_title(f"t = {ex.t[i]:.1f} s", fontsize=9)
        return trail, robot

    FuncAnimation(fig, frame, frames=len(idx), blit=False).save(path.staged,
                                                                writer=PillowWriter(fps=15), dpi=60)
    plt.close(fig)
    return str(path)


def cmd_sweep(args):
    import navigation as nav
    world, field, out = _setup(args)
    res, shares = _sweep(world, field, args, _progress(args, "sweep"))
    rows = []
    for i, s in enumerate(res.step_sizes):
        for j, r in enumerate(res.influences):
            rows.append([float(s), float(r), res.status.shape[-1], res.success_rate[i, j],
                         res.mean_steps[i, j], res.mean_path_length[i, j]]
                        + [shares[k][i, j] for k in shares])
    files = [_write_csv(out / "sweep.csv", ["step_size", "influence", "runs", "success_rate",
                                            "mean_steps", "mean_path_length"] + list(shares), rows)]
    files += _save(_sweep_figure(world, res, shares), out, "sweep", args.svg)
    diverged = [{"step_size": float(res.step_sizes[i]), "influence": float(res.influences[j]),
                 "share": float(shares["diverged"][i, j])}
                for i, j in zip(*np.nonzero(shares["diverged"]))]
    best = np.unravel_index(np.argmax(res.success_rate), res.success_rate.shape)
    summary = {"world": world.name, "step_sizes": res.step_sizes, "influences": res.influences,
               "starts": int(res.status.shape[-1]), "method": args.method,
               "safeguard": args.safeguard, "max_steps": args.max_steps,
               "success_rate": res.success_rate, "mean_steps": res.mean_steps,
               "mean_path_length": res.mean_path_length, "shares": shares,
               "best": {"step_size": float(res.step_sizes[best[0]]),
                        "influence": float(res.influences[best[1]]),
                        "success_rate": float(res.success_rate[best])},
               "diverged_cells": diverged, "runs": int(res.status.size),
               "outcomes": {s.name.lower(): int(np.sum(res.status == s)) for s in nav.Status}}
    summary["files"] = files + [_write_json(out / "sweep.json", dict(summary, files=files))]
    _say(args, f"{world.name}: {res.status.size} descents over {len(res.step_sizes)} step sizes x "
         f"{len(res.influences)} influence distances; best success {summary['best']['success_rate']:.0%}"
         f" at step {summary['best']['step_size']:.3g}, rho0 {summary['best']['influence']:.3g}"
         + (f"; {len(diverged)} cells with diverged runs" if diverged else "")
         + "; wrote " + ", ".join(summary["files"]))
    return summary


def cmd_minima(args):
    import navigation as nav
    world, field, out = _setup(args)
    atlas = _user(nav.find_minima, field, resolution=args.resolution)
    rows = _minima_rows(atlas)
    if not args.json and not args.quiet:
        print(f"{'kind':14s} {'x [m]':>7s} {'y [m]':>7s} {'U':>9s} {'basin':>6s} {'eigenvalues':>20s}")
        for r in rows:
            e = ", ".join(f"{v:.3g}" for v in r["eigenvalues"])
            print(f"{r['kind']:14s} {r['x']:7.3f} {r['y']:7.3f} {r['potential']:9.4g} "
                  f"{r['basin_fraction']:6.1%} {e:>20s}")
    files = [_write_csv(out / "minima.csv", ["kind", "x", "y", "potential", "basin_fraction",
                                             "eigenvalue_1", "eigenvalue_2", "n_starts"],
                        [[r["kind"], r["x"], r["y"], r["potential"], r["basin_fraction"],
                          *r["eigenvalues"], r["n_starts"]] for r in rows])]
    files += _save(_minima_figure(world, field, atlas), out, f"minima_{_slug(world.name)}", args.svg)
    summary = {"world": world.name, "resolution": args.resolution, "critical_points": rows,
               "no_basin_share": float(np.mean((atlas.labels < 0)[atlas.free]))}
    summary["files"] = files + [_write_json(out / "minima.json", dict(summary, files=files))]
    _say(args, f"{world.name}: {len(rows)} critical points; wrote " + ", ".join(summary["files"]))
    return summary


def cmd_demo(args):
    """The gallery: every world's field; u_trap's minimum and basins; corridor's
    oscillation; a sweep of narrow_gap; a timed plan; an executed escape from u_trap."""
    import envs
    import navigation as nav
    import worlds
    from potnav import plots
    out = _out_dir(args)
    files = []
    say = (lambda m: None) if (args.quiet or args.json) else (lambda m: print(f"demo: {m}", flush=True))

    names = worlds.names()
    ncols = 3
    plt, fig, axes = _figure(ncols, math.ceil(len(names) / ncols), size=3.6)
    for ax, name in zip(axes.flat, names):
        w = worlds.load(name)
        _draw_world_field(ax, w, _field_of(w, args), resolution=120)
        ax.set_title(f"{name} ({w.expect})", fontsize=9)
    for ax in list(axes.flat)[len(names):]:
        ax.axis("off")
    fig.tight_layout()
    files += _save(fig, out, "worlds", dpi=70)
    say("the fields of the built-in worlds")

    w = worlds.load("u_trap")
    field = _field_of(w, args)
    atlas = nav.find_minima(field, resolution=31)
    paths = _descent_paths(field, _starts(w, 12, args.seed), nav.DescentParams(),
                           nav.DescentConfig())[:2]
    files += _save(_minima_figure(w, field, atlas, paths), out, "u_trap_minima", dpi=80)
    say("u_trap's local minimum and basins")

    w = worlds.load("corridor")
    field = _field_of(w, args)
    plt, fig, axes = _figure(2, 1, size=4.5)
    for ax, step in zip(axes.flat, (0.2, 0.01)):
        r = nav.descend(field, (1.0, 5.3), nav.DescentParams(step_size=step))
        _draw_world_field(ax, w, field, resolution=120)
        plots.draw_paths(ax, [np.asarray(r.path)[: int(r.n_steps) + 1]], [r.outcome.name])
        ax.set_title(f"corridor, step {step}: {r.outcome.name.lower()}"
                     + (f" (period {int(r.oscillation_period)})" if int(r.oscillation_period) else ""),
                     fontsize=10)
    fig.tight_layout()
    files += _save(fig, out, "corridor_oscillation", dpi=80)
    say("corridor's oscillation")

    w = worlds.load("narrow_gap")
    sweep_args = argparse.Namespace(step_size_range=(0.005, 0.3, 8), influence_range=(0.1, 1.5, 8),
                                    log=["step"], starts=16, start_radius=1.0, seed=args.seed,
                                    method="fixed",
                                    max_steps=1000, safeguard=False)
    res, shares = _sweep(w, _field_of(w, args), sweep_args)
    files += _save(_sweep_figure(w, res, shares), out, "sweep_narrow_gap", dpi=80)
    say("a sweep of narrow_gap")

    plan_args = argparse.Namespace(method="fixed", step_size=0.01, max_steps=2000, escapes=0,
                                   safeguard=True, seed=args.seed, v_max=0.5, a_max=0.5, j_max=2.0,
                                   profile="topp", simplify=0.02, shortcut=None)
    w = worlds.load("corridor").replace(start=(1.0, 5.3))
    field = _field_of(w, args)
    _, path, tr, summary = _plan(w, field, plan_args)
    files += _save(_plan_figure(w, field, path, tr, summary), out, "trajectory")
    say("a timed plan on corridor")

    w = worlds.load("u_trap")
    field = _field_of(w, args)
    plan_args.escapes, plan_args.max_steps, plan_args.shortcut = 8, 20000, 0.05
    _, path, tr, summary = _plan(w, field, plan_args)
    ex = envs.execute(w, tr)
    plt, fig, axes = _figure(1, 1, size=5.5)
    _draw_world_field(axes[0, 0], w, field, resolution=120)
    plots.draw_execution(axes[0, 0], ex, planned=tr.info["path"])
    ax = axes[0, 0]
    trapped = np.asarray(nav.descend(field, w.start).final_position)  # plain descent's minimum
    ax.plot(*trapped, "X", color=plots.OUTCOME_COLORS["LOCAL_MINIMUM"], mec="k", ms=11)
    ax.plot(path[:, 0], path[:, 1], color=plots.OUTCOME_COLORS["REACHED"], lw=0.6, alpha=0.6,
            label="descent with escapes")
    ax.legend(loc="upper right", fontsize=7, framealpha=0.8)
    axes[0, 0].set_title(f"u_trap: escaped ({summary['n_escapes']} random walks), shortcut, executed: "
                         f"{'goal' if ex.reached_goal else 'missed'}, {len(ex.contacts)} contacts, "
                         f"max error {ex.max_error * 1000:.2f} mm", fontsize=9)
    files += _save(fig, out, "run_u_trap", dpi=80)
    say("an executed escape from u_trap")
    _say(args, f"demo: wrote {', '.join(files)}")
    return {"files": files}


# -- the parser ------------------------------------------------------------------------------
def _world_arg(p):
    p.add_argument("world", nargs="?", help="a built-in world name or a world file (.json, .geojson)")
    p.add_argument("--world-file", help="a world file (instead of WORLD)")


def _common(out_dir="out"):
    """The options every command has. A fresh parent per command: argparse shares a
    parent's actions, so a default set on one command would change them all."""
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--json", action="store_true", help="print the summary as JSON")
    common.add_argument("--quiet", action="store_true", help="print nothing on success")
    common.add_argument("--out-dir", default=out_dir,
                        help=f"folder for the files written (default {out_dir}/)")
    # (JAX keys keep 32 bits of a seed unless float64 is on: larger seeds would repeat.)
    common.add_argument("--seed", type=_integer("--seed", 0, 2**32 - 1), default=0,
                        help="seed of every random choice (starts, escapes; default 0)")
    common.add_argument("--svg", action="store_true", help="also write SVG figures")
    return common


def build_parser():
    raw = argparse.RawDescriptionHelpFormatter
    p = _Parser(prog="potnav", description="Potential-field navigation sandbox: fields, descent "
                "planners and their failures, timing, execution on a Pymunk robot.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    s = sub.add_parser("worlds", parents=[_common()], help="list the built-in worlds",
                       description="The built-in worlds: name, obstacles, what each demonstrates.",
                       epilog="examples:\n  potnav worlds\n  potnav worlds --json", formatter_class=raw)
    s.set_defaults(run=cmd_worlds)

    s = sub.add_parser("field", parents=[_common()], help="plot a world's potential",
                       description="Contours (or a heat map) of the potential and its negative "
                       "gradient, the obstacles with their influence band, start and goal; "
                       "optionally descent paths coloured by outcome and the minima atlas.",
                       epilog="examples:\n  potnav field u_trap\n  potnav field u_trap --paths 20 "
                       "--minima\n  potnav field my_world.json --part repulsive --rho0 0.5 --svg",
                       formatter_class=raw)
    _world_arg(s)
    s.add_argument("--part", choices=("total", "attractive", "repulsive"), default="total")
    s.add_argument("--style", choices=("contour", "heatmap"), default="contour")
    s.add_argument("--resolution", type=_integer("--resolution", 2, 2000), default=200,
                   help="grid points along the longer side (default 200)")
    s.add_argument("--paths", type=_integer("--paths", 0, 10_000), default=0,
                   help="overlay descent paths from N starts (the world's and N-1 random ones)")
    s.add_argument("--minima", action="store_true",
                   help="mark local minima and saddles, colour the basins of attraction")
    s.add_argument("--minima-resolution", type=_integer("--minima-resolution", 3, 301), default=31,
                   help="starts per side of the minima atlas grid (default 31)")
    _field_args(s)
    _descent_args(s, escapes=False)
    s.set_defaults(run=cmd_field)

    for name, fn, helptext, desc, ex in [
        ("plan", cmd_plan, "descend, then time the path",
         "Gradient descent from the world's start, then a timing law along the path. Writes "
         "path.csv, trajectory.csv, plan.json and plan.png (the path over the field beside "
         "position, velocity and acceleration against time).",
         "examples:\n  potnav plan corridor --start 1,5.3\n  potnav plan u_trap --escapes 8 "
         "--max-steps 20000 --shortcut 0.05"),
        ("run", cmd_run, "plan, then execute on the Pymunk robot",
         "plan, then execution on the Pymunk point robot with a PD plus feed-forward tracker. "
         "Adds execution.csv, run.png (executed over planned, tracking error), run.json with "
         "the tracking error and contacts, and optionally run.gif.",
         "examples:\n  potnav run open\n  potnav run u_trap --escapes 8 --max-steps 20000 "
         "--shortcut 0.05 --gif")]:
        s = sub.add_parser(name, parents=[_common()], help=helptext, description=desc, epilog=ex,
                           formatter_class=raw)
        _world_arg(s)
        s.add_argument("--start", type=_point("--start"), help="start X,Y, m (default the world's)")
        s.add_argument("--goal", type=_point("--goal"), help="goal X,Y, m (default the world's)")
        s.add_argument("--sample-dt", type=_positive("--sample-dt"), default=0.05,
                       help="time step of trajectory.csv, s (default 0.05)")
        if name == "run":
            s.add_argument("--gif", action="store_true", help="also write an animation, run.gif")
            s.add_argument("--goal-tolerance", type=_positive("--goal-tolerance"), default=0.1,
                           help="how near the goal the robot must end, m (default 0.1)")
        _field_args(s)
        _descent_args(s)
        _timing_args(s)
        s.set_defaults(run=fn)

    s = sub.add_parser("sweep", parents=[_common()], help="outcomes over step size x influence distance",
                       description="Batched descents from many starts for every step size and "
                       "influence distance. Writes sweep.csv (one row per cell), sweep.json and "
                       "sweep.png (success rate, mean path length, outcome shares). Safeguard off "
                       "by default, so that too-large steps show their collisions.",
                       epilog="examples:\n  potnav sweep narrow_gap\n  potnav sweep u_trap "
                       "--step-size 0.001:0.5:10 --influence 0.1:2:10 --log step --starts 64",
                       formatter_class=raw)
    _world_arg(s)
    s.add_argument("--step-size", dest="step_size_range", type=_range("--step-size", lo_limit=1e-9),
                   default=(0.005, 0.2, 8), help="LO:HI:N step sizes (default 0.005:0.2:8)")
    s.add_argument("--influence", dest="influence_range", type=_range("--influence"),
                   default=(0.2, 2.0, 8), help="LO:HI:N influence distances, m (default 0.2:2:8)")
    s.add_argument("--log", action="append", choices=("step", "influence"), default=[],
                   help="log spacing for an axis (repeatable)")
    s.add_argument("--starts", type=_integer("--starts", 1, 100_000), default=32,
                   help="starts per cell: the world's and N-1 random (default 32)")
    s.add_argument("--start-radius", type=_positive("--start-radius"), default=None,
                   help="draw the random starts within this many metres of the world's start "
                   "(default: anywhere in free space)")
    s.add_argument("--method", choices=("fixed", "normalized", "armijo", "momentum"), default="fixed")
    s.add_argument("--max-steps", type=_integer("--max-steps", 1, MAX_STEPS), default=1000)
    s.add_argument("--safeguard", action="store_true", help="cap steps by the clearance")
    _field_args(s, rho0=False)
    s.set_defaults(run=cmd_sweep)

    s = sub.add_parser("minima", parents=[_common()], help="the minima atlas: critical points and basins",
                       description="Descends from a grid of starts, clusters where they stop and "
                       "classifies each point by its Hessian (goal, local minimum, saddle). Prints "
                       "the table; writes minima.csv, minima.json and a basin figure.",
                       epilog="examples:\n  potnav minima u_trap\n  potnav minima saddle --resolution 41",
                       formatter_class=raw)
    _world_arg(s)
    s.add_argument("--resolution", type=_integer("--resolution", 3, 301), default=31,
                   help="starts per side of the grid (default 31)")
    _field_args(s)
    s.set_defaults(run=cmd_minima)

    s = sub.add_parser("demo", parents=[_common("figures")], help="render the gallery",
                       description="The whole pipeline on built-in worlds: writes the gallery "
                       "(worlds, u_trap's minima, corridor's oscillation, a sweep, a timed plan, "
                       "an executed run) into --out-dir (default figures/).",
                       epilog="examples:\n  potnav demo\n  potnav demo --out-dir /tmp/gallery",
                       formatter_class=raw)
    _field_args(s)
    s.set_defaults(run=cmd_demo)
    return p


def main(argv=None) -> int:
    parser = build_parser()
    args = None
    try:
        args = parser.parse_args(argv)
        summary = args.run(args)
        if getattr(args, "output", None) is not None:
            args.output.commit()
            args.output = None
    except UsageError as e:
        print(f"potnav: {e}" if not str(e).startswith("potnav") else str(e), file=sys.stderr)
        return EXIT_USAGE
    except SystemExit as e:  # --help
        return int(e.code or 0)
    except Exception as e:  # noqa: BLE001 - an internal failure: say so, exit 1
        print(f"potnav: internal error: {type(e).__name__}: {e}", file=sys.stderr)
        if os.environ.get("POTNAV_DEBUG"):
            raise
        return EXIT_INTERNAL
    finally:  # a command that did not succeed leaves nothing behind
        if args is not None and getattr(args, "output", None) is not None:
            args.output.discard()
    for text in getattr(args, "said", []):
        print(text)
    if args.json:
        print(json.dumps(_jsonable(summary), indent=1))
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
