r"""The JAX twin of :class:`envs.PotentialNavEnv`: the same robot, observations and rewards
as pure functions that jit and vmap over thousands of envs and over worlds.

gymnax's interface: ``twin.reset(key, params) -> (obs, state)`` and
``twin.step(key, state, action, params) -> (obs, state, reward, terminated, truncated,
info)``, with ``state`` a :class:`TwinState` and ``params`` a :class:`TwinParams` (pytrees:
the compiled world, the robot's numbers, the field's, the rewards'); the static choices
(observation layout, substeps, episode end) are the :class:`PointNavTwin`'s own. ``step``
does not reset; :class:`AutoReset` does, as gymnax's environments and Brax's wrappers do.

>>> import jax
>>> from potnav import envs
>>> twin, params = envs.make_twin("open")
>>> obs, state = twin.reset(jax.random.key(0), params)
>>> obs, state, reward, terminated, truncated, info = twin.step(
...     jax.random.key(1), state, jax.numpy.array([1.0, 1.0]), params)
>>> obs.shape, bool(info["contact"])
((6,), False)

The robot is the Pymunk env's (:mod:`envs.simulation`): a disk of the world's radius and
mass ``m`` driven by a force held for ``dt``, integrated in ``substeps`` steps of
:math:`h` in Chipmunk's order (the position with the previous velocity, then
:math:`v \leftarrow \gamma v + (F/m) h` with the same drag :math:`\gamma`), so that in free
space the two agree to rounding. Contacts are frictionless and inelastic, from the exact
distances: after every substep the overlap with the obstacles and walls is undone by the
least displacement, as the Pymunk env undoes it (over the two constraints, linearised at
the substep's position, that bind most: exact for a wedge of any angle), and the velocity
loses its part into them by the least change (none is left into either side of a wedge).
A substep moves the robot less than its radius (:class:`envs.RobotParams` refuses more),
so it cannot tunnel.

Contacts look only at the obstacles near the robot: the primitives (polygon edges, circles)
within reach of a cell of a grid laid over the world when the params are built, where
reach is the robot radius plus 1.5 times the longest move of one step plus 1 cm, so that
every primitive the robot can touch during a step starting in that cell is among them
(an exact bound, checked by the tests against shapely). The observation's gradient and the
info's clearance are :mod:`fields`' own, over the whole world.

:meth:`PointNavTwin.step_batch` steps a batch with contacts only where there can be
contact: the envs whose clearance exceeds a step's longest move skip the contact solve
(under ``vmap`` every env would run it, in free space too), the others are gathered and
solved alone. Its results are ``vmap(step)``'s.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from gymnasium import spaces

from potnav import fields
from potnav.envs.env import MAX_RAYS, PotentialNavEnv
from potnav.envs.simulation import RobotParams
from potnav.envs.twin_build import NEVER, TOUCH, TwinParams, TwinState, twin_params
from potnav.envs.twin_contact import SLACK, constraints, gather, near_set, overlap, resolve
from potnav.fields.distance import ray_cast
from potnav.fields.near import refine
from potnav.worlds.checks import ParameterError, fail, integer, positive

__all__ = ["TwinParams", "TwinState", "PointNavTwin", "AutoReset", "make_twin", "twin_params"]


class PointNavTwin:
    """The twin of a :class:`envs.PotentialNavEnv` (its static choices: observation
    layout, substeps, starts and goals, episode end). :func:`make_twin` builds one with its
    :class:`TwinParams`; :meth:`from_env` copies a Pymunk env's settings.

    The observation, reward, termination and info are the Pymunk env's (see its docstring),
    with the gradient of the additive field (:class:`fields.Field` with ``field_spec``)
    and the range scan from exact distances. With ``diagnostics``, ``info`` also has
    ``penetration``: the deepest overlap left at the end of a substep during the step (m;
    the near capsules and walls, measured once more after the contact step).
    """

    def __init__(
        self,
        *,
        substeps: int = 10,
        gradient_obs: bool = False,
        gradient_cap: float = 10.0,
        n_rays: int = 0,
        scan_range: float = 2.0,
        field_spec: fields.FieldSpec = fields.FieldSpec(),
        random_start: bool = False,
        random_goal: bool = False,
        terminate_on_collision: bool = False,
        min_goal_distance: float = 1.0,
        diagnostics: bool = False,
    ):
        me = "PointNavTwin"
        self.diagnostics = bool(diagnostics)
        self.substeps = integer(me, "substeps", substeps, 1)
        self.gradient_obs = bool(gradient_obs)
        self.gradient_cap = positive(me, "gradient_cap", gradient_cap)
        self.n_rays = integer(me, "n_rays", n_rays, 0, MAX_RAYS)
        self.scan_range = positive(me, "scan_range", scan_range)
        if not isinstance(field_spec, fields.FieldSpec):
            fail(me, "field_spec", "a fields.FieldSpec", field_spec)
        self.field_spec = field_spec
        self.random_start, self.random_goal = bool(random_start), bool(random_goal)
        self.terminate_on_collision = bool(terminate_on_collision)
        self.min_goal_distance = positive(me, "min_goal_distance", min_goal_distance, zero=True)
        k = np.arange(self.n_rays)
        self._rays = np.stack(
            [
                np.cos(2 * np.pi * k / max(self.n_rays, 1)),
                np.sin(2 * np.pi * k / max(self.n_rays, 1)),
            ],
            axis=1,
        )

    def _settings(self) -> tuple:
        return (
            self.diagnostics,
            self.substeps,
            self.gradient_obs,
            self.gradient_cap,
            self.n_rays,
            self.scan_range,
            self.field_spec,
            self.random_start,
            self.random_goal,
            self.terminate_on_collision,
            self.min_goal_distance,
        )

    # Two twins of the same settings are one static argument of a jitted function: a
    # program compiled for one serves the other (their worlds are in the params).
    def __eq__(self, other):
        return type(other) is type(self) and other._settings() == self._settings()

    def __hash__(self):
        return hash((type(self), self._settings()))

    @classmethod
    def from_env(cls, env, *, seed: int = 0, dtype=None):
        """The twin of a Pymunk env (or a wrapper of one) and its params: the same world,
        robot, field, observation and rewards (the additive field only)."""
        u = env.unwrapped if hasattr(env, "unwrapped") else env
        if not isinstance(u, PotentialNavEnv):
            fail("PointNavTwin.from_env", "env", "a PotentialNavEnv", env)
        if u.field is not None:
            raise ParameterError(
                "PointNavTwin.from_env: the twin observes the additive field's "
                f"gradient only, not the env's {type(u.field).__name__}"
            )
        twin = cls(
            substeps=u.robot.params.substeps,
            gradient_obs=u.gradient_obs,
            gradient_cap=u.gradient_cap,
            n_rays=u.n_rays,
            scan_range=u.scan_range,
            field_spec=u.field_spec,
            random_start=u.random_start,
            random_goal=u.random_goal,
            terminate_on_collision=u.terminate_on_collision,
        )
        steps = u.max_episode_steps if u.max_episode_steps is not None else NEVER
        params = twin_params(
            u.world,
            robot=u.robot.params,
            field_params=u.field_params,
            goal_tolerance=u.goal_tolerance,
            progress_weight=u.progress_weight,
            success_bonus=u.success_bonus,
            collision_penalty=u.collision_penalty,
            control_cost=u.control_cost,
            max_episode_steps=steps,
            seed=seed,
            dtype=dtype,
        )
        return twin, params

    # -- spaces ---------------------------------------------------------------------------
    @property
    def observation_size(self) -> int:
        return 6 + 2 * self.gradient_obs + self.n_rays

    def observation_bounds(self, params: TwinParams):
        """``(low, high)`` of the observation, as the Pymunk env's box."""
        b = params.world.bounds
        w, h = b[..., 2] - b[..., 0], b[..., 3] - b[..., 1]
        vb = 1.5 * params.max_speed
        low = [b[..., 0], b[..., 1], -vb, -vb, -w, -h]
        high = [b[..., 2], b[..., 3], vb, vb, w, h]
        cap = jnp.full_like(w, self.gradient_cap)
        if self.gradient_obs:
            low += [-cap, -cap]
            high += [cap, cap]
        low += [jnp.zeros_like(w)] * self.n_rays
        high += [jnp.full_like(w, self.scan_range)] * self.n_rays
        return jnp.stack(low, axis=-1), jnp.stack(high, axis=-1)

    def observation_space(self, params: TwinParams) -> spaces.Box:
        low, high = (np.asarray(v, np.float32) for v in self.observation_bounds(params))
        return spaces.Box(low, high, dtype=np.float32)

    action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)

    # -- observation ----------------------------------------------------------------------
    def _scan(self, p, params: TwinParams):
        """Distance along each ray from the centre to the first capsule or wall."""
        hit = ray_cast(p, self._rays, params.cap_a, params.cap_b, params.cap_r, params.world)
        # (A box's sides are among the capsules.)
        return jnp.minimum(hit, self.scan_range)

    def _observe(self, p, v, goal, params: TwinParams):
        parts = [p, v, goal - p]
        if self.gradient_obs:
            g = fields.gradient(p, params.world._replace(goal=goal), params.field, self.field_spec)
            n2 = jnp.sum(g * g)
            n = jnp.sqrt(jnp.where(n2 > 0, n2, 1.0))
            k = jnp.where(n > self.gradient_cap, -self.gradient_cap / n, -1.0)
            parts.append(k * g)
        if self.n_rays:
            parts.append(self._scan(p, params))
        low, high = self.observation_bounds(params)
        return jnp.clip(jnp.concatenate(parts), low, high)

    # -- gymnax API -----------------------------------------------------------------------
    def _pick(self, key, params: TwinParams, start):
        """A goal from the table at least ``min_goal_distance`` from ``start``: the first of
        16 candidates that is, else the farthest of them."""
        idx = jax.random.randint(key, (16,), 0, params.starts.shape[0])
        cand = params.starts[idx]
        dist = jnp.sqrt(jnp.sum((cand - start) ** 2, axis=-1))
        far = dist >= self.min_goal_distance
        return cand[jnp.where(jnp.any(far), jnp.argmax(far), jnp.argmax(dist))]

    def reset(self, key, params: TwinParams):
        """``(obs, state)``: the world's start (or a random free one), at rest."""
        # One draw per random choice, and none to spare: under vmap an auto-reset runs
        # this in every env at every step.
        k1, k2 = jax.random.split(key) if self.random_start and self.random_goal else (key, key)
        w = params.world
        start = (
            params.starts[jax.random.randint(k1, (), 0, params.starts.shape[0])]
            if self.random_start
            else w.start
        )
        goal = self._pick(k2, params, start) if self.random_goal else w.goal
        zero = jnp.zeros_like(start)
        d = jnp.sqrt(jnp.sum((goal - start) ** 2))
        state = TwinState(start, zero, goal, d, jnp.zeros((), jnp.int32))
        return self._observe(start, zero, goal, params), state

    def step(self, key, state: TwinState, action, params: TwinParams):
        """One control period: ``(obs, state, reward, terminated, truncated, info)``. The
        action is clipped to [-1, 1]; ``key`` is unused (the dynamics are deterministic)."""
        del key
        a = self._action(state, action)
        return self._finish(state, a, self._move(state, a, params, True), params)

    def step_batch(self, keys, state: TwinState, action, params: TwinParams):
        """:meth:`step` of a batch of envs (``state`` and ``action`` with a leading env axis,
        ``params`` shared), with contacts only where there can be contact: the envs that
        nothing is near enough to touch during the step (their clearance exceeds the
        longest move of one step, 1.5 √2 ``max_speed`` ``dt``) move in free space; the others
        are gathered into a sub-batch (a sixteenth or a quarter of the envs:
        :func:`fields.near.refine`) and run the contact solve, or, when more than a quarter
        may touch, every env does. The results are
        :meth:`step`'s under ``vmap``: in free space the contact solve moves nothing."""
        del keys
        a = jax.vmap(self._action)(state, action)
        may = jax.vmap(lambda p, v: self._may_touch(p, v, params))(state.position, state.velocity)

        def move(s, a, contacts):
            return jax.vmap(lambda s, a: self._move(s, a, params, contacts))(s, a)

        moved = refine(may, move(state, a, False), lambda s, a: move(s, a, True), state, a)
        return jax.vmap(lambda s, a, m: self._finish(s, a, m, params))(state, a, moved)

    def _action(self, state: TwinState, action):
        return jnp.clip(jnp.asarray(action, state.position.dtype), -1.0, 1.0)

    def _may_touch(self, p, v, params: TwinParams):
        """Whether the robot at ``p`` (with velocity ``v``) can come within touching
        distance of anything during one step: its clearance from the near capsules and a
        disk workspace's wall is under the longest move of one step (speed at most
        √2 ``max_speed``, or ``|v|`` if faster) plus the touching tolerance."""
        near = gather(near_set(p, params), params)
        radius = params.world.robot_radius
        cons = constraints(p[0], p[1], near, params)
        d = cons[0][0]
        for c in cons[1:]:
            d = jnp.minimum(d, c[0])
        speed = jnp.maximum(np.sqrt(2.0) * params.max_speed, jnp.sqrt(jnp.sum(v * v)))
        reach = 1.5 * speed * params.dt + (TOUCH + SLACK) * radius
        return d - radius < reach

    def _move(self, state: TwinState, a, params: TwinParams, contacts: bool):
        """The period's substeps from ``state`` under the clipped action ``a``, with the
        contact solve (``contacts``) or in free space: ``(px, py, vx, vy, contact,
        deepest)``."""
        h = params.dt / self.substeps
        gamma = 1.0 - params.max_force * h / (params.mass * params.max_speed)
        acc = a * params.max_force / params.mass * h
        radius = params.world.robot_radius
        near = gather(near_set(state.position, params), params) if contacts else None

        def substep(carry, _):
            px, py, vx, vy, touched, deepest = carry
            # Chipmunk's order: the position with the previous velocity, then the velocity.
            px, py = px + vx * h, py + vy * h
            vx, vy = gamma * vx + acc[0], gamma * vy + acc[1]
            if contacts:
                px, py, vx, vy, t = resolve(px, py, vx, vy, near, params, radius)
                touched = touched | t
                if self.diagnostics:  # the overlap left at the substep's end
                    deepest = jnp.maximum(deepest, overlap(px, py, near, params, radius))
            return (px, py, vx, vy, touched, deepest), None

        p0, v0 = state.position, state.velocity
        init = (p0[0], p0[1], v0[0], v0[1], jnp.zeros((), bool), jnp.asarray(-jnp.inf, p0.dtype))
        out, _ = jax.lax.scan(substep, init, None, length=self.substeps)
        return out

    def _finish(self, state: TwinState, a, moved, params: TwinParams):
        px, py, vx, vy, contact, deepest = moved
        p, v = jnp.stack([px, py]), jnp.stack([vx, vy])
        goal = state.goal
        d = jnp.sqrt(jnp.sum((goal - p) ** 2))
        success = d <= params.goal_tolerance
        reward = (
            params.progress_weight * (state.distance - d)
            + params.success_bonus * success
            - params.collision_penalty * contact
            - params.control_cost * jnp.sum(a * a)
        )
        t = state.time + 1
        terminated = success | (self.terminate_on_collision & contact)
        truncated = t >= params.max_episode_steps
        new = TwinState(p, v, goal, d, t)
        info = {
            "position": p,
            "velocity": v,
            "distance_to_goal": d,
            "clearance": fields.clearance(p, params.world),
            "contact": contact,
            "is_success": success,
        }
        if self.diagnostics:
            info["penetration"] = jnp.maximum(deepest, 0.0)
        return self._observe(p, v, goal, params), new, reward, terminated, truncated, info


