"""The twin behind Gymnasium's vector API (envs.TwinVectorEnv): make_vec builds it, it keeps
Gymnasium's contract (spaces, NEXT_STEP autoreset, infos and their masks, seeding), and it
agrees with SyncVectorEnv of the Pymunk env on the same seeds."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence
from gymnasium.vector import AutoresetMode

from potnav import envs
from potnav.worlds.checks import ParameterError

N = 4
KW = dict(world="u_trap", gradient_obs=True, n_rays=8)


def _twin(**kw):
    return gymnasium.make_vec(envs.ENV_ID, num_envs=N, **{**KW, **kw})


def _sync(**kw):
    kw = {**KW, **kw}
    return gymnasium.vector.SyncVectorEnv(
        [lambda: gymnasium.make(envs.ENV_ID, **kw) for _ in range(N)]
    )


def test_make_vec_gives_the_twin_with_the_pymunk_envs_spaces():
    vec = _twin()
    sync = _sync()
    assert isinstance(vec.unwrapped, envs.TwinVectorEnv) and vec.num_envs == N
    assert vec.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    assert vec.single_observation_space == sync.single_observation_space
    assert vec.single_action_space == sync.single_action_space
    assert vec.observation_space == sync.observation_space
    assert vec.action_space == sync.action_space
    # make_vec's max_episode_steps reads as gymnasium.make's: the registered 1,000.
    assert int(vec.unwrapped.params.max_episode_steps) == 1000
    explicit = gymnasium.make_vec(
        envs.ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", world="open"
    )
    assert isinstance(explicit.unwrapped, envs.TwinVectorEnv)
    vec.close(), sync.close(), explicit.close()


def test_the_twin_steps_as_sync_vector_env_of_the_pymunk_env():
    """Four envs, 60 random steps, episodes of 25 steps: observations, rewards, flags,
    autoresets and infos agree (free space: no contact in either)."""
    vec, sync = _twin(max_episode_steps=25), _sync(max_episode_steps=25)
    rng = np.random.default_rng(0)
    (o1, i1), (o2, i2) = vec.reset(seed=3), sync.reset(seed=3)
    np.testing.assert_allclose(o1, o2, atol=1e-4)
    assert set(i1) == set(i2)
    ends = 0
    for _ in range(60):
        a = rng.uniform(-1.0, 1.0, size=(N, 2)).astype(np.float32)
        o1, r1, te1, tr1, i1 = vec.step(a)
        o2, r2, te2, tr2, i2 = sync.step(a)
        assert o1.dtype == o2.dtype and r1.dtype == r2.dtype and te1.dtype == te2.dtype
        np.testing.assert_allclose(o1, o2, atol=2e-4)
        np.testing.assert_allclose(r1, r2, atol=1e-5)
        np.testing.assert_array_equal(te1, te2)
        np.testing.assert_array_equal(tr1, tr2)
        assert set(i1) == set(i2)
        for k in i2:
            assert i1[k].dtype == i2[k].dtype and i1[k].shape == i2[k].shape, k
            if i2[k].dtype == bool:
                np.testing.assert_array_equal(i1[k], i2[k], err_msg=k)
            else:
                np.testing.assert_allclose(i1[k], i2[k], atol=1e-4, err_msg=k)
        ends += int(np.sum(te1 | tr1))
    assert ends == 2 * N  # every env truncated at steps 25 and 51, and reset after
    vec.close(), sync.close()


def test_next_step_autoreset_ignores_the_action_and_restarts_the_episode():
    vec = _twin(max_episode_steps=3)
    obs0, _ = vec.reset(seed=0)
    a = np.ones((N, 2), np.float32)
    for _ in range(3):
        obs, r, te, tr, info = vec.step(a)
    assert tr.all() and not te.any()
    obs, r, te, tr, info = vec.step(a)  # the reset step
    np.testing.assert_array_equal(obs, obs0)
    np.testing.assert_array_equal(r, 0.0)
    assert not (te | tr).any() and not info["contact"].any()
    np.testing.assert_array_equal(info["velocity"], 0.0)
    vec.close()


def test_seeds_fix_the_rollout_and_each_env_is_its_own():
    kw = dict(random_start=True, random_goal=True, max_episode_steps=5)
    a = np.random.default_rng(1).uniform(-1, 1, size=(12, N, 2))

    def rollout(vec, seed):
        out = [vec.reset(seed=seed)]
        out += [vec.step(x) for x in a]
        return out

    one, two = _twin(**kw), _twin(**kw)
    assert data_equivalence(rollout(one, 7), rollout(two, 7), exact=True)
    assert data_equivalence(rollout(one, 7), rollout(two, [7, 8, 9, 10]), exact=True)
    first = rollout(one, 7)
    assert not np.array_equal(first[0][0][0], first[0][0][1])  # envs differ
    # Env i's episodes are the same whatever the number of envs beside it.
    wide = gymnasium.make_vec(envs.ENV_ID, num_envs=2 * N, **{**KW, **kw})
    obs, _ = wide.reset(seed=7)
    np.testing.assert_array_equal(obs[:N], first[0][0])
    one.close(), two.close(), wide.close()


def test_it_works_with_gymnasiums_vector_wrappers():
    vec = gymnasium.wrappers.vector.RecordEpisodeStatistics(_twin(max_episode_steps=4))
    vec.reset(seed=0)
    for _ in range(4):
        *_, info = vec.step(np.zeros((N, 2), np.float32))
    assert info["_episode"].all() and np.all(info["episode"]["l"] == 4)
    vec.close()


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda v: v.step(np.zeros((N + 1, 2))), r"actions must have shape \(4, 2\)"),
        (lambda v: v.step(np.full((N, 2), np.nan)), r"actions\[0\] = \[nan, nan\] .* not finite"),
        (lambda v: v.reset(seed=-1), "seed"),
        (lambda v: v.reset(seed=[1, 2]), "a list of 4 seeds"),
        (lambda v: v.reset(options={"start": (1, 1)}), "options are not supported"),
    ],
)
def test_bad_input_is_refused_with_its_name(call, match):
    vec = _twin()
    vec.reset(seed=0)
    with pytest.raises(ParameterError, match=match):
        call(vec)
    vec.close()


def test_a_bad_action_gets_the_pymunk_env_s_one_line_refusal():
    """Text and None in an action are refused as the Pymunk env refuses them (never read
    as NaN); a finite action beyond float32 is clipped to the box like any other, with no
    overflow on the way (issue 42: a RuntimeWarning, inf, then the clip)."""
    import warnings

    vec, env = _twin(), gymnasium.make(envs.ENV_ID, **KW)
    for bad in (["x", 0.0], [None, 0.0]):
        actions = np.array([[0.0, 0.0], bad, [0.0, 0.0], [0.0, 0.0]], dtype=object)
        vec.reset(seed=0)
        with pytest.raises(ParameterError) as info:
            vec.step(actions)
        text = str(info.value)
        assert text.startswith(f"TwinVectorEnv.step: actions[1] = {bad!r}") and "\n" not in text
        assert text.endswith("invalid: the action is a pair (force x, force y) in [-1, 1]")
        env.reset(seed=0)
        for given in (np.array(bad, dtype=object), bad):
            with pytest.raises(ParameterError, match=r"invalid: the action is a pair \(force x"):
                env.step(given)
    for bad, match in (
        (
            [[0.0, 0.0], [0.0], [0.0, 0.0], [0.0, 0.0]],
            r"actions must have shape \(4, 2\), got \(4,\)",
        ),
        ([[0.0, 0.0], [10**400, 0], [0.0, 0.0], [0.0, 0.0]], r"actions\[1\] = .* a pair"),
    ):
        with pytest.raises(ParameterError, match=match):
            vec.step(bad)
    vec.reset(seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        huge = vec.step(np.array([[1e300, -1e300]] * N))
    vec.reset(seed=0)
    clipped = vec.step(np.array([[1.0, -1.0]] * N))
    assert data_equivalence(huge, clipped)
    vec.close()
    env.close()


def test_what_the_twin_cannot_do_is_refused():
    with pytest.raises(ParameterError, match="renders nothing"):
        envs.TwinVectorEnv(2, "open", render_mode="rgb_array")
    with pytest.raises(ParameterError, match="goal-conditioned"):
        envs.TwinVectorEnv(2, "open", goal_conditioned=True)
    with pytest.raises(ParameterError, match="call reset"):
        envs.TwinVectorEnv(2, "open").step(np.zeros((2, 2)))
