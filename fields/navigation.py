r"""Navigation functions (Rimon and Koditschek 1992) over a compiled world.

Notation: :math:`\gamma(q) = \|q - q_{goal}\|^2`; for each obstacle an obstacle function
:math:`\beta_i(q)`, zero on its boundary and positive outside; :math:`\beta = \prod_i \beta_i`
(the wall's :math:`\beta_0` included), normalised to 1 at the goal (divided by
:math:`\beta(q_{goal})`: obstacle functions are defined up to a positive factor, and this
one keeps the field's scale the same for every :math:`\kappa`); :math:`\kappa > 0`. The
navigation function is

.. math::

   \varphi(q) = \frac{\gamma}{(\gamma^\kappa + \beta)^{1/\kappa}} \in [0, 1),

zero at the goal and 1 on every boundary. Obstacle functions, with :math:`\rho` the
clearance (signed distance minus the robot radius, metres), so that every obstacle is
inflated by the robot:

* circle of radius :math:`r_i`: :math:`\beta_i = \|q - c_i\|^2 - (r_i + r)^2 = \rho (\rho + 2R_i)`,
  :math:`R_i = r_i + r` (exact, as in the paper);
* disk workspace of radius :math:`R_0`: :math:`\beta_0 = (R_0 - r)^2 - \|q - c_0\|^2 =
  \rho (2R_0' - \rho)`, :math:`R_0' = R_0 - r` (exact: with circles only, this is the
  paper's sphere world, for which a :math:`\kappa` exists above which :math:`\varphi` has no
  spurious minimum);
* polygon: :math:`\beta_i = \rho_i`, its exact signed clearance; a rectangular workspace
  contributes one factor per side, :math:`\beta_w = \rho_w` (the clearance to that side).
  The guarantee is then gone: the minima atlas is how a user finds out.

Numerics. At large :math:`\kappa`, :math:`\varphi` rounds to 1 almost everywhere in float32
and its gradient vanishes, so planners descend on

.. math::

   U(q) = -\log(1 - \varphi(q)),

a monotone function of :math:`\varphi` (the same critical points, the same Hessian
signature at them), computed in logarithms throughout: with
:math:`x = \log\beta - \kappa \log\gamma` (a sum of logs, never a product),
:math:`\log\varphi = -\mathrm{softplus}(x)/\kappa = -s` and :math:`U = -\log(1 - e^{-s})`,
evaluated by the branch that is exact for small and for large :math:`s`. Near the goal
:math:`U \approx \varphi \approx \gamma` (a quadratic bowl, :math:`\beta \approx 1`); far from it
:math:`U \approx \kappa\log\gamma - \log\beta + \log\kappa` (well scaled for every
:math:`\kappa`); at a boundary :math:`U \to \infty` like :math:`-\log\rho`. Below
``rho_min`` (touching or inside an obstacle) each :math:`\log\beta_i` continues along its
tangent, so :math:`U` stays finite and its negative gradient points out of the obstacle.

The range of :math:`\kappa` where descent works. Behind an obstacle (on its side away from
the goal, at distance :math:`d` from it) the attraction pushes into the obstacle with slope
about :math:`2\kappa/d`, and below ``rho_min`` the repulsion holds back with slope about
:math:`1/\rho_{min}` only (the tangent). For

.. math:: \kappa > \kappa_{max} = \min_i \frac{d_i}{2\rho_{min}},

:math:`d_i` the distance from the goal to obstacle :math:`i`'s far side (for a circle
:math:`\|c_i - q_{goal}\| + r_i + r`), :math:`U` falls into that obstacle: a descent that
comes round it is pressed against it, the safeguard shortens its steps to nothing, and it
stops there with a gradient that does not vanish (the minima atlas calls it a ``stall``
against an obstacle, not a critical point). On ``sphere_world`` (:math:`d = 3.58` m behind
the disk at (6.2, 3.4); :math:`\kappa_{max} \approx 180` at the default ``rho_min`` of
1 cm): every start of a 21 x 21 atlas reaches at :math:`\kappa` = 150, 5.5% stall at 200,
22% at 300 and 39-40% from 1000 to 10⁶; with ``rho_min`` = 1 mm the limit is ten
times higher (97.6% reach at 1000, 8% stall at 2000). The accepted range is wider (any
positive :math:`\kappa` that float32 holds): a larger one is legal and stalls, as the atlas
shows; for descent keep :math:`\kappa\,\rho_{min}` below about half the distance from the
goal to the nearest obstacle's far side.
"""

