"""How long a user waits: the CLI's commands and the first descent in a fresh process, with a
cold compilation cache (an empty folder) and a warm one (the same command run again), here
and, side by side, in another checkout (``--against DIR``: a checkout with its own
``.venv``, for example the commit before the compile issue).

    .venv/bin/python benchmarks/latency.py [--against DIR] [--repeat N]

Each command runs in its own process with ``POTNAV_CACHE`` (and ``XDG_CACHE_HOME``)
pointing at a fresh folder for the cold run, then again at that folder for the warm runs
(the best of ``--repeat``). A checkout that has no persistent cache compiles everything each
time: its cold and warm columns are alike. The last rows count the programs that a second
``train`` in one process (another world, other rewards) and a second round of descents
compile.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

DESCEND = """
import time
t = time.perf_counter()
try:
    import potnav.cache; potnav.cache.enable_cache()  # the notebook's opt-in
except ImportError:  # (a checkout from before the cache)
    pass
from potnav import fields, navigation as nav
r = nav.descend(fields.Field("u_trap"), [1.5, 5.0])
print(time.perf_counter() - t)
"""

COMMANDS = [
    ("potnav --help", ["--help"]),
    ("potnav field --help", ["field", "--help"]),
    ("potnav worlds", ["worlds"]),
    ("potnav field u_trap", ["field", "u_trap", "--quiet"]),
    ("potnav plan u_trap", ["plan", "u_trap", "--quiet"]),
]

RETRACE = """
import numpy as np
from potnav import envs, fields, navigation as nav, worlds
from potnav.cache import compiles
from potnav.envs import ppo
small = ppo.PPOConfig(total_steps=2 * 64 * 16, num_envs=64, num_steps=16, minibatches=4)
names = []
for world, bonus in (("open", 10.0), ("saddle", 20.0)):
    twin, params = envs.make_twin(world, random_start=True, auto_reset=True, success_bonus=bonus)
    with compiles() as got:
        ppo.train(twin, params, small)
    names.append(got.count("jit(_update)"))
print("train", *names)
names = []
for world, n, steps in (("corridor", 100, 300), ("narrow_gap", 120, 500)):
    w = worlds.load(world)
    starts = worlds.sample_free(w, n, np.random.default_rng(0))
    with compiles() as got:
        nav.descend_batch(fields.Field(w), starts, config=nav.DescentConfig(max_steps=steps))
    names.append(got.count("jit(_queue)"))
print("descend", *names)
"""


def _python(checkout: Path) -> str:
    return str(checkout / ".venv" / "bin" / "python")


def _timed(python, args, env, cwd) -> float:
    t = time.perf_counter()
    r = subprocess.run([python, *args], env=env, cwd=cwd, capture_output=True, text=True)
    elapsed = time.perf_counter() - t
    if r.returncode != 0:
        raise SystemExit(f"{' '.join(args)} failed:\n{r.stderr[-2000:]}")
    return elapsed


def measure(checkout: Path, repeat: int) -> dict:
    """``{row: (cold, warm)}`` seconds for one checkout."""
    python = _python(checkout)
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out"
        for name, argv in COMMANDS + [("first descend (in-process)", None)]:
            cache = Path(tmp) / name.replace(" ", "_")
            env = dict(os.environ, POTNAV_CACHE=str(cache), XDG_CACHE_HOME=str(cache))
            env.pop("JAX_COMPILATION_CACHE_DIR", None)
            if argv is None:
                run = lambda: float(  # noqa: E731
                    subprocess.run(
                        [python, "-c", DESCEND], env=env, capture_output=True, text=True
                    ).stdout.split()[-1]
                )
            else:
                args = ["-m", "potnav.cli", *argv]
                if "--quiet" in argv:
                    args += ["--out-dir", str(out)]
                run = lambda args=args: _timed(python, args, env, checkout)  # noqa: E731
            cold = run()
            warm = min(run() for _ in range(repeat))
            rows[name] = (cold, warm)
            shutil.rmtree(cache, ignore_errors=True)
    return rows


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--against", type=Path, help="another checkout (with .venv) to measure")
    p.add_argument("--repeat", type=int, default=2, help="warm runs per row (best kept)")
    args = p.parse_args()
    here = measure(ROOT, args.repeat)
    there = measure(args.against, args.repeat) if args.against else None
    head = f"{'':30s} {'cold':>8s} {'warm':>8s}"
    if there:
        head += f" | {'before cold':>11s} {'before warm':>11s}"
    print(head)
    for name, (cold, warm) in here.items():
        line = f"{name:30s} {cold:7.2f}s {warm:7.2f}s"
        if there:
            b = there[name]
            line += f" | {b[0]:10.2f}s {b[1]:10.2f}s"
        print(line)
    env = dict(os.environ, POTNAV_CACHE="off")
    env.pop("JAX_COMPILATION_CACHE_DIR", None)
    r = subprocess.run(
        [_python(ROOT), "-c", RETRACE], env=env, capture_output=True, text=True, check=True
    )
    counts = {line.split()[0]: line.split()[1:] for line in r.stdout.splitlines()}
    print(
        "programs compiled, first then second call in one process: PPO's update training on "
        f"open, then saddle with another success bonus: {' then '.join(counts['train'])}; "
        "the descent on corridor (100 starts, 300 steps), then narrow_gap (120 starts, 500 "
        f"steps): {' then '.join(counts['descend'])}"
    )


if __name__ == "__main__":
    sys.exit(main())
