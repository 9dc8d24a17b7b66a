r"""Proximal policy optimisation on the JAX twin, and the learned policy it leaves.

A compact PPO (Schulman et al. 2017, clipped objective, GAE(λ)) in the style of
PureJaxRL: the rollout, the advantages and the epochs of minibatch updates are one
compiled function of the runner's state, called once per update from Python (so that a
progress bar can follow); the optimiser is optax's Adam with gradient clipping. The actor
and the critic are separate tanh MLPs on the observation scaled to [-1, 1] by the
observation box (no running statistics: the policy is a pure function of its weights and
the box); the actor's Gaussian has a state-independent log standard deviation and the env
clips its samples to the action box. A truncated episode bootstraps from the value of its
last observation (``info["final_observation"]`` of :class:`envs.AutoReset`).

>>> from potnav import envs
>>> from potnav.envs import ppo
>>> twin, params = envs.make_twin("open", random_start=True, auto_reset=True,
...                               max_episode_steps=200)
>>> cfg = ppo.PPOConfig(total_steps=1_000_000, num_envs=256, num_steps=32)
>>> cfg.updates  # then: policy, curve = ppo.train(twin, params, cfg)
122

The learned policy is judged in the Pymunk env (``potnav evaluate``): the twin trains,
the original judges.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import os
import zipfile
import zlib
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from potnav.fields.memory import check_memory
from potnav.navigation.planning.checkpoint import digest
from potnav.worlds.checks import ParameterError, integer, positive

__all__ = [
    "PPOConfig",
    "LearnedPolicy",
    "POLICY_LIMITS",
    "policy_digest",
    "train",
    "evaluate_twin",
    "mlp_init",
    "mlp_apply",
    "init_weights",
]


@dataclasses.dataclass(frozen=True)
class PPOConfig:
    """PPO's numbers (CleanRL's and PureJaxRL's defaults for continuous control, with
    more envs and a longer horizon: gamma = 0.995, so that a success 200 steps away still
    counts when the way out of u_trap's cup first leads away from the goal). ``total_steps`` env steps in all, in updates of ``num_envs`` x
    ``num_steps``; each update runs ``epochs`` passes of ``minibatches`` minibatches."""

    total_steps: int = 2_000_000
    num_envs: int = 512
    num_steps: int = 64
    epochs: int = 4
    minibatches: int = 8
    learning_rate: float = 3e-4
    anneal_lr: bool = True
    gamma: float = 0.995
    gae_lambda: float = 0.95
    clip: float = 0.2
    entropy_coef: float = 0.0
    value_coef: float = 0.5
    max_grad_norm: float = 0.5
    hidden: tuple = (64, 64)
    log_std_init: float = -0.5
    seed: int = 0

    def validate(self) -> PPOConfig:
        me = "PPOConfig"
        for name in ("total_steps", "num_envs", "num_steps", "epochs", "minibatches"):
            integer(me, name, getattr(self, name), 1)
        for name in ("learning_rate", "gamma", "gae_lambda", "clip", "max_grad_norm"):
            positive(me, name, getattr(self, name))
        positive(me, "entropy_coef", self.entropy_coef, zero=True)
        positive(me, "value_coef", self.value_coef, zero=True)
        if (self.num_envs * self.num_steps) % self.minibatches:
            raise ParameterError(
                f"PPOConfig: num_envs * num_steps ({self.num_envs * self.num_steps}) "
                f"is not a multiple of minibatches ({self.minibatches})"
            )
        if not self.hidden or any(int(h) < 1 for h in self.hidden):
            raise ParameterError(f"PPOConfig: hidden {self.hidden!r} must be positive layer widths")
        return self

    @property
    def updates(self) -> int:
        return max(1, self.total_steps // (self.num_envs * self.num_steps))


# -- networks ------------------------------------------------------------------------------
def mlp_init(key, sizes, last_scale: float):
    """A tanh MLP's layers ``[(W, b), ...]``: orthogonal weights (gain √2, the last
    ``last_scale``), zero biases, as CleanRL initialises PPO's networks."""
    layers = []
    keys = jax.random.split(key, len(sizes) - 1)
    for i, (k, n_in, n_out) in enumerate(zip(keys, sizes[:-1], sizes[1:])):
        gain = last_scale if i == len(sizes) - 2 else np.sqrt(2.0)
        w = jax.nn.initializers.orthogonal(gain)(k, (n_in, n_out), jnp.float32)
        layers.append((w, jnp.zeros(n_out, jnp.float32)))
    return layers