from __future__ import annotations

import dataclasses
import functools
import os
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from potnav import worlds
from potnav.fields.compiled import compile_world
from potnav.fields.distance import (
    disk_distance,
    expand,
    obstacle_distances,
    obstacle_sum,
    wall_clearances,
)
from potnav.fields.params import NavigationParams
from potnav.fields.protocol import FieldBase
from potnav.worlds.checks import positive

__all__ = ["NavigationSpec", "NavigationFunction", "navigation_function"]


@dataclasses.dataclass(frozen=True)
class NavigationSpec:
    """Static settings of a navigation function: none yet but its kind."""

    kind: str = "navigation"


def _log_obstacle(rho, a, b, rho_min):
    """:math:`\\log\\beta` for :math:`\\beta = \\rho (a + b \\rho)`, continued along its
    tangent below ``rho_min`` (finite inside obstacles; the max keeps the unused branch's
    derivative finite)."""
    rs = jnp.maximum(rho, rho_min)
    m = a + b * rs
    lb = jnp.log(rs) + jnp.log(m)
    slope = 1.0 / rs + b / m
    return jnp.where(rho >= rho_min, lb, lb + slope * (rho - rho_min))


def log_beta(qx, qy, world, rho_min):
    """:math:`\\log\\beta(q)`: the sum of every obstacle's and the wall's log obstacle
    function (padded slots contribute 0)."""
    nb = qx.ndim
    r = world.robot_radius
    rp, rc = obstacle_distances(qx, qy, world)
    one, zero = jnp.ones((), qx.dtype), jnp.zeros((), qx.dtype)
    polys = jnp.where(expand(world.poly_mask, nb), _log_obstacle(rp - r, one, zero, rho_min), 0.0)
    big_r = expand(world.circle_radius, nb) + r
    circles = jnp.where(
        expand(world.circle_mask, nb), _log_obstacle(rc - r, 2.0 * big_r, one, rho_min), 0.0
    )
    total = obstacle_sum(polys) + obstacle_sum(circles)
    r0 = world.disk[2] - r
    disk = _log_obstacle(disk_distance(qx, qy, world.disk) - r, 2.0 * r0, -one, rho_min)
    box = sum(_log_obstacle(w - r, one, zero, rho_min) for w in wall_clearances(qx, qy, world))
    return total + jnp.where(world.is_disk, disk, box)


def _log_softplus(x):
    """:math:`\\log(\\log(1 + e^x))`, exact where softplus underflows (``x`` < -30: it is
    ``x`` to within :math:`e^x/2`)."""
    xs = jnp.maximum(x, -30.0)
    return jnp.where(x < -30.0, x, jnp.log(jax.nn.softplus(xs)))


def descent_form(x, kappa):
    """:math:`U = -\\log(1 - e^{-s})`, :math:`s = \\mathrm{softplus}(x)/\\kappa`, for
    :math:`x = \\log\\beta - \\kappa\\log\\gamma`: exact for every ``x`` in float32."""
    ls = _log_softplus(x) - jnp.log(kappa)  # log s, never underflowing
    s = jnp.exp(ls)
    big, mid = s > np.log(2.0), s > 1e-4
    s_big = jnp.where(big, s, 1.0)
    s_mid = jnp.where(mid & ~big, s, 0.5)
    log_1m = jnp.where(
        big,
        jnp.log1p(-jnp.exp(-s_big)),  # 1 - e^-s near 1
        jnp.where(
            mid,
            jnp.log(-jnp.expm1(-s_mid)),  # moderate s
            ls - 0.5 * s,
        ),
    )  # tiny s: log s - s/2
    return -log_1m


