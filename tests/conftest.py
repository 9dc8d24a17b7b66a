"""Shared fixtures and references for the tests."""

from __future__ import annotations

import asyncio
import contextlib
import threading

import numpy as np
import pytest
import shapely

from potnav import worlds

RANDOM_KINDS = ("box", "rotated", "circle", "polygon", "l_shape")


def reference_distances(world: worlds.World, q: np.ndarray):
    """Exact signed distances by shapely, float64: polygons [P, N], circles [C, N], wall [N]
    (polygons and circles in world order, as ``fields.compile_world`` lays them out)."""
    q = np.asarray(q, float)
    # (GEOS may leave a floating-point flag of its own set, which NumPy then reports as a
    # RuntimeWarning of this call: seen once, on finite points; nothing here divides)
    with np.errstate(divide="ignore", invalid="ignore"):
        pts = shapely.points(q)
    polys, circles = [], []
    for o in world.obstacles:
        if o.is_circle:
            c = np.asarray(o.shape.center)
            circles.append(np.hypot(q[:, 0] - c[0], q[:, 1] - c[1]) - o.shape.radius)
        else:
            d = shapely.distance(o.shape.boundary, pts)
            inside = shapely.contains_xy(o.shape, q[:, 0], q[:, 1])
            polys.append(np.where(inside, -d, d))
    if world.workspace is not None:  # a disk workspace: its circle is the wall
        (cx, cy), r0 = world.workspace.center, world.workspace.radius
        wall = r0 - np.hypot(q[:, 0] - cx, q[:, 1] - cy)
    else:
        box = shapely.box(*world.bounds)
        wall = shapely.distance(box.boundary, pts)
        wall = np.where(shapely.contains_xy(box, q[:, 0], q[:, 1]), wall, -wall)
    return np.array(polys).reshape(-1, len(q)), np.array(circles).reshape(-1, len(q)), wall


@pytest.fixture(scope="session")
def random_worlds():
    """100 seeded random worlds of every obstacle kind (0 to 12 obstacles each)."""
    rng = np.random.default_rng(12345)
    return [
        worlds.random_world(int(s), int(rng.integers(0, 13)), kinds=RANDOM_KINDS, gap=0.15)
        for s in rng.integers(0, 2**31 - 1, size=100)
    ]


# -- potnav explore ----------------------------------------------------------------------
def pump(doc):
    """Runs what a server would for a Bokeh document that no server runs: the explorer's
    worker queue, then the document's callbacks (debounce timers and next-tick callbacks),
    until nothing is left."""
    from potnav.explore import app

    for _ in range(50):
        app.WORKER.submit(lambda: None).result()
        pending = doc.session_callbacks
        if not pending:
            return
        for cb in pending:
            doc.callbacks.remove_session_callback(cb)
            cb.callback()
    raise AssertionError("the page kept asking for work")


def explore_page(world, out_dir):
    """A page of the explorer on a Bokeh document that no server runs, its first redraw
    done (:func:`pump`)."""
    from bokeh.document import Document

    from potnav.explore import app

    doc = Document()
    page = app.Page(doc, world, out_dir)
    pump(doc)
    return page


@contextlib.contextmanager
def explore_server(world, out_dir):
    """potnav explore's server for ``world`` on its own IO loop in a thread, with a token of
    its own: yields ``(the page's address, the server)``."""
    from potnav.explore import server

    ready, box = threading.Event(), {}
    token = server.new_token()

    def run():
        asyncio.set_event_loop(asyncio.new_event_loop())
        box["server"] = server.make_server(world, out_dir, token=token)
        ready.set()
        box["server"].io_loop.start()

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    assert ready.wait(60)
    s = box["server"]
    try:
        yield server.address(s, token), s
    finally:
        s.io_loop.add_callback(s.io_loop.stop)
        thread.join(10)