def mlp_apply(layers, x):
    for w, b in layers[:-1]:
        x = jnp.tanh(x @ w + b)
    w, b = layers[-1]
    return x @ w + b


def _scale(obs, low, high):
    mid, half = 0.5 * (high + low), 0.5 * (high - low)
    return (obs - mid) / jnp.where(half > 0, half, 1.0)


def _log_prob(mean, log_std, a):
    z = (a - mean) * jnp.exp(-log_std)
    return jnp.sum(-0.5 * z * z - log_std - 0.5 * jnp.log(2 * jnp.pi), axis=-1)


class _Runner(NamedTuple):
    weights: Any
    opt_state: Any
    env_state: Any
    obs: Any
    key: Any
    episode_return: Any


class _Hyper(NamedTuple):
    """PPO's numbers that change no shape, traced (float32 scalars): a second ``train``
    with other rates or coefficients compiles nothing. ``anneal`` is 1.0 to decay the
    learning rate linearly to 0 over ``total`` minibatch steps, 0.0 to keep it."""

    gamma: Any
    gae_lambda: Any
    clip: Any
    entropy_coef: Any
    value_coef: Any
    learning_rate: Any
    max_grad_norm: Any
    anneal: Any
    total: Any

    @classmethod
    def of(cls, config: PPOConfig) -> _Hyper:
        total = config.updates * config.epochs * config.minibatches
        own = {f: np.float32(getattr(config, f)) for f in cls._fields[:-2]}  # (PPOConfig's)
        return cls(**own, anneal=np.float32(config.anneal_lr), total=np.float32(total))


def _optimiser(h: _Hyper):
    """Adam behind a global-norm clip, with the learning rate of ``h`` (decayed linearly to
    0 when annealed): its state's structure is the same whatever the numbers."""

    def rate(count):
        left = 1.0 - jnp.clip(count, 0, h.total) / h.total  # optax.linear_schedule's
        return h.learning_rate * jnp.where(h.anneal > 0, left, 1.0)

    return optax.chain(optax.clip_by_global_norm(h.max_grad_norm), optax.adam(rate, eps=1e-5))


