"""``PotentialNavEnv``: the Gymnasium environment in which agents drive the point robot."""

from __future__ import annotations

import dataclasses
import math

import gymnasium as gym
import jax
import numpy as np
from gymnasium import spaces

from potnav import fields, worlds
from potnav.envs.simulation import PointRobot, RobotParams
from potnav.worlds.checks import ParameterError, fail, finite, integer, one_of, positive

__all__ = ["PotentialNavEnv", "REWARD_TYPES", "goal_reward"]

#: The rewards of the goal-conditioned env (``goal_conditioned=True``): ``"sparse"``,
#: -1 until the goal is within ``goal_tolerance`` and 0 there (Gymnasium-Robotics' Fetch
#: and PointMaze), or ``"dense"``, minus the distance to the goal (m).
REWARD_TYPES = ("sparse", "dense")
#: The longest episode an env (and the twin, and ``potnav train``) takes, steps: beyond it
#: a policy file or a caller would hold a run for hours.
MAX_EPISODE_STEPS = 10**6
#: The most rays of the range scan (``potnav train --rays``' range).
MAX_RAYS = 1024


def goal_reward(achieved_goal, desired_goal, goal_tolerance: float, reward_type: str):
    """The goal-conditioned reward for goals in the last axis (``[..., 2]`` each, any
    leading batch): ``[...]``. :meth:`PotentialNavEnv.compute_reward` and ``step`` both
    call it."""
    d = np.sqrt(np.sum((np.asarray(achieved_goal) - np.asarray(desired_goal)) ** 2, axis=-1))
    if reward_type == "dense":
        return -d
    return -(d > goal_tolerance).astype(d.dtype)


@jax.jit
def _point_gradient(field, q):
    return field.gradient(q)


