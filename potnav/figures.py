"""The figures of the pipeline, laid out from the drawing functions of :mod:`potnav.plots`.

Each function builds one matplotlib figure from results the pipeline computed and returns
it (``potnav.writers.save_figure`` writes and closes it). Nothing here computes a result
of its own: the field's grid is sampled by :func:`fields.potential_grid`.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "new",
    "world_field",
    "field_figure",
    "plan_figure",
    "run_figure",
    "sweep_figure",
    "minima_figure",
    "worlds_figure",
    "oscillation_figure",
    "escape_figure",
    "animation",
]


def new(ncols=1, nrows=1, size=5.0, **kw):
    """``(plt, fig, axes)`` with ``axes`` ``[nrows, ncols]``, on the Agg backend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(
        nrows, ncols, figsize=(size * ncols, size * nrows), squeeze=False, **kw
    )
    return plt, fig, axes


def world_field(ax, world, field, part="total", resolution=160, style="contour"):
    """The potential (contours or a heat map) under the world; returns the grid."""
    from potnav import fields, plots

    grid = fields.potential_grid(field, resolution=resolution, part=part)
    if style == "heatmap":
        plots.draw_heatmap(ax, grid)
    else:
        plots.draw_field(ax, grid)
    additive = isinstance(field, fields.Field)
    plots.draw_world(ax, world, influence=float(field.params.rho0) if additive else None)
    kind = "" if additive and field.kind == "khatib" else f" ({field.kind})"
    ax.set_title(f"{world.name}: {part} potential{kind}", fontsize=10)
    return grid


def field_figure(world, field, part, resolution, style):
    """``(fig, ax, grid)``: one axis with the field of ``world``."""
    plt, fig, axes = new()
    ax = axes[0, 0]
    grid = world_field(ax, world, field, part, resolution, style)
    return fig, ax, grid


def plan_figure(world, field, path, tr, summary):
    """The path over the field beside position, velocity and acceleration against time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from potnav import plots

    fig = plt.figure(figsize=(12, 5))
    gs = fig.add_gridspec(3, 2, width_ratios=(1.1, 1))
    ax = fig.add_subplot(gs[:, 0])
    world_field(ax, world, field, resolution=120)
    plots.draw_paths(ax, [path], [summary["status"]])
    timed = np.asarray(tr.info["path"])
    ax.plot(timed[:, 0], timed[:, 1], ".", color="white", ms=2)
    ax.set_title(
        f"{world.name}: {summary['status'].lower().replace('_', ' ')} in "
        f"{summary['n_steps']} steps, {summary['path_length']:.2f} m",
        fontsize=10,
    )
    taxes = [fig.add_subplot(gs[i, 1]) for i in range(3)]
    plots.draw_trajectory(taxes, tr)
    taxes[0].set_title(f"{summary['profile']}: {tr.duration:.1f} s", fontsize=10)
    fig.tight_layout()
    return fig


def run_figure(world, field, tr, ex):
    """The executed path over the planned one and the field, beside the tracking error."""
    from potnav import plots

    plt, fig, axes = new(2, 1, size=5.0, gridspec_kw={"width_ratios": (1.1, 1)})
    world_field(axes[0, 0], world, field, resolution=120)
    plots.draw_execution(axes[0, 0], ex, planned=tr.info["path"])
    axes[0, 0].set_title(
        f"{world.name}: executed ({'goal reached' if ex.reached_goal else 'goal missed'}"
        f", {len(ex.contacts)} contacts)",
        fontsize=10,
    )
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
    return fig


def animation(path, world, ex, frames=80):
    """The execution as an animated GIF at ``path`` (a :class:`potnav.writers.Target`)."""
    from matplotlib.animation import FuncAnimation, PillowWriter
    from matplotlib.patches import Circle

    from potnav import plots

    plt, fig, axes = new(1, 1, size=4.0)
    ax = axes[0, 0]
    plots.draw_world(ax, world)
    ax.plot(ex.desired_position[:, 0], ex.desired_position[:, 1], "--", color="grey", lw=1)
    (trail,) = ax.plot([], [], color="#1f77b4", lw=1.2)
    robot = ax.add_patch(Circle(ex.position[0], world.robot_radius, color="#1f77b4"))
    idx = np.unique(np.linspace(0, len(ex.t) - 1, frames).astype(int))

    def frame(k):
        i = idx[k]
        trail.set_data(ex.position[: i + 1, 0], ex.position[: i + 1, 1])
        robot.center = ex.position[i]
        ax.set_title(f"t = {ex.t[i]:.1f} s", fontsize=9)
        return trail, robot

    FuncAnimation(fig, frame, frames=len(idx), blit=False).save(
        path.staged, writer=PillowWriter(fps=15), dpi=60
    )
    plt.close(fig)
    return str(path)


def sweep_figure(world, res, shares):
    """Six maps over step size x influence: success, path length, the failures' shares."""
    from potnav import plots

    plt, fig, axes = new(3, 2, size=3.6)
    panels = [
        (res.success_rate, "success rate", "Greens", 0, 1),
        (res.mean_path_length, "mean path length of successes [m]", "viridis", None, None),
        (shares["local_minimum"], "share: local minimum", "Reds", 0, 1),
        (shares["oscillation"], "share: oscillation", "Oranges", 0, 1),
        (shares["collision"], "share: collision", "Purples", 0, 1),
        (shares["max_steps"] + shares["diverged"], "share: max steps or diverged", "Greys", 0, 1),
    ]
    for ax, (v, title, cmap, lo, hi) in zip(axes.flat, panels):
        im = plots.draw_sweep(ax, res, v, title=title, cmap=cmap, vmin=lo, vmax=hi)
        fig.colorbar(im, ax=ax, fraction=0.046)
    fig.suptitle(f"{world.name}: {res.status.shape[-1]} starts per cell", fontsize=11)
    fig.tight_layout()
    return fig


