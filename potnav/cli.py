"""The ``potnav`` command line: it parses, calls :mod:`potnav.pipeline` and prints.

Every command writes its files under ``--out-dir`` and prints a short summary (``--json``:
the summary as JSON; ``--quiet``: nothing). Exit status: 0 on success, 2 on bad input (a
one-line message on stderr, no traceback: a usage error, a :class:`worlds.WorldError` or a
:class:`worlds.ParameterError`), 1 on an internal error (any other exception), 130 on
Ctrl-C (one line; the job's files are all or none, so none are left).

The choices and defaults of the options are the library's own: the forms of
``fields.ATTRACTIVE_FORMS`` and ``REPULSIVE_FORMS``, ``navigation.METHODS`` and
``PROFILES``, and the defaults of ``FieldParams``, ``DescentParams``, ``DescentConfig``,
:class:`potnav.pipeline.Timing` and the pipeline's functions.
"""

from __future__ import annotations

import argparse
import inspect
import json
import math
import os
import sys

import numpy as np

from potnav import cache as potnav_cache
from potnav import fields, pipeline, worlds
from potnav import navigation as nav
from potnav.writers import jsonable

EXIT_OK, EXIT_INTERNAL, EXIT_USAGE = 0, 1, 2
#: Ctrl-C: the shell's code for SIGINT (128 + 2).
EXIT_INTERRUPTED = 130


_RAW = argparse.RawDescriptionHelpFormatter


class UsageError(Exception):
    """Bad input from the user: reported in one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's own usage errors: one line, exit 2
        raise UsageError(f"{self.prog}: {message}")


# -- argument types -------------------------------------------------------------------------
#: The most steps of one descent (its counters are int32), and the most escapes.
MAX_STEPS, MAX_ESCAPES = 10**9, 20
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
            raise argparse.ArgumentTypeError(
                f"{name} must be an integer from {lo} to {hi}, got {text!r}"
            )
        return v

    return parse


def _point(name):
    def parse(text):
        try:
            x, y = (float(v) for v in text.split(","))
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{name} must be X,Y in metres, got {text!r}"
            ) from None
        if not (abs(x) <= HI and abs(y) <= HI):
            raise argparse.ArgumentTypeError(
                f"{name} must be finite, |X| and |Y| at most {HI:g} m, got {text!r}"
            )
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
                f"{name} must be LO:HI:N (two numbers and a count), got {text!r}"
            ) from None
        if not (lo_limit <= lo <= hi_limit and lo_limit <= hi <= hi_limit):
            raise argparse.ArgumentTypeError(
                f"{name}: LO and HI must be from {lo_limit:g} to {hi_limit:g}, got {text!r}"
            )
        if n > max_count:
            raise argparse.ArgumentTypeError(f"{name}: N must be at most {max_count}, got {text!r}")
        if n < 1 or (n == 1 and lo != hi) or (n > 1 and not lo < hi):
            raise argparse.ArgumentTypeError(
                f"{name}: need LO < HI and N >= 2 (or LO = HI and N = 1), got {text!r}"
            )
        return (lo, hi, n)

    return parse


def _values(spec, log):
    lo, hi, n = spec
    return np.geomspace(lo, hi, n) if log else np.linspace(lo, hi, n)


# -- from the arguments to the library's objects -------------------------------------------
def _world(args):
    """WORLD or --world-file: exactly one."""
    given = [s for s in (args.world, args.world_file) if s is not None]
    if len(given) != 1:
        raise UsageError(
            f"potnav {args.command}: give a WORLD (a built-in name or a file) "
            f"or --world-file, exactly one"
        )
    return given[0]


def _field(args) -> dict:
    return dict(
        params=fields.FieldParams(zeta=args.zeta, d_star=args.d_star, eta=args.eta, rho0=args.rho0),
        spec=fields.FieldSpec(args.attractive, args.repulsive),
        **_kind(args),
    )


def _kind(args) -> dict:
    return dict(kind=args.field, kappa=args.kappa, grid_resolution=args.grid_resolution)


def _descent(args) -> dict:
    return dict(
        descent=nav.DescentParams(step_size=args.step_size),
        config=nav.DescentConfig(
            method=args.method,
            max_steps=args.max_steps,
            safeguard=args.safeguard,
            escapes=getattr(args, "escapes", 0),
        ),
    )


def _timing(args) -> pipeline.Timing:
    return pipeline.Timing(
        profile=args.profile,
        v_max=args.v_max,
        a_max=args.a_max,
        j_max=args.j_max,
        simplify=args.simplify,
        shortcut=args.shortcut,
        sample_dt=args.sample_dt,
        corners=args.corners,
    )


def _say(args, text):
    """The command's summary line, printed by :func:`main` once its files are in place."""
    if not args.json and not args.quiet:
        args.said = getattr(args, "said", []) + [text]


def _progress(args, what):
    """A progress bar on stderr, only when stdout and stderr are a terminal (never with
    --quiet or --json): ``show(done, total, message="")``."""
    if args.quiet or args.json or not (sys.stdout.isatty() and sys.stderr.isatty()):
        return None

    def show(done, total, message=""):
        n = int(30 * done / max(total, 1))
        sys.stderr.write(
            f"\r\033[K{what} [{'#' * n}{'.' * (30 - n)}] {done}/{total}"
            + (f" {message}" if message else "")
        )
        if done >= total:
            sys.stderr.write("\n")
        sys.stderr.flush()

    return show


def _files(summary) -> str:
    return "; wrote " + ", ".join(summary["files"])


# -- commands: parse, call the pipeline, say what it did ---------------------------------------
def _cache_parser(sub):
    s = sub.add_parser(
        "cache",
        help="show or clear the compilation cache",
        description="JAX's persistent compilation cache, which every command that computes "
        "uses: compiled programs kept on disk, so that the next run loads them instead of "
        "compiling. It lives in $XDG_CACHE_HOME/potnav/jax (~/.cache/potnav/jax); "
        f"{potnav_cache.ENV}=FOLDER moves it, {potnav_cache.ENV}=off turns it off, and "
        "JAX_COMPILATION_CACHE_DIR, JAX's own setting, wins over both.",
        epilog="examples:\n  potnav cache\n  potnav cache --clear",
        formatter_class=_RAW,
    )
    s.add_argument("--clear", action="store_true", help="delete every entry")
    s.add_argument("--json", action="store_true", help="print the summary as JSON")
    s.add_argument("--quiet", action="store_true", help="print nothing on success")
    s.set_defaults(run=cmd_cache)


def cmd_cache(args):
    folder = potnav_cache.cache_dir()
    entries, size = potnav_cache.cache_size(folder)
    freed = potnav_cache.clear_cache(folder) if args.clear else 0
    summary = {
        "folder": None if folder is None else str(folder),
        "entries": entries,
        "bytes": size,
        "cleared": bool(args.clear),
        "files": [],
    }
    if folder is None:
        _say(args, f"the compilation cache is off ({potnav_cache.ENV}=off)")
    elif args.clear:
        _say(args, f"cleared {folder}: {entries} entries, {freed / 2**20:.1f} MiB")
    else:
        _say(args, f"{folder}: {entries} entries, {size / 2**20:.1f} MiB")
    return summary


