"""Serving ``potnav explore``: a Bokeh server on 127.0.0.1 only."""

from __future__ import annotations

import socket
import webbrowser

from potnav import worlds
from potnav.explore import session
from potnav.worlds.checks import ParameterError, integer

__all__ = ["serve", "free_port", "HOST"]

#: The only address the server listens on: the page is for this machine's browser.
HOST = "127.0.0.1"


def free_port() -> int:
    """A port of :data:`HOST` that is free now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((HOST, 0))
        return s.getsockname()[1]


def make_server(world: worlds.World, out_dir, port: int = 0, settings=session.Settings()):
    """A started (not yet running) Bokeh server of the explorer on ``HOST:port`` (0: a
    free port); its address is ``f"http://{HOST}:{server.port}/"``."""
    from bokeh.application import Application
    from bokeh.application.handlers.function import FunctionHandler
    from bokeh.server.server import Server

    from potnav.explore.app import make_document

    asked = integer("explore", "port", port, 0, 65535)
    app = Application(FunctionHandler(make_document(world, out_dir, settings)))
    for attempt in range(1 if asked else 5):  # a free port may be taken before we bind it
        port = asked or free_port()
        try:
            server = Server(
                {"/": app},
                address=HOST,
                port=port,
                allow_websocket_origin=[f"{HOST}:{port}", f"localhost:{port}"],
                check_unused_sessions_milliseconds=5000,
                unused_session_lifetime_milliseconds=10000,
            )
            break
        except OSError as e:
            if asked or attempt == 4:
                raise ParameterError(
                    f"explore: cannot listen on {HOST}:{port}: {e.strerror}"
                ) from None
    server.start()
    return server


def serve(
    world, out_dir, port: int = 0, browser: bool = True, settings=session.Settings(), say=print
) -> None:
    """Runs the explorer until interrupted: prints its address and opens it in the
    browser (unless ``browser`` is False)."""
    server = make_server(world, out_dir, port, settings)
    url = f"http://{HOST}:{server.port}/"
    say(f"potnav explore: {world.name} at {url} (Ctrl-C stops it)")
    if browser:
        server.io_loop.add_callback(webbrowser.open, url)
    try:
        server.io_loop.start()
    finally:
        server.stop()
