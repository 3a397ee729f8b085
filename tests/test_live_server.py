"""The live page's server on a running simulation: access, refusals, writes, a stalled client.

One run serves the module: the elevation example for a long simulated time, stopped by the
last test through the page's stop request.
"""

from __future__ import annotations

import http.client
import io
import json
import threading
import time
import tomllib
from pathlib import Path

import pytest
from support_live import wait_for

from cosim import config, scenario
from cosim.live import probe
from cosim.live.monitor import LiveMonitor

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "elevation_apg_tuner.toml"
QUIET = ["recording.plots=false", "recording.csv=false", "recording.mat=false"]


def _start(tmp: Path, stop_s: float, **kw) -> tuple[LiveMonitor, threading.Thread, dict]:
    sc = config.load(EXAMPLE, QUIET, stop_s)
    mon = LiveMonitor(sc, stream=io.StringIO(), **kw)
    out: dict = {}

    def run():
        try:
            out["outcome"] = scenario.run(sc, tmp / "run", progress=False, monitor=mon)
        except BaseException as exc:  # noqa: BLE001 - reported by the test
            out["error"] = exc

    th = threading.Thread(target=run, daemon=True)
    th.start()
    return mon, th, out


def _get(mon: LiveMonitor, path: str, headers: dict | None = None,
         method: str = "GET", body: bytes | None = None) -> tuple[int, bytes]:
    c = http.client.HTTPConnection("127.0.0.1", mon.port, timeout=10)
    c.request(method, path, body=body, headers={"Host": f"127.0.0.1:{mon.port}",
                                                **(headers or {})})
    r = c.getresponse()
    data = r.read()
    c.close()
    return r.status, data


def _state(mon: LiveMonitor) -> dict:
    status, data = _get(mon, f"/api/state?token={mon.token}")
    assert status == 200
    return json.loads(data)