class AutoReset:
    """A twin that resets an env whose episode ended within ``step``: the observation and
    state returned are the new episode's, ``info["final_observation"]`` the last of the old
    (for bootstrapping a truncated episode); reward and flags are the ended step's."""

    def __init__(self, twin: PointNavTwin):
        self.twin = twin

    def __getattr__(self, name):
        if name == "twin":  # (not set yet: while unpickling or copying)
            raise AttributeError(name)
        return getattr(self.twin, name)

    def __eq__(self, other):
        return type(other) is type(self) and other.twin == self.twin

    def __hash__(self):
        return hash((type(self), self.twin))

    def reset(self, key, params):
        return self.twin.reset(key, params)

    def step(self, key, state, action, params):
        # The twin's step draws nothing from its key, so the reset may have it whole (a
        # split per env and step is a noticeable share of the step under vmap).
        obs, state, reward, terminated, truncated, info = self.twin.step(key, state, action, params)
        obs_r, state_r = self.twin.reset(key, params)
        done = terminated | truncated
        state = jax.tree.map(lambda r, s: jnp.where(done, r, s), state_r, state)
        info = dict(info, final_observation=obs)
        return jnp.where(done, obs_r, obs), state, reward, terminated, truncated, info

    def step_batch(self, keys, state, action, params):
        """:meth:`step` of a batch of envs, the twin's contacts compacted
        (:meth:`PointNavTwin.step_batch`)."""
        obs, state, reward, terminated, truncated, info = self.twin.step_batch(
            keys, state, action, params
        )
        obs_r, state_r = jax.vmap(self.twin.reset, (0, None))(keys, params)
        done = terminated | truncated

        def pick(r, s):
            return jnp.where(done.reshape(done.shape + (1,) * (s.ndim - 1)), r, s)

        state = jax.tree.map(pick, state_r, state)
        info = dict(info, final_observation=obs)
        return pick(obs_r, obs), state, reward, terminated, truncated, info


def make_twin(
    world="open",
    *,
    robot: RobotParams = RobotParams(),
    field_params: fields.FieldParams = fields.FieldParams(),
    seed: int = 0,
    dtype=None,
    auto_reset: bool = False,
    **options,
):
    """``(twin, params)`` for ``world`` (or a list of worlds, stacked): ``options`` are
    :class:`PointNavTwin`'s (observation, starts, episode end) and :func:`twin_params`'
    reward and episode keywords, named as the Pymunk env names them."""
    reward_keys = {
        "goal_tolerance",
        "progress_weight",
        "success_bonus",
        "collision_penalty",
        "control_cost",
        "max_episode_steps",
    }
    rewards = {k: options.pop(k) for k in list(options) if k in reward_keys}
    twin = PointNavTwin(substeps=robot.substeps, **options)
    params = twin_params(
        world, robot=robot, field_params=field_params, seed=seed, dtype=dtype, **rewards
    )
    return (AutoReset(twin) if auto_reset else twin), params
