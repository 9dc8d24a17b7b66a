"""The JAX twin behind Gymnasium's vector API: ``gymnasium.make_vec("potnav/PointNav-v0",
num_envs=4096, vectorization_mode="vector_entry_point", world=...)``.

A :class:`TwinVectorEnv` is a :class:`gymnasium.vector.VectorEnv` of ``num_envs`` copies of
the Pymunk env (:class:`envs.PotentialNavEnv`, with the same keywords), stepped together by
its twin (:class:`envs.PointNavTwin`) in one jitted call: NumPy arrays in and out, so that
any library that takes a Gymnasium vector env gets the twin's speed without knowing JAX.

* Autoreset is Gymnasium's default, ``AutoresetMode.NEXT_STEP``: an env whose episode
  ended at one step is reset at the next, whose action it ignores; that step returns the
  new episode's first observation and info, reward 0 and both flags False.
* ``reset(seed=s)`` seeds env ``i`` with ``s + i`` (a list gives each env its own seed, as
  :class:`gymnasium.vector.SyncVectorEnv` does); env ``i``'s first episode draws from
  ``key(seed_i)`` and its episode ``e > 0`` from ``fold_in(key(seed_i), e)``, so an env's
  episodes do not depend on ``num_envs``.
* ``info`` has the Pymunk env's keys (position, velocity, distance to the goal, clearance,
  contact, success), each an array over the envs with its ``_key`` mask, laid out as
  ``SyncVectorEnv`` lays out its envs' infos. Rewards are float64, the flags bool and the
  observations the space's float32, as there.

The twin reproduces the env's robot, observations and rewards (to rounding in free space;
see :mod:`envs.twin`); random starts and goals come from the twin's table of free points
(``start_table_seed``), not from the Pymunk env's own draws. A twin cannot render, observe
another field kind than the additive one, or be goal-conditioned: those are refused.
"""

from __future__ import annotations

import functools

import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from potnav import fields
from potnav.envs.env import PotentialNavEnv
from potnav.envs.twin import PointNavTwin
from potnav.worlds.checks import ParameterError, integer, show

__all__ = ["TwinVectorEnv", "make_twin_vector_env"]


def _actions(actions, n: int) -> np.ndarray:
    """``actions`` as an ``[n, 2]`` float64 array clipped to the action box (in float64, so
    that a finite action beyond float32 is clipped, not rounded to inf first), or the
    one-line :class:`ParameterError` that :meth:`PotentialNavEnv.step` gives the same
    action: a pair of numbers (``float`` of each entry, as the Pymunk env takes it: None
    and text are refused, never read as NaN), finite."""
    me = "TwinVectorEnv.step"
    if isinstance(actions, np.ndarray):
        raw = actions
    else:
        try:
            raw = np.asarray(actions)  # (None in a list makes an object array: checked below)
        except ValueError:  # ragged rows
            raw = np.asarray(actions, dtype=object)
    if raw.shape != (n, 2):
        raise ParameterError(f"{me}: actions must have shape ({n}, 2), got {raw.shape}")
    if raw.dtype.kind in "fiub":
        a = raw.astype(np.float64)
    else:
        a = np.empty((n, 2))
        for i, row in enumerate(raw.tolist()):
            try:
                a[i] = [float(v) for v in row]
            except (TypeError, ValueError, OverflowError):
                raise ParameterError(
                    f"{me}: actions[{i}] = {show(row)} ({type(actions)}) invalid: the action "
                    "is a pair (force x, force y) in [-1, 1]"
                ) from None
    bad = ~np.all(np.isfinite(a), axis=1)
    if bad.any():
        i = int(np.argmax(bad))
        raise ParameterError(
            f"{me}: actions[{i}] = {show(a[i].tolist())} ({type(actions)}) invalid: not finite"
        )
    return np.clip(a, -1.0, 1.0)


def _reset_info(state, params):
    """The Pymunk env's reset info, for every env."""
    return {
        "position": state.position,
        "velocity": state.velocity,
        "distance_to_goal": state.distance,
        "clearance": jax.vmap(fields.clearance, (0, None))(state.position, params.world),
        "contact": jnp.zeros(state.distance.shape, bool),
        "is_success": state.distance <= params.goal_tolerance,
    }


@functools.partial(jax.jit, static_argnames=("twin",))
def _reset(keys, params, *, twin):
    obs, state = jax.vmap(twin.reset, (0, None))(keys, params)
    return obs, state, _reset_info(state, params)


@functools.partial(jax.jit, static_argnames=("twin",))
def _step(state, actions, pending, base, episode, params, *, twin):
    """Every env's step; the envs ``pending`` (ended at the last step) are reset instead,
    from their next episode's key. The reset runs only when some env needs it."""
    obs, new, reward, terminated, truncated, info = twin.step_batch(None, state, actions, params)
    episode = episode + pending

    def resets():
        keys = jax.vmap(jax.random.fold_in)(base, episode)
        o, s, i = _reset(keys, params, twin=twin)

        def pick(a, b):
            return jnp.where(pending.reshape(pending.shape + (1,) * (a.ndim - 1)), a, b)

        return (
            pick(o, obs),
            jax.tree_util.tree_map(pick, s, new),
            jnp.where(pending, 0.0, reward),
            terminated & ~pending,
            truncated & ~pending,
            jax.tree_util.tree_map(pick, i, info),
        )

    out = jax.lax.cond(
        jnp.any(pending), resets, lambda: (obs, new, reward, terminated, truncated, info)
    )
    return out, episode


