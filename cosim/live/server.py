"""The live page's web server: tornado, HTTP and one WebSocket per page, in one event loop.

Security (docs/live.md): every request needs the run's token (query ``token``, header
``X-Cosim-Token``, or the cookie the page's own URL sets for its static files), compared in
constant time; the ``Host`` header must name the loopback interface unless the server was
started public; the WebSocket's ``Origin`` must be the page's own; static files are served only
by name from the package's ``static`` directory (and the plotting library from its package);
writes carry the token in the message or header and are checked (:mod:`cosim.live.changes`)
before they reach the loop.

The handlers are in :mod:`cosim.live.web`; this module binds, ticks at 25 Hz (new frames
from the source, the state, the Bode plot every few seconds) and builds each page's data.
"""

from __future__ import annotations

import asyncio
import importlib
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from urllib.parse import urlsplit

import numpy as np
import tornado.httpserver
import tornado.netutil
import tornado.web
from tornado.ioloop import PeriodicCallback

from cosim.live.changes import (
    MAX_MESSAGE_BYTES,
    Request,
    RequestError,
    check_change,
    token_matches,
)
from cosim.live.web import STATIC_DIR, Api, IndexPage, PageSocket, StaticFile

__all__ = ["LiveServer", "STATIC_DIR", "static_files", "TICK_S"]

TICK_S = 0.04  # 25 Hz page updates
STATE_EVERY = 5  # ticks between two state messages
BODE_S = 3.0
MAX_ROWS = 400  # rows per data message (thinned beyond)
MAX_ROWS_RESET = 2000
LOOPBACK = ("127.0.0.1", "localhost", "[::1]")


def static_files() -> dict[str, Path]:
    """The files the server may send, by name: the page's own and the plotting library."""
    files = {p.name: p for p in STATIC_DIR.iterdir() if p.is_file()}
    import plotly

    files["plotly.min.js"] = Path(plotly.__file__).parent / "package_data" / "plotly.min.js"
    return files


def _jsonable(x: np.ndarray) -> list:
    if np.isfinite(x).all():
        return x.tolist()
    return np.where(np.isfinite(x), x, None).tolist()


