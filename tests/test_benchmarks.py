"""The benchmark's NumPy baseline computes the same field as fields (so the speed-up it
reports compares like with like)."""

from __future__ import annotations

import numpy as np

from benchmarks.numpy_field import NumpyField
from potnav import fields, worlds


def test_numpy_baseline_equals_the_jax_field_on_cluttered():
    w = worlds.load("cluttered")
    cw = fields.compile_world(w)
    q = np.random.default_rng(0).uniform(0.2, 9.8, size=(4000, 2)).astype(np.float32)
    params = fields.FieldParams(rho0=1.3, eta=2.0)
    u, (gx, gy) = NumpyField(cw, params).value_and_gradient(q[:, 0], q[:, 1])
    ju = np.asarray(fields.potential(q, cw, params))
    jg = np.asarray(fields.gradient(q, cw, params))
    np.testing.assert_allclose(u, ju, rtol=2e-5, atol=1e-6)
    err = np.linalg.norm(jg - np.stack([gx, gy], -1), axis=1) / (1 + np.linalg.norm(jg, axis=1))
    assert err.max() < 1e-4


def test_the_env_benchmarks_raw_pymunk_loop_is_the_envs_physics():
    # benchmarks/env.py compares the env with a bare loop over the same space: both must
    # drive the robot along the same path, bit for bit, or the ratio would mean nothing.
    from benchmarks.env import actions, raw_pymunk
    from potnav import envs

    acts = actions(600, seed=3)
    robot = envs.PointRobot("maze")
    raw_pymunk(robot, acts)()
    env = envs.PotentialNavEnv("maze", max_episode_steps=None)
    env.reset(seed=0)
    for a in acts:
        env.step(a)
    assert robot.position == env.robot.position and robot.velocity == env.robot.velocity


def test_the_timing_benchmarks_toolbox_quintic_is_our_quintic():
    # benchmarks/timing.py times sampling beside the Toolbox's quintic (or its algorithm,
    # transcribed): the same curve, to 1e-9, or the ratio would mean nothing.
    from benchmarks.timing import QUINTIC, ours_quintic, toolbox_quintic

    theirs, _ = toolbox_quintic()
    t = np.linspace(0.0, QUINTIC[2], 1001)
    q0, qf, T, qd0, qdf = QUINTIC
    for x, y in zip(ours_quintic(t)[:3], theirs(q0, qf, t, qd0, qdf)):
        y = np.asarray(y, float).reshape(-1)
        np.testing.assert_allclose(np.asarray(x).reshape(-1), y, rtol=0, atol=1e-9 * 75)