def _worlds_parser(sub):
    s = sub.add_parser(
        "worlds",
        parents=[_common()],
        help="list the built-in worlds",
        description="The built-in worlds: name, obstacles, what each demonstrates.",
        epilog="examples:\n  potnav worlds\n  potnav worlds --json",
        formatter_class=_RAW,
    )
    s.set_defaults(run=cmd_worlds)


def cmd_worlds(args):
    summary = pipeline.worlds_table()
    if not args.json and not args.quiet:
        print(f"{'name':20s} {'obstacles':>9s}  {'expect':18s} description")
        for r in summary["worlds"]:
            desc = r["description"] if len(r["description"]) < 70 else r["description"][:67] + "..."
            print(f"{r['name']:20s} {r['obstacles']:9d}  {r['expect']:18s} {desc}")
    return summary


def _field_parser(sub):
    s = sub.add_parser(
        "field",
        parents=[_common()],
        help="plot a world's potential",
        description="Contours (or a heat map) of the potential and its negative "
        "gradient, the obstacles with their influence band, start and goal; "
        "optionally descent paths coloured by outcome and the minima atlas.",
        epilog="examples:\n  potnav field u_trap\n  potnav field u_trap --paths 20 "
        "--minima\n  potnav field my_world.json --part repulsive --rho0 0.5 --svg",
        formatter_class=_RAW,
    )
    _world_arg(s)
    f = pipeline.field
    s.add_argument("--part", choices=fields.PARTS, default=_default(f, "part"))
    s.add_argument("--style", choices=pipeline.STYLES, default=_default(f, "style"))
    s.add_argument(
        "--resolution",
        type=_integer("--resolution", 2, 2000),
        default=_default(f, "resolution"),
        help=f"grid points along the longer side (default {_default(f, 'resolution')})",
    )
    s.add_argument(
        "--paths",
        type=_integer("--paths", 0, 10_000),
        default=_default(f, "paths"),
        help="overlay descent paths from N starts (the world's and N-1 random ones)",
    )
    s.add_argument(
        "--minima",
        action="store_true",
        help="mark local minima, saddles and stalls, colour the basins of attraction",
    )
    s.add_argument(
        "--minima-resolution",
        type=_integer("--minima-resolution", 3, 301),
        default=_default(f, "atlas_resolution"),
        help="starts per side of the minima atlas grid (default "
        f"{_default(f, 'atlas_resolution')})",
    )
    _field_args(s)
    _descent_args(s, escapes=False)
    s.set_defaults(run=cmd_field)


def cmd_field(args):
    d = _descent(args)
    s = pipeline.field(
        _world(args),
        **_field(args),
        part=args.part,
        resolution=args.resolution,
        style=args.style,
        paths=args.paths,
        atlas=args.minima,
        atlas_resolution=args.minima_resolution,
        descent=d["descent"],
        config=d["config"],
        seed=args.seed,
        out_dir=args.out_dir,
        svg=args.svg,
        progress=_progress(args, "minima") if args.minima else None,
    )
    _say(
        args,
        f"{s['world']}: {s['part']} potential on {s['grid'][0]}x{s['grid'][1]} points, min {s['potential_min']:.3g}, "
        f"max {s['potential_max']:.3g}"
        + (f"; {len(s.get('critical_points', []))} critical points" if args.minima else "")
        + (f"; paths: {s['outcomes']}" if args.paths else "")
        + _files(s),
    )
    return s


def _plan_run_parsers(sub):
    """``plan`` and ``run``: the same options, ``run`` adds its own."""
    for name, fn, helptext, desc, ex in [
        (
            "plan",
            cmd_plan,
            "descend, then time the path",
            "Gradient descent from the world's start, then a timing law along the path. Writes "
            "path.csv, trajectory.csv, plan.json and plan.png (the path over the field beside "
            "position, velocity and acceleration against time).",
            "examples:\n  potnav plan corridor --start 1,5.3\n  potnav plan u_trap --escapes 8 "
            "--max-steps 20000 --shortcut 0.05",
        ),
        (
            "run",
            cmd_run,
            "plan, then execute on the Pymunk robot",
            "plan, then execution on the Pymunk point robot with a PD plus feed-forward tracker. "
            "Adds execution.csv, run.png (executed over planned, tracking error), run.json with "
            "the tracking error and contacts, and optionally run.gif.",
            "examples:\n  potnav run open\n  potnav run u_trap --escapes 8 --max-steps 20000 "
            "--shortcut 0.05 --gif",
        ),
    ]:
        s = sub.add_parser(
            name,
            parents=[_common()],
            help=helptext,
            description=desc,
            epilog=ex,
            formatter_class=_RAW,
        )
        _world_arg(s)
        s.add_argument("--start", type=_point("--start"), help="start X,Y, m (default the world's)")
        s.add_argument("--goal", type=_point("--goal"), help="goal X,Y, m (default the world's)")
        if name == "run":
            tol = _default(pipeline.run, "goal_tolerance")
            s.add_argument("--gif", action="store_true", help="also write an animation, run.gif")
            s.add_argument(
                "--goal-tolerance",
                type=_positive("--goal-tolerance"),
                default=tol,
                help=f"how near the goal the robot must end, m (default {tol:g})",
            )
        _field_args(s)
        _descent_args(s)
        _timing_args(s)
        s.set_defaults(run=fn)


def cmd_plan(args):
    s = pipeline.plan(
        _world(args),
        start=args.start,
        goal=args.goal,
        **_field(args),
        **_descent(args),
        seed=args.seed,
        timing=_timing(args),
        out_dir=args.out_dir,
        svg=args.svg,
    )
    _say(
        args,
        f"{s['world']}: {s['status']} after {s['n_steps']} steps, "
        f"{s['path_length']:.2f} m; {s['profile']} {s['duration']:.2f} s "
        f"(limits {'kept' if s['limits']['within'] else 'EXCEEDED'}, "
        f"{'clear' if s['limits']['clear'] else 'NOT CLEAR'} by "
        f"{s['limits']['clearance']:.3f} m)" + _files(s),
    )
    return s


def cmd_run(args):
    s = pipeline.run(
        _world(args),
        start=args.start,
        goal=args.goal,
        **_field(args),
        **_descent(args),
        seed=args.seed,
        timing=_timing(args),
        goal_tolerance=args.goal_tolerance,
        gif=args.gif,
        out_dir=args.out_dir,
        svg=args.svg,
        progress=_progress(args, "execute"),
    )
    where = "to the goal" if s["reached_goal"] else f"to {s['final_distance']:.2f} m from the goal"
    _say(
        args,
        f"{s['world']}: planned {s['status']}, executed {where}; "
        f"tracking max {s['tracking']['max_error'] * 1000:.2f} mm, {len(s['contacts'])} contacts"
        + _files(s),
    )
    return s