def minima_figure(world, field, atlas, paths=None):
    """The basins of the atlas over the field (and descent paths, if given)."""
    from potnav import plots

    plt, fig, axes = new(1, 1, size=6.0)
    ax = axes[0, 0]
    world_field(ax, world, field, resolution=120)
    plots.draw_basins(ax, atlas)
    if paths is not None:
        plots.draw_paths(ax, *paths, legend=False)
    n_min, n_stall = len(atlas.of_kind("local_minimum")), len(atlas.of_kind("stall"))
    ax.set_title(
        f"{world.name}: {n_min} local minim{'um' if n_min == 1 else 'a'}, "
        f"{len(atlas.of_kind('saddle'))} saddle(s)"
        + (f", {n_stall} stall(s)" if n_stall else "")
        + "; basins coloured",
        fontsize=10,
    )
    return fig


def worlds_figure(items, ncols=3):
    """One panel per ``(world, field)`` of ``items``: its field, titled with its ``expect``."""
    plt, fig, axes = new(ncols, math.ceil(len(items) / ncols), size=3.6)
    for ax, (w, field) in zip(axes.flat, items):
        world_field(ax, w, field, resolution=120)
        ax.set_title(f"{w.name} ({w.expect})", fontsize=9)
    for ax in list(axes.flat)[len(items) :]:
        ax.axis("off")
    fig.tight_layout()
    return fig


def oscillation_figure(world, field, runs):
    """One panel per ``(step size, descent result)`` of ``runs``: the path and its outcome."""
    from potnav import plots

    plt, fig, axes = new(len(runs), 1, size=4.5)
    for ax, (step, r) in zip(axes.flat, runs):
        world_field(ax, world, field, resolution=120)
        plots.draw_paths(ax, [np.asarray(r.path)[: int(r.n_steps) + 1]], [r.outcome.name])
        ax.set_title(
            f"{world.name}, step {step}: {r.outcome.name.lower()}"
            + (f" (period {int(r.oscillation_period)})" if int(r.oscillation_period) else ""),
            fontsize=10,
        )
    fig.tight_layout()
    return fig


def escape_figure(world, field, path, tr, ex, trapped, summary):
    """An executed escape: the trajectory the robot followed, the descent with escapes, and
    where plain descent is ``trapped``."""
    from potnav import plots

    plt, fig, axes = new(1, 1, size=5.5)
    ax = axes[0, 0]
    world_field(ax, world, field, resolution=120)
    plots.draw_execution(ax, ex, planned=tr.info["path"])
    ax.plot(*trapped, "X", color=plots.OUTCOME_COLORS["LOCAL_MINIMUM"], mec="k", ms=11)
    ax.plot(
        path[:, 0],
        path[:, 1],
        color=plots.OUTCOME_COLORS["REACHED"],
        lw=0.6,
        alpha=0.6,
        label="descent with escapes",
    )
    ax.legend(loc="upper right", fontsize=7, framealpha=0.8)
    ax.set_title(
        f"{world.name}: escaped ({summary['n_escapes']} random walks), shortcut, executed: "
        f"{'goal' if ex.reached_goal else 'missed'}, {len(ex.contacts)} contacts, "
        f"max error {ex.max_error * 1000:.2f} mm",
        fontsize=9,
    )
    return fig


def compare_figure(world, drawn, rows, paths=12):
    """One panel per field kind: its potential, ``paths`` of its descents (green: reached),
    and its row of the comparison in the title."""
    plt, fig, axes = new(len(drawn), 1, size=4.2)
    for ax, (kind, f, r), row in zip(axes.flat, drawn, rows):
        world_field(ax, world, f, resolution=120)
        status = np.asarray(r.status)
        for i in range(min(paths, len(status))):
            p = np.asarray(r.path[i])[: int(r.n_steps[i]) + 1]
            ax.plot(p[:, 0], p[:, 1], lw=1.0, color="#2ca02c" if status[i] == 0 else "#d62728")
        ax.set_title(
            f"{kind}: {row['local_minima']} local minima, "
            f"{row['success_rate']:.0%} reach\npath x{row['mean_path_ratio']:.2f} "
            f"of shortest; build {row['build_seconds']:.2f} s",
            fontsize=9,
        )
    fig.tight_layout()
    return fig


