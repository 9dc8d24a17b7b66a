"""The ``potnav`` command line.

Exit status: 0 on success, 2 on bad input (a one-line message on stderr, no traceback),
1 on an internal error.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path

EXIT_OK, EXIT_INTERNAL, EXIT_USAGE = 0, 1, 2


class UsageError(Exception):
    """Bad input from the user: reported in one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's own usage errors: one line, exit 2
        raise UsageError(f"{self.prog}: {message}")


def _positive(name):
    def parse(text):
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}") from None
        if not (math.isfinite(v) and v > 0):
            raise argparse.ArgumentTypeError(f"{name} must be positive and finite, got {text!r}")
        return v
    return parse


def _out_dir(path: str) -> Path:
    out = Path(path)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise UsageError(f"cannot create output folder {path!r}: {e.strerror}") from e
    if not os.access(out, os.W_OK):
        raise UsageError(f"output folder {path!r} is not writable")
    return out


def _load_world(source: str):
    import worlds
    try:
        return worlds.load(source)
    except worlds.WorldError as e:
        raise UsageError(str(e)) from e


def _field_args(p):
    g = p.add_argument_group("field")
    g.add_argument("--zeta", type=_positive("--zeta"), default=1.0, help="attractive gain (default 1)")
    g.add_argument("--d-star", type=_positive("--d-star"), default=2.0,
                   help="quadratic-to-conic switch distance, m (default 2)")
    g.add_argument("--eta", type=_positive("--eta"), default=1.0, help="repulsive gain (default 1)")
    g.add_argument("--rho0", "--influence", dest="rho0", type=_positive("--rho0"), default=1.0,
                   help="influence distance Q*, m (default 1)")
    g.add_argument("--attractive", choices=("quadratic", "conic", "combined"), default="combined")
    g.add_argument("--repulsive", choices=("khatib", "gnron"), default="khatib")


def _field_of(world, args):
    import fields
    try:
        params = fields.FieldParams(zeta=args.zeta, d_star=args.d_star, eta=args.eta,
                                    rho0=args.rho0).validate()
    except ValueError as e:
        raise UsageError(str(e)) from e
    return fields.Field(world, params, fields.FieldSpec(args.attractive, args.repulsive))


def _figure(ncols=1, nrows=1, size=5.0):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(nrows, ncols, figsize=(size * ncols, size * nrows), squeeze=False)
    return plt, fig, axes


def _draw_world_field(ax, world, field, part="total", resolution=160):
    import fields
    from potnav import plots
    grid = fields.potential_grid(field.world, field.params, field.spec, resolution, part)
    plots.draw_field(ax, grid)
    plots.draw_world(ax, world, influence=float(field.params.rho0))
    ax.set_title(f"{world.name}: {part} potential", fontsize=10)
    return grid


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
    world = _load_world(args.world)
    field = _field_of(world, args)
    out = _out_dir(args.out_dir)
    plt, fig, axes = _figure()
    grid = _draw_world_field(axes[0, 0], world, field, args.part, args.resolution)
    files = []
    for ext in ["png"] + (["svg"] if args.svg else []):
        path = out / f"field_{world.name}_{args.part}.{ext}"
        fig.savefig(path, dpi=100, bbox_inches="tight")
        files.append(str(path))
    plt.close(fig)
    summary = {"world": world.name, "part": args.part, "files": files,
               "potential_min": float(grid.value.min()), "potential_max": float(grid.value.max())}
    if not args.json and not args.quiet:
        print(f"{world.name}: {args.part} potential on {len(grid.x)}x{len(grid.y)} points, "
              f"min {summary['potential_min']:.3g}, max {summary['potential_max']:.3g}; wrote "
              + ", ".join(files))
    return summary


def cmd_demo(args):
    import worlds
    out = _out_dir(args.out_dir)
    names = worlds.names()
    ncols = 3
    nrows = math.ceil(len(names) / ncols)
    plt, fig, axes = _figure(ncols, nrows, size=3.6)
    for ax, name in zip(axes.flat, names):
        w = worlds.load(name)
        _draw_world_field(ax, w, _field_of(w, args), resolution=120)
        ax.set_title(f"{name} ({w.expect})", fontsize=9)
    for ax in list(axes.flat)[len(names):]:
        ax.axis("off")
    fig.tight_layout()
    path = out / "worlds.png"
    fig.savefig(path, dpi=70)
    plt.close(fig)
    files = [str(path)]
    if not args.json and not args.quiet:
        print(f"demo: the field of {len(names)} built-in worlds; wrote {', '.join(files)}")
    return {"worlds": names, "files": files}


def build_parser():
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--json", action="store_true", help="print the summary as JSON")
    common.add_argument("--quiet", action="store_true", help="print nothing on success")
    common.add_argument("--out-dir", default="out", help="folder for the files written (default out/)")
    p = _Parser(prog="potnav", description="Potential-field navigation sandbox.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    s = sub.add_parser("worlds", parents=[common], help="list the built-in worlds",
                       description="The built-in worlds: name, obstacles, what each demonstrates.")
    s.set_defaults(run=cmd_worlds)
    s = sub.add_parser("field", parents=[common], help="plot a world's potential",
                       description="Contours of the potential and its negative gradient, the "
                       "obstacles with their influence band, start and goal.",
                       epilog="examples:\n  potnav field u_trap\n  potnav field my_world.json "
                       "--part repulsive --rho0 0.5 --svg",
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    s.add_argument("world", help="a built-in world name or a world file (.json, .geojson)")
    s.add_argument("--part", choices=("total", "attractive", "repulsive"), default="total")
    s.add_argument("--resolution", type=int, default=200, help="grid points along the longer side")
    s.add_argument("--svg", action="store_true", help="also write an SVG")
    _field_args(s)
    s.set_defaults(run=cmd_field)
    s = sub.add_parser("demo", parents=[common], help="render the gallery of built-in worlds",
                       description="Renders the field of every built-in world into --out-dir.")
    _field_args(s)
    s.set_defaults(run=cmd_demo, out_dir="figures")
    return p


def main(argv=None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if getattr(args, "resolution", 2) < 2:
            raise UsageError(f"--resolution must be at least 2, got {args.resolution}")
        summary = args.run(args)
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
    if args.json:
        print(json.dumps(summary, indent=1))
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
