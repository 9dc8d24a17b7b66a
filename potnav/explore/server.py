"""Serving ``potnav explore``: a Bokeh server on 127.0.0.1 only, for the one user who
started it.

127.0.0.1 is shared by every account and process of the machine, and any page the browser
opens may try to reach it, so the server lets in only who holds the secret of this run:

* the page needs the token of the address ``potnav explore`` prints (``?token=...``, a
  new one per run, as Jupyter's), else it answers 403 (compared in constant time);
* the page's websocket needs the signed session token that only the page carries (Bokeh's
  signed sessions, with this run's secret key), and an Origin of the server's own address
  (or none, as a script has);
* no page of another origin may frame it (``X-Frame-Options: DENY`` and
  ``Content-Security-Policy: frame-ancestors 'none'``), and no address leaves with the
  token in a Referer (``Referrer-Policy: no-referrer``);
* the browser is opened on a file that only the user can read and that redirects to the
  address (as Jupyter does), so the token is never on a command line, which every account
  can read (``/proc/PID/cmdline``).
"""

from __future__ import annotations

import hmac
import html
import os
import secrets
import shutil
import socket
import tempfile
import webbrowser
from pathlib import Path

from potnav import worlds
from potnav.explore import session
from potnav.worlds.checks import ParameterError, integer

__all__ = [
    "serve",
    "make_server",
    "address",
    "new_token",
    "redirect_page",
    "free_port",
    "HOST",
    "HEADERS",
]

#: The only address the server listens on: the page is for this machine's browser.
HOST = "127.0.0.1"
#: Sent with every answer: never framed, never a Referer with the token, no guessed types.
HEADERS = {
    "X-Frame-Options": "DENY",
    "Content-Security-Policy": "frame-ancestors 'none'",
    "Referrer-Policy": "no-referrer",
    "X-Content-Type-Options": "nosniff",
}


def free_port() -> int:
    """A port of :data:`HOST` that is free now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((HOST, 0))
        return s.getsockname()[1]


def new_token() -> str:
    """A secret for one run of the server (256 bits, URL-safe)."""
    return secrets.token_urlsafe(32)


def address(server, token: str) -> str:
    """The page's address: what ``potnav explore`` prints and opens."""
    return f"http://{HOST}:{server.port}/?token={token}"


def redirect_page(url: str, folder) -> Path:
    """A page in ``folder`` (made readable by the user alone) that sends the browser on to
    ``url``: what the browser is opened on, so that the token stays off command lines."""
    folder = Path(folder)
    os.chmod(folder, 0o700)
    path = folder / "explore.html"
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    target = html.escape(url, quote=True)
    with os.fdopen(fd, "w") as f:
        f.write(
            f'<!doctype html><meta charset="utf-8"><meta http-equiv="refresh" content="0;url={target}">'
            f'<title>potnav explore</title><a href="{target}">potnav explore</a>\n'
        )
    return path


def _headers_transform():
    from tornado.web import OutputTransform

    class Headers(OutputTransform):
        """Adds :data:`HEADERS` to every answer of the server (pages, files, errors)."""

        def transform_first_chunk(self, status_code, headers, chunk, finishing):
            for k, v in HEADERS.items():
                headers[k] = v
            return status_code, headers, chunk

    return Headers


def _token_auth(token: str):
    """Bokeh's authorization hooks: a request for the page (or any of Bokeh's session
    endpoints) is let in when its ``token`` argument is this run's; the websocket is left to
    Bokeh's check of the signed session token the page carries."""
    from bokeh.server.auth_provider import AuthProvider
    from bokeh.server.views.ws import WSHandler
    from tornado.web import HTTPError

    expected = token.encode()

    class TokenAuth(AuthProvider):
        @property
        def get_user(self):
            def user(handler):
                if isinstance(handler, WSHandler):
                    return "explorer"
                given = handler.get_argument("token", "")
                return "explorer" if hmac.compare_digest(given.encode(), expected) else None

            return user

        @property
        def get_login_url(self):
            def refuse(handler):
                raise HTTPError(
                    403,
                    reason="potnav explore: open the address it printed (with its token)",
                )

            return refuse

    return TokenAuth()


def make_server(
    world: worlds.World, out_dir, port: int = 0, settings=session.Settings(), *, token: str
):
    """A started (not yet running) Bokeh server of the explorer on ``HOST:port`` (0: a
    free port) that lets in the holder of ``token`` (see the module docstring); its page is
    at :func:`address`."""
    from bokeh.application import Application
    from bokeh.application.handlers.function import FunctionHandler
    from bokeh.server.server import Server

    from potnav.explore.app import make_document

    asked = integer("explore", "port", port, 0, 65535)
    if not isinstance(token, str) or len(token) < 16:
        raise ParameterError("explore: the token must be a secret of at least 16 characters")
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
                auth_provider=_token_auth(token),
                sign_sessions=True,
                secret_key=secrets.token_bytes(32),
                transforms=[_headers_transform()],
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
    """Runs the explorer until interrupted: prints its address (with this run's token) and
    opens it in the browser (unless ``browser`` is False)."""
    token = new_token()
    server = make_server(world, out_dir, port, settings, token=token)
    url = address(server, token)
    say(f"potnav explore: {world.name} at {url} (Ctrl-C stops it)")
    folder = tempfile.mkdtemp(prefix="potnav-explore-")
    try:
        if browser:
            page = redirect_page(url, folder)
            server.io_loop.add_callback(webbrowser.open, page.as_uri())
        server.io_loop.start()
    finally:
        server.stop()
        shutil.rmtree(folder, ignore_errors=True)