@pytest.fixture(scope="module")
def live(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("live")
    mon, th, out = _start(tmp, 3000.0)
    wait_for(lambda: _state(mon).get("loop") == "running", what="the run to start")
    yield mon, tmp / "run", th, out
    _get(mon, "/api/change", {"X-Cosim-Token": mon.token}, "POST",
         json.dumps({"type": "stop", "token": mon.token}).encode())
    th.join(60)
    mon.close(0)


def test_http_needs_the_token(live):
    mon = live[0]
    assert _get(mon, "/")[0] == 401
    assert _get(mon, "/?token=wrong")[0] == 403
    assert _get(mon, "/api/meta")[0] == 401
    assert _get(mon, f"/api/meta?token={mon.token}x")[0] == 403
    assert _get(mon, "/static/live.js")[0] == 401
    status, page = _get(mon, f"/?token={mon.token}")
    assert status == 200 and b"live.js" in page
    assert _get(mon, "/api/meta", {"X-Cosim-Token": mon.token})[0] == 200
    # the cookie the page's URL sets serves its static files, but never a write
    cookie = f"cosim_live_{mon.port}={mon.token}"
    assert _get(mon, "/static/live.js", {"Cookie": cookie})[0] == 200
    assert _get(mon, "/static/plotly.min.js", {"Cookie": cookie})[0] == 200
    body = json.dumps({"type": "set", "target": "elevation.pid_kp", "value": 1.0,
                       "token": mon.token}).encode()
    assert _get(mon, "/api/change", {"Cookie": cookie}, "POST", body)[0] == 403


def test_foreign_host_header_is_refused(live):
    mon = live[0]
    assert _get(mon, f"/?token={mon.token}", {"Host": f"evil.example:{mon.port}"})[0] == 403


@pytest.mark.parametrize("path", ["/static/../server.py", "/static/..%2fserver.py",
                                  "/static/%2e%2e/%2e%2e/recording.py", "/static/.hidden",
                                  "/static/nothing.js", "/static/static/live.js"])
def test_static_files_only_by_name(live, path):
    mon = live[0]
    status, _ = _get(mon, path + ("&" if "?" in path else "?") + f"token={mon.token}")
    assert status in (403, 404)


def test_websocket_needs_token_and_origin(live):
    mon = live[0]
    base = f"http://127.0.0.1:{mon.port}/"
    for url, origin in ((base, None), (base + "?token=wrong", None),
                        (base + f"?token={mon.token}", "http://evil.example"),
                        (base + f"?token={mon.token}", f"http://localhost:{mon.port + 1}")):
        s, status, _ = probe.connect(url, origin=origin, token=None if "token" in url else "")
        s.close()
        assert status in (401, 403), (url, origin, status)
    s, status, _ = probe.connect(mon.url)
    s.close()
    assert status == 101


def _ws_request(mon: LiveMonitor, msg: str | dict, want: tuple[str, ...]) -> dict:
    s, status, rest = probe.connect(mon.url)
    assert status == 101
    buf = bytearray(rest)
    try:
        probe.send_text(s, msg if isinstance(msg, str) else json.dumps(msg))
        while True:
            op, payload = probe.read_message(s, buf)
            m = json.loads(payload) if op == 1 else {}
            if m.get("type") in want:
                return m
    finally:
        s.close()


@pytest.mark.parametrize("msg, needle", [
    ("{not json", "JSON"),
    ({"type": "set", "target": "elevation.pid_kp", "value": "big", "token": None}, "token"),
    ({"type": "set", "target": "elevation.pid_kp", "value": "big"}, "expected a number"),
    ({"type": "set", "target": "elevation.pid_kp", "value": 1e999}, "finite"),
    ({"type": "set", "target": "elevation.sign_dydu", "value": 3.0}, "sign_dydu"),
    ({"type": "set", "target": "elevation.friction_enabled", "value": "yes"}, "boolean"),
    ({"type": "command", "axis": "elevation", "value": [1]}, "number"),
    ({"type": "format_disk"}, "type")])
def test_bad_writes_are_answered_and_never_applied(live, msg, needle):
    mon = live[0]
    if isinstance(msg, dict) and "token" not in msg:
        msg = {**msg, "token": mon.token}
    if isinstance(msg, dict) and msg.get("token") is None:
        msg.pop("token")
    reply = _ws_request(mon, msg, ("error", "ack"))
    assert reply["type"] == "error" and needle in reply["error"], reply
    st = _state(mon)
    assert st["loop"] == "running" and st["events"] == [] and st["pending"] == 0


def test_a_good_write_is_applied_and_recorded(live):
    mon, run_dir = live[0], live[1]
    reply = _ws_request(mon, {"type": "set", "target": "elevation.tuner_eta", "value": 0.02,
                              "token": mon.token}, ("ack", "error"))
    assert reply["type"] == "ack", reply
    ev = wait_for(lambda: _state(mon)["events"], what="the change to be applied")[0]
    assert ev["target"] == "elevation.tuner_eta" and ev["value"] == 0.02
    # an applied change is in the options at once, even before its step's frame is drained
    st = _state(mon)
    assert st["t"] >= ev["time_s"] and st["options"]["elevation"]["tuner_eta"] == 0.02
    tables = tomllib.loads((run_dir / "events.live.toml").read_text())["events"]
    assert tables == [{"time_s": ev["time_s"], "controller": "elevation.tuner_eta",
                       "value": 0.02, "name": "live"}]


def test_z_stop_ends_the_run_with_the_changes_in_its_summary(live):
    mon, run_dir, th, out = live
    status, data = _get(mon, "/api/change", {"X-Cosim-Token": mon.token}, "POST",
                        json.dumps({"type": "stop", "token": mon.token}).encode())
    assert status == 200, data
    th.join(60)
    assert "error" not in out, out.get("error")
    s = out["outcome"].summary
    assert s["status"] == "interrupted" and s["simulated_s"] < 3000.0
    live_events = [e for e in s["events"] if e["origin"] == "live"]
    assert [e["target"] for e in live_events] == ["elevation.tuner_eta"]
    replay = tomllib.loads((run_dir / "config.replay.toml").read_text())
    assert replay["events"][-1]["controller"] == "elevation.tuner_eta"
    wait_for(lambda: _state(mon).get("status"), what="the final status")


def test_stop_before_the_start_never_starts_the_plant(tmp_path):
    mon, th, out = _start(tmp_path, 60.0, wait_start=True)
    try:
        wait_for(lambda: _state(mon).get("loop") == "waiting for start", what="the loop to wait")
        _get(mon, "/api/change", {"X-Cosim-Token": mon.token}, "POST",
             json.dumps({"type": "stop", "token": mon.token}).encode())
        th.join(60)
    finally:
        mon.close(0)
    s = out["outcome"].summary
    assert s["status"] == "interrupted" and s["steps"] == 0
    assert s["interrupted_by"] == "stopped from the live page before the start"


def test_a_page_open_before_the_run_attaches_gets_its_series(tmp_path):
    """The run attaches between two of the server's ticks: a page that connected while the run
    was being prepared must still get the meta that lists the series it can subscribe to."""
    sc = config.load(EXAMPLE, QUIET, 60.0)
    mon = LiveMonitor(sc, wait_start=True, stream=io.StringIO())  # serving, nothing attached
    s, status, rest = probe.connect(mon.url)
    out: dict = {}
    try:
        assert status == 101
        buf = bytearray(rest)
        t_end = time.monotonic() + 60  # the server's pings and states keep the socket busy

        def next_meta() -> dict:
            while True:
                assert time.monotonic() < t_end, "no meta of the attached run reached the page"
                op, payload = probe.read_message(s, buf)
                m = json.loads(payload) if op == 1 else {}
                if m.get("type") == "meta":
                    return m

        metas = [next_meta()]
        assert metas[0]["ready"] is False  # opened before the attach
        th = threading.Thread(target=lambda: out.setdefault(
            "o", scenario.run(sc, tmp_path / "run", progress=False, monitor=mon)), daemon=True)
        th.start()
        while not metas[-1]["ready"]:
            metas.append(next_meta())
        assert "elevation" in json.dumps(metas[-1]["groups"])
        _get(mon, "/api/change", {"X-Cosim-Token": mon.token}, "POST",
             json.dumps({"type": "stop", "token": mon.token}).encode())
        th.join(60)
    finally:
        s.close()
        mon.close(0)
    assert out["o"].summary["steps"] == 0


@pytest.mark.slow
def test_a_stalled_client_does_not_slow_the_loop(tmp_path):
    """Same run, with a client that subscribes to everything and never reads, and without:
    the loop's wall times stay within a generous ratio (the server runs in its own process
    and skips what a slow page cannot take)."""
    walls: dict[str, list[float]] = {"without": [], "with": []}
    for i in range(3):  # interleaved, the fastest of each kept: load only ever adds time
        for mode in ("without", "with"):
            mon, th, out = _start(tmp_path / f"{mode}{i}", 200.0, wait_start=True)
            wait_for(lambda m=mon: _state(m).get("loop") == "waiting for start",
                  what="the loop to wait")
            sock = probe.stalled_client(mon.url) if mode == "with" else None
            _get(mon, "/api/change", {"X-Cosim-Token": mon.token}, "POST",
                 json.dumps({"type": "start", "token": mon.token}).encode())
            th.join(120)
            if sock is not None:  # the server holds it as behind, skipping its updates
                st = wait_for(lambda m=mon: (s := _state(m))["slow_clients"] == 1
                           and s["skipped_updates"] > 0 and s, what="the page to fall behind")
                assert st["clients"] == 1
                sock.close()
            mon.close(0)
            assert "error" not in out, out.get("error")
            walls[mode].append(out["outcome"].summary["timing"]["wall_s"])
    ratio = min(walls["with"]) / min(walls["without"])
    assert ratio < 1.5, walls
