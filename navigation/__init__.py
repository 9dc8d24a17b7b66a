"""Navigation: gradient-descent planners on potential fields (``navigation.planning``, JAX)
and trajectory timing (``navigation.timing``, NumPy/SciPy, any number of axes).

The two halves load apart: ``from potnav.navigation import timing`` (or a timing name from here) loads
no JAX; the planning names load :mod:`navigation.planning`, and JAX, on first use (PEP 562).

>>> from potnav import fields, navigation
>>> r = navigation.descend(fields.Field("open"), [1.5, 1.5])
>>> r.outcome.name
'REACHED'
>>> tr = navigation.time_parameterise(r.path[: int(r.n_steps) + 1], v_max=0.5, a_max=0.5)
>>> tr.limits().within(0.5, 0.5)
True
"""

from potnav.navigation import planning as _planning  # (light: both load their names lazily)
from potnav.navigation import timing as _timing
from potnav.worlds.lazy import lazy_names

__getattr__, __dir__, __all__ = lazy_names(
    __name__, {"planning": tuple(_planning.__all__), "timing": tuple(_timing.__all__)}, globals()
)
