"""Plans per second of every planner on ``cluttered``, and potnav's descent on the world of
PythonRobotics' potential-field example; one run, one table.

* ``cluttered``: seeded free starts to the world's goal. The JAX planners run batched (one
  compiled call for the batch; compilation is done first and not timed); the notes'
  optimisation (SciPy SLSQP) and OMPL's planners (1 s budget each) run one plan at a time.
  Every descent here takes normalised steps of 2 cm (4,000 at most).
* PythonRobotics' ``PathPlanning/PotentialFieldPlanning`` example: point obstacles at
  (15, 25), (5, 15), (20, 26), (25, 25), start (0, 10), goal (30, 30), attraction
  ``0.5 KP |q - goal|`` with KP = 5 (the conic form), Khatib repulsion with ETA = 100 and
  influence 5 m, the grid bounds it derives (the obstacles and ends +- 15 m), steps of its
  0.5 m grid. Its own grid planner takes 48 ms per plan on this machine (the figure the
  issue reports); potnav's descent is timed as one jitted call and as a batch.

Run: ``python benchmarks/planners.py``.
"""

from __future__ import annotations

import os
import sys
import time

sys.path[0] = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

import jax
import numpy as np

from potnav import fields, worlds
from potnav import navigation as nav
from potnav.navigation.planning import sampling
from potnav.worlds import Circle, Obstacle

PYTHONROBOTICS_MS = 48.0


def timed(fn, repeat=1):
    fn()  # compile
    t0 = time.perf_counter()
    for _ in range(repeat):
        out = fn()
    jax.block_until_ready(getattr(out, "status", out))
    return out, (time.perf_counter() - t0) / repeat


def row(name, batch, plans, seconds, success):
    print(
        f"| {name} | {batch} | {plans} | {seconds:.3f} | {plans / seconds:,.0f} | {success:.0%} |"
    )


def cluttered():
    w = worlds.load("cluttered")
    goal = np.asarray(w.goal)
    starts = worlds.sample_free(
        w,
        1024,
        np.random.default_rng(0),
        margin=0.05,
        include_start=True,
        away_from=w.goal,
        min_distance=1.0,
    )
    step = nav.DescentParams(step_size=0.02)
    plain = nav.DescentConfig(method="normalised", max_steps=4000, record_path=False)
    for name, kind, config in (
        ("descent (khatib)", "khatib", plain),
        (
            "descent with 8 escapes",
            "khatib",
            nav.DescentConfig(method="normalised", max_steps=20000, escapes=8, record_path=False),
        ),
        ("descent (navigation)", "navigation", plain),
        ("descent (harmonic)", "harmonic", plain),
        ("descent (wavefront)", "wavefront", plain),
    ):
        f = fields.make_field(kind, w)
        r, s = timed(lambda: nav.descend_batch(f, starts, step, config, jax.random.key(0)))
        row(name, len(starts), len(starts), s, np.mean(np.asarray(r.status) == nav.Status.REACHED))
    n = 256
    inits = [nav.straight_line(s, goal, 48) for s in starts[:n]]
    r, s = timed(lambda: nav.chomp(w, inits))
    row("CHOMP from the straight line", n, n, s, np.mean(r.min_clearance > 0))
    d = nav.descend_batch(
        fields.make_field("khatib", w),
        starts[:n],
        step,
        nav.DescentConfig(method="normalised", max_steps=4000),
    )
    inits = [np.vstack([np.asarray(d.path[i])[: int(d.n_steps[i]) + 1], goal]) for i in range(n)]
    r, s = timed(lambda: nav.chomp(w, inits))
    row("CHOMP from the descent path", n, n, s, np.mean(r.min_clearance > 0))
    m = 16
    wf = fields.make_field("wavefront", w)
    d = nav.descend_batch(
        wf, starts[:m], step, nav.DescentConfig(method="normalised", max_steps=4000)
    )
    inits = [np.vstack([np.asarray(d.path[i])[: int(d.n_steps[i]) + 1], goal]) for i in range(m)]
    nav.notes_optimise(w, inits[0])  # compile
    t0 = time.perf_counter()
    ok = [nav.notes_optimise(w, p).violation <= 1e-4 for p in inits]
    row("notes' optimisation (SLSQP, 24 waypoints)", 1, m, time.perf_counter() - t0, np.mean(ok))
    for p in sampling.PLANNERS:
        t0 = time.perf_counter()
        ok = [
            sampling.plan(w, s, goal, planner=p, time_budget=1.0, seed=i).solved
            for i, s in enumerate(starts[:m])
        ]
        row(f"OMPL {p} (1 s budget)", 1, m, time.perf_counter() - t0, np.mean(ok))


def pythonrobotics_world():
    ox, oy = [15.0, 5.0, 20.0, 25.0], [25.0, 15.0, 26.0, 25.0]
    obstacles = tuple(
        Obstacle(f"p{i}", Circle((x, y), 0.01)) for i, (x, y) in enumerate(zip(ox, oy))
    )
    w = worlds.World(
        name="pythonrobotics",
        bounds=(-15.0, -5.0, 45.0, 45.0),
        start=(0.0, 10.0),
        goal=(30.0, 30.0),
        obstacles=obstacles,
        robot_radius=0.01,
    )
    return worlds.validate(w)


def pythonrobotics():
    w = pythonrobotics_world()
    f = fields.Field(
        w,
        fields.FieldParams(zeta=5.0, eta=100.0, rho0=5.0),
        fields.FieldSpec(attractive="conic", walls=False),
    )
    params = nav.DescentParams(step_size=0.5, goal_tolerance=0.5)
    config = nav.DescentConfig(method="normalised", max_steps=1000)
    r, s = timed(lambda: nav.descend(f, w.start, params, config), repeat=20)
    print(
        f"| potnav descend, one plan | 1 | 1 | {s:.5f} | {1 / s:,.0f} | "
        f"{r.outcome.name} in {int(r.n_steps)} steps |"
    )
    starts = np.repeat(np.asarray([w.start]), 1024, axis=0)
    r, s = timed(lambda: nav.descend_batch(f, starts, params, config))
    print(
        f"| potnav descend_batch, 1,024 plans | 1024 | 1024 | {s:.4f} | {1024 / s:,.0f} | "
        f"{np.mean(np.asarray(r.status) == 0):.0%} |"
    )
    print(
        f"| PythonRobotics grid planner (issue's figure) | 1 | 1 | {PYTHONROBOTICS_MS / 1000:.3f} "
        f"| {1000 / PYTHONROBOTICS_MS:,.0f} | |"
    )


if __name__ == "__main__":
    print(
        f"# planners, {time.strftime('%Y-%m-%d %H:%M')}, {os.cpu_count()} cores, "
        f"{jax.devices()[0].platform}\n"
    )
    print("| cluttered | batch | plans | s | plans/s | success |\n|---|---:|---:|---:|---:|---:|")
    cluttered()
    print(
        "\n| PythonRobotics' world | batch | plans | s | plans/s | outcome |\n"
        "|---|---:|---:|---:|---:|---:|"
    )
    pythonrobotics()