# -- the learned policy ------------------------------------------------------------------
class LearnedPolicy:
    """The actor's mean action, clipped to the box: ``policy(obs)`` for one observation
    ``[d]`` (or a goal-conditioned dict) or a batch ``[n, d]``, float32 actions. ``save``
    and ``load`` write and read one ``.npz`` (weights, observation box and ``meta``, a
    JSON-able dict of how it was trained: the world and the env's options)."""

    def __init__(self, weights, low, high, meta=None):
        self.weights = jax.tree.map(jnp.asarray, weights)
        self.low, self.high = np.asarray(low, np.float32), np.asarray(high, np.float32)
        self.meta = dict(meta or {})

    def __call__(self, obs, info=None):
        if isinstance(obs, dict):
            obs = obs["observation"]
        obs = np.asarray(obs, np.float32)
        if obs.shape[-1] != self.low.shape[0]:
            raise ParameterError(
                f"LearnedPolicy: observations of size {obs.shape[-1]}, but it was "
                f"trained on size {self.low.shape[0]} ({self.meta.get('options', {})})"
            )
        return np.asarray(_act(self.weights, obs, self.low, self.high))

    def save(self, path) -> str:
        path = os.fspath(path)
        flat, _ = jax.tree.flatten(self.weights)
        arrays = dict(
            low=self.low,
            high=self.high,
            meta=np.asarray(json.dumps(self.meta)),
            hidden=np.array([w.shape[1] for w, _ in self.weights["actor"][:-1]]),
            log_std=np.asarray(self.weights["log_std"]),
            **{f"w{i}": np.asarray(x) for i, x in enumerate(flat)},
        )
        np.savez(path, digest=np.asarray(policy_digest(arrays)), **arrays)
        return path if path.endswith(".npz") else path + ".npz"

    @classmethod
    def load(cls, path) -> LearnedPolicy:
        """Reads a policy that :meth:`save` wrote. Anything else (a damaged or truncated
        file, arrays of other shapes or kinds, widths or sizes beyond :data:`POLICY_LIMITS`,
        meta that is not a JSON object of the known env options) is refused with a
        :class:`worlds.ParameterError` naming the problem, before anything of the stated
        size is allocated: the array headers are read first, and every shape is checked
        against the one the widths imply."""
        name = os.fspath(path)

        def bad(why):
            return ParameterError(f"{name}: not a saved policy ({why})")

        try:
            with zipfile.ZipFile(name) as z:
                headers = {n[:-4]: _npy_header(z, n) for n in z.namelist() if n.endswith(".npy")}
                needed = {"low", "high", "meta", "hidden", "log_std"}
                if not needed <= set(headers):
                    raise bad(f"no {sorted(needed - set(headers))[0]}")
                hidden_array = _read(z, "hidden", headers, np.integer, bad)
                hidden = _checked_hidden(hidden_array, bad)
                low = _read(z, "low", headers, np.floating, bad)
                high = _read(z, "high", headers, np.floating, bad)
                if (
                    low.ndim != 1
                    or low.shape != high.shape
                    or not 1 <= len(low) <= POLICY_LIMITS["obs"]
                ):
                    raise bad(
                        f"an observation box of shapes {low.shape} and {high.shape}: need two "
                        f"equal [d], d from 1 to {POLICY_LIMITS['obs']}"
                    )
                if not (
                    np.all(np.isfinite(low)) and np.all(np.isfinite(high)) and np.all(low <= high)
                ):
                    raise bad("an observation box that is not finite with low <= high")
                meta_text = _read(z, "meta", headers, np.str_, bad)
                meta = _checked_meta(meta_text, bad)
                shapes = _weight_shapes(len(low), hidden)
                flat, raw = [], []
                for k, want in enumerate(shapes):
                    key = f"w{k}"
                    if key not in headers:
                        raise bad(f"no {key}")
                    if headers[key][0] != want:
                        raise bad(f"a weight {key} of shape {headers[key][0]} where {want} belongs")
                    w = _read(z, key, headers, np.floating, bad)
                    if not np.all(np.isfinite(w)):
                        raise bad(f"weight {key} is not finite")
                    raw.append(w)
                    flat.append(w.astype(np.float32))
                if f"w{len(shapes)}" in headers:
                    raise bad(f"more weights than its widths {hidden} take")
                if "digest" not in headers:
                    raise bad("no digest: written by an older potnav; train it again")
                arrays = dict(
                    low=low,
                    high=high,
                    meta=meta_text,
                    hidden=hidden_array,
                    log_std=_read(z, "log_std", headers, np.floating, bad),
                    **{f"w{k}": w for k, w in enumerate(raw)},
                )
                if str(_read(z, "digest", headers, np.str_, bad)) != policy_digest(arrays):
                    raise bad("its arrays do not match their digest: damaged or edited")
        except ParameterError:
            raise
        except (
            OSError,
            EOFError,
            ValueError,
            KeyError,
            zipfile.BadZipFile,
            zlib.error,
            NotImplementedError,
        ) as e:
            raise bad(f"{type(e).__name__}: {e}") from None
        _, treedef = jax.tree.flatten(
            jax.eval_shape(lambda: init_weights(jax.random.key(0), len(low), tuple(hidden), 0.0))
        )
        return cls(jax.tree.unflatten(treedef, flat), low, high, meta)


