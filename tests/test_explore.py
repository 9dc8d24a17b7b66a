"""potnav explore without a browser: the request handlers (:mod:`potnav.explore.session`)
and the page's own handlers (:class:`potnav.explore.app.Page` on a Bokeh document that no
server runs: its callbacks are pumped here)."""

import json

import numpy as np
import pytest
import shapely
import shapely.affinity

from potnav import cli, fields, worlds
from potnav import navigation as nav
from potnav.explore import app, session
from potnav.jobs.common import random_starts
from tests.conftest import explore_page, pump

U_TRAP = worlds.load("u_trap")
#: Above the cup: plain descent from here reaches the goal (from the world's start it is
#: trapped in the cup).
FREE_START = (5.0, 8.5)


@pytest.fixture()
def explorer():
    ex = session.Explorer(U_TRAP)
    ex.update()
    return ex


def test_bad_edits_are_refused_by_name():
    e = session.edit_of(U_TRAP)
    cases = [
        (e._replace(start=(5.7, 5.0)), r"obstacle 'u': start \(5.7, 5\) is inside the obstacle"),
        (
            e._replace(polygons=e.polygons + (("", (8, 9, 9, 8), (4.5, 4.5, 5.5, 5.5)),)),
            r"'polygon1': goal \(8.5, 5\) is inside the obstacle",
        ),
        (e._replace(polygons=(("bow", (1, 3, 3, 1), (1, 3, 1, 3)),)), "'bow': Self-intersection"),
        (e._replace(polygons=(("two", (1, 2), (1, 2)),)), "needs at least 3 vertices"),
        (e._replace(circles=(("c", 2.0, 2.0, -1.0),)), "circle radius must be positive"),
        (e._replace(start=(float("nan"), 1.0)), "start must be finite"),
    ]
    for edit, match in cases:
        with pytest.raises(worlds.WorldError, match=match) as info:
            session.edited_world(U_TRAP, edit)
        assert "\n" not in str(info.value)


def test_an_edit_round_trips_and_new_obstacles_get_ids():
    assert session.edited_world(U_TRAP, session.edit_of(U_TRAP)) == U_TRAP
    e = session.edit_of(U_TRAP)
    w = session.edited_world(
        U_TRAP,
        e._replace(
            polygons=e.polygons + (("", (1, 2, 2, 1), (8, 8, 9, 9)),),
            circles=(("", 2.0, 2.0, 0.5), ("", 8.0, 8.0, 0.5)),
        ),
    )
    assert [o.id for o in w.obstacles] == ["u", "polygon1", "circle1", "circle2"]
    assert w.obstacles[0].shape.equals(U_TRAP.obstacles[0].shape)


def test_settings_from_the_page_are_checked():
    s = session.Settings.from_dict({"rho0": "0.5", "max_steps": 3000.0, "atlas": "true"})
    assert (s.rho0, s.max_steps, s.atlas) == (0.5, 3000, True)
    for values, match in [
        ({"rh0": 1}, "unknown setting"),
        ({"step_size": "abc"}, "step_size must be a number"),
        ({"max_steps": 2.5}, "max_steps must be an integer"),
        ({"method": "newton"}, "method"),
        ({"kind": "magic"}, "kind"),
        ({"rho0": -1}, "rho0"),
        ({"many": 10_000}, "many"),
    ]:
        with pytest.raises(worlds.ParameterError, match=match):
            session.Settings.from_dict(values)