def _sweep_parser(sub):
    s = sub.add_parser(
        "sweep",
        parents=[_common()],
        help="outcomes over step size x influence distance",
        description="Batched descents from many starts for every step size and "
        "influence distance. Writes sweep.csv (one row per cell), sweep.json and "
        "sweep.png (success rate, mean path length, outcome shares). Safeguard off "
        "by default, so that too-large steps show their collisions.",
        epilog="examples:\n  potnav sweep narrow_gap\n  potnav sweep u_trap "
        "--step-size 0.001:0.5:10 --influence 0.1:2:10 --log step --starts 64\n  "
        "potnav sweep u_trap --starts 4096 --checkpoint runs/u_trap  (rerun to resume)",
        formatter_class=_RAW,
    )
    _world_arg(s)
    f, dc = pipeline.sweep, _default(pipeline.sweep, "config")
    steps, infl = pipeline.SWEEP_STEP_SIZES, pipeline.SWEEP_INFLUENCES
    s.add_argument(
        "--step-size",
        dest="step_size_range",
        type=_range("--step-size", lo_limit=1e-9),
        default=steps,
        help="LO:HI:N step sizes (default {:g}:{:g}:{:d})".format(*steps),
    )
    s.add_argument(
        "--influence",
        "--kappa-range",
        dest="influence_range",
        type=_range("--influence"),
        default=None,
        help="LO:HI:N values of the field's swept parameter: influence "
        "distances, m (default {:g}:{:g}:{:d}), or kappas of --field navigation "
        "(default {:g}:{:g}:{:d}); none for a grid field".format(*infl, *pipeline.SWEEP_KAPPAS),
    )
    s.add_argument(
        "--log",
        action="append",
        choices=("step", "influence"),
        default=[],
        help="log spacing for an axis (repeatable)",
    )
    s.add_argument(
        "--starts",
        type=_integer("--starts", 1, 100_000),
        default=_default(f, "starts"),
        help=f"starts per cell: the world's and N-1 random (default {_default(f, 'starts')})",
    )
    s.add_argument(
        "--start-radius",
        type=_positive("--start-radius"),
        default=_default(f, "start_radius"),
        help="draw the random starts within this many metres of the world's start "
        "(default: anywhere in free space)",
    )
    s.add_argument("--method", choices=nav.METHODS, default=dc.method)
    s.add_argument("--max-steps", type=_integer("--max-steps", 1, MAX_STEPS), default=dc.max_steps)
    s.add_argument(
        "--safeguard", action="store_true", default=dc.safeguard, help="cap steps by the clearance"
    )
    s.add_argument(
        "--checkpoint",
        metavar="DIR",
        default=None,
        help="keep each finished chunk in DIR; a rerun with the same DIR and inputs "
        "resumes where it stopped (a DIR of other inputs is refused)",
    )
    _field_args(s, rho0=False)
    s.set_defaults(run=cmd_sweep)


def cmd_sweep(args):
    config = nav.DescentConfig(
        method=args.method, max_steps=args.max_steps, safeguard=args.safeguard, record_path=False
    )
    infl = args.influence_range
    if infl is None and args.field == "navigation":
        infl = pipeline.SWEEP_KAPPAS
    elif infl is None and args.field not in fields.GRID_KINDS:
        infl = pipeline.SWEEP_INFLUENCES
    elif infl is not None and args.field in fields.GRID_KINDS:
        raise UsageError(
            f"potnav sweep: a {args.field} field has no parameter to sweep: give --step-size only"
        )
    s = pipeline.sweep(
        _world(args),
        step_sizes=_values(args.step_size_range, "step" in args.log),
        values=None if infl is None else _values(infl, "influence" in args.log),
        starts=args.starts,
        start_radius=args.start_radius,
        **_field(args),
        config=config,
        seed=args.seed,
        out_dir=args.out_dir,
        svg=args.svg,
        progress=_progress(args, "sweep"),
        checkpoint=args.checkpoint,
    )
    best = s["best"]
    _say(
        args,
        f"{s['world']}: {s['runs']} descents over {len(s['step_sizes'])} step sizes x "
        f"{len(s['values'])} values of {s['parameter']}; best success "
        f"{best['success_rate']:.0%} at step {best['step_size']:.3g}, {s['parameter']} "
        f"{best['value']:.3g}"
        + (f"; {len(s['diverged_cells'])} cells with diverged runs" if s["diverged_cells"] else "")
        + _files(s),
    )
    return s


def _minima_parser(sub):
    s = sub.add_parser(
        "minima",
        parents=[_common()],
        help="the minima atlas: critical points and basins",
        description="Descends from a grid of starts, clusters where they stop and "
        "classifies each point by its Hessian (goal, local minimum, saddle), or "
        "as a stall where the gradient does not vanish (descents pressed against "
        "an obstacle, a wall or a joint stop). Prints the table; writes "
        "minima.csv, minima.json and a basin figure.",
        epilog="examples:\n  potnav minima u_trap\n  potnav minima saddle --resolution 41",
        formatter_class=_RAW,
    )
    _world_arg(s)
    res = _default(pipeline.minima, "resolution")
    s.add_argument(
        "--resolution",
        type=_integer("--resolution", 3, 301),
        default=res,
        help=f"starts per side of the grid (default {res})",
    )
    _field_args(s)
    s.set_defaults(run=cmd_minima)


def cmd_minima(args):
    s = pipeline.minima(
        _world(args),
        resolution=args.resolution,
        **_field(args),
        out_dir=args.out_dir,
        svg=args.svg,
        progress=_progress(args, "minima"),
    )
    if not args.json and not args.quiet:
        print(
            f"{'kind':14s} {'x [m]':>7s} {'y [m]':>7s} {'U':>9s} {'basin':>6s} {'eigenvalues':>20s} "
            f"{'|grad U|':>9s} against"
        )
        for r in s["critical_points"]:
            e = ", ".join(f"{v:.3g}" for v in r["eigenvalues"])
            print(
                f"{r['kind']:14s} {r['x']:7.3f} {r['y']:7.3f} {r['potential']:9.4g} "
                f"{r['basin_fraction']:6.1%} {e:>20s} {r['gradient_norm']:9.2g} "
                f"{r['against'] or '-'}"
            )
    stalls = [r for r in s["critical_points"] if r["kind"] == "stall"]
    _say(
        args,
        f"{s['world']}: {len(s['critical_points']) - len(stalls)} critical points"
        + (
            f", {len(stalls)} stalls (descents stopped with |grad U| >= "
            f"{nav.STALL_RELATIVE:g} x the field's {s['gradient_scale']:.3g}: "
            + ", ".join(
                sorted(
                    {f"against {r['against']}" if r["against"] else "in free space" for r in stalls}
                )
            )
            + ")"
            if stalls
            else ""
        )
        + _files(s),
    )
    return s


#: compare's options that only one of its two modes takes: (dest, flag).
_KINDS_ONLY = (
    ("kinds", "--kinds"),
    ("starts", "--starts"),
    ("atlas_resolution", "--atlas-resolution"),
    ("kappa", "--kappa"),
    ("grid_resolution", "--grid-resolution"),
)
_PLANNERS_ONLY = (("pairs", "--pairs"), ("time_budget", "--time-budget"))