def rollout_bytes(n_obs: int) -> int:
    """Bytes one env step of a PPO update holds, for observations of ``n_obs`` numbers: the
    rollout's arrays, the twin's states and the minibatches' gradients (measured: 16.9 GB
    for a million envs of 6 numbers, 64 steps, about 264 bytes a step)."""
    return 4 * (4 * n_obs + 42)


#: The largest policy a file may hold: layer widths, layers, the observation's size and
#: the meta's length (a policy that potnav trains is far inside them).
POLICY_LIMITS = {"width": 4096, "layers": 8, "obs": 4096, "meta": 65536}


def _npy_header(z: zipfile.ZipFile, member: str):
    """``(shape, dtype)`` of an ``.npy`` member from its header alone (nothing allocated)."""
    with z.open(member) as f:
        version = np.lib.format.read_magic(f)
        read = {
            (1, 0): np.lib.format.read_array_header_1_0,
            (2, 0): np.lib.format.read_array_header_2_0,
        }.get(version)
        if read is None:
            raise ValueError(f"{member}: .npy format version {version} is not one numpy writes")
        shape, _, dtype = read(f)
    return tuple(shape), np.dtype(dtype)


def _read(z: zipfile.ZipFile, key: str, headers: dict, kind, bad):
    """Member ``key``'s array, if its dtype is of ``kind`` and it is small enough to be a
    policy's (checked from the header first)."""
    shape, dtype = headers[key]
    if not np.issubdtype(dtype, kind) or dtype.hasobject:
        words = {np.floating: "real numbers", np.integer: "integers", np.str_: "text"}[kind]
        raise bad(f"{key} has dtype {dtype}, not {words}")
    limit = (
        POLICY_LIMITS["width"] * (POLICY_LIMITS["width"] + 1)
        if key.startswith("w")
        else POLICY_LIMITS["meta"]
    )
    if math.prod(shape) > limit:
        raise bad(f"{key} of shape {shape} is larger than any policy's")
    with z.open(key + ".npy") as f:
        return np.lib.format.read_array(f, allow_pickle=False)


def _checked_hidden(hidden, bad) -> tuple:
    if hidden.ndim != 1 or not 1 <= len(hidden) <= POLICY_LIMITS["layers"]:
        raise bad(
            f"hidden widths of shape {hidden.shape}: need 1 to {POLICY_LIMITS['layers']} layers"
        )
    if np.any(hidden < 1) or np.any(hidden > POLICY_LIMITS["width"]):
        raise bad(
            f"hidden widths {hidden.tolist()}: each must be from 1 to {POLICY_LIMITS['width']}"
        )
    return tuple(int(h) for h in hidden)


def _checked_meta(meta, bad) -> dict:
    if meta.ndim != 0:
        raise bad(f"meta of shape {meta.shape}, not one JSON text")
    try:
        meta = json.loads(str(meta))
    except ValueError as e:
        raise bad(f"meta is not JSON: {e}") from None
    if not isinstance(meta, dict):
        raise bad(f"meta is a JSON {type(meta).__name__}, not an object")
    if "world" in meta and not isinstance(meta["world"], str):
        raise bad(f"meta's world is a {type(meta['world']).__name__}, not a name")
    if not isinstance(meta.get("options", {}), dict):
        raise bad("meta's options are not an object")
    return meta


def policy_digest(arrays: dict) -> str:
    """SHA-256 of a policy file's arrays (names, dtypes, shapes and bytes), in name order."""
    return digest(*(x for name in sorted(arrays) for x in (name, np.asarray(arrays[name]))))


def _weight_shapes(n_obs: int, hidden: tuple) -> list:
    """The shapes of the flattened weights (actor, critic, log_std) for these widths."""
    shapes = []
    for out in (2, 1):
        sizes = (n_obs, *hidden, out)
        for a, b in zip(sizes[:-1], sizes[1:]):
            shapes += [(a, b), (b,)]
    return shapes + [(2,)]


