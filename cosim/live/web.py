"""The live page's request handlers: the page, its static files, the API and the WebSocket.

Every handler checks the request first (:meth:`cosim.live.server.LiveServer.check_request`:
the token, the ``Host`` header); the WebSocket also checks its ``Origin``. Each page has one
sender (:class:`PageSocket`), which writes the next message only when the previous one has
gone out: what a slow page cannot take is skipped, not queued.
"""

from __future__ import annotations

import collections
import json
import re
import socket
from pathlib import Path
from typing import Any

import tornado.locks
import tornado.web
import tornado.websocket
from tornado.ioloop import IOLoop

from cosim.live.changes import RequestError, parse_message, token_matches

__all__ = ["PageBase", "IndexPage", "StaticFile", "Api", "PageSocket", "STATIC_DIR", "CSP",
           "SEND_BUFFER"]

STATIC_DIR = Path(__file__).resolve().parent / "static"
SEND_BUFFER = 64 * 1024  # bytes the kernel may hold for one page
CSP = ("default-src 'none'; script-src 'self'; style-src 'self' 'unsafe-inline'; "
       "img-src 'self' data:; connect-src 'self'; font-src 'self' data:; "
       "frame-ancestors 'none'; base-uri 'none'; form-action 'none'")


class PageBase(tornado.web.RequestHandler):
    server: Any  # cosim.live.server.LiveServer

    def initialize(self, server) -> None:
        self.server = server

    def set_default_headers(self) -> None:
        self.set_header("Content-Security-Policy", CSP)
        self.set_header("X-Content-Type-Options", "nosniff")
        self.set_header("X-Frame-Options", "DENY")
        self.set_header("Referrer-Policy", "no-referrer")
        self.set_header("Cache-Control", "no-store")

    def write_error(self, status_code: int, **kwargs) -> None:
        self.set_header("Content-Type", "application/json")
        self.finish(json.dumps({"error": self._reason}))

    def prepare(self) -> None:
        self.server.check_request(self, cookie_ok=True)


class IndexPage(PageBase):
    def get(self) -> None:
        self.set_cookie(self.server.cookie, self.server.token, httponly=True,
                        samesite="Strict", path="/")
        self.set_header("Content-Type", "text/html; charset=utf-8")
        self.write((STATIC_DIR / "index.html").read_bytes())


class StaticFile(PageBase):
    def get(self, name: str) -> None:
        if not re.fullmatch(r"[A-Za-z0-9_][A-Za-z0-9_.-]*", name) or ".." in name:
            raise tornado.web.HTTPError(403, reason="not a file of the page")
        path = self.server.files.get(name)
        if path is None:
            raise tornado.web.HTTPError(404, reason="no such file")
        kind = {".js": "text/javascript", ".css": "text/css", ".html": "text/html",
                ".svg": "image/svg+xml", ".png": "image/png"}.get(path.suffix,
                                                                   "application/octet-stream")
        self.set_header("Content-Type", kind + ("; charset=utf-8" if kind.startswith("text")
                                                else ""))
        self.set_header("Cache-Control", "private, max-age=3600")
        self.write(path.read_bytes())


class Api(PageBase):
    def get(self, what: str) -> None:
        self.set_header("Content-Type", "application/json")
        if what == "meta":
            self.write(json.dumps(self.server.meta()))
        elif what == "state":
            self.write(json.dumps(self.server.state()))
        else:
            raise tornado.web.HTTPError(404, reason="no such resource")

    def post(self, what: str) -> None:
        self.set_header("Content-Type", "application/json")
        if what != "change":
            raise tornado.web.HTTPError(404, reason="no such resource")
        given = self.request.headers.get("X-Cosim-Token", "")
        if not token_matches(given, self.server.token):
            raise tornado.web.HTTPError(403, reason="a write needs the X-Cosim-Token header")
        body = self.request.body
        try:
            msg = parse_message(body, self.server.token)
            reply = self.server.handle(msg)
        except (RequestError, PermissionError, RuntimeError) as exc:
            self.set_status(400)
            self.write(json.dumps(self.server.error_of(exc)))
            return
        self.write(json.dumps(reply))


class PageSocket(tornado.websocket.WebSocketHandler):
    server: Any  # cosim.live.server.LiveServer

    def initialize(self, server) -> None:
        self.server = server
        self.columns: list[str] = []
        self.window_s = 10.0
        self.cursor = 0
        self.reset = True
        self.outbox: collections.deque = collections.deque(maxlen=200)
        self.pending: dict[str, dict] = {}  # newest state / bode / meta only
        self.wake = tornado.locks.Event()
        self.closed = False
        self.busy = False  # a message is still being written: the page is behind
        self.skipped = 0  # wake-ups that found the page behind

    def prepare(self) -> None:
        self.server.check_request(self, cookie_ok=True)

    def check_origin(self, origin: str) -> bool:
        return self.server.origin_ok(origin, self.request.headers.get("Host", ""))

    def open(self) -> None:
        try:  # little kernel buffering: a page that falls behind is skipped, not queued for
            sock = self.ws_connection.stream.socket
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, SEND_BUFFER)
        except (AttributeError, OSError):
            pass
        self.server.clients.add(self)
        self.pending["meta"] = {"type": "meta", **self.server.meta()}
        self.pending["state"] = {"type": "state", **self.server.state()}
        if self.server.bode is not None:
            self.pending["bode"] = self.server.bode
        IOLoop.current().spawn_callback(self._sender)
        self.wake.set()

    def on_message(self, message) -> None:
        try:
            msg = parse_message(message, self.server.token)
            reply = self.server.handle(msg, self)
        except (RequestError, PermissionError, RuntimeError) as exc:
            reply = self.server.error_of(exc)
        if reply is not None:
            self.outbox.append(reply)
            self.wake.set()

    def on_close(self) -> None:
        self.closed = True
        self.server.clients.discard(self)
        self.wake.set()

    async def _sender(self) -> None:
        while not self.closed:
            await self.wake.wait()
            self.wake.clear()

            msgs = list(self.outbox)
            self.outbox.clear()
            msgs += [self.pending.pop(k) for k in ("meta", "state", "bode") if k in self.pending]
            data = self.server.data_for(self)
            if data is not None:
                msgs.append(data)
            self.busy = True
            try:
                for m in msgs:
                    await self.write_message(json.dumps(m))  # waits while the page is slow
            except tornado.websocket.WebSocketClosedError:
                return
            finally:
                self.busy = False
