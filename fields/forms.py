r"""The formulas of the additive field, each written once.

The field is :math:`U(q) = U_{att}(q - q_{goal}) + F(q - q_{goal}) \sum_i k(\rho_i(q))`:
an attractive form, and a repulsive form made of a kernel :math:`k` of each obstacle's (and
each wall's) clearance :math:`\rho_i` and an optional factor :math:`F` of the offset from
the goal (Ge and Cui's :math:`d^n`). Each piece is a function of plain array operators and
of an array namespace ``xp`` (``where``, ``minimum``, ``maximum``, ``clip``, ``sqrt``):

- the JAX field (:mod:`fields.potentials`) calls it with ``jax.numpy`` and differentiates
  the value automatically (forward mode, :func:`fields.protocol.forward_gradient`);
- the env (:meth:`envs.PotentialNavEnv.field_gradient`) calls it per step with
  :data:`SCALAR` (Python floats, no array dispatch) or NumPy and uses the derivative
  written beside the value, chained with the distances' unit vectors.

Each function returns its value and its derivative together: a form's value and the
derivative it is checked against (``tests/test_fields.py`` compares every registered form
with ``jax.grad`` of its value) sit in one place. Parameters are read by name from
:class:`fields.FieldParams` (``p.zeta``, ``p.rho0``, ...).

A new form is one decorated function here: it is then a choice of ``FieldSpec``, of the
CLI and of the env, with no second edit.

>>> from potnav import fields
>>> v, (gx, gy) = fields.ATTRACTIVE_FORMS["quadratic"](3.0, 4.0, fields.FieldParams(), fields.SCALAR)
>>> v, gx, gy
(12.5, 3.0, 4.0)
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

__all__ = [
    "ATTRACTIVE_FORMS",
    "REPULSIVE_FORMS",
    "Repulsive",
    "SCALAR",
    "attractive_form",
    "repulsive_form",
    "safe_norm",
    "khatib_kernel",
]

#: Attractive forms by name: ``form(dx, dy, p, xp) -> (value, (d/dx, d/dy))`` with
#: ``(dx, dy) = q - q_goal``.
ATTRACTIVE_FORMS: dict[str, Callable] = {}


class Repulsive(NamedTuple):
    """A repulsive form: ``kernel(rho, p, xp) -> (k, dk/drho)`` of one clearance, summed
    over obstacles and walls; ``factor(dx, dy, p, xp) -> (F, (dF/dx, dF/dy))`` multiplies
    the sum (``None``: no factor)."""

    kernel: Callable
    factor: Callable | None = None


#: Repulsive forms by name (:class:`Repulsive`).
REPULSIVE_FORMS: dict[str, Repulsive] = {}


def attractive_form(name: str):
    """Registers ``form(dx, dy, p, xp) -> (value, (gx, gy))`` as the attractive form
    ``name``."""

    def register(form):
        ATTRACTIVE_FORMS[name] = form
        return form

    return register


def repulsive_form(name: str, kernel: Callable, factor: Callable | None = None) -> Repulsive:
    """Registers the repulsive form ``name``: a kernel of the clearance and an optional
    factor of the offset from the goal (see :class:`Repulsive`)."""
    REPULSIVE_FORMS[name] = Repulsive(kernel, factor)
    return REPULSIVE_FORMS[name]


class _Scalar:
    """The array namespace of Python floats: what the env's per-step evaluation uses (a
    NumPy call on a scalar costs about a microsecond; these cost a tenth of that)."""

    sqrt = staticmethod(math.sqrt)
    minimum = staticmethod(min)
    maximum = staticmethod(max)

    @staticmethod
    def clip(x, lo, hi):
        return min(max(x, lo), hi)

    @staticmethod
    def where(condition, x, y):
        return x if condition else y


#: The scalar namespace (``xp``) of the forms: Python floats in, Python floats out.
SCALAR = _Scalar()


def safe_norm(x, y, xp):
    """:math:`\\sqrt{x^2 + y^2}`, 0 at the origin with a finite (zero) gradient there."""
    r2 = x * x + y * y
    pos = r2 > 0
    # Double where: the norm's gradient is NaN at 0 otherwise.
    return xp.where(pos, xp.sqrt(xp.where(pos, r2, 1.0)), 0.0)


def _over(d, xp):
    """1/d, and 0 at d = 0."""
    pos = d > 0
    return xp.where(pos, 1.0 / xp.where(pos, d, 1.0), 0.0)


# -- attractive --------------------------------------------------------------------------------
@attractive_form("quadratic")
def quadratic(dx, dy, p, xp):
    r""":math:`\tfrac12 \zeta d^2`, from :math:`d^2` itself: smooth, Hessian
    :math:`\zeta I` at the goal."""
    zeta = p.zeta
    d2 = dx * dx + dy * dy
    return 0.5 * zeta * d2, (zeta * dx, zeta * dy)


@attractive_form("conic")
def conic(dx, dy, p, xp):
    r""":math:`\zeta d` (its gradient, of norm :math:`\zeta`, is taken as 0 at the goal)."""
    zeta = p.zeta
    d = safe_norm(dx, dy, xp)
    s = zeta * _over(d, xp)
    return zeta * d, (s * dx, s * dy)


@attractive_form("combined")
def combined(dx, dy, p, xp):
    r"""Quadratic within :math:`d^*` of the goal, conic beyond, continuous in value and
    gradient: :math:`\zeta d^* d - \tfrac12 \zeta {d^*}^2` for :math:`d > d^*`."""
    zeta, ds = p.zeta, p.d_star
    d2 = dx * dx + dy * dy
    d = safe_norm(dx, dy, xp)
    near = d <= ds
    value = xp.where(near, 0.5 * zeta * d2, zeta * ds * d - 0.5 * zeta * ds * ds)
    s = xp.where(near, zeta, zeta * ds * _over(d, xp))
    return value, (s * dx, s * dy)


# -- repulsive ---------------------------------------------------------------------------------
def khatib_kernel(rho, p, xp):
    r"""Khatib's kernel :math:`\tfrac12\eta(1/\rho - 1/\rho_0)^2` for :math:`\rho \le
    \rho_0`, 0 beyond, continued along its tangent below :math:`\rho_{min}`; returns the
    value and the slope :math:`dk/d\rho`.

    Clipping to ``[rho_min, rho0]`` makes the value and slope exactly 0 beyond ``rho0`` and
    keeps every division away from 0, with no ``where`` to leak a NaN gradient.
    """
    eta, rho0, rho_min = p.eta, p.rho0, p.rho_min
    rc = xp.clip(rho, rho_min, rho0)
    s = 1.0 / rc - 1.0 / rho0
    value = 0.5 * eta * s * s
    slope = -eta * s / (rc * rc)
    return value + slope * xp.minimum(rho - rho_min, 0.0), slope


def goal_factor(dx, dy, p, xp):
    r"""Ge and Cui's :math:`d^n` (:math:`n` = ``goal_power``) and its gradient
    :math:`n d^{n-2} (q - q_{goal})`, both 0 at the goal."""
    g2 = dx * dx + dy * dy
    pos = g2 > 0
    # Double where: g2 ** (n/2) has an infinite derivative at the goal when n < 2.
    f = xp.where(pos, xp.where(pos, g2, 1.0) ** (0.5 * p.goal_power), 0.0)
    c = p.goal_power * f * _over(g2, xp)
    return f, (c * dx, c * dy)


repulsive_form("khatib", khatib_kernel)
repulsive_form("gnron", khatib_kernel, goal_factor)