def init_weights(key, n_obs, hidden, log_std_init):
    ka, kc = jax.random.split(key)
    return {
        "actor": mlp_init(ka, (n_obs, *hidden, 2), 0.01),
        "critic": mlp_init(kc, (n_obs, *hidden, 1), 1.0),
        "log_std": jnp.full(2, log_std_init, jnp.float32),
    }


# -- training ------------------------------------------------------------------------------
def _policy(w, obs, low, high):
    """The actor's mean, its log std and the critic's value at ``obs``."""
    x = _scale(obs, low, high)
    return mlp_apply(w["actor"], x), w["log_std"], mlp_apply(w["critic"], x)[..., 0]


@jax.jit
def _act(w, obs, low, high):
    """The actor's mean action, clipped to the box."""
    return jnp.clip(mlp_apply(w["actor"], _scale(obs, low, high)), -1.0, 1.0)


def _rollout(runner: _Runner, step_env, params, shape, h: _Hyper, low, high):
    """``config.num_steps`` steps of every env under the runner's policy: the runner after
    them and the trajectory (observations, actions, log-probabilities, values, rewards with
    truncations bootstrapped, episode ends and returns)."""
    n = shape.num_envs

    def one(carry, _):
        w, env_state, obs, key, ep_ret = carry
        key, k_act, k_env = jax.random.split(key, 3)
        mean, log_std, value = _policy(w, obs, low, high)
        action = mean + jnp.exp(log_std) * jax.random.normal(k_act, mean.shape)
        logp = _log_prob(mean, log_std, action)
        obs2, env_state, reward, term, trunc, info = step_env(
            jax.random.split(k_env, n), env_state, action, params
        )
        # A truncated (not terminated) episode: bootstrap from its last observation.
        v_final = mlp_apply(
            w["critic"], _scale(info["final_observation"].astype(jnp.float32), low, high)
        )[..., 0]
        boot = jnp.where(trunc & ~term, h.gamma * v_final, 0.0)
        done = term | trunc
        ep_ret = ep_ret + reward
        out = dict(
            obs=obs,
            action=action,
            logp=logp,
            value=value,
            reward=(reward + boot).astype(jnp.float32),
            done=done,
            ended=done,
            success=done & info["is_success"],
            episode_return=jnp.where(done, ep_ret, 0.0),
        )
        ep_ret = jnp.where(done, 0.0, ep_ret)
        return (w, env_state, obs2.astype(jnp.float32), key, ep_ret), out

    (w, env_state, obs, key, ep_ret), traj = jax.lax.scan(
        one,
        (runner.weights, runner.env_state, runner.obs, runner.key, runner.episode_return),
        None,
        length=shape.num_steps,
    )
    return runner._replace(env_state=env_state, obs=obs, key=key, episode_return=ep_ret), traj


def _advantages(traj, last_value, h: _Hyper):
    """Generalised advantage estimates and the returns they imply (GAE(λ))."""

    def back(carry, t):
        gae, next_value = carry
        nonterminal = 1.0 - t["done"].astype(jnp.float32)
        delta = t["reward"] + h.gamma * next_value * nonterminal - t["value"]
        gae = delta + h.gamma * h.gae_lambda * nonterminal * gae
        return (gae, t["value"]), gae

    _, adv = jax.lax.scan(
        back,
        (jnp.zeros_like(last_value), last_value),
        {k: traj[k] for k in ("done", "reward", "value")},
        reverse=True,
    )
    return adv, adv + traj["value"]


def _loss(w, b, h: _Hyper, low, high):
    """PPO's clipped surrogate, the value error and the entropy bonus on minibatch ``b``."""
    mean, log_std, value = _policy(w, b["obs"], low, high)
    logp = _log_prob(mean, log_std, b["action"])
    ratio = jnp.exp(logp - b["logp"])
    adv = (b["adv"] - b["adv"].mean()) / (b["adv"].std() + 1e-8)
    pg = -jnp.minimum(ratio * adv, jnp.clip(ratio, 1 - h.clip, 1 + h.clip) * adv).mean()
    # No value clipping: with unnormalised returns (a contact costs 1 per step, a
    # success brings 10) a clip of 0.2 on the value's change stalls the critic.
    vf = 0.5 * ((value - b["ret"]) ** 2).mean()
    entropy = jnp.sum(log_std + 0.5 * jnp.log(2 * jnp.pi * jnp.e))
    return pg + h.value_coef * vf - h.entropy_coef * entropy


