"""The numbers and settings of the fields, and the names of their kinds: plain Python and
NumPy (no JAX is loaded here), so that the CLI builds its options from them at once."""

from __future__ import annotations

import dataclasses
import sys
from typing import Any, NamedTuple

import numpy as np

from potnav.fields.forms import ATTRACTIVE_FORMS, REPULSIVE_FORMS
from potnav.worlds.checks import boolean, fail, one_of, positive, show

__all__ = [
    "FieldParams",
    "FieldSpec",
    "NavigationParams",
    "check_representable",
    "is_traced",
    "PARTS",
    "KINDS",
    "GRID_KINDS",
    "ADDITIVE_KINDS",
    "DEFAULT_RESOLUTION",
    "grid_shape",
]

#: The parts of the field that can be evaluated alone.
PARTS = ("total", "attractive", "repulsive")
#: The field kinds, each a function of :mod:`fields` (see :func:`fields.make_field`).
KINDS = ("khatib", "gnron", "navigation", "harmonic", "wavefront")
#: The grid fields' kinds.
GRID_KINDS = ("harmonic", "wavefront")
#: The additive kinds: attraction plus that repulsion (FieldParams and FieldSpec).
ADDITIVE_KINDS = ("khatib", "gnron")
#: The grid fields' default spacing, metres.
DEFAULT_RESOLUTION = 0.05


def grid_shape(bounds, resolution: float) -> tuple[int, int]:
    """``(nx, ny)``: the nodes of a grid field of spacing ``resolution`` (metres) over
    ``bounds`` ``(xmin, ymin, xmax, ymax)``: the first at the lower left corner, the last at
    or just beyond the upper right."""
    xmin, ymin, xmax, ymax = (float(v) for v in np.asarray(bounds))
    nx = int(np.ceil((xmax - xmin) / resolution - 1e-9)) + 1
    ny = int(np.ceil((ymax - ymin) / resolution - 1e-9)) + 1
    return nx, ny


def is_traced(value) -> bool:
    """Whether ``value`` is a JAX tracer (never, while JAX is not loaded)."""
    jax = sys.modules.get("jax")
    return jax is not None and isinstance(value, jax.core.Tracer)


class FieldParams(NamedTuple):
    """The numbers of a field, all traced (a sweep vmaps over any of them).

    Attributes:
      zeta: attractive gain (1/s² for the quadratic form).
      d_star: distance where the combined attraction turns from quadratic to conic, metres.
      eta: repulsive gain.
      rho0: influence distance (Q*), metres: obstacles farther than this do not repel.
      goal_power: the exponent n of the goal-aware repulsion (``"gnron"``).
      rho_min: clearance below which the repulsion continues linearly, metres (0 < rho_min
        < rho0).
    """

    zeta: Any = 1.0
    d_star: Any = 2.0
    eta: Any = 1.0
    rho0: Any = 1.0
    goal_power: Any = 2.0
    rho_min: Any = 0.01

    def validate(self, dtype=None) -> FieldParams:
        """Raises :class:`worlds.ParameterError` naming the first parameter that is not
        positive and finite, or that ``dtype`` (the compute dtype, default JAX's float)
        cannot hold as a normal number (or ``rho_min`` not below ``rho0``). Traced values
        are not checked."""
        values = {}
        for name, v in self._asdict().items():
            if is_traced(v):
                return self
            values[name] = positive("FieldParams", name, v, array=True)
            check_representable("FieldParams", name, values[name], dtype)
        if not np.all(values["rho_min"] < values["rho0"]):
            fail("FieldParams", "rho_min", f"smaller than rho0 = {show(self.rho0)}", self.rho_min)
        return self


def check_representable(owner: str, name: str, values, dtype=None, zero: bool = False) -> None:
    """Raises :class:`worlds.ParameterError` when a positive ``values`` (or 0, with
    ``zero``) would not survive the cast to ``dtype`` (default JAX's float): beyond its
    largest number it becomes inf, below its smallest normal one it flushes to 0 (``1e-300``
    in float32)."""
    if dtype is None:
        import jax.numpy as jnp

        dtype = jnp.result_type(float)
    dtype = np.dtype(dtype)
    info = np.finfo(dtype)
    a = np.abs(np.asarray(values, dtype=float))
    if np.any(a > info.max) or np.any((a < info.tiny) & ~(zero & (a == 0))):
        fail(
            owner,
            name,
            f"computable in {dtype.name}, whose magnitudes run from {info.tiny:.3g} "
            f"to {info.max:.3g} (or use float64: jax.config.update('jax_enable_x64', True))",
            values,
        )


@dataclasses.dataclass(frozen=True)
class FieldSpec:
    """The shape of a field (static, hashable): which forms, and whether walls repel."""

    attractive: str = "combined"
    repulsive: str = "khatib"
    walls: bool = True

    def __post_init__(self):
        one_of("FieldSpec", "attractive", self.attractive, ATTRACTIVE_FORMS)
        one_of("FieldSpec", "repulsive", self.repulsive, REPULSIVE_FORMS)
        boolean("FieldSpec", "walls", self.walls)


class NavigationParams(NamedTuple):
    """The numbers of a navigation function, traced (a sweep runs over ``kappa``).

    Attributes:
      kappa: the exponent :math:`\\kappa` (> 0): larger removes spurious minima of a sphere
        world, at the price of a flatter :math:`\\varphi`; above about
        :math:`d / (2\\rho_{min})` (``d`` the distance from the goal to an obstacle's far
        side) descents stall against that obstacle (see the module docstring).
      rho_min: clearance below which each obstacle function continues along its tangent,
        metres.
    """

    kappa: Any = 4.0
    rho_min: Any = 0.01

    def validate(self, dtype=None) -> NavigationParams:
        for name, v in self._asdict().items():
            if is_traced(v):
                return self
            check_representable(
                "NavigationParams", name, positive("NavigationParams", name, v, array=True), dtype
            )
        return self
