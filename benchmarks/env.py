"""``PotentialNavEnv`` steps per second beside raw Pymunk steps of the same space, in one run.

For each world, one sequence of random actions (each held for 20 steps, so the robot
reaches full speed and hits walls) drives:

* raw Pymunk: the env's own space, the force set as the space's acceleration and
  ``substeps`` ``space.step(h)`` calls per control period: the floor of any env on it;
* ``PotentialNavEnv`` unwrapped, with the default observation, with the gradient of the
  potential, with a 16-ray range scan, and with both;
* the same env through ``gymnasium.make`` (its checker, order and ``TimeLimit`` wrappers).

No rendering. The env resets when an episode ends (1,000 steps at most), as a training loop
does.

Then the JAX twin (``envs.make_twin``, issue 16) on ``cluttered``: 1, 64, 1,024 and 4,096
envs stepped together in one compiled ``lax.scan`` of vmapped ``AutoReset`` steps (random
actions drawn in the loop, random free starts), with and without the gradient
observation, beside the Pymunk env on the same world in the same run; and the wall time
and steps of a PPO training run on ``u_trap`` (``--train``: ``envs.ppo.train``, 512 envs).
Targets: at least 3 M steps/s at 4,096 envs and 50 times the Pymunk env.

Then (issue 31) the Pymunk env under contact on ``cluttered`` (a constant action pressing
it against an obstacle, and random actions; targets 25,000 and 30,000 steps/s), and
Gymnasium's vector API: ``make_vec`` of the twin at 4,096 envs (its vector entry point)
beside ``SyncVectorEnv`` and ``AsyncVectorEnv`` of the Pymunk env. Each figure is the best of three runs after a warm-up run. Run: ``python benchmarks/env.py`` (or
``make bench``). Targets (issue 5): at least 20,000 env steps per second, and the env no
slower than 3 times raw Pymunk.
"""

from __future__ import annotations

import os
import sys

sys.path[0] = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

import gymnasium
import numpy as np

from benchmarks.fields import best_of as _best_of
from potnav import envs


def best_of(fn):
    return _best_of(fn, repeats=3)  # after one warm-up run


N_STEPS = 20_000
WORLDS = ("open", "u_trap", "cluttered", "sphere_world")
VARIANTS = [
    ("env", {}),
    ("env + gradient", dict(gradient_obs=True)),
    ("env + 16 rays", dict(n_rays=16)),
    ("env + gradient + 16 rays", dict(gradient_obs=True, n_rays=16)),
]