class _Shape(NamedTuple):
    """PPO's sizes (static: they shape the update's arrays)."""

    num_envs: int
    num_steps: int
    epochs: int
    minibatches: int


@functools.partial(jax.jit, static_argnames=("twin", "shape"))
def _update(runner: _Runner, params, h: _Hyper, low, high, *, twin, shape: _Shape):
    """One PPO update: a rollout, its advantages, then ``shape.epochs`` epochs of minibatch
    steps of Adam on the loss. Compiled once per twin (its static choices) and shape: the
    world's params, the observation box and the numbers ``h`` are traced, so a second
    training on another world of the same bucket, or with other rewards or rates, compiles
    nothing."""
    batch = shape.num_envs * shape.num_steps
    mb = batch // shape.minibatches
    step_env = jax.vmap(twin.step, in_axes=(0, 0, 0, None))
    tx = _optimiser(h)
    runner, traj = _rollout(runner, step_env, params, shape, h, low, high)
    last_value = _policy(runner.weights, runner.obs, low, high)[2]
    adv, ret = _advantages(traj, last_value, h)
    data = dict(
        obs=traj["obs"],
        action=traj["action"],
        logp=traj["logp"],
        value=traj["value"],
        adv=adv,
        ret=ret,
    )
    data = jax.tree.map(lambda x: x.reshape((batch,) + x.shape[2:]), data)

    def epoch(carry, key):
        w, opt_state = carry
        perm = jax.random.permutation(key, batch)
        shuffled = jax.tree.map(
            lambda x: x[perm].reshape((shape.minibatches, mb) + x.shape[1:]), data
        )

        def minibatch(carry, b):
            w, opt_state = carry
            grads = jax.grad(_loss)(w, b, h, low, high)
            upd, opt_state = tx.update(grads, opt_state, w)
            return (optax.apply_updates(w, upd), opt_state), None

        return jax.lax.scan(minibatch, (w, opt_state), shuffled)[0], None

    key, k_epochs = jax.random.split(runner.key)
    (w, opt_state), _ = jax.lax.scan(
        epoch, (runner.weights, runner.opt_state), jax.random.split(k_epochs, shape.epochs)
    )
    ended = traj["ended"].sum()
    metrics = dict(
        episodes=ended, successes=traj["success"].sum(), return_sum=traj["episode_return"].sum()
    )
    return runner._replace(weights=w, opt_state=opt_state, key=key), metrics


