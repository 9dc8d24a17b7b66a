"""potnav explore in a real browser: Debian's headless Chromium driven by Selenium.

Skipped, with the reason, where no ``chromium`` and ``chromedriver`` exist; CI installs
them (``.ci/run``) and sets ``POTNAV_BROWSER_TESTS=require``, which turns the skip into a
failure. Screenshots are saved in each test's temporary folder.
"""

import os
import shutil
import time

import pytest

from potnav import fields, worlds
from potnav import navigation as nav
from potnav.explore import session
from tests.conftest import explore_server

BROWSER, DRIVER = shutil.which("chromium"), shutil.which("chromedriver")
#: How long a redraw may take before a test gives up: the first one compiles.
WAIT = 240.0
#: How long each pointer move of a drag takes, ms (WebDriver's default is 250).
POINTER_MS = 20

if not (BROWSER and DRIVER):
    reason = "no chromium and chromedriver here (apt-get install chromium chromium-driver)"
    if os.environ.get("POTNAV_BROWSER_TESTS") == "require":
        raise RuntimeError(f"the browser tests are required (POTNAV_BROWSER_TESTS): {reason}")
    pytest.skip(reason, allow_module_level=True)

U_TRAP = worlds.load("u_trap")


@pytest.fixture(scope="module")
def address(tmp_path_factory):
    out = tmp_path_factory.mktemp("explore_out")
    with explore_server(U_TRAP, out) as (url, _):
        yield url, out


@pytest.fixture(scope="module")
def driver():
    from selenium import webdriver
    from selenium.webdriver.chrome.options import Options
    from selenium.webdriver.chrome.service import Service

    o = Options()
    o.binary_location = BROWSER
    for a in (
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-dev-shm-usage",
        "--window-size=1300,1500",
    ):
        o.add_argument(a)
    d = webdriver.Chrome(service=Service(DRIVER), options=o)
    yield d
    d.quit()


@pytest.fixture()
def page(driver, address, tmp_path):
    """A fresh page (a new session of the server) in the module's browser."""
    driver.get("about:blank")
    driver.get(address[0])
    p = _Page(driver, tmp_path)
    p.wait_ready()
    return p


class _Page:
    """The page as a test reads and drives it: models by name, pointer actions at data
    coordinates."""

    def __init__(self, driver, folder):
        self.d, self.folder = driver, folder

    def text(self, name):
        return self.d.execute_script(
            "const m = Bokeh.documents[0].get_model_by_name(arguments[0]);"
            "return m ? m.text : null;",
            name,
        )

    def wait_ready(self, after=None):
        """Waits for a status 'ready ...' other than ``after``; returns it."""
        end = time.monotonic() + WAIT
        while time.monotonic() < end:
            try:
                st = self.text("pn-status")
            except Exception:  # noqa: BLE001 - BokehJS not loaded yet
                st = None
            if st and st.startswith("ready") and st != after:
                return st
            time.sleep(0.2)
        raise AssertionError(f"no redraw within {WAIT} s (status {st!r})")

    def label(self):
        return self.text("pn-info").split("pn-label'>")[1].split("<")[0]

    def pixel(self, x, y):
        return self.d.execute_script(
            """const fig = Bokeh.documents[0].get_model_by_name('pn-main');
            const v = Bokeh.index.get_one(fig);
            const r = v.canvas_view.el.getBoundingClientRect();
            return [r.left + v.frame.x_scale.compute(arguments[0]),
                    r.top + v.frame.y_scale.compute(arguments[1])];""",
            x,
            y,
        )

    def drag(self, a, b, steps=12):
        from selenium.webdriver.common.actions.action_builder import ActionBuilder

        (ax, ay), (bx, by) = self.pixel(*a), self.pixel(*b)
        act = ActionBuilder(self.d, duration=POINTER_MS)
        act.pointer_action.move_to_location(int(ax), int(ay)).pointer_down()
        for k in range(1, steps + 1):
            act.pointer_action.move_to_location(
                int(ax + (bx - ax) * k / steps), int(ay + (by - ay) * k / steps)
            )
        act.pointer_action.pointer_up()
        act.perform()

    def click_model(self, name):
        from selenium.webdriver.common.actions.action_builder import ActionBuilder

        x, y = self.d.execute_script(
            """const m = Bokeh.documents[0].get_model_by_name(arguments[0]);
            const r = Bokeh.index.get_one(m).el.getBoundingClientRect();
            return [r.left + r.width / 2, r.top + r.height / 2];""",
            name,
        )
        self.d.execute_script("window.scrollTo(0, 0)")
        act = ActionBuilder(self.d, duration=POINTER_MS)
        act.pointer_action.move_to_location(int(x), int(y)).click()
        act.perform()

    def set_value(self, name, value):
        self.d.execute_script(
            "Bokeh.documents[0].get_model_by_name(arguments[0]).value = arguments[1];",
            name,
            value,
        )

    def shot(self, name):
        path = self.folder / f"{name}.png"
        self.d.save_screenshot(str(path))
        assert path.stat().st_size > 10_000
        return path


