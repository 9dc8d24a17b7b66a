"""Batched gradient descent on ``cluttered``: descent steps per second, side by side.

* JAX: ``navigation.descend_batch`` of 16,384 starts x up to 1,000 steps, every status
  check on (safeguard, segment collision, reached, stall and oscillation windows), paths kept.
* NumPy: the same rules, vectorised, dropping finished members as it goes
  (``benchmarks/numpy_descent.py``).
* A Python loop over single jitted ``navigation.descend`` calls (64 starts).
* The same batch keeping no paths (``record_path=False``).
* A sweep: 24 step sizes x 24 influence distances x 64 starts x up to 1,000 steps, wall time
  including compilation, and again compiled; on one device and, in a subprocess, on 4 host
  devices (``--xla_force_host_platform_device_count=4``: the same 2 cores, so the split is
  there for correctness, not speed); with a checkpoint directory (the cost of writing every
  chunk) and resumed from a complete one.
* The batch and the sweep again with one CPU device per core (in a subprocess that sets
  ``jax_num_cpu_devices`` before JAX starts): the same results; whether it is faster than
  JAX's one CPU device (whose operations XLA already spreads over the cores) is what the
  rows say.
* The first ``descend`` call, compilation included (measured first, in a fresh process).
* The fusions in the work queue's while bodies, from the compiled HLO (``--fusions-only``).

Steps are the steps the members actually take (``sum(n_steps)``): members that stop early
(most of them, at local minima of the clutter) cost nothing more. Run:
``python benchmarks/descent.py`` (or ``make bench``). Targets (issues 3 and 14): at least
5 M useful steps per second and 5 times NumPy, every check on, with and without paths; the
sweep under 15 s; the first call under 3 s.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tempfile
import time

sys.path[0] = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

import jax
import jax.numpy as jnp
import numpy as np

from benchmarks.numpy_descent import numpy_descend
from benchmarks.numpy_field import NumpyField
from potnav import fields, worlds
from potnav import navigation as nav

N_STARTS, N_STEPS = 16_384, 1_000
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

#: The sweep of the table, run here and (``--sweep-only``) in a subprocess with 4 devices.
SWEEP_AXES = (np.geomspace(1e-3, 0.5, 24), np.linspace(0.1, 2.0, 24), 64)


def run_sweep(field, starts, **kw):
    step_sizes, influences, _ = SWEEP_AXES
    return nav.sweep(
        field,
        starts,
        step_sizes,
        influences,
        nav.DescentConfig(max_steps=N_STEPS, record_path=False),
        **kw,
    )


def sweep_starts():
    rng = np.random.default_rng(0)
    return worlds.sample_free(worlds.load("cluttered"), N_STARTS, rng, margin=0.05)[: SWEEP_AXES[2]]


def sweep_only():
    """Times the sweep (compile included, then compiled) and prints one JSON line."""
    import json

    field = fields.Field("cluttered")
    t_first, sw = timed(lambda: run_sweep(field, sweep_starts()).status)
    t_again, sw2 = timed(lambda: run_sweep(field, sweep_starts()).status)
    print(
        json.dumps(
            {
                "devices": len(jax.devices()),
                "first": t_first,
                "again": t_again,
                "status": np.asarray(sw).ravel().tolist(),
            }
        )
    )


def cores() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()


def per_core_only():
    """The batch (paths kept and not) and the sweep with one CPU device per core (set
    before JAX's first computation), timed compiled; one JSON line."""
    import json

    jax.config.update("jax_num_cpu_devices", cores())
    field = fields.Field("cluttered")
    q = worlds.sample_free(
        worlds.load("cluttered"), N_STARTS, np.random.default_rng(0), margin=0.05
    )
    out = {"devices": len(jax.devices())}
    for name, paths in (("paths", True), ("nopath", False)):
        cfg = nav.DescentConfig(max_steps=N_STEPS, record_path=paths)
        timed(lambda: nav.descend_batch(field, q, config=cfg).status)
        t, r = timed(lambda: nav.descend_batch(field, q, config=cfg))
        out[name] = t
        out[name + "_n_steps"] = np.asarray(r.n_steps).tolist()
    timed(lambda: run_sweep(field, sweep_starts()).status)
    out["sweep"], sw = timed(lambda: run_sweep(field, sweep_starts()).status)
    out["sweep_status"] = np.asarray(sw).ravel().tolist()
    print(json.dumps(out))


def sweep_on_devices(n):
    """:func:`sweep_only` in a subprocess with ``n`` host devices."""
    env = dict(os.environ, XLA_FLAGS=f"--xla_force_host_platform_device_count={n}")
    return _subprocess("--sweep-only", env)


def _subprocess(flag, env=None):
    import json

    p = subprocess.run(
        [sys.executable, os.path.abspath(__file__), flag],
        env=env or os.environ,
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(p.stdout.strip().splitlines()[-1])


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

    # 2. The batch (compile once, then time a second run), with and without paths.
    t_compile, _ = timed(lambda: nav.descend_batch(field, q, config=cfg).status)
    t_batch, batch = timed(lambda: nav.descend_batch(field, q, config=cfg))
    steps_batch = int(np.asarray(batch.n_steps).sum())
    cfg_np = nav.DescentConfig(max_steps=N_STEPS, record_path=False)
    timed(lambda: nav.descend_batch(field, q, config=cfg_np).status)
    t_nopath, nopath = timed(lambda: nav.descend_batch(field, q, config=cfg_np))
    steps_nopath = int(np.asarray(nopath.n_steps).sum())
    assert np.array_equal(np.asarray(nopath.status), np.asarray(batch.status))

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
    nav.descend(field, single[0])  # (compiles; results are NumPy, already computed)
    t_loop, outs = timed(lambda: [nav.descend(field, s).n_steps for s in single])
    steps_loop = int(sum(int(n) for n in outs))

    # 5. The sweep, compilation included, then compiled; on 4 devices; with a checkpoint.
    starts = sweep_starts()
    runs_total = 24 * 24 * SWEEP_AXES[2]
    t_sweep, sw = timed(lambda: run_sweep(field, starts).status)
    t_sweep2, _ = timed(lambda: run_sweep(field, starts).status)
    four = sweep_on_devices(4)
    same4 = np.array_equal(np.asarray(four["status"]), np.asarray(sw).ravel())
    with tempfile.TemporaryDirectory() as warm, tempfile.TemporaryDirectory() as d:
        run_sweep(field, starts, checkpoint=warm).status  # compiles the checkpoint's chunk
        t_ck, swc = timed(lambda: run_sweep(field, starts, checkpoint=d).status)
        n_chunks = len([f for f in os.listdir(d) if f.startswith("chunk-")])
        t_resume, swr = timed(lambda: run_sweep(field, starts, checkpoint=d).status)
    # The same chunks without a checkpoint: what the files themselves cost.
    t_chunked, _ = timed(
        lambda: run_sweep(field, starts, chunk_size=-(-runs_total // n_chunks)).status
    )
    same_ck = np.array_equal(np.asarray(swc), np.asarray(sw)) and np.array_equal(
        np.asarray(swr), np.asarray(sw)
    )
    runs = 24 * 24 * SWEEP_AXES[2]
    steps_sweep = int(np.asarray(run_sweep(field, starts).n_steps).sum())
    # 6. One CPU device per core (a fresh process: the count is fixed at JAX's start).
    per_core = _subprocess("--per-core-only")
    same_core = (
        per_core["paths_n_steps"] == np.asarray(batch.n_steps).tolist()
        and per_core["nopath_n_steps"] == np.asarray(nopath.n_steps).tolist()
        and per_core["sweep_status"] == np.asarray(sw).ravel().tolist()
    )
    n_dev = per_core["devices"]

    rate = steps_batch / t_batch
    rows = [
        ("jax descend_batch, 16,384 starts, paths kept", t_batch, steps_batch),
        ("jax descend_batch, 16,384 starts, no paths", t_nopath, steps_nopath),
        ("jax, 16,384 starts x all 1,000 steps (no path)", t_full, steps_full),
        ("numpy, vectorised + compaction, 4,096 starts", t_np, steps_np),
        ("python loop of jitted descend, 64 starts", t_loop, steps_loop),
        ("sweep 24 x 24 x 64, 1 device, compiled", t_sweep2, steps_sweep),
        ("sweep 24 x 24 x 64, 4 host devices, compiled", four["again"], steps_sweep),
        ("sweep 24 x 24 x 64, 1 device, checkpointed", t_ck, steps_sweep),
        (f"  descend_batch, paths kept, {n_dev} CPU devices", per_core["paths"], steps_batch),
        (f"  descend_batch, no paths, {n_dev} CPU devices", per_core["nopath"], steps_nopath),
        (f"  sweep 24 x 24 x 64, {n_dev} CPU devices", per_core["sweep"], steps_sweep),
    ]
    print(
        f"cluttered, up to {N_STEPS} steps, fixed step 0.01, safeguard on, all checks; "
        f"{jax.devices()[0].platform}, {os.cpu_count()} cores, float32"
    )
    print(f"{'descent':48s} {'seconds':>8s} {'steps':>11s} {'M steps/s':>10s} {'x numpy':>8s}")
    np_rate = steps_np / t_np
    for name, t, n in rows:
        print(f"{name:48s} {t:8.3f} {n:11,d} {n / t / 1e6:10.3f} {n / t / np_rate:8.1f}")
    print(
        f"(the batch: {steps_batch / N_STARTS:.0f} steps per start on average; statuses "
        f"{np.bincount(np.asarray(batch.status), minlength=len(nav.Status)).tolist()} "
        f"{[s.name for s in nav.Status]}; "
        f"NumPy agrees on {agree:.1%} of statuses)"
    )
    print(f"{'first descend call, compile included':48s} {t_first:8.3f} s")
    print(f"{'descend_batch compile + first run':48s} {t_compile:8.3f} s")
    print(f"{'sweep 24 x 24 x 64, compile included':48s} {t_sweep:8.3f} s  ({runs:,} runs)")
    print(
        f"{'  the same on 4 host devices':48s} {four['first']:8.3f} s  (identical statuses: "
        f"{same4})"
    )
    label = f"  checkpointed, {n_chunks} chunk(s) written"
    print(
        f"{label:48s} {t_ck:8.3f} s  (compiled; the same {n_chunks} chunks without files "
        f"{t_chunked:.3f} s: the files cost {t_ck - t_chunked:+.3f} s; one chunk for the "
        f"whole sweep {t_sweep2:.3f} s)"
    )
    print(
        f"{'  resumed from the complete checkpoint':48s} {t_resume:8.3f} s  (identical: {same_ck})"
    )
    print(
        f"{'  one CPU device per core (' + str(n_dev) + ')':48s} identical steps and statuses: "
        f"{same_core}"
    )
    print(
        f"JAX batch: {rate / 1e6:.2f} M useful steps/s with paths, "
        f"{steps_nopath / t_nopath / 1e6:.2f} M without, "
        f"{steps_full / t_full / 1e6:.2f} M steps/s when every start runs all {N_STEPS} steps"
    )


def large_world_rows():
    """Descent on the 10,000-edge world (``worlds.large_world``, through its near-obstacle
    grid) beside cluttered, the same 16,384 free starts' rules, no paths (issue 31: at
    least half cluttered's rate per step)."""
    cfg = nav.DescentConfig(max_steps=N_STEPS, record_path=False)
    out = []
    for name in ("cluttered", "large_world"):
        w = worlds.large_world() if name == "large_world" else worlds.load(name)
        t = time.perf_counter()
        field = fields.Field(w)
        t_build = time.perf_counter() - t
        q = worlds.sample_free(w, N_STARTS, np.random.default_rng(0), margin=0.05)
        timed(lambda: nav.descend_batch(field, q, config=cfg).status)
        t, r = timed(lambda: nav.descend_batch(field, q, config=cfg))
        out.append((name, t_build, t, int(np.asarray(r.n_steps).sum())))
    print()
    print(f"{'world (16,384 starts, no paths)':34s} {'field built s':>13s} {'M steps/s':>10s}")
    for name, tb, t, n in out:
        print(f"{name:34s} {tb:13.2f} {n / t / 1e6:10.3f}")
    ratio = (out[1][3] / out[1][2]) / (out[0][3] / out[0][2])
    print(f"large_world per step: {ratio:.0%} of cluttered's rate")


def _fusions(hlo: str) -> list[int]:
    """The fusions in each while loop's body of an HLO module's text, the loops, conditionals
    and calls nested in it included."""
    comps, cur = {}, None
    for line in hlo.splitlines():
        m = re.match(r"^(?:ENTRY )?%?([\w.\-]+) .*\{$", line)
        if m and not line.startswith(" "):
            cur = m.group(1)
            comps[cur] = []
        elif cur:
            comps[cur].append(line)

    def count(c, seen):
        if c in seen or c not in comps:
            return 0
        seen.add(c)
        n = 0
        for line in comps[c]:
            if re.search(r" fusion\(", line):
                n += 1
                continue
            callees = re.findall(r"(?:body|condition|to_apply|calls)=%?([\w.\-]+)", line)
            for group in re.findall(r"branch_computations=\{([^}]*)\}", line):
                callees += [b.strip().lstrip("%") for b in group.split(",")]
            n += sum(count(callee, seen) for callee in callees)
        return n

    return [count(b, set()) for b in re.findall(r"body=%?([\w.\-]+)", hlo)]


def fusion_rows():
    """The fusions in the work queue's while bodies (issue 31): `cluttered`, 16,384
    members, the default 1,024 slots, no paths, from the compiled HLO (the smallest is
    the step's own loop of REFILL_EVERY steps). Compiles only."""
    from potnav.navigation.planning import descent_queue, descent_types

    q = worlds.sample_free(
        worlds.load("cluttered"), N_STARTS, np.random.default_rng(0), margin=0.05
    )
    cfg = nav.DescentConfig(max_steps=N_STEPS, record_path=False)
    field, keys = fields.Field("cluttered"), np.zeros((N_STARTS, 2), np.uint32)

    def queue(q):
        return descent_queue.run_queue(
            q, field, nav.DescentParams(), keys, cfg, descent_types.DEFAULT_SLOTS
        )

    hlo = jax.jit(queue).lower(jnp.asarray(q.T, jnp.float32)).compile().as_text()
    print()
    print(f"fusions in the queue's while bodies (nested included): {sorted(_fusions(hlo))}")


if __name__ == "__main__":
    if "--fusions-only" in sys.argv:
        fusion_rows()
    elif "--sweep-only" in sys.argv:
        sweep_only()
    elif "--per-core-only" in sys.argv:
        per_core_only()
    elif "--large-only" in sys.argv:
        large_world_rows()
    else:
        main()
        large_world_rows()
        fusion_rows()
