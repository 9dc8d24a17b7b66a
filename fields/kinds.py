"""Every field kind by name, and one builder: what the CLI's ``--field`` and the env's
``field=`` read.

>>> from potnav import fields
>>> fields.KINDS
('khatib', 'gnron', 'navigation', 'harmonic', 'wavefront')
>>> fields.make_field("navigation", "sphere_world", kappa=8.0).params.kappa
8.0
"""

from __future__ import annotations

from potnav.fields.grid_fields import harmonic, wavefront
from potnav.fields.navigation import navigation_function
from potnav.fields.params import (
    ADDITIVE_KINDS,
    DEFAULT_RESOLUTION,
    KINDS,
    FieldParams,
    FieldSpec,
    NavigationParams,
)
from potnav.fields.potentials import Field
from potnav.worlds.checks import fail, one_of

__all__ = ["make_field"]


#: The options each kind takes (beyond the world).
OPTIONS = {
    "khatib": ("params", "spec"),
    "gnron": ("params", "spec"),
    "navigation": ("kappa", "rho_min"),
    "harmonic": ("resolution", "goal_slope"),
    "wavefront": ("resolution", "goal_slope"),
}


def make_field(
    kind: str,
    world,
    *,
    params: FieldParams | None = None,
    spec: FieldSpec | None = None,
    kappa: float | None = None,
    rho_min: float | None = None,
    resolution: float | None = None,
    goal_slope: float | None = None,
):
    """The field of ``kind`` (one of :data:`KINDS`) on ``world``, with that kind's options;
    an option of another kind is refused, not ignored.

    ``khatib`` and ``gnron`` are :class:`fields.Field` (``params``, and ``spec`` whose
    repulsive form the kind names; ``spec.repulsive`` must agree), ``navigation`` a
    :class:`fields.NavigationFunction` (``kappa``, ``rho_min``), ``harmonic`` and
    ``wavefront`` a :class:`fields.GridField` (``resolution`` metres, ``goal_slope``).
    """
    one_of("make_field", "kind", kind, KINDS)
    given = {
        k: v
        for k, v in dict(
            params=params,
            spec=spec,
            kappa=kappa,
            rho_min=rho_min,
            resolution=resolution,
            goal_slope=goal_slope,
        ).items()
        if v is not None
    }
    for name in given:
        if name not in OPTIONS[kind]:
            fail(
                "make_field",
                name,
                f"None for the {kind} field (its options: {', '.join(OPTIONS[kind])})",
                given[name],
            )
    if kind in ADDITIVE_KINDS:
        spec = spec or FieldSpec(repulsive=kind)
        if spec.repulsive != kind:
            fail("make_field", "spec.repulsive", f"{kind!r} for the {kind} field", spec.repulsive)
        return Field(world, params or FieldParams(), spec)
    if kind == "navigation":
        d = NavigationParams()
        return navigation_function(
            world, d.kappa if kappa is None else kappa, d.rho_min if rho_min is None else rho_min
        )
    build = harmonic if kind == "harmonic" else wavefront
    return build(
        world,
        DEFAULT_RESOLUTION if resolution is None else resolution,
        goal_slope=1.0 if goal_slope is None else goal_slope,
    )