def _predicted(start):
    return nav.descend(fields.Field(U_TRAP.replace(start=start)), start).outcome.name


def test_the_page_loads_and_labels_the_start_s_descent(page):
    assert page.d.title == "potnav explore"
    assert page.label() == _predicted(U_TRAP.start) == "LOCAL_MINIMUM"
    assert page.text("pn-message") == ""
    page.shot("loaded")


def test_dragging_the_start_changes_the_label_as_the_library_predicts(page):
    status = page.text("pn-status")
    target = (5.0, 8.5)
    page.drag(U_TRAP.start, target)
    page.wait_ready(status)
    xs = page.d.execute_script(
        "const d = Bokeh.documents[0].get_model_by_name('pn-points').data; return [d.x, d.y];"
    )
    start = (xs[0][0], xs[1][0])
    assert abs(start[0] - target[0]) < 0.1 and abs(start[1] - target[1]) < 0.1
    assert page.label() == _predicted(start) == "REACHED"
    assert page.text("pn-dirty").startswith("unsaved: the edited world")
    page.shot("dragged")


def test_a_double_click_drops_a_start_labelled_as_the_library_predicts(page):
    from selenium.webdriver.common.actions.action_builder import ActionBuilder

    status = page.text("pn-status")
    x, y = page.pixel(5.0, 8.5)
    act = ActionBuilder(page.d, duration=POINTER_MS)
    act.pointer_action.move_to_location(int(x), int(y)).double_click()
    act.perform()
    page.wait_ready(status)
    labels = page.d.execute_script(
        "return Bokeh.documents[0].get_model_by_name('pn-labels').data.text"
    )
    assert labels == ["LOCAL_MINIMUM", _predicted((5.0, 8.5))] == ["LOCAL_MINIMUM", "REACHED"]
    page.shot("clicked")


def test_a_slider_change_redraws(page):
    status = page.text("pn-status")
    page.set_value("pn-rho0", 0.4)
    after = page.wait_ready(status)
    assert after.startswith("ready (request 2")
    assert "reach 0/1" in page.text("pn-info") and page.label() == "LOCAL_MINIMUM"
    page.shot("slider")


def test_a_bad_edit_shows_its_message_and_keeps_the_world(page):
    status = page.text("pn-status")
    page.drag(U_TRAP.start, (5.7, 5.0))  # into the cup's back wall
    page.wait_ready(status)
    assert "is inside the obstacle" in page.text("pn-message")
    assert page.label() == "LOCAL_MINIMUM" and "from (1.50, 5.00)" in page.text("pn-info")
    page.shot("bad_edit")


