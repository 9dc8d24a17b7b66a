"""The potential sampled on a regular grid over the bounds, for plots."""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from fields.compiled import CompiledWorld, compile_world
from fields.memory import check_memory
from fields.potentials import FieldParams, FieldSpec, _gradient, _value

__all__ = ["PotentialGrid", "potential_grid"]


class PotentialGrid(NamedTuple):
    """``x`` ``[nx]``, ``y`` ``[ny]`` (metres); ``value`` ``[ny, nx]``; ``gradient``
    ``[ny, nx, 2]`` (NumPy arrays, ready for ``contourf(x, y, value)``)."""

    x: np.ndarray
    y: np.ndarray
    value: np.ndarray
    gradient: np.ndarray


def potential_grid(world, params: FieldParams = FieldParams(), spec: FieldSpec = FieldSpec(),
                   resolution: int = 200, part: str = "total") -> PotentialGrid:
    """Samples the potential (``part``: ``"total"``, ``"attractive"`` or ``"repulsive"``) and
    its gradient on ``resolution`` points along the longer side of the bounds.

    Examples:
      >>> import fields
      >>> g = fields.potential_grid("u_trap", resolution=50)
      >>> g.value.shape, g.gradient.shape
      ((50, 50), (50, 50, 2))
    """
    if isinstance(resolution, bool) or not isinstance(resolution, (int, np.integer)) or resolution < 2:
        raise ValueError(f"potential_grid: resolution must be an integer >= 2, got {resolution!r}")
    if part not in ("total", "attractive", "repulsive"):
        raise ValueError(f"potential_grid: part must be total, attractive or repulsive, got {part!r}")
    cw = world if isinstance(world, CompiledWorld) else compile_world(world)
    xmin, ymin, xmax, ymax = (float(v) for v in np.asarray(cw.bounds))
    step = max(xmax - xmin, ymax - ymin) / (resolution - 1)
    x = np.linspace(xmin, xmax, max(2, int(round((xmax - xmin) / step)) + 1))
    y = np.linspace(ymin, ymax, max(2, int(round((ymax - ymin) / step)) + 1))
    # The points, the per-obstacle distances and the field's intermediates, value and
    # gradient passes: about 16 arrays of every point per obstacle slot.
    check_memory(16 * len(x) * len(y) * (cw.n_polygons + cw.n_circles + 4) * cw.bounds.dtype.itemsize,
                 f"potential_grid: a grid of {len(x)} x {len(y)} points (resolution = {resolution})")
    q = jnp.stack(jnp.meshgrid(jnp.asarray(x), jnp.asarray(y)), axis=-1).astype(cw.bounds.dtype)
    value = _value(q, cw, params, spec, part)
    grad = _gradient(q, cw, params, spec, part)
    return PotentialGrid(x, y, np.asarray(value), np.asarray(grad))
