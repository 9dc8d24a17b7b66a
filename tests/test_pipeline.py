"""The pipeline from Python (no argparse), the one parameter-error format of every layer,
and the one free-point sampler."""

from __future__ import annotations

import argparse
import json
import re

import numpy as np
import pytest

from potnav import cli, envs, fields, pipeline, worlds
from potnav import navigation as nav
from potnav.writers import jsonable


def test_the_pipeline_runs_from_python_with_no_argparse(tmp_path, monkeypatch, capsys):
    """Every job called with keyword arguments and argparse broken: the summaries are the
    CLI's own (the CLI only parses and calls), and the files are written."""

    def no_parsing(*a, **kw):
        raise AssertionError("the pipeline used argparse")

    params, spec = fields.FieldParams(rho0=0.8), fields.FieldSpec("quadratic", "gnron")
    config = nav.DescentConfig(max_steps=600)
    with monkeypatch.context() as m:
        m.setattr(argparse, "ArgumentParser", no_parsing)
        m.setattr(argparse, "Namespace", no_parsing)
        plan = pipeline.plan(
            "open",
            params=params,
            spec=spec,
            config=config,
            timing=pipeline.Timing(profile="quintic"),
            out_dir=tmp_path / "plan",
        )
        field = pipeline.field("u_trap", resolution=30, out_dir=tmp_path / "field")
        sweep = pipeline.sweep(
            "narrow_gap",
            step_sizes=[0.01, 0.05],
            values=[0.2, 1.0],
            starts=3,
            start_radius=0.5,
            out_dir=tmp_path / "sweep",
        )
    assert plan["status"] == "REACHED" and plan["limits"]["within"]
    assert sorted(p.rsplit("/", 1)[1] for p in plan["files"]) == [
        "path.csv",
        "plan.json",
        "plan.png",
        "trajectory.csv",
    ]
    assert json.loads((tmp_path / "plan" / "plan.json").read_text())["n_steps"] == plan["n_steps"]
    assert field["grid"] == [30, 30] and field["potential_min"] >= 0
    assert (tmp_path / "field" / "field_u_trap_total.png").is_file()
    assert sweep["success_rate"].shape == (2, 2) and sweep["success_rate"][0, 0] == 1.0

    argv = [
        "plan",
        "open",
        "--rho0",
        "0.8",
        "--attractive",
        "quadratic",
        "--repulsive",
        "gnron",
        "--max-steps",
        "600",
        "--profile",
        "quintic",
        "--out-dir",
        str(tmp_path / "cli"),
    ]
    assert cli.main(argv + ["--json"]) == 0
    from_cli = json.loads(capsys.readouterr().out)
    ours = jsonable(plan)
    for s in (from_cli, ours):
        s.pop("files")
    assert from_cli == ours
    assert (
        cli.main(
            [
                "sweep",
                "narrow_gap",
                "--step-size",
                "0.01:0.05:2",
                "--influence",
                "0.2:1:2",
                "--starts",
                "3",
                "--start-radius",
                "0.5",
                "--json",
                "--out-dir",
                str(tmp_path / "cli"),
            ]
        )
        == 0
    )
    assert json.loads(capsys.readouterr().out)["success_rate"] == sweep["success_rate"].tolist()


def test_a_library_value_error_that_is_not_bad_input_exits_1(monkeypatch, capsys):
    """Exit 2 is for ParameterError and WorldError; any other ValueError is a bug."""

    def bug(*a, **kw):
        raise ValueError("operands could not be broadcast together")

    monkeypatch.setattr(pipeline, "plan", bug)
    assert cli.main(["plan", "open"]) == 1
    assert "internal error: ValueError" in capsys.readouterr().err

    def bad_input(*a, **kw):
        raise worlds.ParameterError("Timing.v_max must be positive and finite, got -1.0")

    monkeypatch.setattr(pipeline, "plan", bad_input)
    assert cli.main(["plan", "open"]) == 2
    assert capsys.readouterr().err == "potnav: Timing.v_max must be positive and finite, got -1.0\n"


