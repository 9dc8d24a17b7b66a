"""The arm figures: joint space against task space (the notes' figures 5.4-5.6), the
C-space field with its atlas beside the arm in its world, and the motion as a GIF. They draw
results the pipeline computed (:func:`potnav.pipeline.arm`, :func:`potnav.pipeline.arm_cspace`)."""

from __future__ import annotations

import numpy as np

from potnav.figures import new

__all__ = ["arm_comparison_figure", "arm_cspace_figure", "arm_animation", "SCHEME_TITLES"]

SCHEME_TITLES = {
    "non_normalised": "joint space, non-normalised",
    "normalised": "joint space, normalised",
    "task_space": "task space: a straight line",
}


def _draw_arm(ax, skel, color, alpha=1.0, lw=2.0, planar=True):
    """One pose: the skeleton ``[k, 3]`` (frame origins, base to hand)."""
    if planar:
        ax.plot(skel[:, 0], skel[:, 1], "-o", color=color, alpha=alpha, lw=lw, ms=3)
    else:
        ax.plot(skel[:, 0], skel[:, 1], skel[:, 2], "-o", color=color, alpha=alpha, lw=lw, ms=3)


def arm_comparison_figure(arm, schemes):
    """Three panels: the arm at every sample of each scheme and its hand's path, with the
    joint angles of the samples in the legend (degrees), as the notes draw them."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    planar = arm.task == "xy"
    fig = plt.figure(figsize=(15, 5.2))
    colors = plt.get_cmap("viridis")
    for k, (name, sc) in enumerate(schemes.items()):
        ax = fig.add_subplot(1, 3, k + 1, **({} if planar else {"projection": "3d"}))
        skel = sc["skeletons"]
        for i, s in enumerate(skel):
            _draw_arm(ax, s, colors(i / max(len(skel) - 1, 1)), alpha=0.85, planar=planar)
        hand = sc["hand_path"]
        if planar:
            ax.plot(hand[:, 0], hand[:, 1], color="tab:red", lw=1.2, label="hand")
            a, b = sc["line"]
            ax.plot([a[0], b[0]], [a[1], b[1]], ":", color="grey", lw=1, label="straight line A-B")
            ax.set_aspect("equal")
            ax.set_xlabel(f"x [{arm.units}]")
            ax.set_ylabel(f"y [{arm.units}]")
        else:
            ax.plot(hand[:, 0], hand[:, 1], hand[:, 2], color="tab:red", lw=1.2, label="hand")
            a, b = sc["line"]
            ax.plot(*np.stack([a, b]).T, ":", color="grey", lw=1, label="straight line A-B")
            for lab, f in (("x", ax.set_xlabel), ("y", ax.set_ylabel), ("z", ax.set_zlabel)):
                f(f"{lab} [{arm.units}]")
        rows = ", ".join("(" + ", ".join(f"{v:.0f}" for v in q) + ")" for q in sc["table"][:, 1:])
        ax.set_title(
            f"{SCHEME_TITLES[name]}\n{sc['duration']:.2f} s; joints [deg] at the samples:\n{rows}",
            fontsize=7.5,
        )
        ax.legend(fontsize=7, loc="lower left")
        if planar:
            ax.grid(alpha=0.3)
    fig.suptitle(f"{arm.description}: {schemes['task_space']['problems_text']}", fontsize=10)
    fig.tight_layout()
    return fig


def arm_cspace_figure(world, arm, field, atlas, runs, grid):
    """Left: the C-space potential with the C-obstacles (grey: a link touches an obstacle),
    the atlas's critical points and the descents. Right: the arm in its world along each
    descent, and the hand's target."""
    from potnav import plots

    plt, fig, axes = new(2, 1, size=5.5)
    ax = axes[0, 0]
    t1, t2 = np.degrees(grid["theta1"]), np.degrees(grid["theta2"])
    u = np.log1p(np.maximum(grid["potential"], 0.0))
    ax.contourf(t1, t2, np.where(grid["free"], u, np.nan), levels=30, cmap="viridis")
    ax.contourf(t1, t2, (~grid["free"]).astype(float), levels=[0.5, 1.5], colors=["#888888"])
    marks = {
        "goal": ("*", "gold", 14),
        "local_minimum": ("X", "red", 9),
        "saddle": ("^", "white", 6),
        "maximum": ("v", "white", 6),
        "stall": ("s", "#8c564b", 7),
    }
    for p in atlas.points:
        m, c, s = marks.get(p.kind, ("o", "white", 5))
        ax.plot(*np.degrees(p.position), m, color=c, ms=s, mec="k", mew=0.6)
    for r in runs:
        path = np.degrees(r["path"])
        ax.plot(
            path[:, 0],
            path[:, 1],
            color=r["color"],
            lw=2,
            label=f"{r['status'].lower().replace('_', ' ')}",
        )
        ax.plot(*path[0], "o", color=r["color"], ms=5, mec="k")
    # Descents stopped at a joint stop or against a C-obstacle have no vanishing gradient:
    # the atlas counts them apart, as stalls (squares).
    at_stop = [p for p in atlas.of_kind("stall") if p.against == "joint_stop"]
    n_min = len(atlas.of_kind("local_minimum"))
    n_other = len(atlas.of_kind("stall")) - len(at_stop)
    goal = atlas.of_kind("goal")
    ax.set_title(
        f"C-space, log(1 + U): {n_min} spurious minima (X), {len(at_stop)} stalls at a joint "
        f"stop" + (f", {n_other} other stalls" if n_other else "") + " (squares);\n"
        f"grey: a link touches an obstacle; the goal's (*) basin is "
        f"{100 * (goal[0].basin_fraction if goal else 0):.0f}% of the free starts",
        fontsize=9,
    )
    ax.set_xlabel("θ1 [deg]")
    ax.set_ylabel("θ2 [deg]")
    ax.legend(fontsize=8, loc="upper right")
    ax.set_aspect("equal")
    ax = axes[0, 1]
    plots.draw_world(ax, world, label=False)
    ax.plot(*world.goal, "*", color="gold", ms=14, mec="k", zorder=5)
    for r in runs:
        sk = r["skeletons"]
        for i in np.unique(np.linspace(0, len(sk) - 1, 12).astype(int)):
            _draw_arm(
                ax, sk[i][:, :2], r["color"], alpha=0.25 + 0.75 * i / max(len(sk) - 1, 1), lw=2.5
            )
    ax.set_title(f"{world.name}: the arm along each descent (later is darker)", fontsize=9)
    fig.tight_layout()
    return fig