def test_the_view_is_the_library_s_answer(explorer):
    view = explorer.views[0]
    field = fields.Field(U_TRAP)
    r = nav.descend(field, U_TRAP.start)
    d = view.descents[0]
    assert d.status == r.outcome.name == "LOCAL_MINIMUM" and d.label == "LOCAL_MINIMUM"
    np.testing.assert_allclose(d.path[-1], r.final_position, atol=1e-6)
    assert d.n_steps == int(r.n_steps) and len(d.path) == d.n_steps + 1
    # The heat map is blank exactly where the robot does not fit, and finite elsewhere.
    xx, yy = np.meshgrid(view.x, view.y)
    free = np.asarray(field.clearance(np.stack([xx, yy], -1))) > 0
    assert np.array_equal(np.isfinite(view.heat), free)
    assert np.nanmax(view.heat) == pytest.approx(view.cap) and np.nanmin(view.heat) >= 0
    # Each arrow points down the gradient at its foot.
    a = view.arrows
    g = np.asarray(field.gradient(a[:, :2]))
    u = (a[:, 2:] - a[:, :2]) / np.linalg.norm(a[:, 2:] - a[:, :2], axis=1, keepdims=True)
    cos = -np.sum(u * g, 1) / np.linalg.norm(g, axis=1)
    assert len(a) > 100 and np.all(cos > 1 - 1e-5)
    # The band is the obstacle grown by rho0 plus the robot radius (shapely's offset).
    (wx, wy), (bx, by) = view.bands
    reach = 1.0 + U_TRAP.robot_radius
    # The walls' band: the bounds shrunk by the same reach.
    assert sorted(set(np.round(wx, 9))) == sorted(set(np.round(wy, 9))) == [reach, 10 - reach]
    dist = shapely.distance(U_TRAP.obstacles[0].shape, shapely.points(bx, by))
    np.testing.assert_allclose(dist, reach, rtol=1e-6)


def test_clicked_and_many_starts_descend_as_the_library_does(explorer):
    probe = explorer.drop(FREE_START)
    views, message = explorer.update(settings={"many": 16})
    assert message == ""
    v = views[0]
    assert v.n_probes == 1 and v.descents[1].start == probe
    r = nav.descend(fields.Field(U_TRAP), FREE_START)
    assert v.descents[1].status == r.outcome.name == "REACHED"
    many = random_starts(U_TRAP, 17, 0)[1:]
    rb = nav.descend_batch(fields.Field(U_TRAP), many)
    assert v.reach == (int(np.sum(np.asarray(rb.status) == 0)), 16)
    with pytest.raises(worlds.ParameterError, match="does not fit there"):
        explorer.drop((5.7, 5.0))
    explorer.clear_probes()
    explorer.update(settings={})


def test_a_bad_edit_or_setting_keeps_the_last_valid_world(explorer):
    before = explorer.views
    bad = session.edit_of(U_TRAP)._replace(start=(5.7, 5.0))
    views, message = explorer.update(bad)
    assert message.startswith("not applied: u_trap: obstacle 'u': start (5.7, 5) is inside")
    assert explorer.world == U_TRAP and views[0].descents[0].label == "LOCAL_MINIMUM"
    views, message = explorer.update(
        session.edit_of(U_TRAP), {"kind": "wavefront", "grid_resolution": 1e-4}
    )
    # (refused before any work: a grid of ten billion nodes, where the page computes 10^5)
    assert "10,000,200,001 grid nodes on this world, more than the explorer computes" in message
    assert explorer.settings == session.Settings() and views[0].kind == "khatib"
    assert before[0].descents[0].label == views[0].descents[0].label


def test_the_atlas_and_the_goal_s_basin(explorer):
    views, message = explorer.update(settings={"atlas": True, "atlas_resolution": 15})
    at = views[0].atlas
    found = nav.find_minima(fields.Field(U_TRAP), resolution=15)
    goal = sum(p.basin_fraction for p in found.points if p.kind == "goal")
    assert message == "" and at.goal_share == pytest.approx(goal)
    kinds = sorted(p[0] for p in at.points)
    assert kinds == ["goal", "local_minimum"] and 0.5 < at.goal_share < 0.9
    assert np.array_equal(np.isfinite(at.labels), found.free)
    explorer.update(settings={})


