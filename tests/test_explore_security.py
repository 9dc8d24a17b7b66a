"""potnav explore against a careless or hostile user, page or local process: every
reproducer of the fourth red-team round as the user gives it (a world file, a model change
the page sends, a request to the server, Ctrl-C), without a browser (the browser's own
cases are in test_explore_browser.py)."""

import errno
import json
import math
import os
import re
import signal
import subprocess
import sys
import urllib.error
import urllib.request

import pytest

from potnav import cli, worlds
from potnav.explore import server, session
from tests.conftest import explore_page, explore_server, pump

U_TRAP = worlds.load("u_trap")


@pytest.fixture()
def page(tmp_path):
    return explore_page(U_TRAP, tmp_path / "out")


@pytest.fixture(scope="module")
def running(tmp_path_factory):
    """A running server: ``(the page's address with its token, the port)``."""
    with explore_server(U_TRAP, tmp_path_factory.mktemp("explore_security")) as (url, s):
        yield url, s.port


def _disc_world(path, n):
    """A world file of one polygon of ``n`` vertices round a circle (radius 2 m)."""
    ring = [
        (5 + 2 * math.cos(2 * math.pi * k / n), 5 + 2 * math.sin(2 * math.pi * k / n))
        for k in range(n)
    ]
    world = worlds.to_dict(U_TRAP.replace(name="big", start=(1, 1), goal=(9, 9)))
    path.write_text(json.dumps(dict(world, obstacles=[{"id": "disc", "polygon": ring}])))
    return path


def _get(url, headers=None):
    try:
        r = urllib.request.urlopen(urllib.request.Request(url, headers=headers or {}), timeout=60)
        return r.status, r.headers, r.read().decode()
    except urllib.error.HTTPError as e:
        return e.code, e.headers, ""


# -- who may drive the page --------------------------------------------------------------
def test_only_the_holder_of_the_run_s_token_gets_the_page(running):
    url, port = running
    base = f"http://{server.HOST}:{port}/"
    status, headers, text = _get(url)
    assert status == 200 and "Bokeh" in text
    for wrong in (base, base + "?token=", base + "?token=" + "x" * 43, url[:-1]):
        assert _get(wrong)[0] == 403
    # Bokeh's other ways to a session: the autoload script and the app's metadata.
    for path in ("autoload.js?bokeh-autoload-element=x", "metadata"):
        assert _get(base + path)[0] == 403
    # The Host header of a rebinding name changes nothing without the token.
    assert _get(base, {"Host": f"evil.example:{port}"})[0] == 403
    # No other origin may frame any of its answers (the page, Bokeh's files, a refusal).
    for u in (url, base, base + "static/js/bokeh.min.js"):
        h = _get(u)[1]
        assert h["X-Frame-Options"] == "DENY"
        assert h["Content-Security-Policy"] == "frame-ancestors 'none'"
        assert h["Referrer-Policy"] == "no-referrer"


def test_a_websocket_needs_the_signed_token_only_the_page_carries(running):
    """A local process without the page (no Origin header, as a script sends) cannot open
    a session: a token it makes itself is not signed with this run's key; with the page's
    token it can (the page's own websocket), from no Origin or the page's own only."""
    import websocket  # (selenium's dependency)
    from bokeh.util.token import generate_jwt_token, generate_session_id

    url, port = running
    ws = f"ws://{server.HOST}:{port}/ws"

    def connect(token, origin=None):
        try:
            c = websocket.create_connection(
                ws,
                timeout=60,
                subprotocols=["bokeh", token],
                suppress_origin=origin is None,
                **({"origin": origin} if origin else {}),
            )
        except websocket.WebSocketBadStatusException as e:
            return f"refused {e.status_code}"
        try:
            first = c.recv()  # the server's ACK, or nothing: it closed the connection
        except websocket.WebSocketConnectionClosedException:
            first = ""
        finally:
            c.close()
        return "connected " + json.loads(first)["msgtype"] if first else "closed"

    forged = generate_jwt_token(generate_session_id())  # unsigned, as a script would make it
    assert connect(forged) == "closed"
    page_token = re.search(r'"token":"([^"]+)"', _get(url)[2]).group(1)
    assert connect(page_token) == "connected ACK"
    page_token = re.search(r'"token":"([^"]+)"', _get(url)[2]).group(1)
    assert connect(page_token, "http://evil.example") == "refused 403"