def arm_animation(path, arm, tracks, world=None, frames=60):
    """The motions side by side as an animated GIF at ``path`` (a ``Target``): ``tracks``
    maps a title to ``(t [n], skeletons [n, k, 3])``."""
    from matplotlib.animation import FuncAnimation, PillowWriter

    from potnav import plots

    planar = arm.task == "xy"
    plt, fig, axes = new(
        len(tracks), 1, size=3.6, subplot_kw={} if planar else {"projection": "3d"}
    )
    lines, data = [], list(tracks.items())
    reach = arm.reach[2]
    c = arm.reach[0]
    for ax, (title, (t, sk)) in zip(axes[0], data):
        if world is not None:
            plots.draw_world(ax, world, label=False)
        if planar:
            ax.set_xlim(c[0] - 1.1 * reach, c[0] + 1.1 * reach)
            ax.set_ylim(c[1] - 1.1 * reach, c[1] + 1.1 * reach)
            ax.set_aspect("equal")
            (ln,) = ax.plot([], [], "-o", lw=3, ms=4, color="tab:blue")
            (tr,) = ax.plot([], [], color="tab:red", lw=1)
        else:
            for f, k in ((ax.set_xlim, 0), (ax.set_ylim, 1), (ax.set_zlim, 2)):
                f(c[k] - reach, c[k] + reach)
            (ln,) = ax.plot([], [], [], "-o", lw=3, ms=4, color="tab:blue")
            (tr,) = ax.plot([], [], [], color="tab:red", lw=1)
        ax.set_title(title, fontsize=8)
        lines.append((ln, tr))
    idx = np.linspace(0, 1, frames)

    def frame(k):
        out = []
        for (ln, tr), (_, (t, sk)) in zip(lines, data):
            i = int(round(idx[k] * (len(t) - 1)))
            s, hand = sk[i], sk[: i + 1, -1]
            if planar:
                ln.set_data(s[:, 0], s[:, 1])
                tr.set_data(hand[:, 0], hand[:, 1])
            else:
                ln.set_data_3d(s[:, 0], s[:, 1], s[:, 2])
                tr.set_data_3d(hand[:, 0], hand[:, 1], hand[:, 2])
            out += [ln, tr]
        return out

    FuncAnimation(fig, frame, frames=frames, blit=False).save(
        path.staged, writer=PillowWriter(fps=12), dpi=60
    )
    plt.close(fig)
    return str(path)
