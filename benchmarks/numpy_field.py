"""A vectorised NumPy implementation of the default potential and its closed-form gradient:
the baseline that ``benchmarks/fields.py`` measures JAX against (and checks it agrees with).

Same field as ``fields`` with ``FieldSpec()`` (combined attraction, Khatib repulsion, each
of the four walls repels): polygons as padded edge arrays ``[P, M]``, points ``[N]`` in the last axis, every
step one NumPy operation over ``[P, M, N]``.
"""

from __future__ import annotations

import numpy as np


class NumpyField:
    def __init__(self, compiled, params, dtype=np.float32):
        f = lambda x: np.asarray(x, dtype)  # noqa: E731
        a, b = f(compiled.edge_a), f(compiled.edge_b)
        self.ax, self.ay = a[..., 0, None], a[..., 1, None]
        self.dx, self.dy = b[..., 0, None] - self.ax, b[..., 1, None] - self.ay
        self.by = b[..., 1, None]
        len2 = self.dx**2 + self.dy**2
        self.inv = np.where(len2 > 0, 1 / np.where(len2 > 0, len2, 1), 0).astype(dtype)
        self.pmask = np.asarray(compiled.poly_mask)[:, None]
        self.cc, self.cr = f(compiled.circle_center), f(compiled.circle_radius)[:, None]
        self.cmask = np.asarray(compiled.circle_mask)[:, None]
        self.bounds, self.goal = f(compiled.bounds), f(compiled.goal)
        self.r = dtype(compiled.robot_radius)
        self.p = {k: dtype(v) for k, v in params._asdict().items()}
        self.dtype = dtype

    def _kernel(self, rho):
        p = self.p
        rc = np.clip(rho, p["rho_min"], p["rho0"])
        s = 1 / rc - 1 / p["rho0"]
        slope = -p["eta"] * s / (rc * rc)
        value = 0.5 * p["eta"] * s * s + slope * np.minimum(rho - p["rho_min"], 0)
        return value, slope  # slope is dk/drho

    def value_and_gradient(self, qx, qy):
        """U ``[N]`` and (gx, gy) ``[N]`` each, for points ``qx``, ``qy`` ``[N]``."""
        u, g, _ = self.evaluate(qx, qy)
        return u, g

    def evaluate(self, qx, qy):
        """U, (gx, gy) and the clearance, each ``[N]``, from one pass over the edges."""
        p = self.p
        # Attraction (combined).
        ex, ey = qx - self.goal[0], qy - self.goal[1]
        d = np.sqrt(ex * ex + ey * ey)
        inner = d <= p["d_star"]
        u = np.where(
            inner,
            0.5 * p["zeta"] * d * d,
            p["zeta"] * p["d_star"] * d - 0.5 * p["zeta"] * p["d_star"] ** 2,
        )
        scale = np.where(inner, p["zeta"], p["zeta"] * p["d_star"] / np.where(d > 0, d, 1))
        gx, gy = scale * ex, scale * ey
        # Polygons: [P, M, N].
        px, py = qx - self.ax, qy - self.ay
        t = np.clip((px * self.dx + py * self.dy) * self.inv, 0, 1)
        rx, ry = px - t * self.dx, py - t * self.dy
        d2 = rx * rx + ry * ry
        k = np.argmin(d2, axis=1)[:, None]
        d2min = np.take_along_axis(d2, k, 1)[:, 0]
        ox, oy = np.take_along_axis(rx, k, 1)[:, 0], np.take_along_axis(ry, k, 1)[:, 0]
        hits = ((self.ay > qy) != (self.by > qy)) & (
            ((self.dx * py - self.dy * px) > 0) == (self.dy > 0)
        )
        sign = np.where(np.sum(hits, axis=1) % 2 == 1, -1, 1).astype(self.dtype)
        dist = np.sqrt(d2min)
        value, slope = self._kernel(sign * dist - self.r)
        value, slope = np.where(self.pmask, value, 0), np.where(self.pmask, slope, 0)
        coef = slope * sign / np.where(dist > 0, dist, 1)
        u = u + value.sum(0)
        gx, gy = gx + (coef * ox).sum(0), gy + (coef * oy).sum(0)
        clearance = np.min(np.where(self.pmask, sign * dist, np.inf), axis=0)
        # Circles: [C, N].
        cx, cy = qx - self.cc[:, 0, None], qy - self.cc[:, 1, None]
        cd = np.sqrt(cx * cx + cy * cy)
        value, slope = self._kernel(cd - self.cr - self.r)
        value, slope = np.where(self.cmask, value, 0), np.where(self.cmask, slope, 0)
        coef = slope / np.where(cd > 0, cd, 1)
        u = u + value.sum(0)
        gx, gy = gx + (coef * cx).sum(0), gy + (coef * cy).sum(0)
        clearance = np.minimum(
            clearance, np.min(np.where(self.cmask, cd - self.cr, np.inf), axis=0)
        )
        # Walls (points inside the bounds): each side its own term.
        xmin, ymin, xmax, ymax = self.bounds
        sides = np.stack([qx - xmin, xmax - qx, qy - ymin, ymax - qy])
        value, slope = self._kernel(sides - self.r)
        clearance = np.minimum(clearance, np.min(sides, axis=0)) - self.r
        return (u + value.sum(0), (gx + slope[0] - slope[1], gy + slope[2] - slope[3]), clearance)