def test_a_load_refusal_quotes_nothing_of_the_file(tmp_path):
    secret = tmp_path / "private.map"
    secret.write_text("token=ghp_0123456789abcdefSECRET\n")
    with pytest.raises(worlds.WorldError) as info:
        session.load_source(str(secret))
    assert str(info.value) == f"{secret}: line 1: expected 'type octile', got '…'"
    bad = tmp_path / "bad.json"
    bad.write_text('{"name": "x", "<img src=x onerror=1>": 1}')
    with pytest.raises(worlds.WorldError, match=r"unknown key\(s\) '…' \(allowed: bounds,"):
        session.load_source(str(bad))
    with pytest.raises(worlds.WorldError) as info:  # (what the user typed is named)
        worlds.resolve(str(bad))
    assert "<img" in str(info.value)


# -- what the page shows -----------------------------------------------------------------
def test_user_text_is_shown_as_text_on_the_page(page):
    """A world's name and ids reach the page only through Divs that show text, or escaped
    (the Divs that are markup)."""
    name = "<img src=x onerror=alert(1)>"
    hostile = U_TRAP.replace(name=name)
    page.explorer.load(hostile)
    page._draw_world(hostile)
    page.request(now=True)
    pump(page.doc)
    page.points.data = dict(page.points.data, x=[5.7, 8.5], y=[5.0, 5.0])
    pump(page.doc)
    assert page.message.text.startswith(f"not applied: {name}: obstacle 'u': start (5.7, 5)")
    for div in (page.message, page.status, page.dirty):
        assert div.render_as_text


# -- saving ------------------------------------------------------------------------------
def test_save_writes_only_a_regular_file_in_the_out_folder(tmp_path):
    out, elsewhere = tmp_path / "out", tmp_path / "elsewhere"
    out.mkdir()
    elsewhere.mkdir()
    (elsewhere / "notes.txt").write_text("someone else's notes\n")
    os.symlink(elsewhere / "notes.txt", out / "linked.json")
    os.symlink(elsewhere / "created.txt", out / "dangling.json")
    (out / "folder.json").mkdir()
    for name, what in (
        ("linked", "is a symbolic link"),
        ("dangling", "is a symbolic link"),
        ("folder", "is not a regular file"),
    ):
        for overwrite in (False, True):
            with pytest.raises(worlds.ParameterError, match=f"{name}.json {what}: not replaced"):
                session.save_world(U_TRAP, name, out, overwrite=overwrite)
    assert sorted(p.name for p in elsewhere.iterdir()) == ["notes.txt"]
    assert (elsewhere / "notes.txt").read_text() == "someone else's notes\n"
    assert os.path.islink(out / "linked.json") and os.path.islink(out / "dangling.json")
    assert sorted(p.name for p in out.iterdir()) == ["dangling.json", "folder.json", "linked.json"]


def test_a_failed_save_leaves_the_file_that_was_there(tmp_path, monkeypatch):
    """A full disk mid-write (the first bytes written, then ENOSPC) leaves the old world
    file whole, and nothing else in the folder."""
    path = session.save_world(U_TRAP, "precious", tmp_path)
    before = path.read_bytes()

    def full(world, target):
        with open(target, "w") as f:
            f.write('{"name": "clut')
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(session.worlds, "save", full)
    with pytest.raises(OSError, match="No space left on device"):
        session.save_world(worlds.load("cluttered"), "precious", tmp_path, overwrite=True)
    assert path.read_bytes() == before and worlds.load(path) == U_TRAP.replace(name="precious")
    assert [p.name for p in tmp_path.iterdir()] == ["precious.json"]


