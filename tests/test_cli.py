"""The potnav command line: each command writes what it promises; bad input exits 2 with
one line on stderr and no traceback."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import shapely

from potnav import cli, pipeline, worlds
from potnav.jobs import plan as plan_job


def run(*args):
    """Runs the real console entry point in a subprocess (what a user meets)."""
    p = subprocess.run(
        [sys.executable, "-m", "potnav.cli", *args], capture_output=True, text=True, timeout=300
    )
    return p.returncode, p.stdout, p.stderr


def _png_size(path):
    data = Path(path).read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path} is not a PNG"
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


def _sensible_png(path, lo=300, hi=4000):
    w, h = _png_size(path)
    assert lo <= w <= hi and lo <= h <= hi, (path, w, h)


def _csv(path):
    with open(path) as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], dtype=object)


def _main_json(capsys, *argv):
    assert cli.main([*argv, "--json"]) == 0, capsys.readouterr().err
    return json.loads(capsys.readouterr().out)


def test_worlds_lists_every_builtin_as_json(capsys):
    from potnav import worlds

    rows = _main_json(capsys, "worlds")["worlds"]
    assert [r["name"] for r in rows] == worlds.names()
    assert all(r["expect"] and r["description"] and r["obstacles"] >= 0 for r in rows)
    assert cli.main(["worlds"]) == 0
    table = capsys.readouterr().out.splitlines()
    assert table[0].split()[:3] == ["name", "obstacles", "expect"] and len(table) == len(rows) + 1


def test_field_writes_png_and_svg_and_a_summary(tmp_path, capsys):
    summary = _main_json(
        capsys,
        "field",
        "u_trap",
        "--out-dir",
        str(tmp_path),
        "--svg",
        "--resolution",
        "60",
        "--part",
        "repulsive",
        "--rho0",
        "0.8",
    )
    png = tmp_path / "field_u_trap_repulsive.png"
    assert summary["files"] == [str(png), str(tmp_path / "field_u_trap_repulsive.svg")]
    _sensible_png(png)
    assert (tmp_path / "field_u_trap_repulsive.svg").read_text().lstrip().startswith("<?xml")
    assert summary["potential_min"] == 0.0 and summary["potential_max"] > 0


@pytest.mark.slow  # make test's budget: the longest, covered in part by cheaper tests
def test_field_with_paths_and_minima(tmp_path, capsys):
    # (12 paths and a 31 x 31 atlas on u_trap are what the demo draws: one compilation.)
    summary = _main_json(
        capsys,
        "field",
        "u_trap",
        "--out-dir",
        str(tmp_path),
        "--resolution",
        "40",
        "--paths",
        "12",
        "--minima",
        "--minima-resolution",
        "31",
        "--style",
        "heatmap",
    )
    assert sum(summary["outcomes"].values()) == 12
    assert summary["outcomes"].get("LOCAL_MINIMUM", 0) >= 1  # the world's start is trapped
    kinds = {p["kind"] for p in summary["critical_points"]}
    assert {"goal", "local_minimum"} <= kinds
    _sensible_png(summary["files"][0])


def test_plan_writes_path_trajectory_summary_and_figure(tmp_path, capsys):
    s = _main_json(
        capsys,
        "plan",
        "corridor",
        "--start",
        "1,5.3",
        "--out-dir",
        str(tmp_path),
        "--profile",
        "trapezoidal",
        "--v-max",
        "0.4",
        "--simplify",
        "0.05",
    )
    assert s["status"] == "REACHED" and s["reached"] and s["start"] == [1.0, 5.3]
    for key in (
        "n_steps",
        "path_length",
        "min_clearance",
        "duration",
        "limits",
        "profile",
        "n_escapes",
        "final_position",
        "files",
    ):
        assert key in s
    assert s["limits"]["within"] and max(s["limits"]["peak_velocity"]) <= 0.4 * (1 + 1e-6)
    head, rows = _csv(tmp_path / "path.csv")
    assert head == ["step", "x", "y"] and len(rows) == s["n_steps"] + 1
    head, rows = _csv(tmp_path / "trajectory.csv")
    assert head == ["t", "x", "y", "vx", "vy", "ax", "ay"]
    t = rows[:, 0].astype(float)
    assert t[0] == 0 and t[-1] == pytest.approx(s["duration"]) and np.all(np.diff(t) > 0)
    np.testing.assert_allclose(rows[-1, 1:3].astype(float), s["final_position"], atol=1e-6)
    assert json.loads((tmp_path / "plan.json").read_text())["status"] == "REACHED"
    _sensible_png(tmp_path / "plan.png")


def test_plan_corners_stop_comes_to_rest_at_corners_and_blend_does_not(tmp_path, capsys):
    """``--corners stop``: the trapezoidal profile runs segment by segment and comes to rest
    at every corner (within one sample, a_max * dt, of speed 0); ``blend`` keeps moving
    through them and arrives sooner. Both keep the limits. (Speeds are read between the
    first and the last v_max / a_max = 0.8 s, the ramps from and to rest.)"""
    args = (
        "plan",
        "corridor",
        "--start",
        "1,5.3",
        "--profile",
        "trapezoidal",
        "--v-max",
        "0.4",
        "--a-max",
        "0.5",
        "--simplify",
        "0.05",
        "--sample-dt",
        "0.05",
    )
    runs = {}
    for corners in ("blend", "stop"):
        out = tmp_path / corners
        s = _main_json(capsys, *args, "--corners", corners, "--out-dir", str(out))
        assert s["corners"] == corners and s["limits"]["within"] and s["path_points_timed"] > 2
        _, rows = _csv(out / "trajectory.csv")
        t, v = (
            rows[:, 0].astype(float),
            np.hypot(rows[:, 3].astype(float), rows[:, 4].astype(float)),
        )
        cruise = (t > 0.8 + 1e-9) & (t < s["duration"] - 0.8 - 1e-9)
        runs[corners] = s["duration"], v[cruise].min()
    assert runs["stop"][1] <= 0.5 * 0.05 + 1e-9 < 0.2 < runs["blend"][1]
    assert runs["stop"][0] > runs["blend"][0]
    assert cli.main(["plan", "open", "--corners", "sideways"]) == 2
    assert "invalid choice: 'sideways'" in capsys.readouterr().err


def test_run_executes_and_reports_tracking_and_contacts(tmp_path, capsys):
    s = _main_json(
        capsys, "run", "open", "--out-dir", str(tmp_path), "--profile", "quintic", "--gif"
    )
    assert s["reached_goal"] and s["contacts"] == []
    assert (
        0 < s["tracking"]["max_error"] < 0.005
        and s["tracking"]["rms_error"] <= s["tracking"]["max_error"]
    )
    head, rows = _csv(tmp_path / "execution.csv")
    assert head == ["t", "x", "y", "vx", "vy", "x_desired", "y_desired", "error", "fx", "fy"]
    assert len(rows) == s["tracking"]["ticks"]
    assert (tmp_path / "run.gif").read_bytes()[:6] == b"GIF89a"
    for f in ("run.png", "plan.png"):
        _sensible_png(tmp_path / f)
    assert json.loads((tmp_path / "run.json").read_text())["reached_goal"] is True


def test_sweep_writes_cells_summary_and_heat_maps(tmp_path, capsys):
    s = _main_json(
        capsys,
        "sweep",
        "narrow_gap",
        "--out-dir",
        str(tmp_path),
        "--starts",
        "4",
        "--step-size",
        "0.001:0.1:3",
        "--log",
        "step",
        "--influence",
        "0.2:1.0:2",
    )
    np.testing.assert_allclose(s["step_sizes"], [0.001, 0.01, 0.1])  # log spacing
    np.testing.assert_allclose(s["values"], [0.2, 1.0])
    assert s["runs"] == 3 * 2 * 4 and sum(s["outcomes"].values()) == 24
    head, rows = _csv(tmp_path / "sweep.csv")
    assert head == [
        "step_size",
        "influence",
        "runs",
        "success_rate",
        "mean_steps",
        "mean_path_length",
        "local_minimum",
        "oscillation",
        "collision",
        "max_steps",
        "diverged",
    ]
    assert len(rows) == 6
    shares = rows[:, [3, 6, 7, 8, 9, 10]].astype(float)
    np.testing.assert_allclose(shares.sum(axis=1), 1.0)  # every run has one outcome
    assert json.loads((tmp_path / "sweep.json").read_text())["starts"] == 4
    _sensible_png(tmp_path / "sweep.png")


def test_a_sweep_with_diverging_cells_completes_and_reports_them(tmp_path, capsys):
    # Quadratic attraction, fixed steps: gamma zeta > 2 diverges (|1 - gamma zeta| > 1),
    # far from the walls of a large world (as large as float32 resolves to 0.1 mm).
    world = tmp_path / "big.json"
    world.write_text(
        json.dumps(
            {
                "name": "big",
                "bounds": [-1e3, -1e3, 1e3, 1e3],
                "start": [1.0, 1.0],
                "goal": [0.0, 0.0],
                "robot_radius": 0.1,
                "obstacles": [],
            }
        )
    )
    s = _main_json(
        capsys,
        "sweep",
        "--world-file",
        str(world),
        "--out-dir",
        str(tmp_path),
        "--starts",
        "1",
        "--step-size",
        "0.5:3.0:2",
        "--influence",
        "1:1:1",
        "--attractive",
        "quadratic",
    )
    assert s["diverged_cells"] == [{"step_size": 3.0, "value": 1.0, "share": 1.0}]
    assert s["success_rate"] == [[1.0], [0.0]] and s["mean_path_length"][1] == [None]
    _, rows = _csv(tmp_path / "sweep.csv")
    assert rows[1, 5] == "nan"  # no successful path to measure


def test_minima_prints_the_atlas_and_writes_it(tmp_path, capsys):
    assert cli.main(["minima", "saddle", "--resolution", "11", "--out-dir", str(tmp_path)]) == 0
    table = capsys.readouterr().out
    assert table.splitlines()[0].split()[0] == "kind" and "saddle" in table
    head, rows = _csv(tmp_path / "minima.csv")
    assert head[:3] == ["kind", "x", "y"] and {"goal", "saddle"} <= set(rows[:, 0])
    assert head[-2:] == ["gradient_norm", "against"]
    j = json.loads((tmp_path / "minima.json").read_text())
    saddle = [p for p in j["critical_points"] if p["kind"] == "saddle"][0]
    assert saddle["eigenvalues"][0] < 0 < saddle["eigenvalues"][1]
    assert saddle["gradient_norm"] <= 1e-3 * j["gradient_scale"] and saddle["against"] == ""
    _sensible_png(tmp_path / "minima_saddle.png")


@pytest.mark.slow
def test_demo_writes_the_gallery(tmp_path, monkeypatch, capsys):
    """(Slow: the gallery's side-by-side comparisons and kappa sweep take minutes; their
    pipeline functions are tested on their own in test_kinds.) On a terminal its progress
    bar counts every figure."""
    for stream in (sys.stdout, sys.stderr):
        monkeypatch.setattr(stream, "isatty", lambda: True, raising=False)
    assert cli.main(["demo", "--out-dir", str(tmp_path)]) == 0
    out, err = capsys.readouterr()
    assert out.startswith("demo: wrote ") and out.count("\n") == 1
    assert f"{pipeline.DEMO_FIGURES}/{pipeline.DEMO_FIGURES} the kappa sweep" in err
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == [
        "arm_2R.png",
        "compare_maze.png",
        "compare_u_trap.png",
        "corridor_oscillation.png",
        "cspace_arm_post.png",
        "kappa_sphere_world.png",
        "run_u_trap.png",
        "sweep_narrow_gap.png",
        "trajectory.png",
        "u_trap_minima.png",
        "worlds.png",
    ]
    for n in names:
        _sensible_png(tmp_path / n)


def test_every_command_in_the_readme_runs(tmp_path, capsys):
    import shlex

    text = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    block = text.split("## The command line", 1)[1].split("```", 2)[1]
    lines = [ln.split("#", 1)[0].strip() for ln in block.strip().splitlines()]
    assert len(lines) >= 7 and all(ln.startswith("potnav ") for ln in lines)
    for ln in lines:
        argv = shlex.split(ln)[1:]
        if argv[0] in ("demo", "compare", "bench"):
            continue  # the gallery: test_demo_writes_the_gallery; compare: test_kinds runs
            # it; bench: test_maps runs it
        assert cli.main(argv + ["--out-dir", str(tmp_path / argv[0]), "--quiet"]) == 0, ln
    assert capsys.readouterr().out == ""


def test_compare_planners_writes_its_table_json_and_figure(tmp_path, capsys):
    # Both stop at their first solution: the budget is a hang guard, generous so that a
    # loaded machine cannot make a plan in the open world fail (0.5 s failed under stress).
    s = _main_json(
        capsys,
        "compare",
        "open",
        "--planners",
        "rrt_connect",
        "prm",
        "--pairs",
        "2",
        "--time-budget",
        "60",
        "--out-dir",
        str(tmp_path),
    )
    assert [r["planner"] for r in s["planners"]] == ["rrt_connect", "prm"]
    assert all(r["success_rate"] == 1.0 for r in s["planners"])
    head, rows = _csv(tmp_path / "planners.csv")
    assert head[:3] == ["planner", "success_rate", "path_ratio"] and len(rows) == 2
    _sensible_png(tmp_path / "planners_open.png")
    assert json.loads((tmp_path / "planners.json").read_text())["pairs"] == 2


def test_help_of_every_command_exits_0_and_shows_examples(capsys):
    assert cli.main(["--help"]) == 0
    for cmd in (
        "worlds",
        "field",
        "plan",
        "run",
        "sweep",
        "minima",
        "compare",
        "demo",
        "train",
        "evaluate",
        "arm",
    ):
        assert cli.main([cmd, "--help"]) == 0
        assert "examples:" in capsys.readouterr().out, cmd


@pytest.fixture
def bad_world(tmp_path):
    p = tmp_path / "bad.json"
    p.write_text(
        json.dumps(
            {
                "name": "bad",
                "bounds": [0, 0, 10, 10],
                "start": [1, 1],
                "goal": [9, 9],
                "obstacles": [{"id": "o3", "polygon": [[4, 4], [5, 5], [5, 4], [4, 5]]}],
            }
        )
    )
    return p


ERRORS = [
    (["field", "{bad}"], "obstacle 'o3': Self-intersection at (4.5, 4.5)"),
    (["field", "no_such_world"], "no_such_world: no such built-in world or file"),
    (["sweep", "open", "--step-size", "0.1:0.01:5"], "--step-size: need LO < HI"),
    (["sweep", "open", "--influence", "a:b:c"], "--influence must be LO:HI:N"),
    (["plan", "open", "--step-size", "0"], "--step-size must be from 1e-09 to 1e+06"),
    (["plan", "open", "--step-size", "-1"], "--step-size must be from 1e-09 to 1e+06"),
    (["field", "open", "--out-dir", "{file}/sub"], "cannot use output folder"),
    (["plan", "u_trap", "--start", "5.7,5"], "start"),
    (
        ["plan", "open", "--world-file", "{bad}"],
        "give a WORLD (a built-in name or a file) or --world-file, exactly one",
    ),
    (["plan"], "give a WORLD"),
    (["sweep", "open", "--starts", "0"], "--starts must be an integer from 1 to 100000"),
    (["frobnicate"], "invalid choice: 'frobnicate'"),
    (["compare", "u_trap", "--worlds", "open"], "give a WORLD or --worlds, not both"),
    (
        ["compare", "u_trap", "--planners", "rrt", "--time-budget", "0"],
        "--time-budget must be from 0.001 to 3600",
    ),
    (["compare", "u_trap", "--planners", "est"], "invalid choice: 'est'"),
    (["compare", "--planners", "rrt"], "give a WORLD"),
    (["arm", "--from", "1", "2", "3"], "start must be 2 finite joint angles in degrees"),
    (["arm", "lab", "--to", "0", "0", "200"], "goal [0.0, 0.0, 200.0] is outside the joint limits"),
    (["arm", "--start", "0", "10"], "--start and --resolution go with --cspace"),
    (["arm", "--cspace", "--from", "0", "10"], "--from: for joint vs task space only"),
    (["arm", "lab", "--cspace"], "ARM: for joint vs task space only"),
    (["arm", "--resolution", "11"], "--start and --resolution go with --cspace"),
    (["arm", "scara"], "invalid choice: 'scara'"),
    (["arm", "--v-max", "0"], "--v-max must be from 1e-06 to 1e+06"),
    # Issue 28, item 12: options accepted and ignored, ranges that were not the library's.
    (["compare", "u_trap", "--field", "khatib"], "--field does not apply"),
    (
        ["compare", "u_trap", "--planners", "rrt", "--kinds", "khatib"],
        "--kinds only with the field kinds",
    ),
    (
        ["compare", "u_trap", "--planners", "rrt", "--kappa", "5"],
        "--kappa only with the field kinds",
    ),
    (["compare", "u_trap", "--kinds", "khatib", "--pairs", "2"], "--pairs only with --planners"),
    (["compare", "--worlds", "open", "open", "--planners", "rrt"], "world 'open' is listed twice"),
    (
        ["compare", "u_trap", "--planners", "rrt", "--time-budget", "1e9"],
        "--time-budget must be from 0.001 to 3600",
    ),
    (["arm", "--profile", "scurve", "--j-max", "1e9"], "--j-max must be from 1e-06 to 1e+06"),
    (["arm", "--v-max", "1e-6"], "under v_max = 1e-06 the move takes"),
    (["sweep", "open", "--checkpoint", "{file}/ck"], "checkpoint"),
    (["sweep", "open", "--checkpoint", ""], "--checkpoint must name a folder"),
]


@pytest.mark.parametrize("argv, message", ERRORS)
def test_bad_input_exits_2_with_one_line(argv, message, bad_world, tmp_path, capsys):
    afile = tmp_path / "a_file"
    afile.write_text("")
    argv = [a.format(bad=bad_world, file=afile) for a in argv]
    assert (
        cli.main(argv + ["--out-dir", str(tmp_path / "o")] if "--out-dir" not in argv else argv)
        == 2
    )
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and "Traceback" not in err, err


def test_the_console_script_gives_the_same_one_line_errors(bad_world):
    for argv, message in [
        (["field", str(bad_world)], "Self-intersection"),
        (["sweep", "open", "--step-size", "0.1:0.01:5"], "need LO < HI"),
    ]:
        code, out, err = run(*argv)
        assert code == 2 and err.count("\n") == 1 and message in err and "Traceback" not in err


def test_world_file_option_takes_a_world(tmp_path, capsys):
    from potnav import worlds

    worlds.save(worlds.load("saddle"), tmp_path / "s.json")
    s = _main_json(
        capsys,
        "field",
        "--world-file",
        str(tmp_path / "s.json"),
        "--resolution",
        "20",
        "--out-dir",
        str(tmp_path),
    )
    assert s["world"] == "saddle"


def test_an_internal_failure_exits_1_with_one_line(monkeypatch, capsys):
    def broken(args):
        raise RuntimeError("the planner fell over")

    monkeypatch.setattr(cli, "cmd_worlds", broken)
    assert cli.main(["worlds"]) == 1
    err = capsys.readouterr().err
    assert err == "potnav: internal error: RuntimeError: the planner fell over\n"


def test_a_sweep_shows_a_progress_bar_on_a_terminal_only(tmp_path, monkeypatch, capsys):
    argv = [
        "sweep",
        "narrow_gap",
        "--starts",
        "2",
        "--step-size",
        "0.01:0.1:2",
        "--influence",
        "0.2:1:2",
        "--out-dir",
        str(tmp_path),
    ]
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)
    monkeypatch.setattr(sys.stdout, "isatty", lambda: False, raising=False)
    assert cli.main(argv) == 0  # stdout is not a terminal: no bar
    assert capsys.readouterr().err == ""
    monkeypatch.setattr(sys.stdout, "isatty", lambda: True, raising=False)
    assert cli.main(argv + ["--quiet"]) == 0
    assert capsys.readouterr().err == ""
    assert cli.main(argv) == 0
    err = capsys.readouterr().err
    assert err.startswith("\r\033[Ksweep [") and err.rstrip().endswith("8/8")
    assert cli.main(["minima", "open", "--resolution", "5", "--out-dir", str(tmp_path)]) == 0
    assert capsys.readouterr().err.rstrip().endswith("25/25")


def test_a_sweep_resumes_from_its_checkpoint_and_refuses_another_sweeps(tmp_path, capsys):
    ck = tmp_path / "ck"
    argv = [
        "sweep",
        "narrow_gap",
        "--starts",
        "2",
        "--step-size",
        "0.01:0.1:2",
        "--influence",
        "0.2:1:2",
        "--checkpoint",
        str(ck),
    ]
    first = _main_json(capsys, *argv, "--out-dir", str(tmp_path / "a"))
    chunks = sorted(ck.glob("chunk-*.npz"))
    assert (ck / "manifest.json").exists() and chunks
    stamps = [c.stat().st_mtime_ns for c in chunks]
    again = _main_json(capsys, *argv, "--out-dir", str(tmp_path / "b"))
    assert again["outcomes"] == first["outcomes"] and again["success_rate"] == first["success_rate"]
    assert [c.stat().st_mtime_ns for c in chunks] == stamps  # read back, not recomputed
    argv[argv.index("0.01:0.1:2")] = "0.01:0.2:2"
    assert cli.main(argv + ["--out-dir", str(tmp_path / "c")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "inputs: step_sizes differs;" in err and str(ck) in err


def test_arm_prints_the_notes_tables_and_writes_its_files(tmp_path, capsys):
    s = _main_json(capsys, "arm", "--out-dir", str(tmp_path), "--gif")
    assert [row[1:] for row in s["non_normalised"]["samples_deg"]] == [
        [20, 30],
        [30, 40],
        [40, 50],
        [40, 60],
        [40, 70],
        [40, 80],
    ]
    assert [row[1:] for row in s["normalised"]["samples_deg"]] == [
        [20, 30],
        [24, 40],
        [28, 50],
        [32, 60],
        [36, 70],
        [40, 80],
    ]
    task = np.array(s["task_space"]["samples_deg"])[:, 1:]
    assert np.abs(task - [[20, 30], [14, 55], [16, 69], [21, 77], [29, 81], [40, 80]]).max() <= 1.0
    assert s["task_space"]["problems"] == []
    _sensible_png(tmp_path / "arm_2R.png")
    assert (tmp_path / "arm.gif").read_bytes()[:6] == b"GIF89a"
    head, rows = _csv(tmp_path / "joints.csv")
    assert head == ["scheme", "t", "q1_deg", "q2_deg"] and len(rows) == 18
    # A line through the singular centre (the folded arm): the problems are in the summary.
    s = _main_json(
        capsys, "arm", "--from", "0", "10", "--to", "180", "10", "--out-dir", str(tmp_path / "b")
    )
    assert "branch_jump" in {p["kind"] for p in s["task_space"]["problems"]}
    # Every profile times the joints and the line (the S-curve by duration too).
    s = _main_json(capsys, "arm", "--profile", "scurve", "--out-dir", str(tmp_path / "c"))
    assert s["profile"] == "scurve" and s["task_space"]["problems"] == []


def test_arm_cspace_on_the_command_line(tmp_path, capsys):
    s = _main_json(
        capsys,
        "arm",
        "--cspace",
        "arm_post",
        "--resolution",
        "11",
        "--gif",
        "--out-dir",
        str(tmp_path),
    )
    assert [d["status"] for d in s["descents"]] == ["LOCAL_MINIMUM", "REACHED"]
    assert s["execution"]["contacts"] == [] and s["execution"]["max_error_rad"] < 1e-2
    _sensible_png(tmp_path / "cspace_arm_post.png")
    assert (tmp_path / "arm_cspace.gif").read_bytes()[:6] == b"GIF89a"
    assert json.loads((tmp_path / "arm_cspace.json").read_text())["world"] == "arm_post"


def test_ctrl_c_is_one_line_exit_130_and_leaves_no_partial_output(tmp_path, capsys, monkeypatch):
    """Interrupted while writing its figure, after its CSV files were written: the job's files
    are all or none, so none are left, and the message is one line."""

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(plan_job, "save_figure", interrupted)
    out = tmp_path / "o"
    assert cli.main(["plan", "open", "--max-steps", "200", "--out-dir", str(out)]) == 130
    err = capsys.readouterr().err
    assert err.strip() == "potnav: interrupted; nothing was written"
    assert not out.exists()


def test_compare_takes_random_worlds_and_a_planner_that_cannot_run_gets_a_row(tmp_path, capsys):
    """``--worlds random:SEED`` as every other command; a world whose goal is walled off: the
    grid field's descent cannot be built there, so its row says it failed and why, beside
    the other planners' honest failures (before, the whole comparison was refused)."""
    s = pipeline.compare_worlds(["random:5"], planners=("rrt_connect",), pairs=1, time_budget=1.0)
    assert s["worlds"] == ["random_5"]
    wall = worlds.Obstacle("wall", shapely.Polygon([(5, 0), (5.3, 0), (5.3, 10), (5, 10)]))
    walled = worlds.validate(
        worlds.load("open").replace(
            name="walled", obstacles=(wall,), start=(2.0, 5.0), goal=(8.0, 5.0)
        )
    )
    s = pipeline.compare_planners(
        walled, planners=("descent_wavefront", "rrt_connect"), pairs=1, time_budget=0.2
    )  # the world's start: behind the wall
    rows = {r["planner"]: r for r in s["planners"]}
    assert (
        rows["descent_wavefront"]["success_rate"] == 0
        and "goal" in rows["descent_wavefront"]["failed"]
    )
    assert rows["rrt_connect"]["success_rate"] == 0 and "failed" not in rows["rrt_connect"]
    assert "no_shortest_path" in s
