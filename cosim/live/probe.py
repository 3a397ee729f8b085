"""A page without a browser, for measurements: ``python -m cosim.live.probe URL``.

It connects to a live page's WebSocket as a browser would (token, same Origin), subscribes to
every plotted series and reads what the server sends, for ``--seconds`` (or until the server
closes). ``--no-read`` subscribes and then never reads: a client as slow as can be.
:func:`stalled_client` is the same in-process, for tests. Prints one JSON line at the end
(``messages``, ``data_rows``, ``bytes``).
"""

from __future__ import annotations

import argparse
import base64
import json
import os
import socket
import struct
import sys
import time
from urllib.parse import parse_qs, urlsplit

__all__ = ["connect", "send_text", "read_message", "stalled_client", "api_call", "run_with_page",
           "main"]


def connect(url: str, origin: str | None = None, token: str | None = None,
            timeout: float = 10.0, rcvbuf: int | None = None
            ) -> tuple[socket.socket, int, bytes]:
    """Open the page's WebSocket; (socket, HTTP status, rest of the bytes read).

    ``rcvbuf`` caps the receive buffer before connecting (a client that soon stops taking).
    """
    parts = urlsplit(url)
    host, port = parts.hostname or "127.0.0.1", parts.port or 80
    if token is None:
        token = parse_qs(parts.query).get("token", [""])[0]
    netloc = f"{host}:{port}"
    origin = origin if origin is not None else f"http://{netloc}"
    key = base64.b64encode(os.urandom(16)).decode()
    req = (f"GET /ws?token={token} HTTP/1.1\r\nHost: {netloc}\r\nUpgrade: websocket\r\n"
           f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n"
           + (f"Origin: {origin}\r\n" if origin else "") + "\r\n")
    s = socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET, socket.SOCK_STREAM)
    s.settimeout(timeout)
    if rcvbuf is not None:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
    s.connect((host, port))
    s.sendall(req.encode())
    buf = b""
    while b"\r\n\r\n" not in buf:
        chunk = s.recv(4096)
        if not chunk:
            break
        buf += chunk
    head, _, rest = buf.partition(b"\r\n\r\n")
    status = int(head.split(b" ", 2)[1]) if head.startswith(b"HTTP/") else 0
    return s, status, rest


def send_text(s: socket.socket, text: str) -> None:
    """One masked text frame (clients must mask)."""
    data = text.encode()
    n = len(data)
    head = bytes([0x81])
    if n < 126:
        head += bytes([0x80 | n])
    elif n < 65536:
        head += bytes([0x80 | 126]) + struct.pack(">H", n)
    else:
        head += bytes([0x80 | 127]) + struct.pack(">Q", n)
    mask = os.urandom(4)
    s.sendall(head + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(data)))


def _read_exact(s: socket.socket, n: int, buf: bytearray) -> bytes:
    while len(buf) < n:
        chunk = s.recv(max(65536, n - len(buf)))
        if not chunk:
            raise ConnectionError("closed")
        buf += chunk
    out = bytes(buf[:n])
    del buf[:n]
    return out


def read_message(s: socket.socket, buf: bytearray) -> tuple[int, bytes]:
    """(opcode, payload) of the next frame; answers pings."""
    while True:
        b0, b1 = _read_exact(s, 2, buf)
        n = b1 & 0x7F
        if n == 126:
            n = struct.unpack(">H", _read_exact(s, 2, buf))[0]
        elif n == 127:
            n = struct.unpack(">Q", _read_exact(s, 8, buf))[0]
        payload = _read_exact(s, n, buf)
        op = b0 & 0x0F
        if op == 0x9:  # ping -> pong (masked, empty)
            s.sendall(bytes([0x8A, 0x80]) + os.urandom(4))
            continue
        return op, payload


def _subscribe_all(s: socket.socket, buf: bytearray, timeout: float) -> None:
    """Wait for the run's meta (its series) and subscribe to all of them."""
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        op, payload = read_message(s, buf)
        if op != 0x1:
            continue
        m = json.loads(payload)
        if m.get("type") == "meta" and m.get("ready"):
            keys = [k for g in m["groups"] for k in g["series"]]
            send_text(s, json.dumps({"type": "subscribe", "columns": keys, "window_s": 30}))
            return
    raise TimeoutError("the page's run did not become ready")