def _compare_parser(sub):
    s = sub.add_parser(
        "compare",
        parents=[_common()],
        help="every field kind, or every planner, side by side",
        description="For every field kind on the world: the local minima the "
        "atlas finds, the success rate of descents (normalised steps, safeguard "
        "on) from seeded free starts, their mean path length relative to the "
        "shortest collision-free path (a fine wavefront), and the build and "
        "descent times. Prints the table; writes compare.csv, compare.json and "
        "compare_<world>.png. With --planners (or --worlds): every planner "
        "(descent on each field, with escapes, CHOMP, the notes' optimisation, "
        "OMPL's RRT, RRT-Connect, RRT* and PRM) over seeded start-goal pairs at "
        "one time budget per plan: success rate, path length over the shortest, "
        "least clearance, the integral of squared acceleration of the timed path "
        "and the planning time; writes planners.csv, planners.json and "
        "planners_<world>.png (planners_all.csv with --worlds).",
        epilog="examples:\n  potnav compare u_trap\n  potnav compare maze "
        "--kinds khatib wavefront --starts 64 --json\n  potnav compare bugtrap "
        "--planners all\n  potnav compare u_trap --planners descent chomp_line "
        "rrt_connect --pairs 8\n  potnav compare --worlds all --pairs 4",
        formatter_class=_RAW,
    )
    _world_arg(s)
    f = pipeline.compare
    s.add_argument(
        "--kinds",
        nargs="+",
        choices=fields.KINDS,
        default=None,
        help="the kinds to compare (default: all)",
    )
    s.add_argument(
        "--starts",
        type=_integer("--starts", 1, 100_000),
        default=None,
        help=f"seeded free starts (default {_default(f, 'starts')})",
    )
    s.add_argument(
        "--atlas-resolution",
        type=_integer("--atlas-resolution", 3, 301),
        default=None,
        help=f"starts per side of the atlas grid (default {_default(f, 'atlas_resolution')})",
    )
    g = s.add_argument_group("planners")
    g.add_argument(
        "--planners",
        nargs="+",
        choices=("all",) + pipeline.PLANNERS,
        default=None,
        help="compare these planners (all: every one) instead of the field kinds",
    )
    g.add_argument(
        "--worlds",
        nargs="+",
        default=None,
        metavar="WORLD",
        help="compare the planners on these worlds (names, files or random:SEED; "
        f"all: every built-in and {pipeline.RANDOM_WORLDS} seeded random worlds) "
        "in one summary table",
    )
    cp = pipeline.compare_planners
    g.add_argument(
        "--pairs",
        type=_integer("--pairs", 1, 10_000),
        default=None,
        help=f"seeded start-goal pairs per world (default {_default(cp, 'pairs')}; "
        f"{_default(pipeline.compare_worlds, 'pairs')} with --worlds)",
    )
    lo, hi = pipeline.TIME_BUDGET
    g.add_argument(
        "--time-budget",
        type=_positive("--time-budget", lo=lo, hi=hi),
        default=None,
        help=f"seconds per plan, for every planner, from {lo:g} to {hi:g} "
        f"(default {_default(cp, 'time_budget')})",
    )
    g = s.add_argument_group("field")
    _kind_args(g)
    s.set_defaults(run=cmd_compare, field=None)


def cmd_compare(args):
    planners = bool(args.worlds or args.planners)
    if args.field is not None:
        raise UsageError(
            "potnav compare: --field does not apply: the field kinds are compared "
            "with --kinds, and --planners sets each planner's own field"
        )
    given = [
        flag
        for dest, flag in (_KINDS_ONLY if planners else _PLANNERS_ONLY)
        if getattr(args, dest) is not None
    ]
    if given:
        raise UsageError(
            f"potnav compare: {', '.join(given)} only with "
            + (
                "the field kinds (no --planners or --worlds)"
                if planners
                else "--planners or --worlds"
            )
        )
    if planners:
        return _compare_planners(args)
    f = pipeline.compare
    s = pipeline.compare(
        _world(args),
        kinds=args.kinds or fields.KINDS,
        starts=args.starts if args.starts is not None else _default(f, "starts"),
        seed=args.seed,
        kappa=args.kappa,
        grid_resolution=args.grid_resolution,
        atlas_resolution=(
            args.atlas_resolution
            if args.atlas_resolution is not None
            else _default(f, "atlas_resolution")
        ),
        out_dir=args.out_dir,
        svg=args.svg,
        progress=_progress(args, "compare"),
    )
    if not args.json and not args.quiet:
        print(
            f"{'field':11s} {'minima':>6s} {'saddles':>7s} {'stalls':>6s} {'reached':>8s} "
            f"{'path/shortest':>13s} {'build [s]':>9s} {'descent [s]':>11s}"
        )
        for r in s["fields"]:
            print(
                f"{r['field']:11s} {r['local_minima']:6d} {r['saddles']:7d} {r['stalls']:6d} "
                f"{r['success_rate']:8.1%} "
                f"{r['mean_path_ratio']:13.3f} {r['build_seconds']:9.2f} {r['descent_seconds']:11.2f}"
            )
    _say(
        args,
        f"{s['world']}: {len(s['fields'])} fields compared over {s['starts']} starts" + _files(s),
    )
    return s


def _planners(args) -> tuple:
    """The planners ``--planners`` names (every one for none, or ``all``)."""
    return (
        pipeline.PLANNERS if not args.planners or args.planners == ["all"] else tuple(args.planners)
    )


def _compare_planners(args):
    """``potnav compare WORLD --planners ...`` and ``potnav compare --worlds ...``."""
    planners = _planners(args)
    kw = dict(
        planners=planners,
        seed=args.seed,
        out_dir=args.out_dir,
        time_budget=(
            args.time_budget
            if args.time_budget is not None
            else _default(pipeline.compare_planners, "time_budget")
        ),
    )
    if args.pairs is not None:
        kw["pairs"] = args.pairs
    if args.worlds:
        if args.world is not None or args.world_file is not None:
            raise UsageError("potnav compare: give a WORLD or --worlds, not both")
        listed = None if args.worlds == ["all"] else args.worlds
        s = pipeline.compare_worlds(listed, progress=_progress(args, "compare"), **kw)
        where = f"{len(s['worlds'])} worlds"
    else:
        s = pipeline.compare_planners(
            _world(args), progress=_progress(args, "compare"), svg=args.svg, **kw
        )
        where = s["world"]
    if not args.json and not args.quiet:
        print(
            f"{'planner':19s} {'success':>7s} {'path/shortest':>13s} {'clearance [m]':>13s} "
            f"{'∫a² [m²/s³]':>11s} {'plan [s]':>9s} {'compile [s]':>11s}"
        )
        for r in s["planners"]:
            print(
                f"{r['planner']:19s} {r['success_rate']:7.0%} {r['path_ratio']:13.3f} "
                f"{r['min_clearance']:13.3f} {r['smoothness']:11.3f} {r['plan_seconds']:9.4f} "
                f"{r['compile_seconds']:11.2f}"
                + ("  (ompl missing)" if "missing" in r else "")
                + (f"  (could not run: {r['failed']})" if "failed" in r else "")
            )
    _say(
        args,
        f"{where}: {len(s['planners'])} planners compared over {s['pairs']} start-goal "
        f"pairs, {s['time_budget']:g} s budget per plan" + _files(s),
    )
    return s


