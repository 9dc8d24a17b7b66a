"""The potential sampled on a regular grid over the bounds, for plots."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from potnav.fields.compiled import CompiledWorld, compile_world
from potnav.fields.memory import check_memory
from potnav.fields.potentials import Field, FieldParams, FieldSpec
from potnav.fields.protocol import is_field
from potnav.worlds.checks import integer, one_of

__all__ = ["PotentialGrid", "potential_grid"]


class PotentialGrid(NamedTuple):
    """``x`` ``[nx]``, ``y`` ``[ny]`` (metres); ``value`` ``[ny, nx]``; ``gradient``
    ``[ny, nx, 2]`` (NumPy arrays, ready for ``contourf(x, y, value)``)."""

    x: np.ndarray
    y: np.ndarray
    value: np.ndarray
    gradient: np.ndarray


def potential_grid(
    world,
    params: FieldParams = FieldParams(),
    spec: FieldSpec = FieldSpec(),
    resolution: int = 200,
    part: str = "total",
) -> PotentialGrid:
    """Samples the potential (``part``: one of the field's ``parts``, e.g. ``"total"``,
    ``"attractive"`` or ``"repulsive"``) and its gradient on ``resolution`` points along the
    longer side of the bounds.

    ``world`` is a field of any kind (a navigation function, a grid field, a
    :class:`fields.Field`: ``params`` and ``spec`` are then not used), or a world (a
    :class:`CompiledWorld`, a :class:`worlds.World` or a name) for the additive field of
    ``params`` and ``spec``.

    Examples:
      >>> from potnav import fields
      >>> g = fields.potential_grid("u_trap", resolution=50)
      >>> g.value.shape, g.gradient.shape
      ((50, 50), (50, 50, 2))
    """
    resolution = integer("potential_grid", "resolution", resolution, 2)
    field = (
        world
        if is_field(world)
        else Field(
            world if isinstance(world, CompiledWorld) else compile_world(world), params, spec
        )
    )
    one_of("potential_grid", "part", part, field.parts)
    cw = field.world
    xmin, ymin, xmax, ymax = (float(v) for v in np.asarray(cw.bounds))
    step = max(xmax - xmin, ymax - ymin) / (resolution - 1)
    x = np.linspace(xmin, xmax, max(2, int(round((xmax - xmin) / step)) + 1))
    y = np.linspace(ymin, ymax, max(2, int(round((ymax - ymin) / step)) + 1))
    # The points, the per-obstacle distances and the field's intermediates, value and
    # gradient passes: about 16 arrays of every point per obstacle slot.
    check_memory(
        16 * len(x) * len(y) * (cw.n_polygons + cw.n_circles + 4) * cw.bounds.dtype.itemsize,
        f"potential_grid: a grid of {len(x)} x {len(y)} points (resolution = {resolution})",
    )
    qxy = np.stack(np.meshgrid(x, y)).astype(cw.bounds.dtype)  # (on the host: no compile)
    value, grad = field.value_and_gradient_xy(qxy, part)
    return PotentialGrid(x, y, np.asarray(value), np.moveaxis(np.asarray(grad), 0, -1))