BAD_PARAMETERS = [
    (lambda: fields.FieldParams(zeta=-1.0).validate(), "FieldParams", "zeta"),
    (lambda: fields.FieldParams(rho_min=2.0).validate(), "FieldParams", "rho_min"),
    (lambda: fields.FieldSpec(attractive="cubic"), "FieldSpec", "attractive"),
    (lambda: fields.FieldSpec(walls="yes"), "FieldSpec", "walls"),
    (lambda: fields.potential_grid("open", resolution=1), "potential_grid", "resolution"),
    (
        lambda: fields.gradient([[1.0, 1.0]], fields.compile_world("open"), part="all"),
        "gradient",
        "part",
    ),
    (lambda: nav.DescentParams(momentum=1.0).validate(), "DescentParams", "momentum"),
    (lambda: nav.DescentParams(step_size=float("nan")).validate(), "DescentParams", "step_size"),
    (lambda: nav.DescentConfig(method="newton"), "DescentConfig", "method"),
    (lambda: nav.DescentConfig(window=2), "DescentConfig", "window"),
    (lambda: nav.DescentConfig(safeguard=1), "DescentConfig", "safeguard"),
    (
        lambda: nav.descend_batch(fields.Field("open"), [[1.0, 1.0]], slots=0),
        "descend_batch",
        "slots",
    ),
    (lambda: nav.descend(fields.Field("open"), [1.0, 1.0, 1.0]), "descend", "start"),
    (lambda: nav.sweep(fields.Field("open"), [[1.0, 1.0]], [-0.1], [1.0]), "sweep", "step_sizes"),
    (lambda: nav.find_minima(fields.Field("open"), resolution=2), "find_minima", "resolution"),
    (lambda: nav.cubic(0.0, 1.0, -1.0), "cubic", "duration"),
    (lambda: nav.trapezoidal(0.0, 1.0, v_max=0.0, a_max=1.0), "trapezoidal", "v_max"),
    (lambda: nav.via_points([0, 1], [0, 1], method="spline"), "via_points", "method"),
    (
        lambda: nav.time_parameterise([[0, 0], [1, 1]], v_max=1, a_max=1, profile="fast"),
        "time_parameterise",
        "profile",
    ),
    (
        lambda: nav.shortcut_path([[0, 0], [1, 1]], worlds.load("open"), margin=-1.0),
        "shortcut_path",
        "margin",
    ),
    (lambda: envs.RobotParams(mass=0.0).validate(0.1), "RobotParams", "mass"),
    (lambda: envs.RobotParams(substeps=1.5).validate(0.1), "RobotParams", "substeps"),
    (lambda: envs.PotentialNavEnv("open", n_rays=-1), "PotentialNavEnv", "n_rays"),
    (
        lambda: envs.PotentialNavEnv("open", control_cost=float("inf")),
        "PotentialNavEnv",
        "control_cost",
    ),
    (
        lambda: envs.PotentialNavEnv("open").reset(options={"start": "here"}),
        "PotentialNavEnv.reset",
        "options['start']",
    ),
    (
        lambda: envs.GradientPolicy(envs.PotentialNavEnv("open"), gain=-1.0),
        "GradientPolicy",
        "gain",
    ),
    (
        lambda: envs.execute("open", nav.cubic([1.5, 1.5], [2.0, 2.0], 1.0), kp=-1.0),
        "execute",
        "kp",
    ),
    (lambda: pipeline.Timing(profile="fast"), "Timing", "profile"),
    (lambda: pipeline.Timing(v_max=0.0), "Timing", "v_max"),
    (
        lambda: worlds.sample_free(worlds.load("open"), -1, np.random.default_rng(0)),
        "sample_free",
        "n",
    ),
]


@pytest.mark.parametrize(
    "call, owner, name", BAD_PARAMETERS, ids=[f"{o}.{n}" for _, o, n in BAD_PARAMETERS]
)
def test_every_parameter_error_has_one_type_and_one_format(call, owner, name):
    with pytest.raises(worlds.ParameterError) as e:
        call()
    assert isinstance(e.value, ValueError)
    message = str(e.value)
    assert re.fullmatch(
        rf"{re.escape(owner)}\.{re.escape(name)} must be [^\n]+, got [^\n]+", message
    ), message


def test_free_points_are_free_seeded_and_refused_when_there_are_none():
    """sample_free against shapely: every point clears every obstacle and wall by more than
    the margin, lies within the radius, keeps away from a point; a seed fixes the points;
    an impossible request is a ParameterError that says how many it found."""
    import shapely

    w = worlds.load("cluttered")
    q = worlds.sample_free(w, 300, np.random.default_rng(1), margin=0.05)
    assert q.shape == (300, 2) and len(np.unique(q, axis=0)) == 300
    walls = shapely.box(*w.bounds).exterior
    for p in q[:60]:
        d = min([o.distance(p) for o in w.obstacles] + [walls.distance(shapely.Point(p))])
        assert d - w.robot_radius > 0.05
    np.testing.assert_allclose(
        worlds.clearances(w, q[:60]),
        [w.signed_distance(p) - w.robot_radius for p in q[:60]],
        atol=1e-9,
    )
    near = worlds.sample_free(
        w,
        20,
        np.random.default_rng(2),
        include_start=True,
        radius=1.0,
        away_from=w.start,
        min_distance=0.2,
    )
    assert np.array_equal(near[0], w.start)
    dist = np.linalg.norm(near[1:] - np.asarray(w.start), axis=1)
    assert np.all((dist <= 1.0) & (dist >= 0.2))
    again = worlds.sample_free(
        w,
        20,
        np.random.default_rng(2),
        include_start=True,
        radius=1.0,
        away_from=w.start,
        min_distance=0.2,
    )
    assert np.array_equal(near, again)
    with pytest.raises(
        worlds.ParameterError, match=r"found only \d+ of 5 free points within 0.01 m"
    ):
        worlds.sample_free(
            worlds.load("u_trap"),
            5,
            np.random.default_rng(0),
            radius=0.01,
            away_from=worlds.load("u_trap").start,
            min_distance=0.5,
            rounds=3,
        )
