"""Batched gradient descent on ``cluttered``: descent steps per second, side by side.

* JAX: ``navigation.descend_batch`` of 16,384 starts x up to 1,000 steps, every status
  check on (safeguard, segment collision, reached, stall and oscillation windows), paths kept.
* NumPy: the same rules, vectorised, dropping finished members as it goes
  (``benchmarks/numpy_descent.py``).
* A Python loop over single jitted ``navigation.descend`` calls (64 starts).
* A sweep: 24 step sizes x 24 influence distances x 64 starts x up to 1,000 steps, wall time
  including compilation.
* The first ``descend`` call, compilation included (measured first, in a fresh process).

Steps are the steps the members actually take (``sum(n_steps)``): members that stop early
(most of them, at local minima of the clutter) cost nothing more. Run:
``python benchmarks/descent.py`` (or ``make bench``). Targets (issue 3): at least 5 M steps
per second and 5 times NumPy; the sweep under 15 s; the first call under 3 s.
"""

from __future__ import annotations

import os
import sys
import time

sys.path[0] = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

import jax  # noqa: E402
import numpy as np  # noqa: E402

import fields  # noqa: E402
import navigation as nav  # noqa: E402
import worlds  # noqa: E402
from benchmarks.numpy_descent import numpy_descend  # noqa: E402
from benchmarks.numpy_field import NumpyField  # noqa: E402

N_STARTS, N_STEPS = 16_384, 1_000


def timed(fn):
    t = time.perf_counter()
    out = fn()
    jax.block_until_ready(out)
    return time.perf_counter() - t, out


def main():
    field = fields.Field("cluttered")
    w = field.world
    # 1. The first call, compilation included.
    t_first, r = timed(lambda: nav.descend(field, np.asarray(w.start)).status)

    rng = np.random.default_rng(0)
    q = worlds.sample_free(worlds.load("cluttered"), N_STARTS, rng, margin=0.05)
    cfg = nav.DescentConfig(max_steps=N_STEPS)

    # 2. The batch (compile once, then time a second run).
    t_compile, _ = timed(lambda: nav.descend_batch(field, q, config=cfg).status)
    t_batch, batch = timed(lambda: nav.descend_batch(field, q, config=cfg))
    steps_batch = int(np.asarray(batch.n_steps).sum())

    # 2b. The same batch with every stopping rule but the step budget switched off (and the
    #     oscillation window longer than the run): all 16,384 x 1,000 steps are taken.
    full = nav.DescentParams(goal_tolerance=1e-30, gradient_tolerance=1e-30, stall_tolerance=1e-30)
    cfg_full = nav.DescentConfig(max_steps=N_STEPS, window=2 * N_STEPS, record_path=False)
    timed(lambda: nav.descend_batch(field, q, full, cfg_full, slots=N_STARTS).status)
    t_full, full_run = timed(lambda: nav.descend_batch(field, q, full, cfg_full, slots=N_STARTS))
    steps_full = int(np.asarray(full_run.n_steps).sum())

    # 3. NumPy, same rules (a quarter of the starts: it is slow; rates are per step).
    ref = NumpyField(w, field.params)
    nq = q[: N_STARTS // 4]
    t_np, (st_np, ns_np) = timed(lambda: numpy_descend(ref, nq, max_steps=N_STEPS))
    steps_np = int(ns_np.sum())
    agree = np.mean(st_np == np.asarray(batch.status)[: len(nq)])

    # 4. A Python loop over single jitted descents.
    single = q[:64]
    nav.descend(field, single[0]).status.block_until_ready()
    t_loop, outs = timed(lambda: [nav.descend(field, s).n_steps for s in single])
    steps_loop = int(sum(int(n) for n in outs))

    # 5. The sweep, compilation included.
    step_sizes = np.geomspace(1e-3, 0.5, 24)
    influences = np.linspace(0.1, 2.0, 24)
    starts = q[:64]
    t_sweep, sw = timed(lambda: nav.sweep(field, starts, step_sizes, influences,
                                          nav.DescentConfig(max_steps=N_STEPS, record_path=False)).status)

    rate = steps_batch / t_batch
    rows = [
        ("jax descend_batch, 16,384 starts", t_batch, steps_batch),
        ("jax, 16,384 starts x all 1,000 steps (no path)", t_full, steps_full),
        ("numpy, vectorised + compaction, 4,096 starts", t_np, steps_np),
        ("python loop of jitted descend, 64 starts", t_loop, steps_loop),
    ]
    print(f"cluttered, up to {N_STEPS} steps, fixed step 0.01, safeguard on, all checks; "
          f"{jax.devices()[0].platform}, {os.cpu_count()} cores, float32")
    print(f"{'descent':48s} {'seconds':>8s} {'steps':>11s} {'M steps/s':>10s} {'x numpy':>8s}")
    np_rate = steps_np / t_np
    for name, t, n in rows:
        print(f"{name:48s} {t:8.3f} {n:11,d} {n / t / 1e6:10.3f} {n / t / np_rate:8.1f}")
    print(f"(the batch: {steps_batch / N_STARTS:.0f} steps per start on average; statuses "
          f"{np.bincount(np.asarray(batch.status), minlength=6).tolist()} "
          f"[REACHED, LOCAL_MINIMUM, OSCILLATION, COLLISION, MAX_STEPS, DIVERGED]; "
          f"NumPy agrees on {agree:.1%} of statuses)")
    print(f"{'first descend call, compile included':48s} {t_first:8.3f} s")
    print(f"{'descend_batch compile + first run':48s} {t_compile:8.3f} s")
    print(f"{'sweep 24 x 24 x 64, compile included':48s} {t_sweep:8.3f} s  "
          f"({24 * 24 * 64:,} runs)")
    print(f"JAX batch: {rate / 1e6:.2f} M steps/s with early stopping, "
          f"{steps_full / t_full / 1e6:.2f} M steps/s when every start runs all {N_STEPS} steps")


if __name__ == "__main__":
    main()
