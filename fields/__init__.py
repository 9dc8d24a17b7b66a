"""JAX potentials over a compiled polygon world behind one field protocol: the additive
attractive + repulsive field (Khatib, Ge-Cui), navigation functions, and the harmonic and
wavefront grid fields.

>>> from potnav import fields
>>> field = fields.Field("u_trap")
>>> g = field.gradient([[2.0, 5.0], [3.0, 5.0]])
>>> g.shape
(2, 2)

Names load from their modules on first use: ``from potnav import fields`` loads no JAX
until a name that needs it is used (:mod:`fields.params` and :mod:`fields.forms` need none).
"""

from potnav.worlds.lazy import lazy_names

__getattr__, __dir__, __all__ = lazy_names(
    __name__,
    {
        "compiled": ("CompiledWorld", "compile_world", "compile_worlds", "PAD_DISTANCE"),
        "params": (
            "FieldParams",
            "FieldSpec",
            "PARTS",
            "NavigationParams",
            "KINDS",
            "GRID_KINDS",
            "ADDITIVE_KINDS",
            "DEFAULT_RESOLUTION",
            "grid_shape",
        ),
        "potentials": (
            "Field",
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
        ),
        "forms": (
            "ATTRACTIVE_FORMS",
            "REPULSIVE_FORMS",
            "attractive_form",
            "repulsive_form",
            "Repulsive",
            "khatib_kernel",
            "safe_norm",
            "SCALAR",
        ),
        "grid": ("potential_grid", "PotentialGrid"),
        "memory": ("memory_budget", "check_memory"),
        "protocol": ("FieldBase", "is_field"),
        "kinds": ("make_field",),
        "navigation": ("NavigationFunction", "NavigationSpec", "navigation_function"),
        "grid_fields": ("Grid", "GridField", "GridParams", "GridSpec", "harmonic", "wavefront"),
        "buckets": ("bucket",),
    },
    globals(),
)
