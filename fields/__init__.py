"""JAX potentials over a compiled polygon world behind one field protocol: the additive
attractive + repulsive field (Khatib, Ge-Cui), navigation functions, and the harmonic and
wavefront grid fields.

>>> from potnav import fields
>>> field = fields.Field("u_trap")
>>> g = field.gradient([[2.0, 5.0], [3.0, 5.0]])
>>> g.shape
(2, 2)
"""

from potnav.fields.compiled import PAD_DISTANCE, CompiledWorld, compile_world, compile_worlds
from potnav.fields.forms import (
    ATTRACTIVE_FORMS,
    REPULSIVE_FORMS,
    SCALAR,
    Repulsive,
    attractive_form,
    khatib_kernel,
    repulsive_form,
    safe_norm,
)
from potnav.fields.grid import PotentialGrid, potential_grid
from potnav.fields.grid_fields import (
    DEFAULT_RESOLUTION,
    GRID_KINDS,
    Grid,
    GridField,
    GridParams,
    GridSpec,
    harmonic,
    wavefront,
)
from potnav.fields.kinds import KINDS, make_field
from potnav.fields.memory import check_memory, memory_budget
from potnav.fields.navigation import (
    NavigationFunction,
    NavigationParams,
    NavigationSpec,
    navigation_function,
)
from potnav.fields.potentials import (
    PARTS,
    Field,
    FieldParams,
    FieldSpec,
    attractive,
    clearance,
    evaluate_xy,
    gradient,
    gradient_xy,
    potential,
    potential_xy,
    repulsive,
    value_and_gradient_xy,
    value_xy,
)
from potnav.fields.protocol import FieldBase, is_field

__all__ = [
    "CompiledWorld",
    "compile_world",
    "compile_worlds",
    "PAD_DISTANCE",
    "FieldParams",
    "FieldSpec",
    "Field",
    "PARTS",
    "ATTRACTIVE_FORMS",
    "REPULSIVE_FORMS",
    "potential",
    "gradient",
    "evaluate_xy",
    "potential_xy",
    "gradient_xy",
    "value_and_gradient_xy",
    "value_xy",
    "attractive",
    "repulsive",
    "clearance",
    "attractive_form",
    "repulsive_form",
    "Repulsive",
    "khatib_kernel",
    "safe_norm",
    "SCALAR",
    "potential_grid",
    "PotentialGrid",
    "memory_budget",
    "check_memory",
    "FieldBase",
    "is_field",
    "KINDS",
    "make_field",
    "NavigationFunction",
    "NavigationParams",
    "NavigationSpec",
    "navigation_function",
    "Grid",
    "GridField",
    "GridParams",
    "GridSpec",
    "harmonic",
    "wavefront",
    "GRID_KINDS",
    "DEFAULT_RESOLUTION",
]
