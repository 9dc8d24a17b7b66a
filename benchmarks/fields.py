"""Gradient evaluations per second of the potential on ``cluttered`` (20 boxes, 80 edges).

16,384 points, 100 gradient-descent updates inside one jitted loop (so that dispatch is not
what is measured), beside the vectorised NumPy implementation of the same potential in
``benchmarks/numpy_field.py``. Run: ``python benchmarks/fields.py`` (or ``make bench``).
Target (issue 2): at least 8 M gradient evaluations per second, and 8 times NumPy.

A second table (issue 12): every field kind's gradient evaluations per second on the same
points (``field.gradient_xy`` in the same jitted loop), and the grid fields' build times at
0.05 m and 0.02 m (median of three builds after one that compiles the node clearances).
"""

from __future__ import annotations

import os
import sys
import time

# This file is called fields.py, like the package it measures: put the repository, not
# this folder, first on the path.
sys.path[0] = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

import jax
import jax.numpy as jnp
import numpy as np

from benchmarks.numpy_field import NumpyField
from potnav import fields

N_POINTS = 16_384
N_STEPS = 100
STEP = 1e-3


def best_of(fn, repeats=5):
    fn()  # compile / warm up
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def main():
    cw = fields.compile_world("cluttered")
    params, spec = fields.FieldParams(), fields.FieldSpec()
    rng = np.random.default_rng(0)
    q = rng.uniform(0.5, 9.5, size=(N_POINTS, 2)).astype(np.float32)
    # Keep the points in free space so every method follows the same smooth field.
    q = q[np.asarray(fields.clearance(q, cw)) > 0.05]
    q = np.concatenate([q] * (N_POINTS // len(q) + 1))[:N_POINTS]
    n_edges = int(np.asarray(cw.poly_mask).sum()) * cw.edge_a.shape[1]

    @jax.jit
    def loop_xy(qxy, params):
        def body(_, qxy):
            return qxy - STEP * fields.gradient_xy(qxy, cw, params, spec)

        return jax.lax.fori_loop(0, N_STEPS, body, qxy)

    @jax.jit
    def loop_n2(q, params):
        def body(_, q):
            return q - STEP * fields.gradient(q, cw, params, spec)

        return jax.lax.fori_loop(0, N_STEPS, body, q)

    @jax.jit
    def loop_naive(q, params):
        # vmap(jax.grad(potential)) of one point, batch first: the naive formulation.
        g = jax.vmap(jax.grad(lambda p: fields.potential(p, cw, params, spec)))

        def body(_, q):
            return q - STEP * g(q)

        return jax.lax.fori_loop(0, N_STEPS, body, q)

    ref = NumpyField(cw, params)

    def numpy_loop():
        qx, qy = q[:, 0].copy(), q[:, 1].copy()
        for _ in range(N_STEPS):
            _, (gx, gy) = ref.value_and_gradient(qx, qy)
            qx, qy = qx - STEP * gx, qy - STEP * gy
        return qx, qy

    # The two implementations agree before anything is timed.
    _, (gx, gy) = ref.value_and_gradient(q[:, 0], q[:, 1])
    g = np.asarray(fields.gradient(q, cw, params, spec))
    err = np.max(
        np.linalg.norm(g - np.stack([gx, gy], -1), axis=1) / (1 + np.linalg.norm(g, axis=1))
    )
    assert err < 1e-3, f"NumPy and JAX gradients disagree: {err}"

    qxy = jnp.asarray(q.T)
    qj = jnp.asarray(q)
    evals = N_POINTS * N_STEPS
    rows = [
        (
            "jax gradient_xy, points [2, N]",
            best_of(lambda: loop_xy(qxy, params).block_until_ready()),
        ),
        ("jax gradient, points [N, 2]", best_of(lambda: loop_n2(qj, params).block_until_ready())),
        (
            "jax vmap(grad(potential)) (naive)",
            best_of(lambda: loop_naive(qj, params).block_until_ready(), 2),
        ),
        ("numpy, vectorised [P, M, N]", best_of(numpy_loop, 2)),
    ]
    numpy_rate = evals / rows[-1][1]
    print(
        f"cluttered: {n_edges} polygon edges + walls, {N_POINTS} points x {N_STEPS} steps, "
        f"{jax.devices()[0].platform}, {os.cpu_count()} cores, float32"
    )
    print(f"{'implementation':40s} {'seconds':>9s} {'M grad/s':>9s} {'x numpy':>8s}")
    for name, t in rows:
        rate = evals / t
        print(f"{name:40s} {t:9.4f} {rate / 1e6:9.2f} {rate / numpy_rate:8.1f}")
    print(f"max relative gradient difference JAX vs NumPy: {err:.1e}")
    kinds_table(q)


def kinds_table(q):
    """Gradient evaluations per second of every field kind, and grid build times."""
    w = "cluttered"
    qxy = jnp.asarray(q.T)
    evals = N_POINTS * N_STEPS
    print()
    print(
        f"{'field kind':12s} {'seconds':>9s} {'M grad/s':>9s} {'build 0.05 m [s]':>17s} "
        f"{'build 0.02 m [s]':>17s}"
    )
    for kind in fields.KINDS:
        builds = []
        if kind in fields.GRID_KINDS:
            for h in (0.05, 0.02):
                fields.make_field(kind, w, resolution=h)  # compiles the clearance at this size
                times = []
                for _ in range(3):
                    t = time.perf_counter()
                    f = fields.make_field(kind, w, resolution=h)
                    times.append(time.perf_counter() - t)
                builds.append(float(np.median(times)))
            f = fields.make_field(kind, w)
        else:
            f = fields.make_field(kind, w)

        @jax.jit
        def loop(qxy, f):
            def body(_, qxy):
                return qxy - STEP * f.gradient_xy(qxy)

            return jax.lax.fori_loop(0, N_STEPS, body, qxy)

        t = best_of(lambda: loop(qxy, f).block_until_ready(), 3)
        b = [f"{x:17.3f}" for x in builds] or [f"{'-':>17s}"] * 2
        print(f"{kind:12s} {t:9.4f} {evals / t / 1e6:9.2f} {b[0]} {b[1]}")


def large_world_table(n_points=16_384, n_steps=20):
    """The 10,000-edge world (``worlds.large_world``, issue 31): what compiling it and its
    near-obstacle grid cost, and the gradient through the grid beside every edge (the
    all-edges rate on 1,024 points and one step: it is that slow) and beside cluttered's."""
    from potnav import worlds
    from potnav.fields import near

    t = time.perf_counter()
    w = worlds.large_world()
    t_gen = time.perf_counter() - t
    t = time.perf_counter()
    cw0 = fields.compile_world(w, near=False)
    t_compile = time.perf_counter() - t
    t = time.perf_counter()
    grid = near.build_near(cw0, fields.compiled.default_reach(w.robot_radius))
    t_grid = time.perf_counter() - t
    cw = cw0._replace(near=grid)
    rng = np.random.default_rng(0)
    q = worlds.sample_free(w, n_points, rng, margin=0.05)

    def rate(world, n, steps):
        f = fields.Field(world)
        qxy = jnp.asarray(q[:n].T, jnp.float32)

        @jax.jit
        def loop(qxy, f):
            return jax.lax.fori_loop(0, steps, lambda _, p: p - STEP * f.gradient_xy(p), qxy)

        return n * steps / best_of(lambda: loop(qxy, f).block_until_ready(), 3)

    near_rate, all_rate = rate(cw, n_points, n_steps), rate(cw0, 1024, 1)
    cl = fields.compile_world("cluttered")
    qc = jnp.asarray(
        worlds.sample_free(worlds.load("cluttered"), n_points, rng, margin=0.05).T, jnp.float32
    )
    fc = fields.Field(cl)

    @jax.jit
    def loop_c(qxy, f):
        return jax.lax.fori_loop(0, n_steps, lambda _, p: p - STEP * f.gradient_xy(p), qxy)

    cl_rate = n_points * n_steps / best_of(lambda: loop_c(qc, fc).block_until_ready(), 3)
    n_edges = sum(
        0 if o.is_circle else sum(len(r.coords) - 1 for r in [o.shape.exterior, *o.shape.interiors])
        for o in w.obstacles
    )
    print()
    print(
        f"large_world: {len(w.obstacles)} obstacles, {n_edges} edges, "
        f"{cw.n_polygons} x {cw.edge_a.shape[1]} edge slots; generated in {t_gen:.2f} s, "
        f"compiled in {t_compile:.2f} s, grid built in {t_grid:.2f} s ({near.describe(grid)})"
    )
    print(f"{'gradients':40s} {'M grad/s':>9s}")
    print(f"{'large_world, through the grid':40s} {near_rate / 1e6:9.3f}")
    print(f"{'large_world, every edge':40s} {all_rate / 1e6:9.4f}")
    print(f"{'cluttered (no grid: 24 polygons)':40s} {cl_rate / 1e6:9.3f}")
    print(
        f"the grid: x{near_rate / all_rate:.0f} every edge; {near_rate / cl_rate:.0%} of cluttered"
    )


if __name__ == "__main__":
    main()
    large_world_table()
