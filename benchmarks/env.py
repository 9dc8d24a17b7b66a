"""``PotentialNavEnv`` steps per second beside raw Pymunk steps of the same space, in one run.

For each world, one sequence of random actions (each held for 20 steps, so the robot
reaches full speed and hits walls) drives:

* raw Pymunk: the env's own space, the force set as the space's acceleration and
  ``substeps`` ``space.step(h)`` calls per control period: the floor of any env on it;
* ``PotentialNavEnv`` unwrapped, with the default observation, with the gradient of the
  potential, with a 16-ray range scan, and with both;
* the same env through ``gymnasium.make`` (its checker, order and ``TimeLimit`` wrappers).

No rendering. The env resets when an episode ends (1,000 steps at most), as a training loop
does. Each figure is the best of three runs after a warm-up run. Run: ``python benchmarks/env.py`` (or
``make bench``). Targets (issue 5): at least 20,000 env steps per second, and the env no
slower than 3 times raw Pymunk.
"""

from __future__ import annotations

import os
import sys

sys.path[0] = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

import gymnasium  # noqa: E402
import numpy as np  # noqa: E402

import envs  # noqa: E402
from benchmarks.fields import best_of as _best_of  # noqa: E402


def best_of(fn):
    return _best_of(fn, repeats=3)  # after one warm-up run

N_STEPS = 20_000
WORLDS = ("open", "u_trap", "cluttered", "sphere_world")
VARIANTS = [("env", {}), ("env + gradient", dict(gradient_obs=True)),
            ("env + 16 rays", dict(n_rays=16)),
            ("env + gradient + 16 rays", dict(gradient_obs=True, n_rays=16))]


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
                if robot._begun or len(robot._open) > 1:  # the contact tolerance
                    robot._begun = False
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
    print(f"{N_STEPS} steps per run, dt = {envs.RobotParams().dt} s, "
          f"{envs.RobotParams().substeps} Pymunk substeps per step; best of 3\n")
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
            print(f"{world:14s} {label:28s} {N_STEPS / t:10,.0f} {t / N_STEPS * 1e6:8.1f} "
                  f"{t / raw:6.2f}")
        print()


if __name__ == "__main__":
    main()
