"""The gallery: every job once, on the built-in worlds, into ``figures/``."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from potnav import fields, figures, worlds
from potnav import navigation as nav
from potnav.jobs.arm import ARM_EXAMPLES, arm_cspace_run, arm_schemes
from potnav.jobs.common import START_MARGIN, descent_paths, random_starts, shortest_lengths
from potnav.jobs.compare import COMPARE_CONFIG, COMPARE_DESCENT, compare_kind, kappa_sweep
from potnav.jobs.plan import Timing, plan_and_time, sweep_shares
from potnav.writers import Output, save_figure

__all__ = ["demo", "DEMO_FIGURES"]

#: How many figures :func:`demo` draws (it says each as it is done).
DEMO_FIGURES = 11


def demo(
    *,
    params: fields.FieldParams = fields.FieldParams(),
    spec: fields.FieldSpec = fields.FieldSpec(),
    seed: int = 0,
    out_dir="figures",
    say: Callable[[str], None] | None = None,
) -> dict:
    """The gallery: every world's field; u_trap's minimum and basins; corridor's
    oscillation; a sweep of narrow_gap; a timed plan; an executed escape from u_trap; the
    four field kinds side by side on u_trap and maze; the notes' 2-DOF arm in joint and task
    space; the C-space of a 2R arm with its spurious minimum; the kappa sweep on sphere_world.
    ``say(message)`` hears of each figure as it is done."""
    from potnav import envs

    say = say or (lambda message: None)
    with Output(out_dir) as out:
        files = []
        items = [(w, fields.Field(w, params, spec)) for w in map(worlds.load, worlds.names())]
        files += save_figure(figures.worlds_figure(items), out, "worlds", dpi=70)
        say("the fields of the built-in worlds")

        w = worlds.load("u_trap")
        f = fields.Field(w, params, spec)
        atlas = nav.find_minima(f, resolution=31)
        paths = descent_paths(
            f, random_starts(w, 12, seed), nav.DescentParams(), nav.DescentConfig()
        )
        files += save_figure(
            figures.minima_figure(w, f, atlas, paths), out, "u_trap_minima", dpi=80
        )
        say("u_trap's local minimum and basins")

        w = worlds.load("corridor")
        f = fields.Field(w, params, spec)
        runs = [
            (step, nav.descend(f, (1.0, 5.3), nav.DescentParams(step_size=step)))
            for step in (0.2, 0.01)
        ]
        files += save_figure(
            figures.oscillation_figure(w, f, runs), out, "corridor_oscillation", dpi=80
        )
        say("corridor's oscillation")

        w = worlds.load("narrow_gap")
        res, shares = sweep_shares(
            w,
            fields.Field(w, params, spec),
            np.geomspace(0.005, 0.3, 8),
            np.linspace(0.1, 1.5, 8),
            16,
            1.0,
            nav.DescentConfig(safeguard=False, record_path=False),
            seed,
            None,
        )
        files += save_figure(figures.sweep_figure(w, res, shares), out, "sweep_narrow_gap", dpi=80)
        say("a sweep of narrow_gap")

        config = nav.DescentConfig(max_steps=2000)
        w = worlds.load("corridor").replace(start=(1.0, 5.3))
        f = fields.Field(w, params, spec)
        _, path, tr, summary = plan_and_time(w, f, nav.DescentParams(), config, seed, Timing())
        files += save_figure(figures.plan_figure(w, f, path, tr, summary), out, "trajectory")
        say("a timed plan on corridor")

        w = worlds.load("u_trap")
        f = fields.Field(w, params, spec)
        _, path, tr, summary = plan_and_time(
            w,
            f,
            nav.DescentParams(),
            nav.DescentConfig(max_steps=20000, escapes=8),
            seed,
            Timing(shortcut=0.05),
        )
        ex = envs.execute(w, tr)
        trapped = np.asarray(nav.descend(f, w.start).final_position)  # plain descent's minimum
        files += save_figure(
            figures.escape_figure(w, f, path, tr, ex, trapped, summary), out, "run_u_trap", dpi=80
        )
        say("an executed escape from u_trap")

        for name in ("u_trap", "maze"):
            w = worlds.load(name)
            pts = worlds.sample_free(w, 64, np.random.default_rng(seed), margin=START_MARGIN)
            shortest = shortest_lengths(w, pts)
            drawn, rows = [], []
            for kind in ("khatib", "navigation", "harmonic", "wavefront"):
                row, f, r = compare_kind(
                    w, kind, None, None, pts, COMPARE_DESCENT, COMPARE_CONFIG, 21, shortest
                )
                rows.append(row)
                drawn.append((kind, f, r))
            files += save_figure(
                figures.compare_figure(w, drawn, rows, 12), out, f"compare_{name}", dpi=70
            )
            say(f"the four fields side by side on {name}")

        from potnav import arm_figures, arms

        a = arms.model("2r")
        lim = {"v_max": 10.0}
        _, schemes, _, _ = arm_schemes(
            a, np.array(ARM_EXAMPLES["2r"][0]), np.array(ARM_EXAMPLES["2r"][1]), "linear", lim, 5
        )
        files += save_figure(arm_figures.arm_comparison_figure(a, schemes), out, "arm_2R", dpi=70)
        say("the notes' 2-DOF arm: joint space against task space")

        w, a, s0, fp = arms.arm_world("arm_post")
        f, atlas, runs, _ = arm_cspace_run(
            w, a, [np.asarray(s0, float), np.array([0.0, -0.3])], fp, 31, 1.0, 2.0, None
        )
        files += save_figure(
            arm_figures.arm_cspace_figure(w, a, f, atlas, runs, arms.cspace_grid(f, 121)),
            out,
            "cspace_arm_post",
            dpi=80,
        )
        say("the C-space of a 2R arm: a spurious minimum, and a descent that reaches")

        ks = kappa_sweep("sphere_world", resolution=21)
        files += save_figure(
            figures.kappa_figure(
                ks, fields.navigation_function("sphere_world", kappa=ks["threshold"] or 8.0)
            ),
            out,
            "kappa_sphere_world",
            dpi=80,
        )
        say(f"the kappa sweep on sphere_world (no spurious minimum from kappa = {ks['threshold']})")
    return {"files": files}