def train(
    twin,
    params,
    config: PPOConfig = PPOConfig(),
    *,
    progress=None,
    meta=None,
    init: LearnedPolicy | None = None,
):
    """Trains a policy on ``twin`` (an :class:`envs.AutoReset` twin) with ``params`` (one
    world's), from fresh weights or from those of ``init`` (a saved policy: training goes
    on from it, with a fresh optimiser state). Returns ``(policy, curve)``: the :class:`LearnedPolicy` and one row per update,
    ``steps`` (env steps so far), ``episodes`` ended in the update, their ``success_rate``
    and mean ``return`` (NaN where none ended). ``progress(done, total)`` is called after
    each update."""
    from potnav.envs.twin import AutoReset

    config = config.validate()
    if not isinstance(twin, AutoReset):
        raise ParameterError(
            "ppo.train: the twin must reset its envs (make_twin(..., auto_reset=True))"
        )
    low, high = (jnp.asarray(v, jnp.float32) for v in twin.observation_bounds(params))
    if low.ndim != 1:
        raise ParameterError("ppo.train: params of one world (not a stack)")
    check_memory(
        config.num_envs * config.num_steps * rollout_bytes(low.shape[0]),
        f"ppo.train: the rollout of num_envs = {config.num_envs:,} x num_steps = "
        f"{config.num_steps} env steps per update",
    )
    key = jax.random.key(config.seed)
    k_w, k_env, k_run = jax.random.split(key, 3)
    weights = init_weights(
        k_w, low.shape[0], tuple(int(h) for h in config.hidden), config.log_std_init
    )
    if init is not None:
        shapes = [np.shape(x) for x in jax.tree.leaves(weights)]
        if [np.shape(x) for x in jax.tree.leaves(init.weights)] != shapes:
            raise ParameterError(
                f"ppo.train: the policy to resume has other layers than "
                f"{low.shape[0]} observations through hidden {tuple(config.hidden)}"
            )
        if not (
            np.array_equal(init.low, np.asarray(low))
            and np.array_equal(init.high, np.asarray(high))
        ):
            raise ParameterError(
                "ppo.train: the policy to resume was trained on another "
                "observation box (another world or observation)"
            )
        weights = jax.tree.map(jnp.asarray, init.weights)
    h = _Hyper.of(config)
    shape = _Shape(config.num_envs, config.num_steps, config.epochs, config.minibatches)
    obs, env_state = jax.vmap(twin.reset, in_axes=(0, None))(
        jax.random.split(k_env, config.num_envs), params
    )
    runner = _Runner(
        weights,
        _optimiser(h).init(weights),
        env_state,
        obs.astype(jnp.float32),
        k_run,
        jnp.zeros(config.num_envs, jnp.float32),
    )
    curve, per_update = [], config.num_envs * config.num_steps
    for i in range(config.updates):
        runner, m = _update(runner, params, h, low, high, twin=twin, shape=shape)
        m = jax.device_get(m)
        episodes = int(m["episodes"])
        curve.append(
            {
                "steps": (i + 1) * per_update,
                "episodes": episodes,
                "success_rate": float(m["successes"]) / episodes if episodes else float("nan"),
                "return": float(m["return_sum"]) / episodes if episodes else float("nan"),
            }
        )
        if progress is not None:
            progress(i + 1, config.updates)
    return LearnedPolicy(runner.weights, low, high, meta), curve


def evaluate_twin(policy: LearnedPolicy, twin, params, episodes: int = 512, *, seed: int = 0):
    """The share of ``episodes`` twin episodes (reset by ``twin`` from ``seed``, run until
    they end or the params' ``max_episode_steps``) that ``policy``'s mean action brings to
    the goal: a quick judge in the twin (the Pymunk env is the real one)."""
    from potnav.envs.twin import AutoReset

    base = twin.twin if isinstance(twin, AutoReset) else twin
    episodes = integer("evaluate_twin", "episodes", episodes, 1)
    return float(
        _evaluate(
            policy.weights,
            jax.random.key(seed),
            params,
            policy.low,
            policy.high,
            params.max_episode_steps,
            twin=base,
            episodes=episodes,
        )
    )


@functools.partial(jax.jit, static_argnames=("twin", "episodes"))
def _evaluate(weights, key, params, low, high, horizon, *, twin, episodes):
    """The share of ``episodes`` twin episodes that the mean action brings to the goal
    within ``horizon`` steps (traced, as are the weights, the params and the box)."""
    obs, state = jax.vmap(twin.reset, in_axes=(0, None))(jax.random.split(key, episodes), params)

    def one(_, carry):
        obs, state, done, success = carry
        a = jnp.clip(mlp_apply(weights["actor"], _scale(obs.astype(jnp.float32), low, high)), -1, 1)
        obs, state2, _, term, trunc, info = jax.vmap(twin.step, in_axes=(None, 0, 0, None))(
            key, state, a, params
        )
        success = success | (~done & info["is_success"])
        state = jax.tree.map(
            lambda old, new: jnp.where(done.reshape(done.shape + (1,) * (old.ndim - 1)), old, new),
            state,
            state2,
        )
        return obs, state, done | term | trunc, success

    init = (obs, state, jnp.zeros(episodes, bool), jnp.zeros(episodes, bool))
    return jax.lax.fori_loop(0, horizon, one, init)[3].mean()
