"""How long ``potnav explore`` takes to redraw after a drag or a slider change, on
``cluttered`` at the default settings (the issue's mark: 300 ms after the first compile),
beside the CLI's own answer to the same question (``pipeline.field`` with one descent: a
matplotlib figure of the field, which is what a user had before).

    .venv/bin/python benchmarks/explore.py [--repeat N] [--no-browser]

Rows: the first redraw (it compiles, or loads from the cache), then the median and the worst
of ``--repeat`` redraws of each kind of change, measured twice: in the server's handler
(``session.Explorer.update``: the world checked, the field built, the heat map, arrows,
bands and descents computed) and, with Debian's headless Chromium (skipped without it),
from the change in the browser's document to the page's status saying it is drawn (the
round trip: debounce, websocket, compute, the new data drawn).
"""

from __future__ import annotations

import argparse
import asyncio
import shutil
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np

from potnav import fields, pipeline, worlds
from potnav.cache import enable_cache
from potnav.explore import session


def _changes(world, n):
    """n edits of each kind: the start dragged, an obstacle dragged, rho0 moved, and 64
    random starts with rho0 moved."""
    e = session.edit_of(world)
    rng = np.random.default_rng(0)
    starts = worlds.sample_free(world, n, rng, margin=0.1)
    out = {"drag the start": [(e._replace(start=tuple(s)), None) for s in starts]}
    pid, xs, ys = e.polygons[3]
    out["drag an obstacle"] = [
        (
            e._replace(
                polygons=e.polygons[:3] + ((pid, tuple(np.add(xs, d)), ys),) + e.polygons[4:]
            ),
            None,
        )
        for d in np.linspace(-0.1, 0.1, n)
    ]
    out["move the rho0 slider"] = [(None, {"rho0": r}) for r in np.linspace(0.5, 1.5, n)]
    out["64 starts, move rho0"] = [
        (None, {"rho0": r, "many": 64}) for r in np.linspace(0.5, 1.5, n)
    ]
    return out


def handler_rows(world, repeat):
    ex = session.Explorer(world)
    t = time.perf_counter()
    ex.update()
    rows = [("first redraw (compiles or loads)", time.perf_counter() - t, None)]
    for name, changes in _changes(world, repeat).items():
        ex.update(*changes[0])  # its own programs, once (the 64 starts' batch)
        times = []
        for edit, settings in changes[1:]:
            t = time.perf_counter()
            _, message = ex.update(edit, settings)
            times.append(time.perf_counter() - t)
            assert not message, message
        rows.append((name, float(np.median(times)), max(times)))
        ex.update(session.edit_of(world), session.Settings())
    return rows


def browser_rows(world, repeat):
    from selenium import webdriver
    from selenium.webdriver.chrome.options import Options
    from selenium.webdriver.chrome.service import Service

    from potnav.explore import server

    box, ready = {}, threading.Event()
    token = server.new_token()

    def run():
        asyncio.set_event_loop(asyncio.new_event_loop())
        box["s"] = server.make_server(world, tempfile.mkdtemp(), token=token)
        ready.set()
        box["s"].io_loop.start()

    threading.Thread(target=run, daemon=True).start()
    ready.wait(60)
    o = Options()
    o.binary_location = shutil.which("chromium")
    for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1300,1500"):
        o.add_argument(a)
    d = webdriver.Chrome(service=Service(shutil.which("chromedriver")), options=o)
    read = "return Bokeh.documents[0].get_model_by_name('pn-status').text"

    def wait(after):
        while True:
            try:
                st = d.execute_script(read)
            except Exception:  # noqa: BLE001 - BokehJS not loaded yet
                st = None
            if st and st.startswith("ready") and st != after:
                return st
            time.sleep(0.005)

    t = time.perf_counter()
    d.get(server.address(box["s"], token))
    status = wait(None)
    rows = [("page load and first redraw", time.perf_counter() - t, None)]
    starts = worlds.sample_free(world, repeat, np.random.default_rng(1), margin=0.1)
    scripts = {
        "drag the start": [
            (
                "const s = Bokeh.documents[0].get_model_by_name('pn-points');"
                f"s.data = {{...s.data, x: [{x}, s.data.x[1]], y: [{y}, s.data.y[1]]}};"
            )
            for x, y in starts
        ],
        "move the rho0 slider": [
            f"Bokeh.documents[0].get_model_by_name('pn-rho0').value = {r};"
            for r in np.linspace(0.5, 1.5, repeat)
        ],
    }
    for name, steps in scripts.items():
        times = []
        for js in steps:
            t = time.perf_counter()
            d.execute_script(js)
            status = wait(status)
            times.append(time.perf_counter() - t)
        rows.append((name + " (round trip)", float(np.median(times[1:])), max(times[1:])))
    d.quit()
    box["s"].io_loop.add_callback(box["s"].io_loop.stop)
    return rows


def baseline_rows(world, repeat):
    pipeline.field(world, paths=1)
    times = []
    for r in np.linspace(0.5, 1.5, repeat):
        t = time.perf_counter()
        pipeline.field(world, paths=1, params=fields.FieldParams(rho0=float(r)))
        times.append(time.perf_counter() - t)
    return [("CLI: pipeline.field, 1 descent (baseline)", float(np.median(times)), max(times))]


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--repeat", type=int, default=15)
    p.add_argument("--no-browser", action="store_true")
    args = p.parse_args(argv)
    enable_cache()
    world = worlds.load("cluttered")
    rows = handler_rows(world, args.repeat)
    if not args.no_browser and shutil.which("chromium") and shutil.which("chromedriver"):
        rows += browser_rows(world, args.repeat)
    else:
        rows.append(("browser round trip", float("nan"), None))
    rows += baseline_rows(world, args.repeat)
    print(f"potnav explore on cluttered (default settings), {args.repeat} changes of each kind")
    print(f"{'redraw after':46s} {'median [ms]':>12s} {'worst [ms]':>11s} {'<= 300 ms':>10s}")
    for name, med, worst in rows:
        ok = "" if worst is None or name.startswith("CLI") else ("yes" if worst <= 0.3 else "NO")
        w = "" if worst is None else f"{1000 * worst:11.0f}"
        print(f"{name:46s} {1000 * med:12.0f} {w:>11s} {ok:>10s}")


if __name__ == "__main__":
    main()