def test_saving_writes_a_valid_world_file(page, address):
    status = page.text("pn-status")
    page.drag(U_TRAP.start, (5.0, 8.5))
    status = page.wait_ready(status)
    page.set_value("pn-save-name", "from_the_browser")
    page.click_model("pn-save")
    end = time.monotonic() + 30
    while time.monotonic() < end and not page.text("pn-status").startswith("saved"):
        time.sleep(0.2)
    path = address[1] / "from_the_browser.json"
    saved = worlds.load(path)
    assert saved.name == "from_the_browser" and saved.obstacles == U_TRAP.obstacles
    assert abs(saved.start[0] - 5.0) < 0.1 and page.text("pn-dirty") == ""
    page.shot("saved")


def test_side_by_side_the_atlas_and_many_starts(page):
    status = page.text("pn-status")
    page.set_value("pn-compare", "wavefront")
    status = page.wait_ready(status)
    page.set_value("pn-many", 32)
    status = page.wait_ready(status)
    page.d.execute_script("Bokeh.documents[0].get_model_by_name('pn-atlas').active = true;")
    page.wait_ready(status)
    info = page.text("pn-info").split("<br>")
    assert len(info) == 2 and info[0].startswith("<b>khatib</b>")
    assert info[1].startswith("<b>wavefront</b>") and "goal basin 100.0%, 0 local minima" in info[1]
    assert "1 local minimum" in info[0] and "reach " in info[0]
    visible = page.d.execute_script(
        "return Bokeh.documents[0].get_model_by_name('pn-second').visible"
    )
    assert visible
    page.shot("side_by_side")


def test_a_reached_path_is_timed_and_played_back(page):
    status = page.text("pn-status")
    page.drag(U_TRAP.start, (5.0, 8.5))
    page.wait_ready(status)
    page.click_model("pn-run")
    end = time.monotonic() + WAIT
    while time.monotonic() < end and not page.text("pn-run-info"):
        time.sleep(0.2)
    run = page.text("pn-run-info")
    assert (
        "reached the goal" in run and "0 contact(s)" in run and "(within 0.5 m/s, 0.5 m/s²)" in run
    )
    n = page.d.execute_script(
        "return Bokeh.documents[0].get_model_by_name('pn-playback').data.t.length"
    )
    assert n > 20
    page.set_value("pn-clock", 3.0)  # the robot is drawn where the execution was at 3 s
    robot, trace = page.d.execute_script(
        """const d = Bokeh.documents[0];
        const play = d.get_model_by_name('pn-playback').data;
        const robot = d.get_model_by_name('pn-robot').data;
        return [[robot.x[0], robot.y[0]], [play.x[arguments[0]], play.y[arguments[0]]]];""",
        3 * session.PLAYBACK_FPS,
    )
    assert robot == trace  # the frame of 3 s
    page.shot("timed")


def test_a_reload_with_unsaved_edits_asks_first(page):
    # WebDriver's own reload answers the browser's "leave the page?" prompt by itself, so
    # the page's handler is asked directly: it holds the page (preventDefault) only while
    # there are unsaved edits.
    ask = """const e = new Event('beforeunload', {cancelable: true});
             window.dispatchEvent(e); return e.defaultPrevented;"""
    assert page.d.execute_script(ask) is False
    status = page.text("pn-status")
    page.drag(U_TRAP.start, (5.0, 8.5))
    page.wait_ready(status)
    assert page.text("pn-dirty").startswith("unsaved: the edited world")
    assert page.d.execute_script(ask) is True
    page.set_value("pn-save-name", "kept")
    page.click_model("pn-save")
    end = time.monotonic() + 30
    while time.monotonic() < end and page.text("pn-dirty"):
        time.sleep(0.2)
    assert page.d.execute_script(ask) is False