def _bench_parser(sub):
    s = sub.add_parser(
        "bench",
        parents=[_common()],
        help="every planner on a MovingAI scenario file's pairs",
        description="Every planner of the comparison (descent on each field, with "
        "escapes, CHOMP, the notes' optimisation, OMPL's planners) on the start-goal "
        "pairs of a MovingAI scenario file (.scen) and its map (beside it): per planner, "
        "and per bucket, the success rate, path length over the exact any-angle shortest "
        "path and over the file's optimal octile length, least clearance and time per "
        "plan. The pairs are grouped by goal, each goal's fields built once. Prints the "
        "table; writes bench.csv, bench_pairs.csv, bench.json and a figure per bucket.",
        epilog="examples:\n  potnav bench maze-26-4.map.scen\n  potnav bench "
        "rooms-25.map.scen --planners descent_wavefront rrt_connect --buckets 3 4 "
        "--pairs 2\n  (the shipped files: python -c 'from potnav import worlds; "
        "print(worlds.map_files())')",
        formatter_class=_RAW,
    )
    s.add_argument("scen", help="a MovingAI scenario file (.scen); its map lies beside it")
    b = pipeline.bench
    s.add_argument(
        "--planners",
        nargs="+",
        choices=("all",) + pipeline.PLANNERS,
        default=None,
        help="the planners to run (default: all)",
    )
    s.add_argument(
        "--buckets",
        nargs="+",
        type=_integer("--buckets", 0, 10**6),
        default=None,
        help="only these buckets (default: all)",
    )
    s.add_argument(
        "--pairs",
        type=_integer("--pairs", 1, 10**6),
        default=None,
        help="at most this many pairs per bucket, in the file's order (default: all)",
    )
    lo, hi = pipeline.TIME_BUDGET
    s.add_argument(
        "--time-budget",
        type=_positive("--time-budget", lo=lo, hi=hi),
        default=_default(b, "time_budget"),
        help=f"seconds per plan, for every planner (default {_default(b, 'time_budget'):g})",
    )
    s.add_argument(
        "--cell-size",
        type=_positive("--cell-size"),
        default=_default(b, "cell_size"),
        help="metres per cell (default 1)",
    )
    s.add_argument(
        "--robot-radius",
        type=_positive("--robot-radius"),
        default=None,
        help="the robot's radius, metres (default a quarter cell)",
    )
    s.add_argument(
        "--grid-resolution",
        type=_positive("--grid-resolution"),
        default=None,
        help="the grid fields' spacing, metres (default 0.03 cells)",
    )
    s.set_defaults(run=cmd_bench)


def cmd_bench(args):
    planners = _planners(args)
    s = pipeline.bench(
        args.scen,
        planners=planners,
        buckets=args.buckets,
        pairs=args.pairs,
        time_budget=args.time_budget,
        grid_resolution=args.grid_resolution,
        cell_size=args.cell_size,
        robot_radius=args.robot_radius,
        seed=args.seed,
        out_dir=args.out_dir,
        svg=args.svg,
        progress=_progress(args, "bench"),
    )
    if not args.json and not args.quiet:
        print(
            f"{'planner':19s} {'bucket':>6s} {'pairs':>5s} {'success':>7s} {'path/exact':>10s} "
            f"{'path/octile':>11s} {'clearance [m]':>13s} {'plan [s]':>9s}"
        )
        for r in s["planners"] + s["by_bucket"]:
            print(
                f"{r['planner']:19s} {r['bucket']!s:>6s} {r['pairs']:5d} {r['success_rate']:7.0%} "
                f"{r['exact_ratio']:10.3f} {r['octile_ratio']:11.3f} {r['min_clearance']:13.3f} "
                f"{r['plan_seconds']:9.4f}"
                + ("  (ompl missing)" if "missing" in r else "")
                + (f"  (could not run: {r['failed']})" if "failed" in r else "")
            )
    _say(
        args,
        f"{s['map']}: {len(s['planners'])} planners on {s['pairs']} pairs ({s['goals']} goals, "
        f"buckets {', '.join(map(str, s['buckets']))}), {s['time_budget']:g} s budget per plan"
        + _files(s),
    )
    return s


def _train_parser(sub):
    s = sub.add_parser(
        "train",
        parents=[_common()],
        help="train a PPO agent on the JAX twin",
        description="Trains a policy with PPO on the JAX twin of the world's env "
        "(random free starts, the world's goal; thousands of envs in one compiled "
        "call). Writes policy.npz, curve.csv (success rate and return against "
        "environment steps), learning_curve.png and train.json. Judge it in the "
        "Pymunk env with potnav evaluate.",
        epilog="examples:\n  potnav train open --steps 1000000\n  potnav train u_trap "
        "--steps 20000000 --out-dir out/u_trap",
        formatter_class=_RAW,
    )
    _world_arg(s)
    f = pipeline.train
    s.add_argument(
        "--steps",
        type=_integer("--steps", 1, 10**11),
        default=_default(f, "steps"),
        help=f"environment steps in all (default {_default(f, 'steps'):,})",
    )
    s.add_argument(
        "--envs",
        type=_integer("--envs", 1, 1_000_000),
        default=_default(f, "num_envs"),
        help=f"envs stepped together (default {_default(f, 'num_envs')})",
    )
    s.add_argument(
        "--max-episode-steps",
        type=_integer("--max-episode-steps", 1, 10**6),
        default=_default(f, "max_episode_steps"),
        help=f"steps before an episode is truncated (default {_default(f, 'max_episode_steps')})",
    )
    s.add_argument(
        "--collision-penalty",
        type=_positive("--collision-penalty", zero=True),
        default=_default(f, "collision_penalty"),
        help=f"reward lost per step in contact (default {_default(f, 'collision_penalty')}; "
        "the env's own 1.0 makes PPO keep still near walls)",
    )
    s.add_argument("--gradient-obs", action="store_true", help="observe the potential's -grad U")
    s.add_argument(
        "--resume",
        metavar="POLICY",
        default=None,
        help="go on training from this policy.npz (same world and observation)",
    )
    s.add_argument(
        "--rays",
        type=_integer("--rays", 0, 1024),
        default=0,
        help="rays of the range scan observed (default 0)",
    )
    s.set_defaults(run=cmd_train)