def test_timing_and_execution_of_a_reached_path():
    ex = session.Explorer(U_TRAP.replace(start=FREE_START))
    views, _ = ex.update()
    run = session.timed_run(ex.world, views[0], "trapezoidal")
    s = run.summary
    assert s["reached_goal"] and s["contacts"] == 0 and s["within"]
    assert s["peak_velocity"] <= 0.5 * (1 + 1e-6) and s["duration"] > 0
    assert run.t[-1] == pytest.approx(s["duration"]) and run.trace.shape == (len(run.trace_t), 2)
    np.testing.assert_allclose(run.trace[0], FREE_START, atol=1e-6)
    with pytest.raises(worlds.ParameterError, match="ended LOCAL_MINIMUM: only a reached path"):
        session.timed_run(U_TRAP, session.field_view(U_TRAP, session.Settings()))


def test_saving_writes_a_world_file_every_command_loads(tmp_path, capsys):
    moved = U_TRAP.replace(start=FREE_START)
    path = session.save_world(moved, "my trap", tmp_path / "out")
    assert path.name == "my_trap.json"
    assert worlds.load(path) == moved.replace(name="my trap")
    assert cli.main(["plan", str(path), "--json", "--out-dir", str(tmp_path / "plan")]) == 0
    assert json.loads(capsys.readouterr().out)["status"] == "REACHED"
    with pytest.raises(worlds.ParameterError, match="give the world a name"):
        session.save_world(moved, " ", tmp_path)
    with pytest.raises(session.FileExists, match="my_trap.json exists"):
        session.save_world(U_TRAP, "my trap", tmp_path / "out")
    assert worlds.load(path).start == FREE_START  # not replaced ...
    session.save_world(U_TRAP, "my trap", tmp_path / "out", overwrite=True)
    assert worlds.load(path).start == U_TRAP.start  # ... unless asked