#: rho_min for beta at the goal (which is free; this only keeps the log finite there).
_GOAL_RHO_MIN = 1e-6
#: The squared distance to the goal below which it counts as 0 (log stays finite).
_TINY_GAMMA = 1e-30


def log_phi_terms(qx, qy, world, params):
    """``x`` = :math:`\\log\\beta - \\kappa \\log\\gamma` at the points."""
    dx, dy = qx - world.goal[0], qy - world.goal[1]
    g2 = dx * dx + dy * dy
    # Double where: log has an infinite derivative at 0 (the goal itself).
    ok = g2 > _TINY_GAMMA
    log_gamma = jnp.where(ok, jnp.log(jnp.where(ok, g2, 1.0)), np.log(_TINY_GAMMA))
    # beta / beta(q_goal): U is then about |q - q_goal|^2 near the goal for every kappa.
    # (The goal is free: its beta needs no continuation, so one rho_min serves every member.)
    log_beta_goal = log_beta(world.goal[0], world.goal[1], world, _GOAL_RHO_MIN)
    return log_beta(qx, qy, world, params.rho_min) - log_beta_goal - params.kappa * log_gamma


@functools.partial(
    jax.tree_util.register_dataclass, data_fields=["world", "params"], meta_fields=["spec"]
)
@dataclasses.dataclass(frozen=True)
class NavigationFunction(FieldBase):
    """A navigation function over a world (see the module docstring); its potential is the
    descent form :math:`U = -\\log(1 - \\varphi)`, and ``part="phi"`` gives
    :math:`\\varphi` itself.

    Examples:
      >>> from potnav import fields
      >>> nf = fields.navigation_function("sphere_world", kappa=6.0)
      >>> round(float(nf.potential([8.6, 5.0])), 6)  # the goal
      0.0
      >>> float(nf.potential([5.0, 8.0], part="phi"))  # phi has rounded to 1 in float32 ...
      1.0
      >>> round(float(nf.potential([5.0, 8.0])), 2)   # ... the descent form has not
      21.46
    """

    world: Any
    params: Any = NavigationParams()
    spec: NavigationSpec = NavigationSpec()

    parts = ("total", "phi")
    swept = "kappa"
    kind = "navigation"

    def __post_init__(self):
        if isinstance(self.world, (str, os.PathLike, worlds.World)):
            object.__setattr__(self, "world", compile_world(self.world))
            if isinstance(self.params, NavigationParams):
                self.params.validate(self.world.bounds.dtype)

    def value_xy(self, qx, qy, part="total"):
        x = log_phi_terms(qx, qy, self.world, self.params)
        if part == "phi":
            return jnp.exp(-jax.nn.softplus(x) / self.params.kappa)
        return descent_form(x, self.params.kappa)

    def with_goal(self, goal) -> NavigationFunction:
        """The same field aiming at ``goal`` (traced: no rebuild, no recompilation)."""
        return dataclasses.replace(self, world=self.world._replace(goal=self.checked_goal(goal)))


def navigation_function(
    world,
    kappa=NavigationParams._field_defaults["kappa"],
    rho_min=NavigationParams._field_defaults["rho_min"],
) -> NavigationFunction:
    """The navigation function of ``world`` (a :class:`worlds.World`, a name or a path) with
    exponent ``kappa``: a :class:`NavigationFunction`.

    Raises:
      worlds.ParameterError: ``kappa`` or ``rho_min`` not positive and finite.
    """
    if not isinstance(kappa, jax.core.Tracer):
        positive("navigation_function", "kappa", kappa, array=True)
    return NavigationFunction(world, NavigationParams(kappa=kappa, rho_min=rho_min))
