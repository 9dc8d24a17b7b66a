"""The potential field as an agent: GradientPolicy's success rate over seeded episodes.

    python examples/gradient_policy.py                       # every built-in world, 20 episodes
    python examples/gradient_policy.py --worlds open,u_trap --episodes 5 --start world

Each episode starts at a random free point (``--start random``, from the episode's seed) or
at the world's start (``--start world``), and ends on success or after 1000 steps. Where
the field has local minima (u_trap, maze, narrow_gap, corridor, cluttered) the agent stalls
in the same minima as gradient descent from the same start; where Khatib repulsion moves
the minimum off the goal (goal_near_obstacle) it settles beside the goal; in the stiff field
of a narrow gap it can keep oscillating (the force is held for a 50 ms step). That is the
baseline any learned agent is compared with.
"""

import argparse

from potnav import envs, worlds


def run(world: str, episodes: int, random_start: bool, max_steps: int = 1000):
    env = envs.PotentialNavEnv(world, random_start=random_start, max_episode_steps=max_steps)
    r = envs.evaluate_policy(env, envs.GradientPolicy(env), episodes, max_steps=max_steps)
    return r["success_rate"], r["mean_steps"], r["contacts"]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--worlds",
        default=",".join(worlds.names()),
        help="comma-separated world names (default: every built-in world)",
    )
    ap.add_argument("--episodes", type=int, default=20, help="seeded episodes per world")
    ap.add_argument(
        "--start",
        choices=["random", "world"],
        default="random",
        help="random free starts, or the world's own start",
    )
    args = ap.parse_args(argv)
    if args.episodes < 1:
        ap.error("--episodes must be at least 1")
    print(f"{'world':20s} {'episodes':>8s} {'success':>8s} {'mean_steps':>10s} {'contacts':>8s}")
    print("-" * 58)
    for name in args.worlds.split(","):
        rate, mean_steps, contacts = run(name, args.episodes, args.start == "random")
        print(f"{name:20s} {args.episodes:8d} {rate:8.0%} {mean_steps:10.1f} {contacts:8d}")


if __name__ == "__main__":
    main()