def actions(n, seed=0):
    rng = np.random.default_rng(seed)
    held = np.repeat(rng.uniform(-1, 1, (n // 20 + 1, 2)), 20, axis=0)[:n]
    return held.astype(np.float32)


def raw_pymunk(robot, acts):
    """Drive ``robot`` (an :class:`envs.PointRobot`) with bare Pymunk calls."""
    space, p = robot.space, robot.params
    h, substeps, scale = p.h, p.substeps, p.max_force / p.mass

    def run():
        robot.reset(robot.world.start)
        step, resolve = space.step, robot._resolve
        for ax, ay in acts.tolist():
            space.gravity = (ax * scale, ay * scale)
            for _ in range(substeps):
                step(h)
                if robot._begun:  # the contact tolerance: an impact at once,
                    robot._begun = False
                    resolve()
            if len(robot._open) > 1:  # a wedge once a period
                resolve()

    return run


def env_loop(env, acts):
    def run():
        env.reset(seed=0)
        step, reset = env.step, env.reset
        for a in acts:
            _, _, term, trunc, _ = step(a)
            if term or trunc:
                reset()

    return run


def main():
    acts = actions(N_STEPS)
    print(
        f"{N_STEPS} steps per run, dt = {envs.RobotParams().dt} s, "
        f"{envs.RobotParams().substeps} Pymunk substeps per step; best of 3\n"
    )
    print(f"{'world':14s} {'what':28s} {'steps/s':>10s} {'us/step':>8s} {'x raw':>6s}")
    print("-" * 70)
    for world in WORLDS:
        raw = best_of(raw_pymunk(envs.PotentialNavEnv(world).robot, acts))
        rows = [("raw Pymunk", raw)]
        for label, kw in VARIANTS:
            env = envs.PotentialNavEnv(world, max_episode_steps=1000, **kw)
            rows.append((label, best_of(env_loop(env, acts))))
        made = gymnasium.make(envs.ENV_ID, world=world)
        rows.append(("gymnasium.make(...) wrapped", best_of(env_loop(made, acts))))
        for label, t in rows:
            print(
                f"{world:14s} {label:28s} {N_STEPS / t:10,.0f} {t / N_STEPS * 1e6:8.1f} "
                f"{t / raw:6.2f}"
            )
        print()
    twin_table(acts)
    contact_table()
    vector_table()
    if "--train" in sys.argv:
        train_row()


TWIN_ENVS = (1, 64, 1024, 4096)


def twin_rate(n_envs, gradient_obs, n_steps, batch=True):
    """Steps per second of ``n_envs`` twin envs on cluttered (best of 3, compiled): by
    ``step_batch`` (contacts only where there can be contact), or by ``vmap(step)``."""
    import jax

    twin, params = envs.make_twin(
        "cluttered", random_start=True, auto_reset=True, gradient_obs=gradient_obs
    )
    _, state = jax.vmap(twin.reset, (0, None))(jax.random.split(jax.random.key(0), n_envs), params)

    @jax.jit
    def run(state, params, key):
        def one(state, k):
            ka, ks = jax.random.split(k)
            a = jax.random.uniform(ka, (n_envs, 2), minval=-1, maxval=1)
            step = twin.step_batch if batch else jax.vmap(twin.step, (0, 0, 0, None))
            _, state, r, *_ = step(jax.random.split(ks, n_envs), state, a, params)
            return state, r.sum()

        return jax.lax.scan(one, state, jax.random.split(key, n_steps))

    jax.block_until_ready(run(state, params, jax.random.key(1)))
    t = best_of(lambda: jax.block_until_ready(run(state, params, jax.random.key(2))))
    return n_envs * n_steps / t


def twin_table(acts):
    print("the JAX twin on cluttered (AutoReset, random actions, random starts; compiled)")
    pymunk = {}
    for label, kw in (("obs", {}), ("obs + gradient", dict(gradient_obs=True))):
        env = envs.PotentialNavEnv("cluttered", max_episode_steps=1000, **kw)
        pymunk[label] = N_STEPS / best_of(env_loop(env, acts))
    print(
        f"{'envs':>6s} {'observation':16s} {'step_batch /s':>14s} {'x Pymunk env':>13s} "
        f"{'vmap(step) /s':>14s}"
    )
    print("-" * 68)
    for label, grad in (("obs", False), ("obs + gradient", True)):
        print(f"{'Pymunk':>6s} {label:16s} {pymunk[label]:14,.0f} {1.0:13.1f}")
        for n in TWIN_ENVS:
            steps = max(200, 200_000 // n)
            rate = twin_rate(n, grad, steps)
            plain = twin_rate(n, grad, steps, batch=False)
            print(f"{n:6d} {label:16s} {rate:14,.0f} {rate / pymunk[label]:13.1f} {plain:14,.0f}")
    print()


def contact_table():
    """The Pymunk env on cluttered pressed against an obstacle (a constant action: most
    steps in contact, a wedge among them) beside random actions held for 20 steps."""
    print("the Pymunk env under contact, cluttered (best of 3, 3,000 steps each)")
    print(f"{'actions':28s} {'steps/s':>10s} {'in contact':>11s}")
    print("-" * 52)
    n = 3000
    const = np.tile(np.array([[1.0, 1.0]], np.float32), (n, 1))
    for label, acts in (("constant (1, 1)", const), ("random, held 20 steps", actions(n))):
        env = envs.PotentialNavEnv("cluttered", max_episode_steps=None)
        contact = []

        def run(env=env, acts=acts, contact=contact):
            env.reset(seed=0)
            contact.clear()
            for a in acts:
                contact.append(env.step(a)[4]["contact"])

        t = best_of(run)
        print(f"{label:28s} {n / t:10,.0f} {np.mean(contact):10.0%}")
    print()


def vector_table(n_twin=4096, n_pymunk=8, n_steps=200):
    """Gymnasium's vector API on cluttered with random actions: the twin
    (``make_vec``'s vector entry point, NumPy in and out) beside ``SyncVectorEnv`` and
    ``AsyncVectorEnv`` of the Pymunk env (spawned workers, one per core)."""
    print("gymnasium.make_vec on cluttered, random actions (best of 3)")
    print(f"{'vectorisation':34s} {'envs':>6s} {'steps/s':>12s} {'x sync':>7s}")
    print("-" * 62)
    rng = np.random.default_rng(0)
    rows = []
    for mode, n, kw in (
        ("sync", n_pymunk, {}),
        ("async", n_pymunk, dict(vector_kwargs={"context": "spawn"})),
        ("vector_entry_point", n_twin, {}),
    ):
        vec = gymnasium.make_vec(
            envs.ENV_ID, num_envs=n, vectorization_mode=mode, world="cluttered", **kw
        )
        acts = rng.uniform(-1, 1, size=(n_steps, n, 2)).astype(np.float32)
        steps = n_steps if mode == "vector_entry_point" else max(20, 4000 // n)

        def run(vec=vec, acts=acts, steps=steps):
            vec.reset(seed=0)
            for a in acts[:steps]:
                vec.step(a)

        t = best_of(run)
        rows.append((mode, n, n * steps / t))
        vec.close()
    sync = rows[0][2]
    for mode, n, rate in rows:
        label = {"vector_entry_point": "vector_entry_point (the JAX twin)"}.get(mode, mode)
        print(f"{label:34s} {n:6d} {rate:12,.0f} {rate / sync:7.1f}")
    print()


def train_row(steps=20_000_000):
    from potnav import pipeline

    s = pipeline.train("u_trap", steps=steps, max_episode_steps=400)
    print(
        f"PPO on the twin of u_trap: {s['steps']:,} steps, {s['updates']} updates of "
        f"{s['num_envs']} envs, {s['wall_time_s']:.0f} s wall ({s['steps_per_s']:,.0f} steps/s "
        f"including the updates and compilation)"
    )


if __name__ == "__main__":
    main()