def cmd_train(args):
    if args.resume is not None and not os.path.exists(args.resume):
        raise UsageError(f"potnav train: no such policy file: {args.resume}")
    show = _progress(args, "train")
    s = pipeline.train(
        _world(args),
        steps=args.steps,
        num_envs=args.envs,
        gradient_obs=args.gradient_obs,
        n_rays=args.rays,
        collision_penalty=args.collision_penalty,
        resume=args.resume,
        max_episode_steps=args.max_episode_steps,
        seed=args.seed,
        out_dir=args.out_dir,
        svg=args.svg,
        progress=(lambda done, total: show(done, total)) if show else None,
    )
    s.pop("policy", None)
    rate = s["final_success_rate"]
    _say(
        args,
        f"{s['world']}: PPO on the JAX twin, {s['steps']:,} steps in {s['wall_time_s']:.1f} s "
        f"({s['steps_per_s']:,.0f} steps/s); success rate of the last tenth's episodes "
        f"{'n/a' if rate is None else f'{rate:.0%}'}" + _files(s),
    )
    return s


_ARM_TASK_OPTIONS = (
    ("arm", "ARM"),
    ("from_", "--from"),
    ("to", "--to"),
    ("profile", "--profile"),
    ("v_max", "--v-max"),
    ("a_max", "--a-max"),
    ("j_max", "--j-max"),
    ("segments", "--segments"),
)


def _arm_parser(sub):
    s = sub.add_parser(
        "arm",
        parents=[_common()],
        help="arms: joint vs task space, the C-space field",
        description="Joint space against task space for an arm (the notes' figures 5.4-5.6): "
        "every joint at its rate (non-normalised), all together (normalised), and the hand "
        "on a straight line with IK at each sample, with the task-space problems labelled. "
        "Prints the joint angles at the samples; writes joints.csv, arm.json and "
        "arm_<arm>.png. With --cspace: the C-space potential of a 2R arm in its world, its "
        "minima atlas, descents and their execution on the Pymunk arm (arm_cspace.json, "
        "cspace_<world>.png). Angles in degrees.",
        epilog="examples:\n  potnav arm\n  potnav arm lab\n  potnav arm 2r --from 20 30 "
        "--to 40 80 --profile trapezoidal\n  potnav arm --cspace arm_post --gif",
        formatter_class=_RAW,
    )
    from potnav import arms as _arms

    s.add_argument(
        "arm",
        nargs="?",
        default=None,
        choices=list(_arms.MODEL_NAMES),
        help="the arm (default 2r: the notes' 2-DOF arm)",
    )
    s.add_argument(
        "--from",
        dest="from_",
        type=float,
        nargs="+",
        default=None,
        help="start joint angles, deg (default: the notes' example)",
    )
    s.add_argument("--to", type=float, nargs="+", default=None, help="end joint angles, deg")
    s.add_argument(
        "--profile",
        default=None,
        choices=list(_arms.JOINT_PROFILES),
        help="the timing profile per joint and along the line (default linear: the notes')",
    )
    for flag, dest, words in (
        ("--v-max", "v_max", "joint rate limit, deg/s"),
        ("--a-max", "a_max", "joint acceleration limit, deg/s²"),
        ("--j-max", "j_max", "joint jerk limit of scurve, deg/s³"),
    ):
        d = _default(pipeline.arm, dest)
        s.add_argument(
            flag, dest=dest, type=_positive(flag), default=None, help=f"{words} (default {d:g})"
        )
    s.add_argument(
        "--segments",
        type=_integer("--segments", 1, 10_000),
        default=None,
        help="segments of the straight line (default 5 for 2r, 10 otherwise, as the notes)",
    )
    s.add_argument(
        "--cspace",
        nargs="?",
        const="arm_post",
        default=None,
        choices=list(_arms.ARM_WORLDS),
        help="the C-space field of the 2R arm in this arm world (default arm_post)",
    )
    s.add_argument(
        "--start", type=float, nargs=2, default=None, help="with --cspace: the start, deg"
    )
    res = _default(pipeline.arm_cspace, "resolution")
    s.add_argument(
        "--resolution",
        type=_integer("--resolution", 3, 301),
        default=None,
        help=f"with --cspace: atlas starts per side (default {res})",
    )
    s.add_argument("--gif", action="store_true", help="also write the motion as a GIF")
    s.set_defaults(run=cmd_arm)


def cmd_arm(args):
    if args.cspace is not None:
        given = [flag for dest, flag in _ARM_TASK_OPTIONS if getattr(args, dest) is not None]
        if given:
            raise UsageError(
                f"arm: {', '.join(given)}: for joint vs task space only (the C-space is the "
                "2R arm's); with --cspace give --start and --resolution"
            )
        s = pipeline.arm_cspace(
            args.cspace,
            start=args.start,
            gif=args.gif,
            **({} if args.resolution is None else {"resolution": args.resolution}),
            out_dir=args.out_dir,
            svg=args.svg,
            progress=_progress(args, "atlas"),
        )
        if not args.json and not args.quiet:
            for d in s["descents"]:
                print(
                    f"  descent from ({d['start_deg'][0]:.1f}, {d['start_deg'][1]:.1f}) deg: "
                    f"{d['status'].lower().replace('_', ' ')} at ({d['end_deg'][0]:.1f}, {d['end_deg'][1]:.1f}) deg "
                    f"in {d['n_steps']} steps"
                )
            ex = s["execution"]
            if ex:
                print(
                    f"  Pymunk arm: max tracking error {ex['max_error_rad']:.2e} rad, {len(ex['contacts'])} contacts"
                )
        kinds = [p["kind"] for p in s["critical_points"]]
        _say(
            args,
            f"{s['world']}: {kinds.count('local_minimum')} spurious minima, goal at "
            f"({s['goal_deg'][0]:.1f}, {s['goal_deg'][1]:.1f}) deg" + _files(s),
        )
        return s
    if args.start is not None or args.resolution is not None:
        raise UsageError(
            "arm: --start and --resolution go with --cspace; for joint vs task space give "
            "--from and --to"
        )
    options = {
        k: getattr(args, k)
        for k in ("profile", "v_max", "a_max", "j_max")
        if getattr(args, k) is not None
    }
    s = pipeline.arm(
        args.arm or "2r",
        start=args.from_,
        goal=args.to,
        segments=args.segments,
        gif=args.gif,
        out_dir=args.out_dir,
        svg=args.svg,
        progress=_progress(args, "IK"),
        **options,
    )
    if not args.json and not args.quiet:
        for name in ("non_normalised", "normalised", "task_space"):
            print(f"  {name.replace('_', ' ')} ({s[name]['duration']:.2f} s):")
            for row in s[name]["samples_deg"]:
                print(f"    t = {row[0]:6.2f} s  " + "  ".join(f"{v:8.2f}" for v in row[1:]))
        ts = s["task_space"]
        print(
            f"  task space: hand off the line by {ts['deviation_at_samples']:.2e} at the samples, "
            f"{ts['deviation_between_samples']:.3g} between them"
        )
        for p in ts["problems"]:
            print(f"  problem: {p['kind']} at t = {p['t']:.2f} s: {p['detail']}")
    _say(
        args,
        f"{s['arm']}: joint vs task space, {len(s['task_space']['problems'])} task-space problems"
        + _files(s),
    )
    return s


