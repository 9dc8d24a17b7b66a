"""A vectorised NumPy gradient descent with the same rules and checks as
``navigation.descend`` (fixed step, safeguard, reached / collision / stall / oscillation
windows): the baseline of ``benchmarks/descent.py``. Finished members are dropped from the
arrays at every step (boolean compaction), the natural NumPy way to stop paying for them.
"""

from __future__ import annotations

import numpy as np

from benchmarks.numpy_field import NumpyField

REACHED, LOCAL_MINIMUM, OSCILLATION, COLLISION, MAX_STEPS = 0, 1, 2, 3, 4


def numpy_descend(
    field: NumpyField,
    starts,
    *,
    step_size=0.01,
    goal_tolerance=0.05,
    gradient_tolerance=1e-3,
    stall_tolerance=1e-3,
    safety=0.5,
    window=32,
    max_steps=1000,
):
    """Returns ``status`` and ``n_steps`` ``[N]``."""
    n = len(starts)
    qx, qy = starts[:, 0].astype(field.dtype).copy(), starts[:, 1].astype(field.dtype).copy()
    gxs, gys = field.goal
    status = np.full(n, -1)
    n_steps = np.zeros(n, int)
    ids = np.arange(n)
    _, (gx, gy), c = field.evaluate(qx, qy)
    px = py = np.zeros(n, field.dtype)
    anchor_x, anchor_y = qx.copy(), qy.copy()
    t1 = np.zeros(n, field.dtype)
    t2 = np.zeros(n, field.dtype)
    nrev = np.zeros(n, int)
    bpos = np.zeros(n, int)
    for k in range(max_steps):
        if len(ids) == 0:
            break
        dx, dy = -step_size * gx, -step_size * gy
        step = np.hypot(dx, dy)
        cap = safety * np.maximum(c, 0)
        scale = np.where(step > cap, cap / np.where(step > 0, step, 1), 1)
        dx, dy, step = dx * scale, dy * scale, step * scale
        qx, qy = qx + dx, qy + dy
        _, (gx, gy), c = field.evaluate(qx, qy)
        rev = (dx * px + dy * py) < -0.5 * step * np.hypot(px, py)
        first = bpos < window // 2
        t1 = t1 + np.where(first, step, 0)
        t2 = t2 + np.where(first, 0, step)
        nrev = nrev + rev
        bpos = bpos + 1
        closes = bpos >= window
        travel = t1 + t2
        net = np.hypot(qx - anchor_x, qy - anchor_y)
        osc = (
            closes
            & (4 * nrev >= window)
            & (net <= 0.25 * travel)
            & (travel > stall_tolerance)
            & (t2 >= 0.45 * t1)
        )
        stuck = (np.hypot(gx, gy) <= gradient_tolerance) | (closes & (travel <= stall_tolerance))
        reached = np.hypot(qx - gxs, qy - gys) <= goal_tolerance
        new = np.select(
            [c <= 0, reached, stuck, osc], [COLLISION, REACHED, LOCAL_MINIMUM, OSCILLATION], -1
        )
        if k + 1 == max_steps:
            new = np.where(new < 0, MAX_STEPS, new)
        n_steps[ids] += 1
        anchor_x = np.where(closes, qx, anchor_x)
        anchor_y = np.where(closes, qy, anchor_y)
        t1, t2, nrev, bpos = (np.where(closes, 0, a) for a in (t1, t2, nrev, bpos))
        px, py = dx, dy
        fin = new >= 0
        if fin.any():
            status[ids[fin]] = new[fin]
            keep = ~fin
            ids, qx, qy, gx, gy, c, px, py = (a[keep] for a in (ids, qx, qy, gx, gy, c, px, py))
            anchor_x, anchor_y, t1, t2, nrev, bpos = (
                a[keep] for a in (anchor_x, anchor_y, t1, t2, nrev, bpos)
            )
    return status, n_steps
