"""The values of a grid field's nodes that its solve did not reach, for the interpolant
(:mod:`fields.grid_fields`): the ring beside the reached nodes, continued gently so that
descent slides along a wall (:func:`rim`), and everything else filled outwards, each ring
above the last, so that no such node is a minimum (:func:`fill_unreached`). Node arrays
are ``[ny, nx]``; NumPy and SciPy, run once when a field is built."""

from __future__ import annotations

import math

import numpy as np
import scipy.ndimage

__all__ = ["fill_unreached", "rim", "RIM_SLOPE", "RIM_RISE"]

#: The rise per metre of the ring of nodes beside the wavefront's reached ones, and the
#: least rise (in spacings) of one inside an obstacle above the nodes it faces (see
#: :func:`rim`).
RIM_SLOPE = 0.72
RIM_RISE = 0.0


def fill_unreached(values, reach, spacing):
    """Node values for the interpolant: the unreached nodes (blocked, unreachable or flat)
    are filled ring by ring outwards from the reached ones, each ring ``2 * spacing`` above
    the highest of its 8 neighbours already filled. A filled node is above every neighbour
    it was filled from, so it is never a minimum, and the potential rises into every
    obstacle with slope about 2 per cell: gentle enough that descent along a wall does not
    zig-zag off it, and pointing out of the obstacle from anywhere inside."""
    val = np.where(reach, values, -np.inf)
    done = reach.copy()
    rise = 2.0 * spacing
    while not done.all():
        grown = scipy.ndimage.grey_dilation(val, size=(3, 3), mode="constant", cval=-np.inf)
        new = ~done & np.isfinite(grown)
        if not new.any():  # nothing reached at all
            return np.where(done, val, 0.0)
        val[new] = grown[new] + rise
        done |= new
    return val


def rim(values, reach, spacing, inside, joined):
    """The ring of nodes beside the reached ones, valued for the interpolant. A node ``b``
    not reached but with a reached 8-neighbour gets ``min_f (values[f] + RIM_SLOPE |b - f|)``
    over its reached 8-neighbours ``f``: above the node it is valued from, so no minimum.
    A ring node ``inside`` an obstacle (the robot's clearance there is not positive) is
    raised to ``RIM_RISE`` spacings above each 4-neighbour that is reached or a ring node
    outside, so that one valued from round a corner, nearer the goal, is no way into the
    obstacle for the nodes that face it across a cell's edge (descent on cluttered at 5 cm
    steps pressed into a box's corner without it). Beside a wall the geodesic runs along, a
    ring node is only a fiftieth of a spacing above the wall's last reached nodes
    (``RIM_SLOPE`` is just above ``1 / sqrt 2``, below which the diagonal would put it
    below them). The ring fill alone rose three spacings per spacing there, and descent
    sliding along the margin was kicked off it at every cell: 9.66 m round a disk whose
    exact path is 9.13 m. Returns the values and the mask of the valued nodes."""
    ny, nx = values.shape

    def shifts(a, fill):
        pad = np.full((ny + 2, nx + 2), fill)
        pad[1:-1, 1:-1] = a
        for dj in (-1, 0, 1):
            for di in (-1, 0, 1):
                if di or dj:
                    yield di, dj, pad[1 + dj : 1 + dj + ny, 1 + di : 1 + di + nx]

    low = np.full((ny, nx), np.inf)
    rim = np.zeros((ny, nx), bool)
    for di, dj, v in shifts(values, np.inf):
        rim |= np.isfinite(v)
        # A ring node outside obstacles takes its value through a free segment only: a
        # neighbour across a wall thinner than the spacing is not its way to the goal.
        ok = inside | joined(di, dj, ~reach & ~inside & np.isfinite(v))
        low = np.minimum(low, np.where(ok, v + RIM_SLOPE * spacing * math.hypot(di, dj), np.inf))
    rim &= ~reach
    # A ring node with no neighbour it is joined to is valued as one inside an obstacle.
    inside = inside | (rim & ~np.isfinite(low))
    low = np.where(rim & ~np.isfinite(low), -np.inf, low)
    # The faces: the reached nodes and the ring's nodes outside obstacles.
    outside = np.where(reach, values, np.where(rim & ~inside, low, -np.inf))
    face = np.full((ny, nx), -np.inf)
    for di, dj, v in shifts(outside, -np.inf):
        if not (di and dj):
            face = np.maximum(face, v)
    best = np.where(inside, np.maximum(low, face + RIM_RISE * spacing), low)
    rim &= np.isfinite(best)  # (a node that faces nothing is left to the ring fill)
    out = np.where(reach, values, np.where(rim, best, 0.0))
    return out, reach | rim
