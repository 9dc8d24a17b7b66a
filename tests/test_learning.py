"""Agents: the goal-conditioned env with its vectorised reward, PPO on the JAX twin that
learns to reach the goal and is judged in the Pymunk env, policies saved and loaded, and
``potnav train`` / ``potnav evaluate``."""

import json
import warnings

import gymnasium
import jax
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import envs
from envs import ppo
from potnav import cli


# -- goal-conditioned ----------------------------------------------------------------------
@pytest.mark.parametrize("reward_type", ["sparse", "dense"])
def test_goal_conditioned_env_passes_check_env_with_no_warning(reward_type):
    env = gymnasium.make("potnav/PointNav-v0", world="u_trap", goal_conditioned=True,
                         reward_type=reward_type, random_start=True, random_goal=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
    obs, info = env.reset(seed=0)
    assert set(obs) == {"observation", "achieved_goal", "desired_goal"}
    assert env.observation_space.contains(obs)
    np.testing.assert_allclose(obs["achieved_goal"], info["position"], atol=1e-5)


@pytest.mark.parametrize("reward_type", ["sparse", "dense"])
def test_compute_reward_is_vectorised_and_is_the_step_reward(reward_type):
    env = envs.PotentialNavEnv("open", goal_conditioned=True, reward_type=reward_type,
                               random_goal=True)
    obs, info = env.reset(seed=1)
    rng = np.random.default_rng(0)
    achieved = rng.uniform(0, 10, (256, 2)).astype(np.float32)
    desired = achieved + rng.normal(0, 0.1, (256, 2)).astype(np.float32)  # some within 0.1 m
    batch = env.compute_reward(achieved, desired, [info] * 256)
    assert batch.shape == (256,)
    each = [env.compute_reward(a, d, info) for a, d in zip(achieved, desired)]
    np.testing.assert_array_equal(batch, np.array(each))
    if reward_type == "sparse":
        assert set(np.unique(batch)) == {-1.0, 0.0}
    else:
        np.testing.assert_allclose(batch, -np.linalg.norm(achieved - desired, axis=1), rtol=1e-6)
    for _ in range(20):  # hindsight relabelling recomputes exactly what step gave
        obs, r, term, trunc, info = env.step(env.action_space.sample())
        assert r == env.compute_reward(obs["achieved_goal"], obs["desired_goal"], info)


def test_goal_conditioned_input_is_checked():
    with pytest.raises(ValueError, match="reward_type"):
        envs.PotentialNavEnv("open", goal_conditioned=True, reward_type="shaped")
    env = envs.PotentialNavEnv("open", goal_conditioned=True)
    with pytest.raises(ValueError, match="goals are points"):
        env.compute_reward(np.zeros((4, 3)), np.zeros((4, 3)), None)


# -- PPO on the twin -----------------------------------------------------------------------
@pytest.fixture(scope="module")
def trained_open():
    twin, params = envs.make_twin("open", random_start=True, auto_reset=True,
                                  max_episode_steps=400)
    cfg = ppo.PPOConfig(total_steps=600_000, num_envs=256, num_steps=32, learning_rate=1e-3)
    policy, curve = ppo.train(twin, params, cfg, meta={"world": "open",
                                                       "options": {"max_episode_steps": 400}})
    return twin, params, policy, curve


def test_a_short_ppo_run_learns_to_reach_the_goal_on_open(trained_open):
    twin, params, policy, curve = trained_open
    assert curve[-1]["steps"] == 600_000 // (256 * 32) * 256 * 32
    # Judged where it did not train: the Pymunk env, seeded random starts, beside the
    # random policy on the same starts.
    env = envs.PotentialNavEnv("open", random_start=True, max_episode_steps=400)
    learned = envs.evaluate_policy(env, policy, 30, seed=100, max_steps=400)
    rng = np.random.default_rng(0)
    random = envs.evaluate_policy(env, lambda obs: rng.uniform(-1, 1, 2).astype(np.float32), 30,
                                  seed=100, max_steps=400)
    assert random["success_rate"] < 0.3
    assert learned["success_rate"] > 0.9
    assert ppo.evaluate_twin(policy, twin, params, 256) > 0.9
    # The curve: one row per update, steps rising, rates in [0, 1] where episodes ended.
    # (Its early rates are no baseline: before the first truncation only successes end.)
    assert [r["steps"] for r in curve] == [(i + 1) * 256 * 32 for i in range(len(curve))]
    assert all(0 <= r["success_rate"] <= 1 for r in curve if r["episodes"])
    assert np.mean([r["success_rate"] for r in curve[-5:] if r["episodes"]]) > 0.9


def test_a_saved_policy_loads_and_acts_the_same(trained_open, tmp_path):
    twin, params, policy, curve = trained_open
    path = policy.save(tmp_path / "p.npz")
    again = ppo.LearnedPolicy.load(path)
    obs = np.asarray(twin.observation_space(params).sample()[None].repeat(8, 0))
    np.testing.assert_array_equal(again(obs), policy(obs))
    assert again.meta == policy.meta
    with pytest.raises(ValueError, match="size"):
        again(np.zeros(9, np.float32))
    bad = tmp_path / "bad.npz"
    np.savez(bad, low=np.zeros(6))
    with pytest.raises(ValueError, match="not a saved policy"):
        ppo.LearnedPolicy.load(bad)


def test_ppo_refuses_bad_settings():
    twin, params = envs.make_twin("open")
    with pytest.raises(ValueError, match="reset its envs"):
        ppo.train(twin, params, ppo.PPOConfig(total_steps=10))
    with pytest.raises(ValueError, match="minibatches"):
        ppo.PPOConfig(num_envs=3, num_steps=3, minibatches=2).validate()
    with pytest.raises(ValueError, match="learning_rate"):
        ppo.PPOConfig(learning_rate=0).validate()


# -- the CLI -------------------------------------------------------------------------------
def test_potnav_train_then_evaluate(tmp_path, capsys):
    out = tmp_path / "run"
    assert cli.main(["train", "open", "--steps", "8192", "--envs", "64", "--max-episode-steps",
                     "300", "--out-dir", str(out), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    for name in ("policy.npz", "curve.csv", "learning_curve.png", "train.json"):
        assert (out / name).exists()
    assert s["steps"] == 8192 and s["options"]["max_episode_steps"] == 300
    rows = (out / "curve.csv").read_text().splitlines()
    assert rows[0] == "steps,episodes,success_rate,return" and len(rows) == 1 + s["updates"]
    assert cli.main(["evaluate", str(out / "policy.npz"), "--episodes", "3", "--out-dir",
                     str(out), "--json"]) == 0
    e = json.loads(capsys.readouterr().out)
    assert [p["policy"] for p in e["policies"]] == ["learned (PPO on the twin)", "GradientPolicy"]
    assert e["policies"][1]["success_rate"] == 1.0  # open: the field reaches from anywhere
    assert (out / "policies.png").exists() and (out / "evaluate.json").exists()
    # A checkpoint goes on training: from the saved weights, not fresh ones.
    more = tmp_path / "more"
    assert cli.main(["train", "open", "--steps", "2048", "--envs", "64", "--max-episode-steps",
                     "300", "--resume", str(out / "policy.npz"), "--out-dir", str(more),
                     "--json"]) == 0
    capsys.readouterr()
    first = ppo.LearnedPolicy.load(out / "policy.npz")
    fresh = ppo._weights(jax.random.key(0), 6, (64, 64), -0.5)
    again = ppo.LearnedPolicy.load(more / "policy.npz")
    assert again.meta["resumed"]
    w0, w1, wf = (np.asarray(p.weights["log_std"] if hasattr(p, "weights") else p["log_std"])
                  for p in (first, again, fresh))
    assert not np.array_equal(w0, wf) and np.abs(w1 - w0).max() < np.abs(w1 - wf).max()


@pytest.mark.parametrize("argv, match", [
    (["evaluate", "/nonexistent/policy.npz"], "no such policy file"),
    (["evaluate"], "give the policy file"),
    (["train", "open", "--steps", "0"], "--steps"),
    (["train"], "give a WORLD"),
    (["train", "open", "--resume", "/nonexistent/p.npz"], "no such policy file"),
])
def test_potnav_train_and_evaluate_refuse_bad_input(argv, match, capsys, tmp_path):
    assert cli.main(argv + ["--out-dir", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert match in err and len(err.strip().splitlines()) == 1
