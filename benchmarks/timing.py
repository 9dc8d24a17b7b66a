"""TOPP beside TOPP-RA: ``python -m benchmarks.timing``.

For paths of 100 and 1,000 points (the issue's zig-zag, and seeded random walks with a
persistent heading), one run, a table: the wall time and the duration of
``time_parameterise(profile="topp")`` (TOPP-RA's passes with both-sided acceleration bounds,
grid refinement, an exact limit report) beside the ``toppra`` package used the standard
way on the same curves (its stock constraints on the grid it proposes; its limits hold at
grid points only), our exact peak |a| over a_max, and toppra's duration once its timing,
composed exactly as ours is, is stretched until the exact report holds ("exact").
"""

from __future__ import annotations

import time

import numpy as np

from potnav.navigation.timing import time_parameterise
from potnav.navigation.timing import topp as T

V, A = 0.8, 1.5


def zigzag(n):
    x = np.linspace(0, 4 * n / 400, n)
    return np.stack([x, 0.3 * np.sign(np.sin(9 * x)) * np.minimum(1, 5 * np.abs(np.sin(9 * x)))], 1)


def walk(n, seed):
    rng = np.random.default_rng(seed)
    heading = np.cumsum(rng.normal(scale=0.6, size=n - 1))
    step = rng.uniform(0.02, 1.0, n - 1)[:, None]
    return np.concatenate(
        [[[0.0, 0.0]], np.cumsum(step * np.stack([np.cos(heading), np.sin(heading)], 1), 0)]
    )


def toppra_stock(path):
    """(wall time, duration, duration made exact) of stock toppra on our curves and grid."""
    v, a = np.array([V, V]), np.array([A, A])
    t0 = time.perf_counter()
    d = T.toppra_duration(path, v, a)
    elapsed = time.perf_counter() - t0
    return elapsed, d, T.toppra_duration(path, v, a, exact=True)


def main():
    rows = []
    for n in (100, 1000):
        for name, path in (("zigzag", zigzag(n)), ("walk", walk(n, 0))):
            t0 = time.perf_counter()
            tr = time_parameterise(path, v_max=V, a_max=A, profile="topp")
            ours = time.perf_counter() - t0
            peak = float(np.max(tr.limits().a / A))
            t_ra, d_ra, d_exact = toppra_stock(path)
            rows.append((n, name, ours, tr.duration, peak, t_ra, d_ra, d_exact))
    print(
        f"{'points':>6} {'path':>7} | {'topp s':>7} {'duration':>9} {'|a|/a_max':>9} | "
        f"{'toppra s':>8} {'duration':>9} {'exact':>9} | {'ratio':>6}"
    )
    for n, name, ours, d, pk, t_ra, d_ra, d_exact in rows:
        print(
            f"{n:>6} {name:>7} | {ours:7.2f} {d:9.2f} {pk:9.4f} | {t_ra:8.2f} {d_ra:9.2f} "
            f"{d_exact:9.2f} | {d / d_ra:6.3f}"
        )


if __name__ == "__main__":
    main()