class TwinVectorEnv(gym.vector.VectorEnv):
    """``num_envs`` Pymunk envs of ``world`` (and ``env_kwargs``: every keyword of
    :class:`envs.PotentialNavEnv`), stepped by the JAX twin (see the module docstring).

    Args:
      num_envs: how many envs.
      world: a world, its name or a path.
      max_episode_steps: steps before an episode is truncated (``None``: never).
      start_table_seed: the seed of the twin's table of random starts and goals.
      dtype: the twin's float dtype (default float32, float64 under ``jax_enable_x64``).
    """

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int = 1,
        world="open",
        *,
        max_episode_steps: int | None = 1000,
        render_mode=None,
        start_table_seed: int = 0,
        dtype=None,
        **env_kwargs,
    ):
        me = "TwinVectorEnv"
        self.num_envs = integer(me, "num_envs", num_envs, 1)
        if render_mode is not None:
            raise ParameterError(f"{me}: the twin renders nothing (render_mode={render_mode!r})")
        if env_kwargs.get("goal_conditioned"):
            raise ParameterError(f"{me}: the twin is not goal-conditioned (goal_conditioned=True)")
        # The Pymunk env checks every keyword and gives the spaces.
        template = PotentialNavEnv(world, max_episode_steps=max_episode_steps, **env_kwargs)
        self.twin, self.params = PointNavTwin.from_env(template, seed=start_table_seed, dtype=dtype)
        self.world = template.world
        self.render_mode = None
        self.single_observation_space = template.observation_space
        self.single_action_space = template.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.metadata = dict(type(self).metadata, render_fps=template.metadata["render_fps"])
        self._state = None
        template.close()

    def _keys(self, seed):
        n = self.num_envs
        if seed is None:
            seeds = self.np_random.integers(0, 2**31 - n) + np.arange(n)
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            seeds = int(seed) + np.arange(n)
        elif isinstance(seed, (list, tuple, np.ndarray)) and len(seed) == n:
            seeds = [int(self.np_random.integers(0, 2**31)) if s is None else s for s in seed]
            seeds = [integer("TwinVectorEnv.reset", "seed", s, 0) for s in seeds]
        else:
            raise ParameterError(
                f"TwinVectorEnv.reset: seed must be an integer, None or a list of "
                f"{n} seeds, got {show(seed)}"
            )
        if np.min(seeds) < 0 or np.max(seeds) >= 2**32:
            raise ParameterError(
                f"TwinVectorEnv.reset: seeds must lie in [0, 2**32), got {show(seed)}"
            )
        return jax.vmap(jax.random.key)(jnp.asarray(np.asarray(seeds), jnp.uint32))

    def reset(self, *, seed=None, options=None):
        """Every env's first observation and info (see the module docstring for seeds)."""
        if options:
            raise ParameterError(
                f"TwinVectorEnv.reset: options are not supported, got {show(options)}"
            )
        if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            integer("TwinVectorEnv.reset", "seed", seed, 0)
        super().reset(seed=int(seed) if isinstance(seed, (int, np.integer)) else None)
        self._base = self._keys(seed)
        self._episode = jnp.zeros(self.num_envs, jnp.uint32)
        self._pending = jnp.zeros(self.num_envs, bool)
        obs, self._state, info = _reset(self._base, self.params, twin=self.twin)
        obs, info = jax.device_get((obs, info))
        return self._obs(obs), self._info(info)

    def step(self, actions):
        """One step of every env: ``(obs, reward, terminated, truncated, info)``."""
        if self._state is None:
            raise ParameterError("TwinVectorEnv.step: call reset() first")
        a = _actions(actions, self.num_envs)
        (obs, self._state, reward, terminated, truncated, info), self._episode = _step(
            self._state,
            jnp.asarray(a, self.params.world.bounds.dtype),
            self._pending,
            self._base,
            self._episode,
            self.params,
            twin=self.twin,
        )
        self._pending = terminated | truncated
        obs, reward, terminated, truncated, info = jax.device_get(
            (obs, reward, terminated, truncated, info)
        )
        return (
            self._obs(obs),
            np.asarray(reward, np.float64),
            np.array(terminated, bool),
            np.array(truncated, bool),
            self._info(info),
        )

    def _obs(self, obs):
        return np.array(obs, self.single_observation_space.dtype)

    def _info(self, info):
        out = {}
        for k, v in info.items():
            v = np.array(v)
            out[k] = v.astype(np.float64) if v.dtype.kind == "f" else v
            out["_" + k] = np.ones(self.num_envs, bool)
        return out

    def close_extras(self, **kwargs):
        self._state = None


def make_twin_vector_env(num_envs: int = 1, max_episode_steps: int | None = None, **kwargs):
    """The ``vector_entry_point`` of ``potnav/PointNav-v0``: ``max_episode_steps`` as
    ``gymnasium.make`` reads it (``None``: the registered limit, 1,000; ``-1``: never)."""
    if max_episode_steps is None:
        max_episode_steps = gym.spec("potnav/PointNav-v0").max_episode_steps
    elif max_episode_steps == -1:
        max_episode_steps = None
    return TwinVectorEnv(num_envs, max_episode_steps=max_episode_steps, **kwargs)