def _evaluate_parser(sub):
    s = sub.add_parser(
        "evaluate",
        parents=[_common()],
        help="run a trained policy in the Pymunk env beside GradientPolicy",
        description="Runs a policy from potnav train in the Pymunk env (the twin "
        "trained, the original judges) from seeded random free starts, beside "
        "GradientPolicy on the same starts. Prints the success rates; writes "
        "evaluate.json and policies.png (the paths over the field).",
        epilog="examples:\n  potnav evaluate out/policy.npz\n  potnav evaluate "
        "out/u_trap/policy.npz --episodes 200",
        formatter_class=_RAW,
    )
    s.add_argument("policy", nargs="?", help="policy.npz written by potnav train")
    s.add_argument("--world", default=None, help="the world (default: the one it was trained on)")
    s.add_argument(
        "--episodes",
        type=_integer("--episodes", 1, 100_000),
        default=100,
        help="seeded episodes per policy (default 100)",
    )
    s.add_argument("--no-baseline", action="store_true", help="skip GradientPolicy")
    s.set_defaults(run=cmd_evaluate)


def cmd_evaluate(args):
    if not args.policy:
        raise UsageError("potnav evaluate: give the policy file (policy.npz from potnav train)")
    if not os.path.exists(args.policy):
        raise UsageError(f"potnav evaluate: no such policy file: {args.policy}")
    s = pipeline.evaluate(
        args.policy,
        world=args.world,
        episodes=args.episodes,
        seed=args.seed,
        baseline=not args.no_baseline,
        out_dir=args.out_dir,
        svg=args.svg,
    )
    if not args.json and not args.quiet:
        print(f"{'policy':28s} {'success':>8s} {'mean_steps':>10s} {'contacts':>8s}")
        for r in s["policies"]:
            print(
                f"{r['policy']:28s} {r['success_rate']:8.0%} {r['mean_steps']:10.1f} {r['contacts']:8d}"
            )
    _say(
        args,
        f"{s['world']}: {s['episodes']} episodes from random starts in the Pymunk env" + _files(s),
    )
    return s


def _explore_parser(sub):
    s = sub.add_parser(
        "explore",
        parents=[_common()],
        help="the field in the browser: drag the world, watch the descents",
        description="Serves a page on 127.0.0.1 (only) where the world can be edited by "
        "dragging (start, goal, obstacles, vertices; add and remove boxes and circles) and "
        "every change redraws the field (heat map, -grad U arrows, influence bands), the "
        "labelled descents from the start and from clicked starts, the minima atlas, a "
        "second kind side by side, and the timed path executed on the Pymunk robot. The "
        "options set the page's first settings; --out-dir is where Save writes world "
        "files. Runs until Ctrl-C.",
        epilog="examples:\n  potnav explore\n  potnav explore cluttered --field wavefront"
        "\n  potnav explore my_world.json --port 5006 --no-browser",
        formatter_class=_RAW,
    )
    _world_arg(s)
    _field_args(s)
    _descent_args(s)
    s.add_argument(
        "--port",
        type=_integer("--port", 0, 65535),
        default=0,
        help="the port on 127.0.0.1 (default 0: a free one)",
    )
    s.add_argument(
        "--no-browser", action="store_true", help="only print the address (open no browser)"
    )
    s.set_defaults(run=cmd_explore)


def cmd_explore(args):
    """The browser explorer (see :mod:`potnav.explore`); returns when interrupted."""
    from potnav.explore import server, session

    source = "u_trap" if args.world is None and args.world_file is None else _world(args)
    world = pipeline.load_world(source)
    kind = args.field or args.repulsive
    # As in every command, an option of another kind is refused, not ignored.
    pipeline.check_kind_options(**_field(args) | {"kind": kind})
    settings = session.Settings(
        kind=kind,
        zeta=args.zeta,
        eta=args.eta,
        rho0=args.rho0,
        d_star=args.d_star,
        attractive=args.attractive,
        kappa=args.kappa or fields.NavigationParams().kappa,
        grid_resolution=args.grid_resolution or fields.DEFAULT_RESOLUTION,
        method=args.method,
        step_size=args.step_size,
        max_steps=args.max_steps,
        escapes=args.escapes,
        safeguard=args.safeguard,
        seed=args.seed,
    )
    potnav_cache.enable_cache()
    said = []
    # (the address is the only way to the page: with --quiet or --json it goes to stderr)
    quiet = args.quiet or args.json
    say = lambda text: print(text, file=sys.stderr if quiet else sys.stdout, flush=True)  # noqa: E731
    try:
        server.serve(
            world,
            args.out_dir,
            port=args.port,
            browser=not args.no_browser,
            settings=settings,
            say=lambda text: (said.append(text), say(text)),
        )
    except KeyboardInterrupt:
        # Ctrl-C: 130, as every command. A redraw being computed is not waited for (the
        # worker is a daemon thread; XLA is not stopped mid-program at the interpreter's
        # exit, the process ends at once).
        from potnav.explore import app

        if app.WORKER.busy():
            print("potnav explore: stopped (the redraw being computed is dropped)", file=sys.stderr)
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(EXIT_INTERRUPTED)
        print("potnav explore: stopped", file=sys.stderr)
        raise SystemExit(EXIT_INTERRUPTED) from None
    return {"world": world.name, "served": said}


def _demo_parser(sub):
    s = sub.add_parser(
        "demo",
        parents=[_common("figures")],
        help="render the gallery",
        description="The whole pipeline on built-in worlds: writes the gallery "
        "(worlds, u_trap's minima, corridor's oscillation, a sweep, a timed plan, "
        "an executed run) into --out-dir (default figures/).",
        epilog="examples:\n  potnav demo\n  potnav demo --out-dir /tmp/gallery",
        formatter_class=_RAW,
    )
    _field_args(s, kinds=False)
    s.set_defaults(run=cmd_demo)


def cmd_demo(args):
    """The gallery (see :func:`potnav.pipeline.demo`)."""
    show, done = _progress(args, "demo"), []

    def say(message):
        done.append(message)
        show(len(done), pipeline.DEMO_FIGURES, message)

    s = pipeline.demo(
        **{k: v for k, v in _field(args).items() if k in ("params", "spec")},
        seed=args.seed,
        out_dir=args.out_dir,
        say=say if show else None,
    )
    _say(args, f"demo: wrote {', '.join(s['files'])}")
    return s


# -- the parsers' pieces ------------------------------------------------------------------------------
def _default(fn, name):
    """The default of keyword ``name`` of the pipeline function ``fn``: one source."""
    return inspect.signature(fn).parameters[name].default


def _numbers(group, defaults, options):
    """One option per ``(flag, attribute, words)``: a number in [LO, HI], its default the
    attribute of ``defaults`` (the library's own object)."""
    for flag, attr, words in options:
        v = getattr(defaults, attr)
        group.add_argument(
            flag, dest=attr, type=_positive(flag), default=v, help=f"{words} (default {v:g})"
        )


