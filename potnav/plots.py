"""Plot functions: each takes a matplotlib ``Axes`` and returns what it drew.

Nothing here shows a window or picks a backend; the CLI selects ``Agg``.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "draw_world",
    "draw_field",
    "draw_heatmap",
    "draw_paths",
    "draw_basins",
    "draw_critical_points",
    "draw_trajectory",
    "draw_sweep",
    "draw_execution",
    "COLORS",
    "OUTCOME_COLORS",
    "CRITICAL_MARKERS",
    "BASIN_PALETTE",
]

#: One colour per thing, the same in every figure.
COLORS = {
    "obstacle": "#4a4a4a",
    "influence": "#f2b880",
    "start": "#1f77b4",
    "goal": "#2ca02c",
    "wall": "#222222",
}


def draw_world(ax, world, *, influence: float | None = None, label: bool = True):
    """Draws the bounds, obstacles (with an optional influence band of width
    ``influence`` metres beyond the robot radius), start and goal. Returns the artists."""
    from matplotlib.patches import Circle as CirclePatch
    from matplotlib.patches import PathPatch
    from matplotlib.path import Path as MplPath
    from shapely.geometry import Point
    from shapely.geometry.polygon import orient

    def patch(geom, **kw):
        geom = orient(geom, 1.0)  # shell counter-clockwise, holes clockwise: holes stay open
        verts, codes = [], []
        for ring in [geom.exterior, *geom.interiors]:
            c = np.asarray(ring.coords)[:, :2]
            verts.append(c)
            codes += [MplPath.MOVETO] + [MplPath.LINETO] * (len(c) - 2) + [MplPath.CLOSEPOLY]
        return ax.add_patch(PathPatch(MplPath(np.concatenate(verts), codes), **kw))

    artists = []
    xmin, ymin, xmax, ymax = world.bounds
    if world.workspace is None:
        artists += ax.plot(
            [xmin, xmax, xmax, xmin, xmin],
            [ymin, ymin, ymax, ymax, ymin],
            color=COLORS["wall"],
            lw=1.5,
        )
    else:  # a disk workspace: its circle is the wall, the corners of the box are outside
        import shapely

        (cx, cy), r0 = world.workspace.center, world.workspace.radius
        pad = 0.02 * r0
        outside = shapely.box(xmin - pad, ymin - pad, xmax + pad, ymax + pad).difference(
            Point(cx, cy).buffer(r0, quad_segs=64)
        )
        for g in getattr(outside, "geoms", [outside]):
            artists.append(patch(g, facecolor=COLORS["obstacle"], edgecolor="none", alpha=0.6))
        artists.append(
            ax.add_patch(
                CirclePatch((cx, cy), r0, facecolor="none", edgecolor=COLORS["wall"], lw=1.5)
            )
        )

    for o in world.obstacles:
        if influence:
            band = (
                Point(o.shape.center).buffer(o.shape.radius + world.robot_radius + influence)
                if o.is_circle
                else o.shape.buffer(world.robot_radius + influence)
            )
            for g in getattr(band, "geoms", [band]):
                artists.append(
                    patch(g, facecolor=COLORS["influence"], edgecolor="none", alpha=0.35)
                )
    for o in world.obstacles:
        if o.is_circle:
            artists.append(
                ax.add_patch(
                    CirclePatch(
                        o.shape.center, o.shape.radius, facecolor=COLORS["obstacle"], edgecolor="k"
                    )
                )
            )
        else:
            artists.append(patch(o.shape, facecolor=COLORS["obstacle"], edgecolor="k"))
    artists += ax.plot(
        *world.start, "o", color=COLORS["start"], ms=8, label="start" if label else None
    )
    artists += ax.plot(
        *world.goal, "*", color=COLORS["goal"], ms=14, label="goal" if label else None
    )
    ax.set_xlim(xmin, xmax)
    ax.set_ylim(ymin, ymax)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    return artists


def draw_field(ax, grid, *, levels: int = 30, quiver: int = 25, cap: float | None = None):
    """Contours of a :class:`fields.PotentialGrid` (log-spaced colours, capped at ``cap``,
    by default the 95th percentile) and the negative gradient as a quiver of ``quiver``
    arrows a side. Returns ``(contour_set, quiver)``."""
    v = np.asarray(grid.value, float)
    cap = float(np.percentile(v, 95)) if cap is None else cap
    shown = np.log1p(np.minimum(v, cap))
    cs = ax.contourf(grid.x, grid.y, shown, levels=levels, cmap="viridis")
    qv = None
    if quiver:
        sx = max(1, len(grid.x) // quiver)
        sy = max(1, len(grid.y) // quiver)
        g = -np.asarray(grid.gradient)[::sy, ::sx]
        n = np.linalg.norm(g, axis=-1, keepdims=True)
        g = np.where(
            n > 0, g / np.where(n > 0, n, 1), 0
        )  # directions only: magnitudes span decades
        qv = ax.quiver(
            grid.x[::sx],
            grid.y[::sy],
            g[..., 0],
            g[..., 1],
            color="white",
            alpha=0.6,
            scale=quiver * 1.4,
            width=0.002,
        )
    return cs, qv


#: The outcome of a descent, the same colour in every figure (by ``navigation.Status`` name).
OUTCOME_COLORS = {
    "REACHED": "#2ca02c",
    "LOCAL_MINIMUM": "#d62728",
    "OSCILLATION": "#ff7f0e",
    "COLLISION": "#9467bd",
    "MAX_STEPS": "#7f7f7f",
    "DIVERGED": "#8c564b",
    "CUT_OFF": "#17becf",
}
#: The basins' colours, one per critical point (grey, "#bbbbbb", is no basin).
BASIN_PALETTE = (
    "#a6cee3",
    "#fb9a99",
    "#fdbf6f",
    "#cab2d6",
    "#b2df8a",
    "#ffff99",
    "#1f78b4",
    "#e31a1c",
)
#: Critical points of the minima atlas.
CRITICAL_MARKERS = {
    "goal": ("*", COLORS["goal"]),
    "local_minimum": ("X", "#d62728"),
    "saddle": ("P", "#ff7f0e"),
    "maximum": ("^", "#9467bd"),
    "stall": ("s", "#8c564b"),
}


def draw_heatmap(ax, grid, *, cap: float | None = None):
    """The potential as an image (log colours, capped like :func:`draw_field`)."""
    v = np.asarray(grid.value, float)
    cap = float(np.percentile(v, 95)) if cap is None else cap
    return ax.imshow(
        np.log1p(np.minimum(v, cap)),
        origin="lower",
        cmap="viridis",
        extent=(grid.x[0], grid.x[-1], grid.y[0], grid.y[-1]),
        aspect="equal",
    )


def draw_paths(ax, paths, statuses, *, lw: float = 1.2, legend: bool = True):
    """Descent paths (a sequence of ``[n_i, 2]`` arrays), each coloured by its outcome (a
    ``navigation.Status`` or its name); the end of each is marked. Returns the lines."""
    lines, seen = [], set()
    for path, status in zip(paths, statuses):
        name = getattr(status, "name", str(status))
        p = np.asarray(path, float)
        label = name.lower().replace("_", " ") if legend and name not in seen else None
        seen.add(name)
        lines += ax.plot(p[:, 0], p[:, 1], color=OUTCOME_COLORS[name], lw=lw, label=label)
        ax.plot(p[-1, 0], p[-1, 1], "o", color=OUTCOME_COLORS[name], ms=3)
    if legend and lines:
        ax.legend(loc="upper right", fontsize=7, framealpha=0.8)
    return lines


def draw_basins(ax, atlas, *, alpha: float = 0.45):
    """Colours each start of a :class:`navigation.MinimaAtlas` by the critical point its
    descent ended in (grey: no basin) and marks the points. Returns the image."""
    from matplotlib.colors import ListedColormap

    x, y = atlas.grid
    # Starts inside obstacles are masked (transparent); -1 (no basin) is grey.
    labels = np.ma.masked_where(~atlas.free, atlas.labels.astype(float))
    palette = BASIN_PALETTE
    n = max(len(atlas.points), 1)
    cmap = ListedColormap(
        ["#bbbbbb"] + [palette[i % len(palette)] for i in range(n)]
    ).with_extremes(bad=(0, 0, 0, 0))
    dx, dy = (x[1] - x[0]) / 2, (y[1] - y[0]) / 2
    # Above the field's contours (zorder 1), below the obstacles and the paths.
    im = ax.imshow(
        labels + 1,
        origin="lower",
        cmap=cmap,
        vmin=-0.5,
        vmax=n + 0.5,
        alpha=alpha,
        extent=(x[0] - dx, x[-1] + dx, y[0] - dy, y[-1] + dy),
        interpolation="nearest",
        zorder=1.05,
    )
    draw_critical_points(ax, atlas.points)
    return im


def draw_critical_points(ax, points):
    """Marks critical points by kind (goal, local minimum, saddle, maximum) and the stalls
    (labelled by what they are pressed against)."""
    artists, seen = [], set()
    for p in points:
        marker, color = CRITICAL_MARKERS[p.kind]
        name = p.kind.replace("_", " ")
        if p.kind == "stall":
            name += f" ({p.against.replace('_', ' ')})" if p.against else " (free space)"
        # The goal is in the legend already (draw_world).
        label = name if name not in seen and p.kind != "goal" else None
        seen.add(name)
        artists += ax.plot(*p.position, marker, color=color, mec="k", ms=11, label=label)
    if artists:
        ax.legend(loc="upper right", fontsize=7, framealpha=0.8)
    return artists


def draw_trajectory(axes, trajectory, *, n: int = 1000, labels=("x", "y")):
    """Position, velocity and acceleration against time on three ``Axes``, one line per
    axis of ``trajectory`` (a ``navigation.Trajectory``). Returns the lines."""
    t = np.linspace(0.0, max(trajectory.duration, 1e-9), n)
    s = trajectory.sample(t)
    lines = []
    for ax, values, what, unit in zip(
        axes, (s.q, s.qd, s.qdd), ("position", "velocity", "acceleration"), ("m", "m/s", "m/s²")
    ):
        for k in range(values.shape[1]):
            lines += ax.plot(t, values[:, k], lw=1.2, label=labels[k] if k < len(labels) else None)
        ax.set_ylabel(f"{what} [{unit}]")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("t [s]")
    return lines


def draw_sweep(
    ax,
    result,
    values,
    *,
    title: str,
    cmap: str = "viridis",
    vmin=None,
    vmax=None,
    fmt: str = "{:.2f}",
):
    """A heat map of ``values`` ``[S, I]`` over a sweep's step size (rows) and influence
    distance (columns), each cell annotated; NaN cells (nothing to measure) left blank."""
    v = np.asarray(values, float)
    im = ax.imshow(v, origin="lower", cmap=cmap, vmin=vmin, vmax=vmax, aspect="auto")
    ax.set_xticks(
        range(len(result.values)), [f"{r:.3g}" for r in result.values], rotation=45, fontsize=7
    )
    ax.set_yticks(
        range(len(result.step_sizes)), [f"{s:.3g}" for s in result.step_sizes], fontsize=7
    )
    ax.set_xlabel(
        {"rho0": "influence distance ρ0 [m]", "kappa": "κ"}.get(
            getattr(result, "parameter", "rho0"), "(no field parameter)"
        )
    )
    ax.set_ylabel("step size [m]")
    ax.set_title(title, fontsize=9)
    if v.size <= 144:
        for (i, j), x in np.ndenumerate(v):
            if np.isfinite(x):
                r, g, b, _ = im.cmap(im.norm(x))
                dark = 0.299 * r + 0.587 * g + 0.114 * b < 0.5  # white text on dark cells
                ax.text(
                    j,
                    i,
                    fmt.format(x),
                    ha="center",
                    va="center",
                    fontsize=6,
                    color="white" if dark else "black",
                )
    return im


def draw_execution(ax, execution, *, planned=None):
    """The executed path (solid) over the planned one (dashed), contacts as red crosses."""
    artists = []
    if planned is not None:
        p = np.asarray(planned, float)
        artists += ax.plot(p[:, 0], p[:, 1], "--", color="white", lw=1.5, label="planned")
    q = execution.position
    artists += ax.plot(q[:, 0], q[:, 1], "-", color="#1f77b4", lw=1.2, label="executed")
    for c in execution.contacts:
        artists += ax.plot(*c.position, "x", color="red", ms=9, mew=2)
    ax.legend(loc="upper right", fontsize=7, framealpha=0.8)
    return artists
