r"""Baseline agents for :class:`envs.PotentialNavEnv`.

``GradientPolicy`` is the potential field as an agent: the force
:math:`F = -k \nabla U(q) - k_v v`, as a fraction of the force limit and clipped to the
action box. It reads the position, velocity and goal offset from the observation only, so it
is an agent like any other and can be compared with one on the same env; it stops where
gradient descent stops, in the same local minima.
"""

from __future__ import annotations

import functools

import jax
import numpy as np

from potnav import fields
from potnav.worlds.checks import integer, positive

__all__ = ["GradientPolicy", "evaluate_policy"]


@functools.partial(jax.jit, static_argnames=("spec",))
def _gradients(q, goals, world, params, spec):
    # One goal per observation (a vector env's episodes may differ): vmap over the goal.
    return jax.vmap(lambda qi, gi: fields.gradient(qi, world._replace(goal=gi), params, spec))(
        q, goals
    )


@jax.jit
def _kind_gradients(q, goals, field):
    return jax.vmap(lambda qi, gi: field.with_goal(gi).gradient(qi))(q, goals)


class GradientPolicy:
    """Action from :math:`-\\nabla U`: ``policy(obs)`` for one observation ``[d]`` or a batch
    ``[n, d]`` (a vector env's), returning float32 actions ``[2]`` or ``[n, 2]``.

    Args:
      env: the :class:`envs.PotentialNavEnv` (or a wrapper of it, or a vector env of them):
        its world, field parameters and force limit are used, nothing else.
      gain: :math:`k`, N per unit of :math:`\\nabla U` (the default makes the robot's motion
        towards a quadratic goal over-damped with the default drag).
      damping: :math:`k_v`, N·s/m, on top of the robot's drag.

    Examples:
      >>> from potnav.envs import PotentialNavEnv, GradientPolicy
      >>> env = PotentialNavEnv("open")
      >>> policy = GradientPolicy(env)
      >>> obs, info = env.reset(seed=0)
      >>> [round(float(a), 3) for a in policy(obs)]  # far from the goal: full force along it
      [1.0, 1.0]
    """

    def __init__(self, env, gain: float = 5.0, damping: float = 0.0):
        u = env.unwrapped if hasattr(env, "unwrapped") else env
        if not hasattr(u, "field_params"):  # a vector env: read one of its envs
            u = env.get_attr("unwrapped")[0] if hasattr(env, "get_attr") else u
        self.world = fields.compile_world(u.world)
        self.params, self.spec = u.field_params, u.field_spec
        self.field = getattr(u, "field", None)  # a field of another kind, or None
        self._by_goal = {}
        self.max_force = u.robot.params.max_force
        self.gain = positive("GradientPolicy", "gain", gain, zero=True)
        self.damping = positive("GradientPolicy", "damping", damping, zero=True)

    def _grid_gradients(self, q, goals):
        """A grid field is solved for one goal: one field per distinct goal (cached; the
        goals are rounded to a micrometre, below the observation's float32 resolution)."""
        g = np.empty_like(q)
        keys = [tuple(np.round(gl.astype(float), 6)) for gl in goals]
        for key in set(keys):
            f = self._by_goal.get(key)
            if f is None:
                same = np.allclose(np.asarray(self.field.goal, float), key, atol=1e-4)
                f = self._by_goal[key] = self.field if same else self.field.with_goal(key)
            rows = [i for i, k in enumerate(keys) if k == key]
            g[rows] = np.asarray(f.gradient(q[rows]))
        return g

    def __call__(self, obs, info=None):
        if isinstance(obs, dict):  # a goal-conditioned env's observation
            obs = obs["observation"]
        obs = np.asarray(obs, np.float32)
        single = obs.ndim == 1
        o = obs[None] if single else obs
        q, v = o[:, 0:2], o[:, 2:4]
        goals = q + o[:, 4:6]
        if self.field is None:
            g = np.asarray(_gradients(q, goals, self.world, self.params, self.spec))
        elif isinstance(self.field, fields.GridField):
            g = self._grid_gradients(q, goals)
        else:  # the goal is traced: one call for every observation's goal
            g = np.asarray(_kind_gradients(q, goals, self.field))
        force = -self.gain * g - self.damping * v
        a = np.clip(force / self.max_force, -1.0, 1.0).astype(np.float32)
        return a[0] if single else a


def evaluate_policy(
    env, policy, episodes: int, *, seed: int = 0, max_steps: int = 1000, keep_paths: bool = False
) -> dict:
    """Runs ``policy`` (``obs -> action``) for ``episodes`` seeded episodes (seeds ``seed``,
    ``seed + 1``, ...) in ``env`` (a :class:`envs.PotentialNavEnv`), each ending on success
    or after ``max_steps`` steps. Returns ``success_rate``, ``successes``, ``mean_steps``,
    ``contacts`` (episodes that touched something) and, with ``keep_paths``, ``paths``
    (each ``[n, 2]``, m) and ``success`` (per episode)."""
    episodes = integer("evaluate_policy", "episodes", episodes, 1)
    max_steps = integer("evaluate_policy", "max_steps", max_steps, 1)
    successes, steps, contacts, paths, flags = 0, [], 0, [], []
    for k in range(episodes):
        obs, info = env.reset(seed=seed + k)
        path = [info["position"]]
        touched = False
        for n in range(1, max_steps + 1):
            obs, _, term, trunc, info = env.step(policy(obs))
            touched |= bool(info["contact"])
            if keep_paths:
                path.append(info["position"])
            if term or trunc:
                break
        successes += bool(info["is_success"])
        flags.append(bool(info["is_success"]))
        steps.append(n)
        contacts += touched
        if keep_paths:
            paths.append(np.array(path))
    out = {
        "episodes": episodes,
        "successes": successes,
        "success_rate": successes / episodes,
        "mean_steps": float(np.mean(steps)),
        "contacts": contacts,
    }
    if keep_paths:
        out.update(paths=paths, success=flags)
    return out
