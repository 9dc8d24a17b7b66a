"""JAX potentials over a compiled polygon world: distances, attractive, repulsive, total.

>>> import fields
>>> field = fields.Field("u_trap")
>>> g = field.gradient([[2.0, 5.0], [3.0, 5.0]])
>>> g.shape
(2, 2)
"""

from fields.compiled import PAD_DISTANCE, CompiledWorld, compile_world, compile_worlds
from fields.grid import PotentialGrid, potential_grid
from fields.memory import check_memory, memory_budget
from fields.forms import (
    ATTRACTIVE_FORMS, REPULSIVE_FORMS, SCALAR, Repulsive, attractive_form, khatib_kernel,
    repulsive_form, safe_norm,
)
from fields.potentials import (
    PARTS, Field, FieldParams, FieldSpec, attractive, clearance, evaluate_xy, gradient, gradient_xy,
    potential, potential_xy, repulsive, value_and_gradient_xy, value_xy,
)

__all__ = [
    "CompiledWorld", "compile_world", "compile_worlds", "PAD_DISTANCE",
    "FieldParams", "FieldSpec", "Field", "PARTS", "ATTRACTIVE_FORMS", "REPULSIVE_FORMS",
    "potential", "gradient", "evaluate_xy", "potential_xy", "gradient_xy", "value_and_gradient_xy", "value_xy", "attractive", "repulsive", "clearance",
    "attractive_form", "repulsive_form", "Repulsive", "khatib_kernel", "safe_norm", "SCALAR",
    "potential_grid", "PotentialGrid", "memory_budget", "check_memory",
]