class LiveServer:
    """Serve one source (:mod:`cosim.live.sources`) to any number of pages.

    Parameters
    ----------
    source : cosim.live.sources.Source
    token : str
        The run's access token.
    host, port : str, int
        Bind address (port 0: a free one).
    public : bool
        Accept any ``Host`` header (a non-loopback bind).
    """

    def __init__(self, source, token: str, host: str = "127.0.0.1", port: int = 0,
                 public: bool = False):
        self.source = source
        self.token = token
        self.host = host
        self.public = public
        self.files = static_files()
        self.clients: set[PageSocket] = set()
        self.bode: dict | None = None
        self._bode_busy = False
        self._bode_at = 0.0
        self._bode_final = False
        self._ticks = 0
        self._ready_told = False  # the pages have the meta of the attached run
        self._pool = ThreadPoolExecutor(1, thread_name_prefix="bode")
        self._pool.submit(importlib.import_module, "cosim.analysis.linear")  # python-control
        args = {"server": self}
        self.app = tornado.web.Application([
            (r"/", IndexPage, args), (r"/static/(.*)", StaticFile, args),
            (r"/api/([a-z]+)", Api, args), (r"/ws", PageSocket, args)],
            websocket_ping_interval=10, websocket_ping_timeout=10,
            websocket_max_message_size=MAX_MESSAGE_BYTES)
        bind = host.strip("[]")
        self.sockets = tornado.netutil.bind_sockets(port, address=bind)
        self.port = self.sockets[0].getsockname()[1]
        self.cookie = f"cosim_live_{self.port}"
        self.hosts = {f"{h}:{self.port}" for h in LOOPBACK}
        if host not in LOOPBACK:
            self.hosts.add(f"{host}:{self.port}")

    def start(self) -> None:
        """Start serving on the current event loop (call from the loop's thread)."""
        self.http = tornado.httpserver.HTTPServer(self.app, max_body_size=MAX_MESSAGE_BYTES)
        self.http.add_sockets(self.sockets)
        self._tick = PeriodicCallback(self.tick, TICK_S * 1000)
        self._tick.start()

    def stop(self) -> None:
        self._tick.stop()
        self.http.stop()
        for c in list(self.clients):
            c.close()
        self._pool.shutdown(wait=False, cancel_futures=True)

    # -- checks -----------------------------------------------------------------------------

    def check_request(self, handler, cookie_ok: bool) -> None:
        host = handler.request.headers.get("Host", "")
        if not self.public and host not in self.hosts:
            raise tornado.web.HTTPError(403, reason="unexpected Host header")
        given = (handler.get_query_argument("token", "")
                 or handler.request.headers.get("X-Cosim-Token", "")
                 or (handler.get_cookie(self.cookie, "") if cookie_ok else ""))
        if not given:
            raise tornado.web.HTTPError(401, reason="missing token")
        if not token_matches(given, self.token):
            raise tornado.web.HTTPError(403, reason="wrong token")

    def origin_ok(self, origin: str, host: str) -> bool:
        try:
            parts = urlsplit(origin)
        except ValueError:
            return False
        if parts.scheme != "http" or parts.netloc != host:
            return False
        return self.public or host in self.hosts

    @staticmethod
    def error_of(exc: Exception) -> dict:
        path = getattr(exc, "path", "")
        text = getattr(exc, "message", None) or str(exc)
        return {"type": "error", "error": f"{path}: {text}" if path else text, "path": path}

    # -- requests ---------------------------------------------------------------------------

    def meta(self) -> dict:
        return self.source.meta()

    def state(self) -> dict:
        st = self.source.state()
        st["safety"] = self.source.safety(st)
        st["clients"] = len(self.clients)
        st["slow_clients"] = sum(c.busy for c in self.clients)
        st["skipped_updates"] = sum(c.skipped for c in self.clients)
        return st

    def handle(self, msg: dict, client: PageSocket | None = None) -> dict | None:
        src = self.source
        if src.model is None:
            raise RuntimeError("the run is still being prepared; try again in a moment")
        req: Request = check_change(msg, src.model.axes, src.model.params)
        if req.type == "ping":
            return {"type": "pong", "id": req.id}
        if req.type == "subscribe":
            if client is None:
                raise RequestError("subscribe works on the WebSocket only", "type")
            model = src.model
            bad = [c for c in req.columns if model is None or not model.valid(c)]
            if bad:
                raise RequestError(f"unknown series {bad[0]!r}", "columns")
            client.columns, client.window_s = req.columns, req.window_s
            client.reset = True
            client.wake.set()
            return None
        if not src.writable:
            raise PermissionError("this page only shows a recorded run: it cannot change it")
        if req.type in ("start", "stop"):
            src.control(req.type)
            return {"type": "ack", "id": req.id, "request": req.type}
        seq = src.submit(req.change)
        if seq is None:
            raise RuntimeError("too many changes waiting for the loop; try again")
        return {"type": "ack", "id": req.id, "request": req.type, "seq": seq,
                "change": req.change}

    def data_for(self, client: PageSocket) -> dict | None:
        hist, model = self.source.history, self.source.model
        if hist is None or model is None or not client.columns:
            return None
        last = hist.last()
        if last is None:
            return None
        t_from = float(last[0]) - client.window_s
        reset = client.reset
        rows, client.cursor = hist.since(0 if reset else client.cursor, t_from,
                                         MAX_ROWS_RESET if reset else MAX_ROWS)
        if rows.shape[0] == 0 and not reset:
            return None
        client.reset = False
        cols = {k: _jsonable(model.compute(k, rows, hist.index)) for k in client.columns}
        return {"type": "data", "reset": reset, "t": rows[:, 0].tolist(), "cols": cols}

    # -- the tick -----------------------------------------------------------------------------

    def tick(self) -> None:
        applied = self.source.poll()
        self._ticks += 1
        # the run attaches between ticks (or in poll): pages open before it get the new meta
        tell = self.source.ready and not self._ready_told
        self._ready_told = self.source.ready
        for c in list(self.clients):
            if tell:
                c.pending["meta"] = {"type": "meta", **self.meta()}
            for ev in applied:
                c.outbox.append({"type": "applied", **ev})
        if self._ticks % STATE_EVERY == 0 or applied:
            st = {"type": "state", **self.state()}
            for c in self.clients:
                c.pending["state"] = st
        now = time.monotonic()
        final = self.source.finished and not self._bode_final  # once more at the end
        has_data = self.source.history is not None and self.source.history.n > 0
        if has_data and not self._bode_busy and (now - self._bode_at > BODE_S or final):
            self._bode_at = now
            self._bode_final = self.source.finished
            self._bode_busy = True
            fut = self._pool.submit(self._compute_bode, self.source.last_values())
            asyncio.wrap_future(fut).add_done_callback(self._bode_done)
        for c in list(self.clients):
            c.skipped += c.busy
            c.wake.set()

    def _compute_bode(self, row: dict) -> dict:
        from cosim.live.bode import bode_of_row

        out = {}
        src = self.source
        for a in src.model.axes:
            p = src.model.params[a]
            try:
                out[a] = bode_of_row(a, row, src.dt, float(p.ident_y_scale),
                                     float(p.pid_gain_unit))
            except Exception as exc:  # noqa: BLE001 - a bad model must not stop the page
                out[a] = {"error": f"no Bode plot: {exc}"}
        return {"type": "bode", "t": row.get("time"), "axes": out}

    def _bode_done(self, fut) -> None:
        self._bode_busy = False
        if fut.cancelled() or fut.exception() is not None:
            return
        self.bode = fut.result()
        for c in self.clients:
            c.pending["bode"] = self.bode