class PotentialNavEnv(gym.Env):
    r"""Drive a disk robot to the goal of a polygon world by forces, in Pymunk.

    The world is one of potnav's (``worlds.names()``), a world file or a seeded random one;
    the robot is :class:`envs.PointRobot`: a disk of the world's ``robot_radius``, mass
    ``robot.mass``, frictionless and inelastic contacts, linear drag that makes
    ``robot.max_speed`` the terminal speed per axis under the largest force. One step holds
    one force for ``robot.dt`` seconds (``robot.substeps`` Pymunk steps).

    Contact tolerance: after a Pymunk step in which a contact began (an impact), or with
    two shapes or more in contact, an overlap of more than 0.25% of the radius
    (``envs.simulation.OVERLAP_TRIGGER``) is undone by the least displacement; a lasting
    single contact Pymunk holds to about 0.1%. So the overlap stays under 1% of the radius
    even pushed with full force into an acute corner (tested down to 2°), and the robot
    cannot pass a gap narrower than 99.5% of its diameter. It never tunnels: a substep
    moves it less than its radius.

    ## Action Space
    ``Box(-1, 1, (2,), float32)``: the force along x and y as a fraction of
    ``robot.max_force`` (N). Out-of-range actions are clipped to the box before use (and the
    clipped action is what the control cost sees); an action that is not finite raises
    ``ValueError``.

    ## Observation Space
    ``Box(float32)`` of shape ``(6 + 2 * gradient_obs + n_rays,)``:

    | index | observation | min | max | unit |
    |---|---|---|---|---|
    | 0, 1 | position x, y | bounds xmin, ymin | bounds xmax, ymax | m |
    | 2, 3 | velocity x, y | -1.5 max_speed | 1.5 max_speed | m/s |
    | 4, 5 | goal - position | -(width, height) | (width, height) | m |
    | 6, 7 | :math:`-\nabla U` (if ``gradient_obs``), its norm capped at ``gradient_cap`` | -gradient_cap | gradient_cap | N (J/m) |
    | 6 + 2 g ... | range scan (if ``n_rays`` > 0): distance from the robot's centre to the first obstacle or wall along ray k at angle :math:`2\pi k / n` in the world frame, capped at ``scan_range`` | 0 | scan_range | m |

    :math:`U` is the potential of :mod:`fields` with ``field_params`` and ``field_spec`` and the
    episode's goal, or that of ``field`` (any kind of :data:`fields.KINDS`: a name, or a
    field built on this world). The speed never exceeds :math:`\sqrt 2\,` ``max_speed`` (drag), so the
    velocity entries are inside their bounds; every entry is clipped to the box anyway.

    ## Rewards
    With :math:`d_t` the distance from the robot's centre to the goal after step t (m),
    :math:`a` the clipped action, ``success`` = :math:`d_t \le` ``goal_tolerance`` and
    ``contact`` = the robot touched an obstacle or wall during the step:

    .. math::

        r_t = w_p (d_{t-1} - d_t) + w_s [\text{success}] - w_c [\text{contact}]
              - w_u (a_x^2 + a_y^2)

    with :math:`w_p` = ``progress_weight`` (per m), :math:`w_s` = ``success_bonus``,
    :math:`w_c` = ``collision_penalty`` and :math:`w_u` = ``control_cost``.

    ## Goal-conditioned
    With ``goal_conditioned=True`` the observation is the ``Dict`` of Gymnasium-Robotics'
    goal environments: ``observation`` (the vector above), ``achieved_goal`` (the position,
    m) and ``desired_goal`` (the episode's goal, m), each float32; the reward is
    :meth:`compute_reward` of the two goals, ``"sparse"`` (-1, or 0 within
    ``goal_tolerance``) or ``"dense"`` (:math:`-d_t`) by ``reward_type``, vectorised over a
    batch in the leading axis, so that hindsight relabelling works unchanged:

    >>> env = PotentialNavEnv("open", goal_conditioned=True)
    >>> obs, info = env.reset(seed=0)
    >>> sorted(obs), float(env.compute_reward(obs["achieved_goal"], obs["desired_goal"], info))
    (['achieved_goal', 'desired_goal', 'observation'], -1.0)

    ## Starting State
    The world's start, at rest, unless ``random_start`` (uniform over the free space, at
    least ``2 * robot_radius`` from every obstacle and wall, from ``np_random``) or
    ``options["start"]``. The goal is the world's, unless ``random_goal`` (sampled the same
    way, at least 1 m from the start) or ``options["goal"]``. Given starts and goals are
    refused with a ``ValueError`` if the robot would overlap something there.

    ## Episode End
    Terminated when the goal is reached (``success``), or on a contact if
    ``terminate_on_collision``. Truncated after ``max_episode_steps`` steps (``None``: never;
    registered with ``gymnasium.make`` the ``TimeLimit`` wrapper does it, with 1000 steps by
    default).

    ## Info
    ``position`` and ``velocity`` (true, unclipped, float64, m and m/s), ``distance_to_goal``
    (m), ``clearance`` (m from the robot's surface to the nearest obstacle or wall; negative
    means overlap), ``contact`` and ``is_success``.

    ## Arguments
    ``world`` (name, path, ``worlds.World`` or ``"random:SEED"``), ``robot``
    (:class:`envs.RobotParams`), ``field_params``, ``field_spec``, ``field`` (a kind of
    :data:`fields.KINDS` with its defaults, or a field object built on this world, e.g.
    ``fields.navigation_function(world, kappa=8)``; the additive kinds are evaluated per step
    in NumPy from Pymunk's distances, the others by one compiled JAX call per step, and a
    grid field is rebuilt, once per goal, when the episode's goal changes), ``gradient_obs``,
    ``gradient_cap`` (N), ``n_rays``, ``scan_range`` (m), ``goal_tolerance`` (m),
    ``progress_weight``, ``success_bonus``, ``collision_penalty``, ``control_cost``,
    ``terminate_on_collision``, ``max_episode_steps``, ``random_start``, ``random_goal``,
    ``render_mode`` (``"rgb_array"`` or None), ``render_size`` (pixels along the longer side),
    ``render_field`` (draw the potential behind the world), ``goal_conditioned`` and
    ``reward_type`` (above).

    >>> env = PotentialNavEnv("open", gradient_obs=True, n_rays=8)
    >>> obs, info = env.reset(seed=1)
    >>> env.observation_space.shape, [round(float(v), 3) for v in obs[:6]]
    ((16,), [1.5, 1.5, 0.0, 0.0, 7.0, 7.0])

    ## Version History
    * v0: the first version.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(
        self,
        world="open",
        *,
        robot: RobotParams = RobotParams(),
        field_params: fields.FieldParams = fields.FieldParams(),
        field_spec: fields.FieldSpec = fields.FieldSpec(),
        field=None,
        gradient_obs: bool = False,
        gradient_cap: float = 10.0,
        n_rays: int = 0,
        scan_range: float = 2.0,
        goal_tolerance: float = 0.1,
        progress_weight: float = 1.0,
        success_bonus: float = 10.0,
        collision_penalty: float = 1.0,
        control_cost: float = 0.01,
        terminate_on_collision: bool = False,
        max_episode_steps: int | None = 1000,
        random_start: bool = False,
        random_goal: bool = False,
        render_mode: str | None = None,
        render_size: int = 400,
        render_field: bool = False,
        goal_conditioned: bool = False,
        reward_type: str = "sparse",
    ):
        self.world = worlds.resolve(world)
        if not isinstance(robot, RobotParams):
            raise TypeError(
                f"PotentialNavEnv.robot must be an envs.RobotParams, got {type(robot).__name__}"
            )
        self.robot = PointRobot(self.world, robot)
        self.field_params = field_params.validate()
        try:
            self._fp = fields.FieldParams(
                **{k: float(v) for k, v in field_params._asdict().items()}
            )
        except TypeError:
            fail("PotentialNavEnv", "field_params", "scalars (one field per env)", field_params)
        self.field_spec = field_spec
        self.field = None  # a field of another kind than the additive one (or None)
        self._fields_by_goal = {}
        if isinstance(field, str):
            one_of("PotentialNavEnv", "field", field, fields.KINDS)
            if field in fields.ADDITIVE_KINDS:
                self.field_spec = dataclasses.replace(field_spec, repulsive=field)
            else:
                self.field = fields.make_field(field, self.world)
        elif isinstance(field, fields.Field):
            self.field_params, self.field_spec = field.params, field.spec
            try:
                self._fp = fields.FieldParams(
                    **{k: float(v) for k, v in field.params._asdict().items()}
                )
            except TypeError:
                fail("PotentialNavEnv", "field.params", "scalars (one field per env)", field.params)
        elif field is not None:
            if not fields.is_field(field):
                fail(
                    "PotentialNavEnv", "field", f"a kind of {fields.KINDS} or a field object", field
                )
            self.field = field
        if render_mode is not None:
            one_of("PotentialNavEnv", "render_mode", render_mode, self.metadata["render_modes"])
        self.render_mode = render_mode
        self.metadata = dict(self.metadata, render_fps=round(1.0 / robot.dt))
        self.gradient_obs = bool(gradient_obs)
        me = "PotentialNavEnv"
        self.gradient_cap = positive(me, "gradient_cap", gradient_cap)
        self.n_rays = integer(me, "n_rays", n_rays, 0, MAX_RAYS)
        self.scan_range = positive(me, "scan_range", scan_range)
        self.goal_tolerance = positive(me, "goal_tolerance", goal_tolerance)
        self.progress_weight = finite(me, "progress_weight", progress_weight)
        self.success_bonus = finite(me, "success_bonus", success_bonus)
        self.collision_penalty = finite(me, "collision_penalty", collision_penalty)
        self.control_cost = finite(me, "control_cost", control_cost)
        self.terminate_on_collision = bool(terminate_on_collision)
        self.max_episode_steps = (
            None
            if max_episode_steps is None
            else integer(me, "max_episode_steps", max_episode_steps, 1, MAX_EPISODE_STEPS)
        )
        self.random_start, self.random_goal = bool(random_start), bool(random_goal)
        self.render_size = integer(me, "render_size", render_size, 16, 4096)
        self.render_field = bool(render_field)

        xmin, ymin, xmax, ymax = (float(v) for v in self.world.bounds)
        w, h = xmax - xmin, ymax - ymin
        vb = 1.5 * robot.max_speed
        low = [xmin, ymin, -vb, -vb, -w, -h]
        high = [xmax, ymax, vb, vb, w, h]
        if self.gradient_obs:
            low += [-self.gradient_cap] * 2
            high += [self.gradient_cap] * 2
        low += [0.0] * self.n_rays
        high += [self.scan_range] * self.n_rays
        self.observation_space = spaces.Box(
            np.array(low, np.float32), np.array(high, np.float32), dtype=np.float32
        )
        self._low, self._high = self.observation_space.low, self.observation_space.high
        self.goal_conditioned = bool(goal_conditioned)
        self.reward_type = one_of(me, "reward_type", reward_type, REWARD_TYPES)
        if self.goal_conditioned:
            box = spaces.Box(
                np.array([xmin, ymin], np.float32),
                np.array([xmax, ymax], np.float32),
                dtype=np.float32,
            )
            self.observation_space = spaces.Dict(
                {"observation": self.observation_space, "achieved_goal": box, "desired_goal": box}
            )
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        k = np.arange(self.n_rays)
        self._rays = np.stack(
            [
                np.cos(2 * np.pi * k / max(self.n_rays, 1)),
                np.sin(2 * np.pi * k / max(self.n_rays, 1)),
            ],
            axis=1,
        )
        self.goal = tuple(map(float, self.world.goal))
        self._distance = 0.0
        self._steps = 0
        self._background = None

    # -- the field -------------------------------------------------------------------------
    def compiled_world(self) -> fields.CompiledWorld:
        """The world as :mod:`fields` arrays, with the episode's goal. Built on demand: the
        env itself runs no JAX while it steps (so it forks safely into async vector envs)."""
        return fields.compile_world(self.world.replace(goal=self.goal))

    def kind_field(self):
        """The non-additive field aimed at the episode's goal (built once per goal), or
        ``None`` for the additive field."""
        if self.field is None:
            return None
        goal = tuple(self.goal)
        f = self._fields_by_goal.get(goal)
        if f is None:
            same = np.allclose(np.asarray(self.field.goal, float), goal, rtol=0, atol=1e-6)
            f = self.field if same else self.field.with_goal(goal)
            self._fields_by_goal = {goal: f}  # the current goal's only: memory stays bounded
        return f

    def field_gradient(self, position) -> np.ndarray:
        r""":math:`\nabla U` at ``position`` (m) for the episode's goal, float64 ``[2]``.

        The potential is :mod:`fields`' (``field_params``, ``field_spec``), evaluated with
        the same forms (:mod:`fields.forms`) on Python floats; its gradient is the forms'
        derivatives chained with the exact distances that Pymunk's point query gives for the
        obstacles and walls within the influence distance (the gradient of a distance is the
        unit vector away from the nearest point). One JAX call per step would cost more than
        the whole physics step; the tests check this against ``fields.gradient``
        (``jax.grad``).
        """
        x, y = float(position[0]), float(position[1])
        if self.field is not None:
            return np.asarray(
                _point_gradient(self.kind_field(), np.array([x, y], np.float32)), float
            )
        p, xp = self._fp, fields.SCALAR
        r = self.world.robot_radius
        nearest = {}
        of = self.robot.obstacle_of
        walls = self.field_spec.walls
        for hit in self.robot.point_query((x, y), p.rho0 + r):
            oid = of[hit.shape]
            if hit.shape in self.robot.wall_shapes:
                if not walls:
                    continue
                # Each side of the box is its own term, as in fields; a disk workspace's
                # circle is one term, exact below (Pymunk has it as 256 chords).
                if self.world.workspace is None:
                    nearest[hit.shape] = hit
                continue
            if oid not in nearest or hit.distance < nearest[oid].distance:
                nearest[oid] = hit
        repulsive = fields.REPULSIVE_FORMS[self.field_spec.repulsive]
        terms = [(hit.distance, hit.gradient) for hit in nearest.values()]
        if walls and self.world.workspace is not None:
            (cx, cy), r0 = self.world.workspace.center, self.world.workspace.radius
            ox, oy = x - cx, y - cy
            n = math.hypot(ox, oy)
            # The distance to the circle, r0 - |q - c|: its gradient points to the centre.
            terms.append((r0 - n, (-ox / n, -oy / n) if n > 0 else (0.0, 0.0)))
        total = rx = ry = 0.0
        for distance, (gx, gy) in terms:
            k, slope = repulsive.kernel(distance - r, p, xp)
            total += k
            rx += slope * gx
            ry += slope * gy
        dx, dy = x - self.goal[0], y - self.goal[1]
        if repulsive.factor is not None:  # F(q) sum k: the product rule
            f, (fx, fy) = repulsive.factor(dx, dy, p, xp)
            rx, ry = rx * f + total * fx, ry * f + total * fy
        _, (ax, ay) = fields.ATTRACTIVE_FORMS[self.field_spec.attractive](dx, dy, p, xp)
        return np.array([ax + rx, ay + ry])

    # -- gymnasium API ---------------------------------------------------------------------
    def _sample_free(self, away_from=None):
        r = self.world.robot_radius
        return tuple(
            float(v)
            for v in worlds.sample_free(
                self.world, 1, self.np_random, margin=r, away_from=away_from, min_distance=1.0
            )[0]
        )

    def _given(self, options, key):
        q = options[key]
        try:
            q = np.asarray(q, dtype=float)
        except (TypeError, ValueError):
            fail("PotentialNavEnv.reset", f"options[{key!r}]", "a point (x, y)", options[key])
        if q.shape != (2,) or not np.all(np.isfinite(q)):
            fail(
                "PotentialNavEnv.reset", f"options[{key!r}]", "a finite point (x, y)", options[key]
            )
        xmin, ymin, xmax, ymax = self.world.bounds
        if not (xmin < q[0] < xmax and ymin < q[1] < ymax):
            raise ParameterError(
                f"reset: options[{key!r}] ({q[0]:g}, {q[1]:g}) is outside the bounds "
                f"{tuple(self.world.bounds)}"
            )
        c = self.robot.clearance(q)
        if c < 0:
            raise ParameterError(
                f"reset: options[{key!r}] ({q[0]:g}, {q[1]:g}): the robot would overlap an "
                f"obstacle or wall by {-c:.3g} m there"
            )
        return (float(q[0]), float(q[1]))

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        options = {} if options is None else dict(options)
        unknown = set(options) - {"start", "goal"}
        if unknown:
            raise ParameterError(
                f"reset: unknown options {sorted(unknown)}; known: ['goal', 'start']"
            )
        start = (
            self._given(options, "start")
            if "start" in options
            else self._sample_free()
            if self.random_start
            else tuple(map(float, self.world.start))
        )
        goal = (
            self._given(options, "goal")
            if "goal" in options
            else self._sample_free(away_from=start)
            if self.random_goal
            else tuple(map(float, self.world.goal))
        )
        if goal != self.goal:
            self.goal = goal
            self._background = None  # a field picture shows the goal's potential
        self.robot.reset(start)
        self._steps = 0
        self._distance = math.dist(start, goal)
        x, y, vx, vy = self._state()
        return self._observation(x, y, vx, vy), self._info(
            x, y, vx, vy, self._distance <= self.goal_tolerance
        )

    def _observation(self, x, y, vx, vy):
        gx, gy = self.goal
        obs = [x, y, vx, vy, gx - x, gy - y]
        if self.gradient_obs:
            g = self.field_gradient((x, y))
            n = math.hypot(g[0], g[1])
            k = -self.gradient_cap / n if n > self.gradient_cap else -1.0
            obs += [k * g[0], k * g[1]]
        out = np.array(obs, np.float32)
        if self.n_rays:
            out = np.concatenate(
                [out, self.robot.scan(self._rays, self.scan_range).astype(np.float32)]
            )
        out = np.minimum(np.maximum(out, self._low), self._high)  # (np.clip is slower)
        if self.goal_conditioned:
            return {
                "observation": out,
                "achieved_goal": out[0:2].copy(),
                "desired_goal": np.minimum(
                    np.maximum(np.array(self.goal, np.float32), self._low[0:2]), self._high[0:2]
                ),
            }
        return out

    def compute_reward(self, achieved_goal, desired_goal, info=None):
        """The goal-conditioned reward (``reward_type``) of ``achieved_goal`` against
        ``desired_goal`` (``[2]`` each, or ``[n, 2]`` batches: then ``[n]``), as
        Gymnasium-Robotics' goal environments have it, so that hindsight relabelling
        (Stable-Baselines3's ``HerReplayBuffer``) can recompute it; ``info`` is not used.
        The reward ``step`` returns in goal-conditioned mode is this of the step's
        achieved and desired goals."""
        a = np.asarray(achieved_goal, np.float64)
        g = np.asarray(desired_goal, np.float64)
        if a.shape[-1:] != (2,) or g.shape[-1:] != (2,):
            raise ParameterError(
                f"compute_reward: goals are points in the last axis ([..., 2]), got "
                f"shapes {a.shape} and {g.shape}"
            )
        return goal_reward(a, g, self.goal_tolerance, self.reward_type)

    def _state(self):
        p, v = self.robot.body.position, self.robot.body.velocity
        return p.x, p.y, v.x, v.y

    def _info(self, x, y, vx, vy, success):
        return {
            "position": np.array((x, y)),
            "velocity": np.array((vx, vy)),
            "distance_to_goal": self._distance,
            "clearance": self.robot.clearance(),
            "contact": self.robot.touched,
            "is_success": success,
        }

    def step(self, action):
        try:
            if type(action) is np.ndarray and action.shape == (2,):
                ax, ay = action.tolist()  # the common case, fast
            else:  # (as objects: None and text are refused by float, never read as NaN)
                ax, ay = np.asarray(action, dtype=object).reshape(2).tolist()
            ax, ay = float(ax), float(ay)
        except (TypeError, ValueError, OverflowError):
            raise ParameterError(
                f"{action!r} ({type(action)}) invalid: the action is a pair "
                f"(force x, force y) in [-1, 1]"
            ) from None
        if not (math.isfinite(ax) and math.isfinite(ay)):
            raise ParameterError(f"{action!r} ({type(action)}) invalid: not finite")
        ax = 1.0 if ax > 1.0 else (-1.0 if ax < -1.0 else ax)
        ay = 1.0 if ay > 1.0 else (-1.0 if ay < -1.0 else ay)
        fmax = self.robot.params.max_force
        self.robot.step((ax * fmax, ay * fmax))
        self._steps += 1
        x, y, vx, vy = self._state()
        gx, gy = self.goal
        d = math.hypot(gx - x, gy - y)
        success = d <= self.goal_tolerance
        contact = self.robot.touched
        obs = self._observation(x, y, vx, vy)
        if self.goal_conditioned:  # of the observed goals, as relabelling recomputes it
            reward = float(
                goal_reward(
                    obs["achieved_goal"].astype(np.float64),
                    obs["desired_goal"].astype(np.float64),
                    self.goal_tolerance,
                    self.reward_type,
                )
            )
        else:
            reward = (
                self.progress_weight * (self._distance - d)
                + self.success_bonus * success
                - self.collision_penalty * contact
                - self.control_cost * (ax * ax + ay * ay)
            )
        self._distance = d
        terminated = success or (self.terminate_on_collision and contact)
        truncated = self.max_episode_steps is not None and self._steps >= self.max_episode_steps
        return obs, reward, terminated, truncated, self._info(x, y, vx, vy, success)

    # -- rendering -------------------------------------------------------------------------
    def _pixels(self):
        xmin, ymin, xmax, ymax = (float(v) for v in self.world.bounds)
        scale = self.render_size / max(xmax - xmin, ymax - ymin)
        width = max(1, round((xmax - xmin) * scale))
        height = max(1, round((ymax - ymin) * scale))
        return xmin, ymax, scale, width, height

    def _draw_background(self):
        import shapely

        xmin, ymax, scale, width, height = self._pixels()
        px = xmin + (np.arange(width) + 0.5) / scale
        py = ymax - (np.arange(height) + 0.5) / scale
        X, Y = np.meshgrid(px, py)
        if self.render_field:
            import matplotlib

            q = np.stack([X, Y], axis=-1).astype(np.float32)
            if self.field is not None:
                u = np.asarray(self.kind_field().potential(q))
            else:
                u = np.asarray(
                    fields.potential(q, self.compiled_world(), self.field_params, self.field_spec)
                )
            u = np.log1p(np.maximum(u, 0.0))
            hi = float(np.percentile(u, 98))  # the repulsion's spikes would flatten the rest
            u = np.clip((u - u.min()) / max(hi - float(u.min()), 1e-12), 0.0, 1.0)
            img = matplotlib.colormaps["viridis"](u)[..., :3] * 0.55 + 0.45
        else:
            img = np.ones((height, width, 3))
        mask = np.zeros((height, width), bool)
        for o in self.world.obstacles:
            if o.is_circle:
                (cx, cy), r = o.shape.center, o.shape.radius
                mask |= (X - cx) ** 2 + (Y - cy) ** 2 <= r * r
            else:
                mask |= shapely.contains_xy(o.shape, X, Y)
        img[mask] = (0.35, 0.35, 0.38)
        self._background = (img * 255).astype(np.uint8)
        self._X, self._Y = X, Y

    def _disk(self, img, center, radius, color):
        xmin, ymax, scale, width, height = self._pixels()
        c0 = int(max(0, (center[0] - radius - xmin) * scale - 1))
        c1 = int(min(width, (center[0] + radius - xmin) * scale + 2))
        r0 = int(max(0, (ymax - center[1] - radius) * scale - 1))
        r1 = int(min(height, (ymax - center[1] + radius) * scale + 2))
        X, Y = self._X[r0:r1, c0:c1], self._Y[r0:r1, c0:c1]
        inside = (X - center[0]) ** 2 + (Y - center[1]) ** 2 <= radius * radius
        img[r0:r1, c0:c1][inside] = color

    def render(self):
        """An ``rgb_array`` picture (uint8 ``[H, W, 3]``, y up): obstacles grey, goal
        tolerance disk green, robot blue (and the potential behind, if ``render_field``)."""
        if self.render_mode is None:
            gym.logger.warn(
                "PotentialNavEnv.render() called without a render_mode; "
                "make the env with render_mode='rgb_array'"
            )
            return None
        if self._background is None:
            self._draw_background()
        img = self._background.copy()
        px = 1.5 / self._pixels()[2]
        self._disk(img, self.goal, max(self.goal_tolerance, px), (40, 160, 60))
        self._disk(img, self.robot.position, max(self.world.robot_radius, px), (30, 90, 200))
        return img

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_background"] = None  # redrawn on demand
        state.pop("_X", None)
        state.pop("_Y", None)
        return state
