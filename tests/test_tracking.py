"""Executing timed plans on the Pymunk robot, and the gradient-field baseline agent."""

import subprocess
import sys
from pathlib import Path

import jax
import numpy as np
import pytest

from potnav import envs, fields, worlds
from potnav import navigation as nav
from potnav.envs import GradientPolicy, PotentialNavEnv, execute
from potnav.navigation import DescentConfig, Status

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("profile", ["quintic", "trapezoidal"])
def test_execute_tracks_within_5_percent_of_the_radius_on_open(profile):
    w = worlds.load("open")
    tr = nav.time_parameterise(np.array([w.start, w.goal]), v_max=0.8, a_max=1.0, profile=profile)
    ex = execute(w, tr)
    assert ex.max_error < 0.05 * w.robot_radius, ex.max_error
    assert ex.rms_error <= ex.max_error and ex.reached_goal and not ex.collided
    # The record is consistent: error is |actual - desired| at the ticks, desired the samples.
    s = tr.sample(ex.t)
    np.testing.assert_allclose(ex.desired_position, s.q, atol=0)
    np.testing.assert_allclose(ex.error, np.linalg.norm(ex.position - s.q, axis=1), atol=0)
    np.testing.assert_allclose(np.diff(ex.t), envs.TRACKING_ROBOT.dt, rtol=1e-12)
    assert ex.t[-1] >= tr.duration + 1.0 and ex.saturated == 0


def test_without_feedback_the_feed_forward_alone_drifts_and_pd_corrects_it():
    # The gains matter: with kp = kd = 0 only the feed-forward drives, and the robot's
    # zero-order hold lets it drift far more than with the default gains.
    w = worlds.load("open")
    tr = nav.time_parameterise(
        np.array([w.start, w.goal]), v_max=0.8, a_max=1.0, profile="trapezoidal"
    )
    open_loop = execute(w, tr, kp=0.0, kd=0.0)
    closed = execute(w, tr)
    assert open_loop.max_error > 10 * closed.max_error


def test_every_profile_executes_a_descent_plan_on_open():
    w = worlds.load("open")
    r = nav.descend(fields.Field(w), w.start)
    assert r.outcome == Status.REACHED
    path = np.asarray(r.path[: int(r.n_steps) + 1], float)
    for profile in nav.PROFILES:
        tr = nav.time_parameterise(
            path, v_max=0.5, a_max=0.5, profile=profile, j_max=2.0 if profile == "scurve" else None
        )
        ex = execute(w, tr, goal_tolerance=0.06)  # descent stops within 0.05 m of the goal
        assert ex.max_error < 0.05 * w.robot_radius and ex.reached_goal and not ex.collided, profile


def test_the_escaped_u_trap_plan_reaches_the_goal_without_a_contact():
    w = worlds.load("u_trap")
    plain = nav.descend(fields.Field(w), w.start)
    assert plain.outcome == Status.LOCAL_MINIMUM
    r = nav.descend(
        fields.Field(w),
        w.start,
        config=DescentConfig(escapes=8, max_steps=20000),
        key=jax.random.key(0),
    )
    assert r.outcome == Status.REACHED and int(r.n_escapes) >= 1
    path = np.asarray(r.path[: int(r.n_steps) + 1], float)
    # TOPP's shape-preserving interpolation stays inside each segment's box, and the
    # simplification keeps the robot clear of the cup: the timed path never touches it.
    tr = nav.time_parameterise(path, v_max=0.5, a_max=0.5, profile="topp", simplify=0.05, world=w)
    ex = execute(w, tr)
    assert ex.reached_goal and not ex.contacts
    assert ex.max_error < 0.05 * w.robot_radius
    # Shortcuts cut the random walks out: the same goal, no contact, a fraction of the time.
    short = nav.time_parameterise(
        path, v_max=0.5, a_max=0.5, profile="topp", shortcut=0.05, world=w
    )
    ex2 = execute(w, short)
    assert ex2.reached_goal and not ex2.contacts and ex2.max_error < 0.05 * w.robot_radius
    assert short.duration < 0.05 * tr.duration