def stalled_client(url: str, timeout: float = 30.0) -> socket.socket:
    """Connect, subscribe to every series, and return the socket unread from then on."""
    s, status, rest = connect(url, rcvbuf=4096)  # its window fills up soon
    if status != 101:
        raise ConnectionError(f"WebSocket refused: HTTP {status}")
    _subscribe_all(s, bytearray(rest), timeout)
    return s


def api_call(mon, path: str, msg: dict | None = None) -> dict:
    """The JSON answer of the live API at ``path`` of the monitor ``mon``: a GET with the token
    in the query, or with ``msg`` a POST of ``msg`` and the token (body and header)."""
    import urllib.request

    url = f"http://127.0.0.1:{mon.port}{path}"
    if msg is None:
        req = urllib.request.Request(f"{url}?token={mon.token}")
    else:
        req = urllib.request.Request(url, data=json.dumps({**msg, "token": mon.token}).encode(),
                                     headers={"X-Cosim-Token": mon.token}, method="POST")
    with urllib.request.urlopen(req, timeout=30) as r:
        return json.loads(r.read())


def run_with_page(sc, run_dir, *, page: bool = True, stream=None):
    """Run a scenario with the live page and, if ``page``, a reading client connected from
    another process before the first period (benchmarks: the same run with and without).

    Returns the :class:`cosim.scenario.RunOutcome` and the client's counts (``messages``,
    ``data_rows``, ``bytes``; empty without a page) with ``loop_cpu_s``, the loop thread's
    CPU time from the first period to the last.
    """
    import subprocess
    import threading

    from cosim import scenario
    from cosim.live.monitor import LiveMonitor

    mon = LiveMonitor(sc, wait_start=True, stream=stream if stream is not None else
                      open(os.devnull, "w"))  # noqa: SIM115 - closed with the process
    out: dict = {}

    def run():
        out["outcome"] = scenario.run(sc, run_dir, progress=False, plots=False, monitor=mon)

    th = threading.Thread(target=run, name="run")
    th.start()
    client = None
    try:
        while api_call(mon, "/api/state").get("loop") != "waiting for start":
            time.sleep(0.05)
        if page:
            client = subprocess.Popen([sys.executable, "-m", "cosim.live.probe", mon.url,
                                       "--seconds", "1e6"], stdout=subprocess.PIPE, text=True)
            while api_call(mon, "/api/state").get("clients", 0) < 1:
                time.sleep(0.05)
        api_call(mon, "/api/change", {"type": "start"})
        th.join()
    finally:
        if th.is_alive():
            api_call(mon, "/api/change", {"type": "stop"})
            th.join()
        mon.close(0.5)
    counts: dict = {}
    if client is not None:
        text, _ = client.communicate(timeout=30)
        counts = json.loads(text.strip().splitlines()[-1]) if text.strip() else {}
    counts["loop_cpu_s"] = mon.loop_cpu_s
    return out["outcome"], counts


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("url")
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--no-read", action="store_true", help="subscribe, then never read")
    args = ap.parse_args(argv)
    s, status, rest = connect(args.url)
    if status != 101:
        print(json.dumps({"error": f"HTTP {status}"}))
        return 1
    buf = bytearray(rest)
    t_end = time.monotonic() + args.seconds
    stats = {"messages": 0, "data_rows": 0, "bytes": 0}
    try:
        s.settimeout(max(1.0, args.seconds))
        _subscribe_all(s, buf, args.seconds)
        if args.no_read:
            time.sleep(max(0.0, t_end - time.monotonic()))
        while not args.no_read and time.monotonic() < t_end:
            s.settimeout(max(0.05, t_end - time.monotonic()))
            op, payload = read_message(s, buf)
            if op == 0x8:
                break
            stats["messages"] += 1
            stats["bytes"] += len(payload)
            if op == 0x1 and payload.startswith(b'{"type": "data"'):
                stats["data_rows"] += len(json.loads(payload)["t"])
    except (TimeoutError, ConnectionError, OSError):
        pass
    finally:
        s.close()
    print(json.dumps(stats), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
