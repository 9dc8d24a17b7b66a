"""Plot functions: each takes a matplotlib ``Axes`` and returns what it drew.

Nothing here shows a window or picks a backend; the CLI selects ``Agg``.
"""

from __future__ import annotations

import numpy as np

__all__ = ["draw_world", "draw_field", "COLORS"]

#: One colour per thing, the same in every figure.
COLORS = {"obstacle": "#4a4a4a", "influence": "#f2b880", "start": "#1f77b4", "goal": "#2ca02c",
          "wall": "#222222"}


def draw_world(ax, world, *, influence: float | None = None, label: bool = True):
    """Draws the bounds, obstacles (with an optional influence band of width
    ``influence`` metres beyond the robot radius), start and goal. Returns the artists."""
    from matplotlib.patches import Circle as CirclePatch
    from matplotlib.patches import PathPatch
    from matplotlib.path import Path as MplPath
    from shapely.geometry import Point
    from shapely.geometry.polygon import orient

    artists = []
    xmin, ymin, xmax, ymax = world.bounds
    artists += ax.plot([xmin, xmax, xmax, xmin, xmin], [ymin, ymin, ymax, ymax, ymin],
                       color=COLORS["wall"], lw=1.5)

    def patch(geom, **kw):
        geom = orient(geom, 1.0)  # shell counter-clockwise, holes clockwise: holes stay open
        verts, codes = [], []
        for ring in [geom.exterior, *geom.interiors]:
            c = np.asarray(ring.coords)[:, :2]
            verts.append(c)
            codes += [MplPath.MOVETO] + [MplPath.LINETO] * (len(c) - 2) + [MplPath.CLOSEPOLY]
        return ax.add_patch(PathPatch(MplPath(np.concatenate(verts), codes), **kw))

    for o in world.obstacles:
        if influence:
            band = (Point(o.shape.center).buffer(o.shape.radius + world.robot_radius + influence)
                    if o.is_circle else o.shape.buffer(world.robot_radius + influence))
            for g in getattr(band, "geoms", [band]):
                artists.append(patch(g, facecolor=COLORS["influence"], edgecolor="none", alpha=0.35))
    for o in world.obstacles:
        if o.is_circle:
            artists.append(ax.add_patch(CirclePatch(o.shape.center, o.shape.radius,
                                                    facecolor=COLORS["obstacle"], edgecolor="k")))
        else:
            artists.append(patch(o.shape, facecolor=COLORS["obstacle"], edgecolor="k"))
    artists += ax.plot(*world.start, "o", color=COLORS["start"], ms=8, label="start" if label else None)
    artists += ax.plot(*world.goal, "*", color=COLORS["goal"], ms=14, label="goal" if label else None)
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
        g = np.where(n > 0, g / np.where(n > 0, n, 1), 0)  # directions only: magnitudes span decades
        qv = ax.quiver(grid.x[::sx], grid.y[::sy], g[..., 0], g[..., 1], color="white",
                       alpha=0.6, scale=quiver * 1.4, width=0.002)
    return cs, qv
