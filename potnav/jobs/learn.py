"""Learning: train a PPO policy on the JAX twin, judge it in the Pymunk env."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from potnav import figures, worlds
from potnav.jobs.common import build_field, load_world, writing
from potnav.worlds.checks import ParameterError, boolean, integer, positive, show
from potnav.writers import save_figure, write_csv, write_json

__all__ = ["train", "evaluate", "POLICY_OPTIONS"]

# -- learning: train on the JAX twin, judge in the Pymunk env ------------------------------
#: The env options a trained policy remembers (its observation layout and its episodes).
POLICY_OPTIONS = (
    "gradient_obs",
    "n_rays",
    "scan_range",
    "goal_tolerance",
    "collision_penalty",
    "max_episode_steps",
)


def train(
    world,
    *,
    steps: int = 20_000_000,
    num_envs: int = 512,
    gradient_obs: bool = False,
    n_rays: int = 0,
    scan_range: float = 2.0,
    goal_tolerance: float = 0.1,
    collision_penalty: float = 0.1,
    max_episode_steps: int = 400,
    seed: int = 0,
    config=None,
    resume=None,
    out_dir=None,
    svg: bool = False,
    progress: Callable | None = None,
) -> dict:
    """Trains a PPO policy (:mod:`envs.ppo`) on the JAX twin of ``world``'s env, from
    random free starts to the world's goal. Writes ``policy.npz``, ``curve.csv`` (success
    rate and mean return of the episodes ended in each update, against env steps),
    ``learning_curve.png`` and ``train.json``. ``resume``: a saved policy (path or
    :class:`envs.ppo.LearnedPolicy`) to go on training from.

    The env's rewards are the Pymunk env's but for ``collision_penalty``, 0.1 here instead
    of its 1.0: at 1 per step of contact (twenty times the most progress a step can make)
    PPO learns to keep still near walls and reaches nothing on u_trap."""
    import time

    from potnav import envs
    from potnav.envs import ppo

    w = load_world(world)
    options = dict(
        gradient_obs=boolean("train", "gradient_obs", gradient_obs),
        n_rays=integer("train", "n_rays", n_rays, 0, envs.MAX_RAYS),
        scan_range=positive("train", "scan_range", scan_range),
        goal_tolerance=positive("train", "goal_tolerance", goal_tolerance),
        collision_penalty=positive("train", "collision_penalty", collision_penalty, zero=True),
        max_episode_steps=integer(
            "train", "max_episode_steps", max_episode_steps, 1, envs.MAX_EPISODE_STEPS
        ),
    )
    base = config if config is not None else ppo.PPOConfig()
    config = dataclasses.replace(
        base,
        total_steps=integer("train", "steps", steps, 1),
        num_envs=integer("train", "num_envs", num_envs, 1),
        seed=seed,
    ).validate()
    twin, params = envs.make_twin(w, random_start=True, auto_reset=True, seed=seed, **options)
    source = world if isinstance(world, str) else w.name
    t0 = time.perf_counter()
    init = None
    if resume is not None:
        init = resume if isinstance(resume, ppo.LearnedPolicy) else ppo.LearnedPolicy.load(resume)
    policy, curve = ppo.train(
        twin,
        params,
        config,
        progress=progress,
        init=init,
        meta={"world": source, "options": options, "seed": seed, "resumed": init is not None},
    )
    wall = time.perf_counter() - t0
    tail = [r for r in curve[-max(1, len(curve) // 10) :] if r["episodes"]]
    summary = {
        "world": w.name,
        "steps": curve[-1]["steps"],
        "updates": len(curve),
        "num_envs": config.num_envs,
        "wall_time_s": wall,
        "steps_per_s": curve[-1]["steps"] / wall,
        "options": options,
        "final_success_rate": (
            sum(r["success_rate"] * r["episodes"] for r in tail) / sum(r["episodes"] for r in tail)
        )
        if tail
        else None,
        "config": dataclasses.asdict(config),
    }
    with writing(out_dir) as out:
        if not out:
            summary["files"] = []
            summary["policy"] = policy
            return summary
        path = out / "policy.npz"
        policy.save(path.staged)
        files = [
            str(path),
            write_csv(
                out / "curve.csv",
                ["steps", "episodes", "success_rate", "return"],
                [(r["steps"], r["episodes"], r["success_rate"], r["return"]) for r in curve],
            ),
        ]
        files += save_figure(
            figures.learning_curve_figure(
                curve, f"PPO on the twin of {w.name}: {summary['steps']:,} steps, {wall:.0f} s"
            ),
            out,
            "learning_curve",
            svg,
        )
        summary["files"] = files + [write_json(out / "train.json", dict(summary, files=files))]
    summary["policy"] = policy
    return summary


def evaluate(
    policy,
    *,
    world=None,
    episodes: int = 100,
    seed: int = 0,
    baseline: bool = True,
    out_dir=None,
    svg: bool = False,
) -> dict:
    """Runs a saved policy (a path to ``policy.npz``, or an :class:`envs.ppo.LearnedPolicy`)
    in the Pymunk env from ``episodes`` seeded random free starts (the twin trained, the
    original judges), beside :class:`envs.GradientPolicy` on the same starts
    (``baseline``). ``world`` defaults to the one it was trained on. Writes
    ``evaluate.json`` and ``policies.png`` (the paths over the field)."""
    from gymnasium import spaces

    from potnav import envs
    from potnav.envs import ppo

    if not isinstance(policy, ppo.LearnedPolicy):
        policy = ppo.LearnedPolicy.load(policy)
    options = dict(policy.meta.get("options", {}))
    unknown = set(options) - set(POLICY_OPTIONS)
    if unknown:
        raise ParameterError(f"evaluate: the policy names unknown env options {sorted(unknown)}")
    if world is None:
        world = policy.meta.get("world")
        if world is None:
            raise ParameterError("evaluate: the policy does not say its world; give world=")
        # A file's word is taken only for what names no path: a path comes from the user.
        if world not in worlds.names() and not world.startswith("random:"):
            raise ParameterError(
                f"evaluate: the policy was trained on {show(world)}, which is not "
                "a built-in world or random:SEED; give the world file with world= "
                "(--world)"
            )
    w = load_world(world)
    steps = options.pop("max_episode_steps", 1000)
    env = envs.PotentialNavEnv(w, random_start=True, max_episode_steps=steps, **options)
    box = env.observation_space
    box = box["observation"] if isinstance(box, spaces.Dict) else box
    if box.shape != policy.low.shape or not (
        np.array_equal(box.low, policy.low) and np.array_equal(box.high, policy.high)
    ):
        raise ParameterError(
            f"evaluate: {w.name}'s observation box differs from the one the policy was trained on "
            f"(low {show(policy.low.tolist())}, high {show(policy.high.tolist())}; here low "
            f"{show(box.low.tolist())}, high {show(box.high.tolist())}): the policy scales its "
            "observations by its own box, so positions here would not mean what they meant in "
            "training; evaluate on a world with the training world's bounds"
        )
    results = [
        (
            "learned (PPO on the twin)",
            envs.evaluate_policy(
                env, policy, episodes, seed=seed, max_steps=steps, keep_paths=True
            ),
        )
    ]
    if boolean("evaluate", "baseline", baseline):
        results.append(
            (
                "GradientPolicy",
                envs.evaluate_policy(
                    env,
                    envs.GradientPolicy(env),
                    episodes,
                    seed=seed,
                    max_steps=steps,
                    keep_paths=True,
                ),
            )
        )
    summary = {
        "world": w.name,
        "episodes": episodes,
        "seed": seed,
        "max_episode_steps": steps,
        "policies": [
            {"policy": n, **{k: v for k, v in r.items() if k not in ("paths", "success")}}
            for n, r in results
        ],
    }
    with writing(out_dir) as out:
        if not out:
            summary["files"] = []
            return summary
        f = build_field(w)
        files = save_figure(figures.policies_figure(w, f, results), out, "policies", svg)
        summary["files"] = files + [write_json(out / "evaluate.json", dict(summary, files=files))]
    return summary