def test_the_cli_refuses_bad_options_in_one_line(capsys, monkeypatch):
    from potnav.explore import server

    def serve(*a, **k):
        raise AssertionError("the server was started")

    monkeypatch.setattr(server, "serve", serve)
    assert cli.main(["explore", "u_trap", "--port", "70000"]) == 2
    assert cli.main(["explore", "nosuch", "--no-browser"]) == 2
    assert cli.main(["explore", "u_trap", "--field", "wavefront", "--rho0", "2"]) == 2
    assert cli.main(["explore", "u_trap", "--kappa", "3"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 4 and "--port must be an integer from 0 to 65535" in err[0]
    assert "no such built-in world" in err[1]
    # (the refusals of every command: jobs.common.check_kind_options)
    assert "build_field.params must be the default for the wavefront field" in err[2]
    assert "build_field.kappa must be None for the khatib field" in err[3]


def test_an_oscillation_is_labelled_with_its_period():
    corridor = worlds.load("corridor").replace(start=(1.0, 5.3))
    v = session.field_view(corridor, session.Settings(step_size=0.2))
    r = nav.descend(fields.Field(corridor), corridor.start, nav.DescentParams(step_size=0.2))
    d = v.descents[0]
    assert d.status == r.outcome.name == "OSCILLATION" and d.period == int(r.oscillation_period)
    assert d.label == f"OSCILLATION (period {d.period})" and d.period >= 2


def test_the_start_s_escapes_are_those_of_descend_with_the_seed(explorer):
    """With clicks and many starts in the batch, the start's descent is still the one
    ``descend(field, start, key=jax.random.key(seed))`` (and ``potnav plan --seed``)
    makes, escapes and all."""
    import jax

    explorer.drop(FREE_START)
    settings = {"escapes": 8, "max_steps": 20000, "seed": 0, "many": 4}
    views, message = explorer.update(settings=settings)
    r = nav.descend(
        fields.Field(U_TRAP),
        U_TRAP.start,
        config=nav.DescentConfig(escapes=8, max_steps=20000),
        key=jax.random.key(0),
    )
    d = views[0].descents[0]
    assert message == "" and d.status == r.outcome.name == "REACHED" and d.escapes > 0
    assert d.escapes == int(r.n_escapes) and d.label.endswith(f"{d.escapes} escapes")
    np.testing.assert_array_equal(d.path, np.asarray(r.path)[: int(r.n_steps) + 1])


def test_an_answer_changes_nothing_until_it_is_committed(explorer):
    edit = session.edit_of(U_TRAP)._replace(start=FREE_START)
    a = explorer.answer(edit, {"rho0": 0.5})
    assert explorer.world == U_TRAP and explorer.settings == session.Settings()
    assert a.world.start == FREE_START and a.settings.rho0 == 0.5 and a.message == ""
    explorer.commit(a)
    assert explorer.world == a.world and explorer.views == a.views


def test_a_refused_setting_does_not_hold_back_a_valid_edit(explorer):
    edit = session.edit_of(U_TRAP)._replace(start=FREE_START)
    views, message = explorer.update(edit, {"kind": "wavefront", "grid_resolution": 1e-4})
    assert "more than" in message and explorer.world.start == FREE_START
    assert explorer.settings == session.Settings() and views[0].descents[0].status == "REACHED"
    # ... and a refused edit does not hold back a valid setting.
    views, message = explorer.update(edit._replace(start=(5.7, 5.0)), {"rho0": 0.5})
    assert "inside the obstacle" in message and explorer.settings.rho0 == 0.5
    assert explorer.world.start == FREE_START


def test_a_dragged_polygon_takes_its_holes_and_new_ids_are_new():
    ring = shapely.Polygon([(2, 2), (6, 2), (6, 6), (2, 6)], [[(3, 3), (5, 3), (5, 5), (3, 5)]])
    base = U_TRAP.replace(obstacles=(worlds.Obstacle("polygon1", ring),), start=(1.0, 1.0))
    e = session.edit_of(base)
    oid, xs, ys = e.polygons[0]
    moved = session.edited_world(
        base, e._replace(polygons=((oid, tuple(x + 1 for x in xs), ys), ("", (8, 9, 9), (8, 8, 9))))
    )
    assert moved.obstacles[0].shape.equals(shapely.affinity.translate(ring, 1.0))
    assert [o.id for o in moved.obstacles] == ["polygon1", "polygon2"]
    assert not moved.obstacles[1].shape.interiors


# -- the page's handlers, on a document that no server runs -----------------------------
@pytest.fixture()
def page(tmp_path):
    return explore_page(U_TRAP, tmp_path / "saved")


def _label(page):
    return page.info.text.split("pn-label'>")[1].split("<")[0]


def test_the_page_draws_the_start_s_descent_and_redraws_on_a_change(page):
    assert page.status.text.startswith("ready (request 1")
    assert _label(page) == "LOCAL_MINIMUM" and page.message.text == ""
    assert len(page.main.heat.data["image"]) == 1 and len(page.main.arrows.data["x0"]) > 100
    page.points.data = dict(page.points.data, x=[FREE_START[0], 8.5], y=[FREE_START[1], 5.0])
    pump(page.doc)
    assert _label(page) == "REACHED" and page.dirty.text.startswith("unsaved: the edited world")
    page.w["rho0"].value = 0.5
    pump(page.doc)
    assert page.explorer.settings.rho0 == 0.5 and page.status.text.startswith("ready (request 3")


def test_changes_are_debounced_and_stale_answers_dropped(page, monkeypatch):
    calls = []
    answer = page.explorer.answer
    monkeypatch.setattr(
        page.explorer, "answer", lambda e, st, p: (calls.append(st["rho0"]), answer(e, st, p))[1]
    )
    for v in (0.6, 0.7, 0.8):  # the first at once; the two made meanwhile: one request
        page.w["rho0"].value = v
    pump(page.doc)
    # (0.6 is computed unless the worker found it stale before it began: 0.7 never is)
    assert calls in ([0.6, 0.8], [0.8]) and page.explorer.settings.rho0 == 0.8
    # Request a is computed, but before its answer is drawn a change is made: a's answer
    # is dropped, the change's drawn.
    drawn = []
    show = page.main.show
    monkeypatch.setattr(page.main, "show", lambda v, n: (drawn.append(v), show(v, n)))
    page.w["rho0"].value = 0.9
    a = page.latest.current()
    app.WORKER.submit(lambda: None).result()  # a is computed; its answer waits
    page.w["eta"].value = 2.0
    pump(page.doc)
    assert page.status.text.startswith(f"ready (request {a + 1},") and len(drawn) == 1
    assert page.explorer.settings.eta == 2.0 and page.explorer.settings.rho0 == 0.9


def test_a_click_during_a_redraw_is_kept(page):
    from types import SimpleNamespace

    page.w["rho0"].value = 0.5  # a redraw is on its way ...
    page._tapped(SimpleNamespace(x=FREE_START[0], y=FREE_START[1]))  # ... when a start is dropped
    pump(page.doc)
    assert page.explorer.probes == (FREE_START,) and list(page.probe_marks.data["x"]) == [5.0]
    assert page.info.text.count("pn-label") == 1 and "REACHED" in page.main.labels.data["text"]
    page._tapped(SimpleNamespace(x=5.7, y=5.0))
    assert "does not fit there" in page.message.text and len(page.explorer.probes) == 1


def test_a_deleted_start_and_a_polygon_being_drawn(page):
    page.points.data = dict(x=[8.5], y=[5.0], role=["goal"], color=["green"])
    pump(page.doc)
    assert "the start and the goal are both needed" in page.message.text
    page._revert()
    pump(page.doc)
    p = {k: list(v) for k, v in page.polygons.data.items()}
    page.polygons.data = dict(
        xs=p["xs"] + [[1.0, 2.0]], ys=p["ys"] + [[8.0, 8.0]], id=p["id"] + [""]
    )
    pump(page.doc)
    assert page.message.text == "" and [o.id for o in page.explorer.world.obstacles] == ["u"]


def test_a_bad_drag_shows_its_message_and_keeps_the_world(page):
    page.points.data = dict(page.points.data, x=[5.7, 8.5], y=[5.0, 5.0])
    pump(page.doc)
    assert "start (5.7, 5) is inside the obstacle" in page.message.text
    assert page.explorer.world == U_TRAP and _label(page) == "LOCAL_MINIMUM"
    page._revert()
    pump(page.doc)
    assert page.message.text == "" and list(page.points.data["x"]) == [1.5, 8.5]


def test_boxes_circles_removal_and_saving(page, tmp_path):
    page.boxes.data = dict(x=[2.0], y=[8.0], width=[1.0], height=[0.5])
    pump(page.doc)
    assert list(page.polygons.data["id"]) == ["u", "polygon1"] and not page.boxes.data["x"]
    page._add("circle")
    pump(page.doc)
    ids = [o.id for o in page.explorer.world.obstacles]
    assert ids == ["u", "polygon1", "circle1"]
    page.polygons.selected.indices = [1]
    page._remove()
    pump(page.doc)
    assert [o.id for o in page.explorer.world.obstacles] == ["u", "circle1"]
    page.save_name.value = "edited"
    page._save()
    saved = worlds.load(tmp_path / "saved" / "edited.json")
    assert saved == page.explorer.world.replace(name="edited") and page.dirty.text == ""
    page._save()  # the file is there: a second press replaces it
    assert "press Save again to overwrite" in page.message.text
    page._save()
    assert page.status.text.startswith("saved")
    # An unsaved edit is not discarded by one press of Load.
    page._add("box")
    pump(page.doc)
    page.world_select.value = "open"
    page._load()
    assert "press Load again" in page.message.text and page.explorer.base.name == "u_trap"
    page._load()
    pump(page.doc)
    assert page.explorer.world.name == "open" and page.dirty.text == ""
    page.world_file.value = str(tmp_path / "nowhere.json")
    page._load()
    pump(page.doc)
    assert page.message.text.startswith("not loaded:") and page.explorer.world.name == "open"