def test_a_hostile_world_file_s_text_is_shown_as_text_never_run(page, address, tmp_path):
    """A world file whose name and obstacle id are markup that would run a script (it set
    the save name and pressed Save, overwriting a file): loaded, then refused an edit and
    loaded refused, its text appears in the message as text, and nothing runs."""
    import json

    out = address[1]
    victim = out / "victim.json"
    victim.write_text('{"precious": true}\n')
    payload = (
        "document.title='PWNED';const D=Bokeh.documents[0];"
        "D.get_model_by_name('pn-save-name').value='victim';"
        "Bokeh.index.get_one(D.get_model_by_name('pn-save')).button_el.click()"
    )
    name = (
        "<img src=x onerror=eval(Bokeh.documents[0].get_model_by_name('pn-polygons').data.id[0])>"
    )
    hostile = dict(worlds.to_dict(U_TRAP), name=name)
    hostile["obstacles"] = [dict(hostile["obstacles"][0], id=payload)]
    path = tmp_path / "nice_world.json"
    path.write_text(json.dumps(hostile))
    status = page.text("pn-status")
    page.set_value("pn-world-file", str(path))
    page.click_model("pn-load")
    status = page.wait_ready(status)
    ids = page.d.execute_script(
        "return Bokeh.documents[0].get_model_by_name('pn-polygons').data.id"
    )
    assert list(ids) == [payload]  # loaded
    # The start dragged onto the obstacle: refused, the message quotes the world's name.
    page.d.execute_script(
        """const s = Bokeh.documents[0].get_model_by_name('pn-points');
        s.data = Object.assign({}, s.data, {x: [5.7, s.data.x[1]], y: [5.0, s.data.y[1]]});"""
    )
    page.wait_ready(status)
    end = time.monotonic() + 30
    while time.monotonic() < end and "inside the obstacle" not in page.text("pn-message"):
        time.sleep(0.2)
    message = page.text("pn-message")
    assert message.startswith(f"not applied: {name}: obstacle") and "inside the obstacle" in message
    images, shown = page.d.execute_script(
        """const root = Bokeh.index.get_one(
            Bokeh.documents[0].get_model_by_name('pn-message')).el.shadowRoot;
        return [root.querySelectorAll('img').length, root.textContent];"""
    )
    assert images == 0 and message in shown  # the markup is text on the page
    # A refused file's own text (an unknown key that is markup) is not even quoted.
    bad = tmp_path / "bad.json"
    bad.write_text('{"name": "x", "<img src=x onerror=document.title=4242>": 1}')
    page.set_value("pn-world-file", str(bad))
    page.click_model("pn-load")  # (unsaved edits: the first press asks)
    end = time.monotonic() + 30
    while time.monotonic() < end and not page.text("pn-message").startswith("unsaved edits"):
        time.sleep(0.2)
    page.click_model("pn-load")
    end = time.monotonic() + 30
    while time.monotonic() < end and not page.text("pn-message").startswith("not loaded"):
        time.sleep(0.2)
    assert page.text("pn-message") == f"not loaded: {bad}: unknown key(s) '…' (allowed: " + (
        "bounds, description, expect, goal, name, obstacles, robot_radius, start, workspace)"
    )
    time.sleep(3)  # (what a script would have done by now)
    assert page.d.title == "potnav explore" and victim.read_text() == '{"precious": true}\n'
    page.shot("hostile_text")


def test_no_page_of_another_origin_can_frame_the_explorer(page, address):
    """The explorer in a frame of another page (here a data: URL's, an origin of its own)
    is not shown: the browser refuses it (frame-ancestors 'none'), so no invisible frame
    can press its buttons."""
    url = address[0]
    page.d.get(f"data:text/html,<iframe id=f src='{url}' width=900 height=600></iframe>")
    frame = page.d.find_element("id", "f")
    page.d.switch_to.frame(frame)
    try:
        end = time.monotonic() + 10
        while time.monotonic() < end:
            assert page.d.execute_script("return typeof Bokeh") == "undefined"
            time.sleep(0.5)
    finally:
        page.d.switch_to.default_content()