@pytest.mark.parametrize(
    "kw, message",
    [
        (dict(kp=-1.0), "execute.kp must be non-negative and finite"),
        (dict(settle=float("nan")), "execute.settle must be non-negative and finite"),
        (dict(goal=(1.0,)), "execute.goal must be a finite point"),
    ],
)
def test_execute_refuses_bad_arguments(kw, message):
    tr = nav.time_parameterise(np.array([[1.5, 1.5], [2.5, 1.5]]), v_max=1.0, a_max=1.0)
    with pytest.raises(ValueError, match=message):
        execute("open", tr, **kw)


def test_execute_refuses_a_trajectory_it_cannot_run():
    tr3 = nav.quintic([0.0, 0.0, 0.0], [1.0, 1.0, 1.0], 2.0)
    with pytest.raises(ValueError, match="execute.trajectory must be a Trajectory of 2 axes"):
        execute("open", tr3)
    inside = nav.time_parameterise(np.array([[5.7, 5.0], [8.0, 5.0]]), v_max=1.0, a_max=1.0)
    with pytest.raises(ValueError, match=r"starts at \(5.7, 5\), where the robot overlaps"):
        execute("u_trap", inside)


# -- the baseline agent -------------------------------------------------------------------------
@pytest.fixture(scope="module")
def open_env():
    return PotentialNavEnv("open", random_start=True)


def _episode(env, policy, seed=None, options=None):
    obs, info = env.reset(seed=seed, options=options)
    for _ in range(env.max_episode_steps):
        obs, _, term, trunc, info = env.step(policy(obs))
        if term or trunc:
            break
    return info


def test_gradient_policy_reaches_the_goal_on_open_in_every_seeded_episode(open_env):
    policy = GradientPolicy(open_env)
    for seed in range(10):
        info = _episode(open_env, policy, seed)
        assert info["is_success"] and not info["contact"], seed


def test_gradient_policy_stalls_in_the_u_trap_minimum_the_planner_finds():
    env = PotentialNavEnv("u_trap")
    info = _episode(env, GradientPolicy(env), seed=0)
    r = nav.descend(fields.Field(env.world), env.world.start)
    assert r.outcome == Status.LOCAL_MINIMUM and not info["is_success"]
    np.testing.assert_allclose(info["position"], np.asarray(r.final_position), atol=0.02)
    assert np.hypot(*info["velocity"]) < 1e-3  # at rest: stalled, not still moving


def test_gradient_policy_batches_like_it_acts_one_by_one(open_env):
    policy = GradientPolicy(open_env)
    obs = np.stack([open_env.reset(seed=s)[0] for s in range(6)])
    batch = policy(obs)
    assert batch.shape == (6, 2) and batch.dtype == np.float32
    for o, a in zip(obs, batch):
        np.testing.assert_allclose(policy(o), a, atol=1e-6)
    # Its force is -gain * grad U, as a fraction of the force limit.
    o = obs[0]
    g = open_env.field_gradient(o[:2].astype(float))
    np.testing.assert_allclose(policy(o), np.clip(-5.0 * g / 5.0, -1, 1), atol=1e-5)
    with pytest.raises(ValueError, match="GradientPolicy.gain must be non-negative"):
        GradientPolicy(open_env, gain=-1.0)


def test_the_example_reports_success_rates():
    out = subprocess.run(
        [
            sys.executable,
            str(ROOT / "examples" / "gradient_policy.py"),
            "--episodes",
            "2",
            "--worlds",
            "open,u_trap",
            "--start",
            "world",
        ],
        capture_output=True,
        text=True,
        check=True,
        cwd=ROOT,
    )
    lines = out.stdout.strip().splitlines()
    assert lines[0].split() == ["world", "episodes", "success", "mean_steps", "contacts"]
    rows = {ln.split()[0]: ln.split() for ln in lines[2:]}
    assert rows["open"][2] == "100%" and rows["u_trap"][2] == "0%"