def test_the_overwrite_guard_is_armed_for_one_path(page):
    out = page.out_dir
    out.mkdir(parents=True, exist_ok=True)
    for n in "ab":
        (out / f"{n}.json").write_text(f'{{"precious": "{n}"}}\n')
    page.save_name.value = "a"
    page._save()
    assert page.message.text.endswith("a.json exists: press Save again to overwrite it")
    page.save_name.value = "b"  # another file: its own question, not the first's answer
    page._save()
    assert page.message.text.endswith("b.json exists: press Save again to overwrite it")
    assert (out / "b.json").read_text() == '{"precious": "b"}\n'
    page._save()
    assert worlds.load(out / "b.json").name == "b"
    assert (out / "a.json").read_text() == '{"precious": "a"}\n'


# -- edits the page cannot read, and the size of the work --------------------------------
@pytest.mark.filterwarnings("ignore:ColumnDataSource's columns must be of the same length")
@pytest.mark.parametrize(
    "source, patch, problem",
    [
        ("points", {"role": [1, "goal"]}, "the points' roles must be text, got [1, 'goal']"),
        ("points", {"role": [None, "goal"]}, "the points' roles must be text"),
        ("points", {"x": [1.5], "y": [5.0, 5.0]}, "the points' columns differ in length (x 1,"),
        ("polygons", {"xs": [5], "ys": [[3, 3, 4]], "id": ["u"]}, "a polygon's x must be a list"),
        ("circles", {"x": [1.0], "y": [1.0], "r": [0.2], "id": [7]}, "an obstacle id must be text"),
        ("boxes", {"x": ["a"], "y": [1], "width": [1], "height": [1]}, "a box must be numbers"),
        ("boxes", {"x": [1.0], "y": [1.0], "width": [1.0]}, "the boxes' columns differ in length"),
    ],
)
def test_a_malformed_edit_is_refused_and_the_last_valid_world_drawn(page, source, patch, problem):
    src = getattr(page, source)
    src.data = dict(src.data, **patch)
    pump(page.doc)
    assert page.message.text == (
        f"not applied: u_trap: {problem}" + page.message.text.split(problem, 1)[1]
    )
    assert page.message.text.endswith("; the last valid world is drawn again")
    assert page.edit() == session.edit_of(U_TRAP) and page.explorer.world == U_TRAP
    assert page.status.text.startswith("ready")


def test_an_integer_box_given_infinity_is_refused_by_name(page):
    with pytest.raises(worlds.ParameterError, match=r"^Settings.seed must be an integer, got"):
        session.Settings.from_dict({"seed": "inf"})
    for name in ("seed", "max_steps", "many", "escapes"):
        page.w[name].value = math.inf
        pump(page.doc)
        assert page.message.text == f"not applied: Settings.{name} must be an integer, got inf"
        assert page.status.text.startswith("ready")
        page.w[name].value = session.Settings().__getattribute__(name)
        pump(page.doc)


