"""Arms: joint space against task space (the notes' figures 5.4-5.6), and a planar arm's
C-space field, its atlas, descents and their execution on the Pymunk arm."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from potnav import arms
from potnav import navigation as nav
from potnav.jobs.common import minima_rows, writing
from potnav.worlds.checks import ParameterError, boolean, integer, one_of, positive
from potnav.writers import save_figure, slug, write_csv, write_json

__all__ = [
    "arm",
    "arm_cspace",
    "arm_schemes",
    "arm_cspace_run",
    "ARM_EXAMPLES",
    "ARM_DESCENT",
    "ARM_CONFIG",
]

#: arm's are the notes' line from (9, 6, 10) to (3, 5, 8) in; the Puma's, two poses in front of it).
ARM_EXAMPLES = {
    "2r": ((20.0, 30.0), (40.0, 80.0)),
    "lab": ((56.31, 27.18, 104.7), (30.96, 18.9, 142.16)),
    "puma560": ((0.0, 45.0, -60.0, 0.0, -30.0, 0.0), (40.0, 20.0, -40.0, 20.0, -50.0, 30.0)),
}
#: The descent on an arm's C-space: backtracking (the C-space valleys are narrow: fixed
#: steps oscillate in them), rates in rad.
ARM_DESCENT = nav.DescentParams(step_size=0.5, stall_tolerance=1e-4, goal_tolerance=0.02)
ARM_CONFIG = nav.DescentConfig(method="armijo", max_steps=3000)


def _deg_points(owner, name, value, n):
    a = np.asarray(value, float) if value is not None else None
    if a is not None and (a.shape != (n,) or not np.all(np.isfinite(a))):
        raise ParameterError(
            f"{owner}: {name} must be {n} finite joint angles in degrees, got {value!r}"
        )
    return a


def arm_schemes(a, q0, q1, profile, lim, segments, progress=None):
    """The three schemes of :func:`arm` and its summary (no files)."""
    schemes, table_rows = {}, []
    for name, normalised in (("non_normalised", False), ("normalised", True)):
        tr = arms.joint_trajectory(q0, q1, profile=profile, normalised=normalised, **lim)
        ts = np.linspace(0.0, tr.duration, segments + 1)
        tf = np.linspace(0.0, tr.duration, 201)
        rep = tr.limits()
        schemes[name] = {
            "trajectory": tr,
            "duration": tr.duration,
            "times": ts,
            "table": np.column_stack([ts, tr.sample(ts).q]),
            "dense": (tf, arms.joint_origins(a, np.radians(tr.sample(tf).q))),
            "skeletons": arms.joint_origins(a, np.radians(tr.sample(ts).q)),
            "hand_path": arms.joint_origins(a, np.radians(tr.sample(tf).q))[:, -1],
            "arrival": tr.info["arrival"],
            "v_peak": rep.v,
            "a_peak": rep.a,
            "jumps": len(rep.jumps),
        }
    T = schemes["normalised"]["duration"]
    longest = nav.timing.trajectory.POSITIVE_RANGE[1]
    if T > longest:  # the line takes the joints' time: say which of the user's numbers set it
        raise ParameterError(
            f"arm: under {', '.join(f'{k} = {v:g}' for k, v in lim.items())} the "
            f"move takes {T:.4g} s, longer than the {longest:g} s a trajectory "
            "may last; raise the limits"
        )
    tt, ends, t_dense, dense_q = arms.task_line(
        a,
        np.radians(q0),
        np.radians(q1),
        profile=profile,
        duration=T,
        samples=segments + 1,
        progress=progress,
    )
    problems = [
        {"kind": p.kind, "t": p.t, "index": p.index, "detail": p.detail} for p in tt.problems
    ]
    text = (
        "the line is clear of the task-space problems"
        if not problems
        else "task-space problems: " + ", ".join(sorted({p["kind"] for p in problems}))
    )
    q_task = np.degrees(tt.q)
    schemes["task_space"] = {
        "duration": T,
        "times": tt.times,
        "table": np.column_stack([tt.times, q_task]),
        "dense": (t_dense, arms.joint_origins(a, dense_q)),
        "skeletons": arms.joint_origins(a, tt.q),
        "hand_path": arms.joint_origins(a, dense_q)[:, -1],
        "problems_text": text,
    }
    for sc in schemes.values():
        sc["line"] = (ends[0], ends[1])
    for name, sc in schemes.items():
        table_rows += [[name, *row] for row in sc["table"].tolist()]
    summary = {
        "arm": a.name,
        "description": a.description,
        "profile": profile,
        "segments": segments,
        "start_deg": q0.tolist(),
        "goal_deg": q1.tolist(),
        "non_normalised": {
            "duration": schemes["non_normalised"]["duration"],
            "arrival": schemes["non_normalised"]["arrival"].tolist(),
            "v_peak": schemes["non_normalised"]["v_peak"].tolist(),
            "samples_deg": schemes["non_normalised"]["table"].tolist(),
        },
        "normalised": {
            "duration": T,
            "v_peak": schemes["normalised"]["v_peak"].tolist(),
            "samples_deg": schemes["normalised"]["table"].tolist(),
        },
        "task_space": {
            "duration": T,
            "samples_deg": schemes["task_space"]["table"].tolist(),
            "ik_status": [arms.IKStatus(s).name for s in tt.status],
            "deviation_at_samples": float(np.max(tt.deviation)),
            "deviation_between_samples": tt.deviation_between,
            "joint_rate_peak_deg": (np.degrees(np.abs(tt.joint_rates).max(0))).tolist(),
            "problems": problems,
        },
    }
    return a, schemes, table_rows, summary


def arm(
    model: str = "2r",
    *,
    start=None,
    goal=None,
    profile: str = "linear",
    v_max: float = 10.0,
    a_max: float = 20.0,
    j_max: float = 100.0,
    segments: int | None = None,
    gif: bool = False,
    out_dir=None,
    svg: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> dict:
    """Joint space against task space for one arm and move (Niku sec. 5.4): every joint at
    its ``v_max`` (deg/s) stopping when it arrives (non-normalised), all joints together
    (normalised), and the hand along the straight line between the two poses in ``segments``
    equal-time segments, solved by IK at each sample, in the normalised move's duration.

    ``model``: one of :data:`arms.MODELS`; ``start``, ``goal``: joint angles in degrees (the
    notes' examples by default, :data:`ARM_EXAMPLES`); ``profile`` one of
    :data:`arms.JOINT_PROFILES` with ``a_max`` (deg/s²) and ``j_max`` (deg/s³) as it needs.
    Writes ``arm.json``, ``joints.csv``, ``arm_<name>.png`` (and ``arm.gif``).
    ``progress(done, total)`` follows the line's IK, sample by sample.
    """
    a = arms.model(model)
    one_of("arm", "profile", profile, arms.JOINT_PROFILES)
    s0, s1 = ARM_EXAMPLES[model]
    q0 = _deg_points("arm", "start", s0 if start is None else start, a.n)
    q1 = _deg_points("arm", "goal", s1 if goal is None else goal, a.n)
    segments = (
        (5 if model == "2r" else 10)
        if segments is None
        else integer("arm", "segments", segments, lo=1, hi=10_000)
    )
    lim = dict(
        v_max=positive("arm", "v_max", v_max, lo=1e-6, hi=1e6),
        a_max=positive("arm", "a_max", a_max, lo=1e-6, hi=1e6),
        j_max=positive("arm", "j_max", j_max, lo=1e-6, hi=1e6),
    )
    need = {"linear": ("v_max",), "scurve": ("v_max", "a_max", "j_max")}.get(
        profile, ("v_max", "a_max")
    )
    lim = {k: v for k, v in lim.items() if k in need}
    for name, q in (("start", q0), ("goal", q1)):
        lo, hi = np.degrees(a.qlim).T
        if np.any(q < lo - 1e-9) or np.any(q > hi + 1e-9):
            raise ParameterError(
                f"arm: {name} {q.tolist()} is outside the joint limits {np.round(np.degrees(a.qlim), 3).tolist()} deg"
            )
    a, schemes, table_rows, summary = arm_schemes(a, q0, q1, profile, lim, segments, progress)
    with writing(out_dir) as out:
        if not out:
            summary["files"] = []
            return summary
        files = [
            write_csv(
                out / "joints.csv",
                ["scheme", "t"] + [f"q{i + 1}_deg" for i in range(a.n)],
                table_rows,
            )
        ]
        from potnav import arm_figures

        files += save_figure(
            arm_figures.arm_comparison_figure(a, schemes), out, f"arm_{slug(a.name)}", svg
        )
        if boolean("arm", "gif", gif):
            files.append(
                arm_figures.arm_animation(
                    out / "arm.gif",
                    a,
                    {arm_figures.SCHEME_TITLES[k]: sc["dense"] for k, sc in schemes.items()},
                )
            )
        summary["files"] = files + [write_json(out / "arm.json", dict(summary, files=files))]
    return summary


def arm_cspace_run(w, a, starts_, params, resolution, v_max, a_max, progress):
    """The field, atlas, descents and execution of :func:`arm_cspace` (no files)."""
    from potnav import envs

    f = arms.arm_field(w, a, start=starts_[0], params=params)
    atlas = nav.find_minima(
        f,
        resolution=resolution,
        params=ARM_DESCENT,
        config=dataclasses.replace(ARM_CONFIG, record_path=False),
        progress=progress,
    )
    runs, colors = [], ["tab:red", "tab:cyan", "tab:orange"]
    for k, s in enumerate(starts_):
        r = nav.descend(f, s, ARM_DESCENT, ARM_CONFIG)
        path = np.asarray(r.path[: int(r.n_steps) + 1], float)
        runs.append(
            {
                "start_deg": np.degrees(s).tolist(),
                "status": r.outcome.name,
                "n_steps": int(r.n_steps),
                "end_deg": np.degrees(path[-1]).tolist(),
                "min_clearance_rad": float(r.min_clearance),
                "path": path,
                "skeletons": arms.joint_origins(a, path),
                "color": colors[k % 3],
            }
        )
    reached = [r for r in runs if r["status"] == "REACHED"]
    execution = None
    if reached:
        tr = nav.time_parameterise(reached[0]["path"], v_max=v_max, a_max=a_max)
        ex = envs.execute_arm(w, a, tr)
        execution = {
            "duration": tr.duration,
            "max_error_rad": ex.max_error,
            "rms_error_rad": ex.rms_error,
            "max_hand_error": ex.max_hand_error,
            "final_error_rad": ex.final_error,
            "saturated_ticks": ex.saturated,
            "contacts": [
                {
                    "obstacle": c.obstacle,
                    "start_time": c.start_time,
                    "end_time": c.end_time,
                    "position": c.position,
                }
                for c in ex.contacts
            ],
        }
    summary = {
        "world": w.name,
        "arm": a.description,
        "goal_deg": np.degrees(np.asarray(f.world.goal, float)).tolist(),
        "resolution": resolution,
        "critical_points": [
            {
                **row,
                "theta1_deg": float(np.degrees(row["x"])),
                "theta2_deg": float(np.degrees(row["y"])),
            }
            for row in minima_rows(atlas)
        ],
        "free_share": float(atlas.free.mean()),
        "descents": [
            {k: v for k, v in r.items() if k not in ("path", "skeletons", "color")} for r in runs
        ],
        "execution": execution,
    }
    return f, atlas, runs, summary


def arm_cspace(
    world: str = "arm_post",
    *,
    start=None,
    resolution: int = 31,
    grid: int = 121,
    v_max: float = 1.0,
    a_max: float = 2.0,
    gif: bool = False,
    out_dir=None,
    svg: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> dict:
    """The C-space field of a planar arm in its world (one of :data:`arms.ARM_WORLDS`): the
    minima atlas on a ``resolution``² grid of starts, a descent from the scenario's start
    (a spurious minimum) and one from under the shoulder (it reaches), or from ``start``
    (degrees) alone; the reaching path timed (TOPP-RA, ``v_max`` rad/s, ``a_max`` rad/s²)
    and executed on the Pymunk arm. Writes ``arm_cspace.json`` and ``cspace_<world>.png``
    (and ``arm_cspace.gif``)."""
    w, a, s0, params = arms.arm_world(world)
    resolution = integer("arm_cspace", "resolution", resolution, lo=3, hi=301)
    grid = integer("arm_cspace", "grid", grid, lo=3, hi=1001)
    v_max = positive("arm_cspace", "v_max", v_max, lo=1e-6, hi=1e6)
    a_max = positive("arm_cspace", "a_max", a_max, lo=1e-6, hi=1e6)
    starts_ = (
        [np.asarray(s0, float), np.array([0.0, -0.3])]
        if start is None
        else [np.radians(_deg_points("arm_cspace", "start", start, 2))]
    )
    f, atlas, runs, summary = arm_cspace_run(
        w, a, starts_, params, resolution, v_max, a_max, progress
    )
    with writing(out_dir) as out:
        if not out:
            summary["files"] = []
            return summary
        from potnav import arm_figures

        files = save_figure(
            arm_figures.arm_cspace_figure(w, a, f, atlas, runs, arms.cspace_grid(f, grid)),
            out,
            f"cspace_{slug(w.name)}",
            svg,
        )
        if boolean("arm_cspace", "gif", gif):
            tracks = {
                f"{k + 1}: {r['status'].lower().replace('_', ' ')}": (
                    np.arange(len(r["path"])),
                    r["skeletons"],
                )
                for k, r in enumerate(runs)
            }
            files.append(arm_figures.arm_animation(out / "arm_cspace.gif", a, tracks, world=w))
        summary["files"] = files + [write_json(out / "arm_cspace.json", dict(summary, files=files))]
    return summary