def kappa_figure(ks, nf):
    """The kappa sweep: spurious minima and the share of starts reaching the goal against
    kappa, beside the navigation function at the threshold."""
    plt, fig, axes = new(2, 1, size=4.6)
    k = [r["kappa"] for r in ks["rows"]]
    ax = axes[0, 0]
    ax.plot(
        k,
        [r["local_minima"] for r in ks["rows"]],
        "o-",
        color="#d62728",
        label="spurious local minima",
    )
    ax.set_xlabel("κ")
    ax.set_ylabel("local minima found by the atlas")
    ax2 = ax.twinx()
    ax2.plot(
        k,
        [r["reached"] for r in ks["rows"]],
        "s--",
        color="#2ca02c",
        label="share of grid starts reaching the goal",
    )
    ax2.set_ylim(0, 1.05)
    ax2.set_ylabel("reached")
    ax.set_title(f"{ks['world']}: no spurious minimum from κ = {ks['threshold']}", fontsize=10)
    fig.legend(loc="lower right", fontsize=8)
    from potnav import worlds

    world_field(axes[0, 1], worlds.load(ks["world"]), nf, resolution=120)
    fig.tight_layout()
    return fig


def planners_figure(world, rows, drawn, ncols=4):
    """One panel per planner of the comparison: the world and the planner's paths (green:
    collision-free to the goal; red: not), its success rate and path ratio in the title."""
    from potnav import plots

    plt, fig, axes = new(ncols, math.ceil(len(rows) / ncols), size=3.4)
    for ax, row, paths in zip(axes.flat, rows, drawn):
        plots.draw_world(ax, world, label=False)
        for p, good in paths:
            if p is not None:
                p = np.asarray(p)
                ax.plot(
                    p[:, 0], p[:, 1], lw=1.0, color="#2ca02c" if good else "#d62728", alpha=0.85
                )
        title = (
            f"{row['planner']}: not installed"
            if "missing" in row
            else f"{row['planner']}: could not run"
            if "failed" in row
            else row["planner"]
        )
        ax.set_title(
            f"{title}\n{row['success_rate']:.0%} reach, path x{row['path_ratio']:.2f}", fontsize=9
        )
    for ax in list(axes.flat)[len(rows) :]:
        ax.axis("off")
    fig.tight_layout()
    return fig


def bench_figure(title, planners, optimal, success, ratio):
    """One bucket of a scenario benchmark: each planner's success rate (left) and its
    path length over the exact shortest against the pairs' optimal octile length (right;
    a cross at the bottom for a pair it failed)."""
    plt, fig, axes = new(2, 1, size=4.2)
    left, right = axes[0, 0], axes[0, 1]
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    x = np.arange(len(planners))
    left.bar(x, [float(np.mean(success[p])) for p in planners], color=colours[: len(planners)])
    left.set_xticks(x, planners, rotation=60, ha="right", fontsize=7)
    left.set_ylim(0, 1.05)
    left.set_ylabel("success rate")
    for k, p in enumerate(planners):
        c = colours[k % len(colours)]
        ok = np.asarray(success[p], bool)
        right.plot(optimal[ok], np.asarray(ratio[p])[ok], "o", ms=4, color=c, label=p)
        right.plot(
            optimal[~ok],
            np.full(int((~ok).sum()), 0.03),
            "x",
            ms=5,
            color=c,
            transform=right.get_xaxis_transform(),  # at the bottom, whatever the ratios
        )
    right.axhline(1.0, color="0.5", lw=0.8)
    right.set_xlabel("optimal octile length (m)")
    right.set_ylabel("path length / exact shortest")
    right.legend(fontsize=6, ncol=2, loc="best")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def learning_curve_figure(curve, title):
    """Success rate and mean return of the episodes ended in each update, against env steps."""
    plt, fig, axes = new(2, 1, size=4.2)
    steps = np.array([r["steps"] for r in curve], float)
    for ax, key, label in (
        (axes[0, 0], "success_rate", "success rate"),
        (axes[0, 1], "return", "mean episode return"),
    ):
        y = np.array([np.nan if r[key] is None else r[key] for r in curve], float)
        ax.plot(steps, y, lw=1.2)
        ax.set_xlabel("environment steps")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylim(-0.02, 1.02)
    fig.suptitle(title, fontsize=10)
    return fig


def policies_figure(world, field, results):
    """One panel per policy: its episodes' paths over the field, reached in one colour and
    failed in another, its success rate in the title. ``results``: ``[(name, result)]``
    with the ``paths`` and ``success`` of :func:`envs.evaluate_policy`."""
    from potnav import plots

    plt, fig, axes = new(len(results), 1, size=4.6)
    for ax, (name, r) in zip(axes[0], results):
        world_field(ax, world, field, resolution=120)
        plots.draw_paths(
            ax, r["paths"], ["REACHED" if s else "MAX_STEPS" for s in r["success"]], lw=0.8
        )
        ax.set_title(
            f"{name}: {r['success_rate']:.0%} of {r['episodes']} random starts", fontsize=10
        )
    return fig