def _field_args(p, rho0=True, kinds=True):
    fp = fields.FieldParams()
    g = p.add_argument_group("field")
    _numbers(
        g,
        fp,
        [
            ("--zeta", "zeta", "attractive gain"),
            ("--d-star", "d_star", "quadratic-to-conic switch distance, m"),
            ("--eta", "eta", "repulsive gain"),
        ],
    )
    if rho0:  # (a sweep takes its influence distances from --influence)
        g.add_argument(
            "--rho0",
            "--influence",
            dest="rho0",
            type=_positive("--rho0"),
            default=fp.rho0,
            help=f"influence distance Q*, m (default {fp.rho0:g})",
        )
    else:
        p.set_defaults(rho0=fp.rho0)
    spec = fields.FieldSpec()
    g.add_argument("--attractive", choices=tuple(fields.ATTRACTIVE_FORMS), default=spec.attractive)
    g.add_argument(
        "--repulsive",
        choices=tuple(fields.REPULSIVE_FORMS),
        default=spec.repulsive,
        help="the additive field's repulsion (--field khatib|gnron sets it too)",
    )
    if kinds:
        _kind_args(g)
    else:
        p.set_defaults(field=None, kappa=None, grid_resolution=None)


def _kind_args(g):
    """--field and each kind's own options (None: the kind's default)."""
    g.add_argument(
        "--field",
        choices=fields.KINDS,
        default=None,
        help="the field kind (default: the additive field of --repulsive); "
        "navigation takes --kappa, harmonic and wavefront --grid-resolution",
    )
    nav_defaults = fields.NavigationParams()
    g.add_argument(
        "--kappa",
        type=_positive("--kappa"),
        default=None,
        help=f"the navigation function's exponent (default {nav_defaults.kappa:g})",
    )
    g.add_argument(
        "--grid-resolution",
        type=_positive("--grid-resolution"),
        default=None,
        help="grid spacing of the harmonic and wavefront fields, m "
        f"(default {fields.DEFAULT_RESOLUTION:g})",
    )


def _descent_args(p, *, escapes=True):
    dp, dc = nav.DescentParams(), nav.DescentConfig()
    g = p.add_argument_group("descent")
    g.add_argument(
        "--method",
        choices=nav.METHODS,
        default=dc.method,
        help=f"update rule (default {dc.method})",
    )
    g.add_argument(
        "--step-size",
        type=_positive("--step-size", lo=1e-9),
        default=dp.step_size,
        help=f"step size, m per unit gradient (default {dp.step_size:g})",
    )
    g.add_argument(
        "--max-steps",
        type=_integer("--max-steps", 1, MAX_STEPS),
        default=dc.max_steps,
        help=f"steps per descent at most (default {dc.max_steps})",
    )
    if escapes:
        g.add_argument(
            "--escapes",
            type=_integer("--escapes", 0, MAX_ESCAPES),
            default=dc.escapes,
            help=f"random-walk escapes from local minima (default {dc.escapes}: off)",
        )
    g.add_argument(
        "--no-safeguard",
        dest="safeguard",
        action="store_false",
        help="do not cap steps by the clearance (exposes collisions)",
    )


def _timing_args(p):
    t = pipeline.Timing()
    g = p.add_argument_group("timing")
    g.add_argument(
        "--profile",
        choices=nav.PROFILES,
        default=t.profile,
        help=f"timing law along the path (default {t.profile})",
    )
    g.add_argument(
        "--corners",
        choices=nav.CORNERS,
        default=t.corners,
        help=f"how the arc-length profiles take the path's corners: blended within "
        f"the acceleration limit, or at rest (default {t.corners}; topp ignores it)",
    )
    _numbers(
        g,
        t,
        [
            ("--v-max", "v_max", "speed limit, m/s"),
            ("--a-max", "a_max", "acceleration limit, m/s²"),
            ("--j-max", "j_max", "jerk limit of the S-curve, m/s³"),
            (
                "--simplify",
                "simplify",
                "path simplification tolerance, m, never cutting into an obstacle",
            ),
        ],
    )
    g.add_argument(
        "--shortcut",
        type=_positive("--shortcut", zero=True),
        default=t.shortcut,
        help="cut loops and zig-zags by straight shortcuts that keep the robot this "
        "many metres clear (e.g. 0.05; default: no shortcuts)",
    )
    _numbers(g, t, [("--sample-dt", "sample_dt", "time step of trajectory.csv, s")])


def _world_arg(p):
    p.add_argument(
        "world",
        nargs="?",
        help="a built-in world name or a world file (.json, .geojson; a MovingAI .map, a "
        ".poly polygon map, an OMPL.app .cfg problem)",
    )
    p.add_argument("--world-file", help="a world file (instead of WORLD)")


def _common(out_dir="out"):
    """The options every command has. A fresh parent per command: argparse shares a
    parent's actions, so a default set on one command would change them all."""
    common = argparse.ArgumentParser(add_help=False)  # (never parses: it only lends options)
    common.add_argument("--json", action="store_true", help="print the summary as JSON")
    common.add_argument("--quiet", action="store_true", help="print nothing on success")
    common.add_argument(
        "--out-dir", default=out_dir, help=f"folder for the files written (default {out_dir}/)"
    )
    # (JAX keys keep 32 bits of a seed unless float64 is on: larger seeds would repeat.)
    common.add_argument(
        "--seed",
        type=_integer("--seed", 0, 2**32 - 1),
        default=0,
        help="seed of every random choice (starts, escapes; default 0)",
    )
    common.add_argument("--svg", action="store_true", help="also write SVG figures")
    return common


#: The commands' parsers, in the order of ``potnav --help``; each sits beside its command.
_PARSERS = (
    _worlds_parser,
    _cache_parser,
    _field_parser,
    _plan_run_parsers,
    _sweep_parser,
    _minima_parser,
    _compare_parser,
    _bench_parser,
    _train_parser,
    _evaluate_parser,
    _arm_parser,
    _explore_parser,
    _demo_parser,
)


def build_parser():
    """The ``potnav`` parser: every command's, assembled."""
    p = _Parser(
        prog="potnav",
        description="Potential-field navigation sandbox: fields, descent "
        "planners and their failures, timing, execution on a Pymunk robot.",
    )
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for add in _PARSERS:
        add(sub)
    return p


def main(argv=None) -> int:
    parser = build_parser()
    args = None
    try:
        args = parser.parse_args(argv)
        for flag in ("out_dir", "checkpoint"):
            value = getattr(args, flag, None)
            if value is not None and not value.strip():
                raise UsageError(f"--{flag.replace('_', '-')} must name a folder, got {value!r}")
        summary = args.run(args)
    except (UsageError, worlds.WorldError, worlds.ParameterError) as e:
        print(f"potnav: {e}" if not str(e).startswith("potnav") else str(e), file=sys.stderr)
        return EXIT_USAGE
    except SystemExit as e:  # --help
        return int(e.code or 0)
    except KeyboardInterrupt:  # Ctrl-C: the job's files were discarded (writers.Output)
        print("potnav: interrupted; nothing was written", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as e:  # noqa: BLE001 - an internal failure: say so, exit 1
        print(f"potnav: internal error: {type(e).__name__}: {e}", file=sys.stderr)
        if os.environ.get("POTNAV_DEBUG"):
            raise
        return EXIT_INTERNAL
    for text in getattr(args, "said", []):
        print(text)
    if args.json:
        print(json.dumps(jsonable(summary), indent=1))
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
