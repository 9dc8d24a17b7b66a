"""Agents: the goal-conditioned env with its vectorised reward, PPO on the JAX twin that
learns to reach the goal and is judged in the Pymunk env, policies saved and loaded, and
``potnav train`` / ``potnav evaluate``."""

import io
import json
import warnings
from pathlib import Path

import gymnasium
import jax
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from potnav import cache, cli, envs
from potnav.envs import ppo


# -- goal-conditioned ----------------------------------------------------------------------
@pytest.mark.parametrize("reward_type", ["sparse", "dense"])
def test_goal_conditioned_env_passes_check_env_with_no_warning(reward_type):
    env = gymnasium.make(
        "potnav/PointNav-v0",
        world="u_trap",
        goal_conditioned=True,
        reward_type=reward_type,
        random_start=True,
        random_goal=True,
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
    obs, info = env.reset(seed=0)
    assert set(obs) == {"observation", "achieved_goal", "desired_goal"}
    assert env.observation_space.contains(obs)
    np.testing.assert_allclose(obs["achieved_goal"], info["position"], atol=1e-5)


@pytest.mark.parametrize("reward_type", ["sparse", "dense"])
def test_compute_reward_is_vectorised_and_is_the_step_reward(reward_type):
    env = envs.PotentialNavEnv(
        "open", goal_conditioned=True, reward_type=reward_type, random_goal=True
    )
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
    twin, params = envs.make_twin("open", random_start=True, auto_reset=True, max_episode_steps=400)
    cfg = ppo.PPOConfig(total_steps=600_000, num_envs=256, num_steps=32, learning_rate=1e-3)
    policy, curve = ppo.train(
        twin, params, cfg, meta={"world": "open", "options": {"max_episode_steps": 400}}
    )
    return twin, params, policy, curve


def test_a_short_ppo_run_learns_to_reach_the_goal_on_open(trained_open):
    twin, params, policy, curve = trained_open
    assert curve[-1]["steps"] == 600_000 // (256 * 32) * 256 * 32
    # Judged where it did not train: the Pymunk env, seeded random starts, beside the
    # random policy on the same starts.
    env = envs.PotentialNavEnv("open", random_start=True, max_episode_steps=400)
    learned = envs.evaluate_policy(env, policy, 30, seed=100, max_steps=400)
    rng = np.random.default_rng(0)
    random = envs.evaluate_policy(
        env, lambda obs: rng.uniform(-1, 1, 2).astype(np.float32), 30, seed=100, max_steps=400
    )
    assert random["success_rate"] < 0.3
    assert learned["success_rate"] > 0.9
    assert ppo.evaluate_twin(policy, twin, params, 256) > 0.9
    # The curve: one row per update, steps rising, rates in [0, 1] where episodes ended.
    # (Its early rates are no baseline: before the first truncation only successes end.)
    assert [r["steps"] for r in curve] == [(i + 1) * 256 * 32 for i in range(len(curve))]
    assert all(0 <= r["success_rate"] <= 1 for r in curve if r["episodes"])
    assert np.mean([r["success_rate"] for r in curve[-5:] if r["episodes"]]) > 0.9


def test_a_second_training_on_another_world_of_its_bucket_compiles_no_update(trained_open):
    """`saddle` is in `open`'s bucket (world, capsules, contact grid): training there, with
    another success bonus, episode length and learning rate, reuses the update compiled for
    `open` (the world, rewards and rates are traced arguments, not constants)."""
    twin, params = envs.make_twin(
        "saddle", random_start=True, auto_reset=True, success_bonus=20.0, max_episode_steps=300
    )
    cfg = ppo.PPOConfig(total_steps=256 * 32, num_envs=256, num_steps=32, learning_rate=5e-4)
    with cache.compiles() as names:
        _, curve = ppo.train(twin, params, cfg)
    assert len(curve) == 1 and "jit(_update)" not in names, names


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
    assert (
        cli.main(
            [
                "train",
                "open",
                "--steps",
                "8192",
                "--envs",
                "64",
                "--max-episode-steps",
                "300",
                "--out-dir",
                str(out),
                "--json",
            ]
        )
        == 0
    )
    s = json.loads(capsys.readouterr().out)
    for name in ("policy.npz", "curve.csv", "learning_curve.png", "train.json"):
        assert (out / name).exists()
    assert s["steps"] == 8192 and s["options"]["max_episode_steps"] == 300
    rows = (out / "curve.csv").read_text().splitlines()
    assert rows[0] == "steps,episodes,success_rate,return" and len(rows) == 1 + s["updates"]
    assert (
        cli.main(
            [
                "evaluate",
                str(out / "policy.npz"),
                "--episodes",
                "3",
                "--out-dir",
                str(out),
                "--json",
            ]
        )
        == 0
    )
    e = json.loads(capsys.readouterr().out)
    assert [p["policy"] for p in e["policies"]] == ["learned (PPO on the twin)", "GradientPolicy"]
    assert e["policies"][1]["success_rate"] == 1.0  # open: the field reaches from anywhere
    assert (out / "policies.png").exists() and (out / "evaluate.json").exists()
    # A checkpoint goes on training: from the saved weights, not fresh ones.
    more = tmp_path / "more"
    assert (
        cli.main(
            [
                "train",
                "open",
                "--steps",
                "2048",
                "--envs",
                "64",
                "--max-episode-steps",
                "300",
                "--resume",
                str(out / "policy.npz"),
                "--out-dir",
                str(more),
                "--json",
            ]
        )
        == 0
    )
    capsys.readouterr()
    first = ppo.LearnedPolicy.load(out / "policy.npz")
    fresh = ppo.init_weights(jax.random.key(0), 6, (64, 64), -0.5)
    again = ppo.LearnedPolicy.load(more / "policy.npz")
    assert again.meta["resumed"]
    w0, w1, wf = (
        np.asarray(p.weights["log_std"] if hasattr(p, "weights") else p["log_std"])
        for p in (first, again, fresh)
    )
    assert not np.array_equal(w0, wf) and np.abs(w1 - w0).max() < np.abs(w1 - wf).max()


@pytest.mark.parametrize(
    "argv, match",
    [
        (["evaluate", "/nonexistent/policy.npz"], "no such policy file"),
        (["evaluate"], "give the policy file"),
        (["train", "open", "--steps", "0"], "--steps"),
        (["train"], "give a WORLD"),
        (["train", "open", "--resume", "/nonexistent/p.npz"], "no such policy file"),
        # Trained on u_trap's 10 m box; sphere_world's box is 0.2-9.8 m: positions would be
        # scaled by the wrong box.
        (
            ["evaluate", "figures/agent/policy.npz", "--world", "sphere_world"],
            "observation box differs",
        ),
        (["train", "open", "--max-episode-steps", str(10**6 + 1)], "--max-episode-steps"),
    ],
)
def test_potnav_train_and_evaluate_refuse_bad_input(argv, match, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(Path(__file__).resolve().parents[1])
    assert cli.main(argv + ["--out-dir", str(tmp_path / "out")]) == 2
    assert not (tmp_path / "out").exists()
    err = capsys.readouterr().err
    assert match in err and len(err.strip().splitlines()) == 1


# -- policy files: every corruption refused in one line (issue 28, items 8 and 11) ----------
POLICY = Path(__file__).resolve().parents[1] / "figures" / "agent" / "policy.npz"


def _arrays(path):
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def _resaved(arrays, **changes):
    """The policy's arrays with ``changes``, its digest recomputed: damage that only the
    loader's own checks can catch."""
    a = {k: v for k, v in arrays.items() if k != "digest"}
    a.update(changes)
    a = {k: v for k, v in a.items() if v is not None}
    buf = io.BytesIO()
    np.savez(buf, digest=np.asarray(ppo.policy_digest(a)), **a)
    return buf.getvalue()


def _meta(arrays, **edit):
    meta = json.loads(str(arrays["meta"]))
    options = dict(meta["options"], **edit.pop("options", {}))
    return np.asarray(json.dumps(dict(meta, options=options, **edit)))


def _semantic_corruptions(a):
    """Files whose digest is right but whose contents no policy has."""
    w0 = a["w0"]
    return [
        _resaved(a, hidden=np.array([30000, 30000])),  # 13 GB of template before
        _resaved(a, hidden=np.array([-64, 64])),
        _resaved(a, hidden=np.array([64])),  # widths and weights disagree
        _resaved(a, low=np.float32(0.0)),  # a 0-d low
        _resaved(a, low=a["high"] + 1),  # low above high
        _resaved(a, w0=w0.astype(str)),  # string weights
        _resaved(a, w0=w0.astype(complex)),
        _resaved(a, w0=np.full_like(w0, np.nan)),
        _resaved(a, w0=None),
        _resaved(a, meta=np.asarray("{not json")),
        _resaved(a, meta=np.asarray("[1, 2]")),  # not a dict
        _resaved(a, meta=_meta(a, world=7)),  # a non-string world
        _resaved(a, meta=_meta(a, world="../../etc/passwd")),  # a path from a file
        _resaved(a, meta=_meta(a, options={"max_episode_steps": 10**12})),
        _resaved(a, meta=_meta(a, options={"n_rays": 10**9})),
        _resaved(a, meta=_meta(a, options={"unknown": 1})),
    ]


def test_policy_file_fuzz_every_corruption_is_refused_in_one_line(tmp_path, capsys):
    """200 seeded corruptions of the gallery's real policy.npz: truncations, flipped bytes,
    arrays replaced (digest not updated), meta edited, and the semantic ones above (digest
    recomputed). Through ``potnav evaluate``: each exits 2 with one line and writes nothing,
    and the whole run stays within 1 GB of memory. A flip that changes nothing the file holds
    (a zip header's timestamp) may load, and then to exactly the original policy."""
    import resource

    original = POLICY.read_bytes()
    a = _arrays(POLICY)
    reference = ppo.LearnedPolicy.load(POLICY)
    rng = np.random.default_rng(28)
    cases = _semantic_corruptions(a)
    while len(cases) < 200:
        kind = len(cases) % 4
        if kind == 0:
            cases.append(original[: int(rng.integers(len(original)))])
        elif kind == 1:
            b = bytearray(original)
            for i in rng.integers(len(b), size=int(rng.integers(1, 5))):
                b[i] ^= int(rng.integers(1, 256))
            cases.append(bytes(b))
        elif kind == 2:
            name = str(rng.choice(sorted(k for k in a if k not in ("digest", "meta"))))
            buf = io.BytesIO()
            np.savez(buf, **dict(a, **{name: np.zeros((3, 3)) if rng.integers(2) else a[name] + 1}))
            cases.append(buf.getvalue())
        else:  # meta edited, digest not updated
            buf = io.BytesIO()
            np.savez(buf, **dict(a, meta=_meta(a, seed=int(rng.integers(1, 1000)))))
            cases.append(buf.getvalue())
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    path, out = tmp_path / "policy.npz", tmp_path / "out"
    loaded = 0
    for i, data in enumerate(cases):
        path.write_bytes(data)
        try:
            p = ppo.LearnedPolicy.load(path)
        except ValueError:
            p = None
        if p is not None and i >= 16 and data is not original:
            # Nothing it holds was changed: it must be the original policy, bit for bit.
            same = all(
                np.array_equal(x, y)
                for x, y in zip(jax.tree.leaves(p.weights), jax.tree.leaves(reference.weights))
            )
            if same and p.meta == reference.meta and np.array_equal(p.low, reference.low):
                loaded += 1
                continue
        assert (
            cli.main(
                ["evaluate", str(path), "--episodes", "1", "--no-baseline", "--out-dir", str(out)]
            )
            == 2
        ), i
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and err.startswith("potnav:"), (i, err)
        assert not out.exists(), i
    grown = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before  # KiB on Linux
    assert grown < 1 << 20, f"{grown} KiB"
    assert loaded < 20  # the harmless flips are few