def test_new_ids_cost_one_look_each():
    """n obstacles drawn without ids get ids in O(n) look-ups (a count, not a clock)."""

    class Counting(set):
        looks = 0

        def __contains__(self, x):
            Counting.looks += 1
            return super().__contains__(x)

    fresh = session.FreshIds(Counting({"circle2", "polygon1"}))
    ids = [fresh("circle") for _ in range(1000)]
    assert ids[:3] == ["circle1", "circle3", "circle4"] and len(set(ids)) == 1000
    assert Counting.looks == 1001  # (one more for the id that was taken)
    e = session.edit_of(U_TRAP)
    circles = tuple(
        ("", 0.2 + (i % 140) * 0.07, 0.2 + 0.01 * (i // 140), 0.001) for i in range(1500)
    )
    w = session.edited_world(U_TRAP, e._replace(circles=circles))
    assert [o.id for o in w.obstacles[1:]] == [f"circle{i}" for i in range(1, 1501)]


def test_worlds_larger_than_the_page_computes_are_refused_before_any_work(page, tmp_path):
    e = session.edit_of(U_TRAP)
    many = tuple(("", 0.2 + (i % 140) * 0.07, 0.2, 0.001) for i in range(20_000))
    with pytest.raises(worlds.WorldError, match="20,001 obstacles with 20,008 vertices, more"):
        session.edited_world(U_TRAP, e._replace(circles=many))
    big = _disc_world(tmp_path / "poly.json", 300_000)
    with pytest.raises(worlds.WorldError, match="1 obstacles with 300,000 vertices, more than"):
        session.load_source(str(big))
    # On the page: the edit sent as a model change, and the file loaded.
    page.circles.data = dict(
        x=[c[1] for c in many], y=[c[2] for c in many], r=[c[3] for c in many], id=[""] * len(many)
    )
    pump(page.doc)
    assert "20,001 obstacles" in page.message.text and page.explorer.world == U_TRAP
    page._revert()
    pump(page.doc)
    page.world_file.value = str(big)
    page._load()
    pump(page.doc)
    assert page.message.text.startswith(f"not loaded: {big}: 1 obstacles with 300,000 vertices")
    # The work of a redraw is bounded too: grid nodes and steps.
    settings = session.Settings(kind="wavefront", grid_resolution=0.01)
    with pytest.raises(worlds.ParameterError, match="1,002,001 grid nodes on this world, more"):
        session.field_view(U_TRAP, settings)
    with pytest.raises(worlds.ParameterError, match="max_steps"):
        session.Settings(max_steps=session.MAX_STEPS + 1)


def test_the_browser_is_opened_on_a_private_page_not_on_the_token(tmp_path):
    """The browser's command line (which every account can read) names a file only the
    user can read, which sends the browser on to the address with the token."""
    url = "http://127.0.0.1:5006/?token=" + server.new_token()
    page = server.redirect_page(url, tmp_path)
    assert page.stat().st_mode & 0o777 == 0o600 and tmp_path.stat().st_mode & 0o777 == 0o700
    assert f'content="0;url={url}"' in page.read_text() and "token" not in page.as_uri()


# -- stopping ----------------------------------------------------------------------------
def test_ctrl_c_exits_130(monkeypatch, capsys):
    def serve(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(server, "serve", serve)
    assert cli.main(["explore", "u_trap", "--no-browser"]) == cli.EXIT_INTERRUPTED
    assert capsys.readouterr().err.strip() == "potnav explore: stopped"


def test_ctrl_c_during_a_redraw_does_not_wait_for_it(tmp_path):
    """Ctrl-C while the worker computes a long first redraw (the wavefront of a polygon of
    10^4 vertices: tens of seconds): the process ends with 130 at once, saying the redraw
    was dropped, with no traceback (it used to wait for the redraw to end)."""
    big = _disc_world(tmp_path / "big.json", 10_000)
    p = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "potnav.cli",
            "explore",
            str(big),
            "--field",
            "wavefront",
            "--port",
            "0",
            "--no-browser",
            "--quiet",  # (the address still comes, on stderr: the only way to the page)
            "--out-dir",
            str(tmp_path / "out"),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        line = p.stderr.readline()
        url = re.search(r"(http://127\.0\.0\.1:\d+/\?token=\S+)", line).group(1)
        assert _get(url)[0] == 200  # the page: its first redraw starts on the worker
        p.send_signal(signal.SIGINT)
        try:  # a second Ctrl-C, as an impatient user gives it
            p.send_signal(signal.SIGINT)
        except ProcessLookupError:
            pass
        out, err = p.communicate(timeout=600)
    finally:
        p.kill()
    assert p.returncode == 130 and "Traceback" not in err
    assert err.strip().splitlines()[-1] == (
        "potnav explore: stopped (the redraw being computed is dropped)"
    )
