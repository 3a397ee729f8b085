"""The live page's parts without a run: arguments, message checks, the handoff, history."""

from __future__ import annotations

import argparse
import dataclasses
import io
import json

import numpy as np
import pytest

from cosim.errors import ConfigError
from cosim.live import handoff
from cosim.live.args import add_live_arguments, check_bind, monitor_from_args, parse_hostport
from cosim.live.changes import RequestError, check_change, parse_message, token_matches
from cosim.live.history import History, PeriodStats
from cosim.live.kernel import write_frame

TOKEN = "t0k3n-for-tests"


def _params():
    from cosim.axis_params import base_axis_params

    return {"elevation": base_axis_params("elevation")}


@pytest.mark.parametrize("text, expected", [
    ("127.0.0.1:8765", ("127.0.0.1", 8765)), (":0", ("127.0.0.1", 0)),
    ("9000", ("127.0.0.1", 9000)), ("localhost", ("localhost", 0)),
    ("[::1]:80", ("[::1]", 80)), ("0.0.0.0:1234", ("0.0.0.0", 1234))])
def test_hostport(text, expected):
    assert parse_hostport(text) == expected


@pytest.mark.parametrize("text", ["examples/x.toml", "a:b", "1.2.3.4:99999", "run.toml"])
def test_hostport_refuses_what_is_not_an_address(text):
    with pytest.raises(ConfigError, match="HOST:PORT"):
        parse_hostport(text)


def test_non_loopback_needs_the_explicit_flag_and_warns():
    with pytest.raises(ConfigError, match="--live-public"):
        check_bind("0.0.0.0", public=False)
    out = io.StringIO()
    check_bind("0.0.0.0", public=True, stream=out)
    assert "warning" in out.getvalue() and "0.0.0.0" in out.getvalue()
    check_bind("127.0.0.1", public=False, stream=out)  # loopback: no flag, no warning
    assert out.getvalue().count("warning") == 1


def test_live_arguments():
    p = argparse.ArgumentParser()
    p.add_argument("config")
    add_live_arguments(p)
    a = p.parse_args(["c.toml", "--live"])
    assert a.live == "127.0.0.1:0" and not a.wait_start and not a.live_public
    a = p.parse_args(["c.toml", "--live", "127.0.0.1:9999", "--wait-start"])
    assert a.live == "127.0.0.1:9999" and a.wait_start
    assert monitor_from_args(p.parse_args(["c.toml"]), None) is None
    with pytest.raises(ConfigError, match="--live"):
        monitor_from_args(p.parse_args(["c.toml", "--wait-start"]), None)


def test_token_comparison():
    assert token_matches(TOKEN, TOKEN)
    assert not token_matches(TOKEN + "x", TOKEN)
    assert not token_matches("", TOKEN) and not token_matches(None, TOKEN)
    assert not token_matches(123, TOKEN)


@pytest.mark.parametrize("text, needle", [
    ("not json", "invalid JSON"), ("[1, 2]", "JSON object"), ('{"type": "rm -rf"}', "type"),
    ('{"type": "set", "target": "elevation.pid_kp", "value": 1}', "token"),
    ('{"type": "set", "token": "nope", "target": "elevation.pid_kp", "value": 1}', "token"),
    ('{"type": "set", "token": "' + TOKEN + '", "value": NaN}', "finite"),
    ("x" * 20000, "larger")])
def test_malformed_messages_are_refused(text, needle):
    with pytest.raises(RequestError, match=needle):
        parse_message(text, TOKEN)


@pytest.mark.parametrize("msg, needle", [
    ({"target": "elevation.tuner_eta", "value": "fast"}, "expected a number"),
    ({"target": "elevation.tuner_eta", "value": True}, "expected a number"),
    ({"target": "elevation.tuner_eta", "value": 1e400}, "finite"),
    ({"target": "elevation.friction_enabled", "value": 1}, "expected a boolean"),
    ({"target": "elevation.sign_dydu", "value": 0.5}, "sign_dydu"),
    ({"target": "elevation.tuner_etaa", "value": 0.1}, "tuner_eta"),
    ({"target": "traverse.pid_kp", "value": 1.0}, "axis"),
    ({"target": "elevation.friction_restart", "value": True}, "found 'network'"),
    ({"target": "elevation.friction_restart", "value": 1}, "expected true"),
    ({"target": "elevation.pid_kp"}, "missing")])
def test_wrong_writes_are_refused(msg, needle):
    with pytest.raises(RequestError, match=needle):
        check_change({"type": "set", **msg}, ["elevation"], _params())


def test_good_writes_become_changes():
    r = check_change({"type": "set", "target": "elevation.pid_kp", "value": 3},
                     ["elevation"], _params())
    assert r.change == {"kind": "controller", "axis": "elevation", "option": "pid_kp",
                        "value": 3.0}
    r = check_change({"type": "command", "axis": "elevation", "value": 5},
                     ["elevation"], _params())
    assert r.change == {"kind": "command", "axis": "elevation", "value": 5.0}
    with pytest.raises(RequestError, match="number"):
        check_change({"type": "command", "axis": "elevation", "value": "up"}, ["elevation"],
                     _params())
    rls = {"elevation": dataclasses.replace(_params()["elevation"], friction_estimator="rls")}
    r = check_change({"type": "set", "target": "elevation.friction_restart", "value": True},
                     ["elevation"], rls)
    assert r.change["option"] == "friction_restart" and r.change["value"] is True


def test_handoff_ring_mailbox_and_acks():
    lay = handoff.Layout(naxes=1, nframe=3, nsig=2, nbench=0, capacity=8)
    loop = handoff.Handoff.create(lay)
    try:
        server = handoff.Handoff.attach(loop.name, lay)
        ts = np.arange(40.0).reshape(20, 2)
        lay_arr = np.array([lay.ts0, lay.nsum, lay.frame0, lay.sig0, lay.nsig], np.int64)
        for n in range(11):  # laps the ring of 8
            pending = write_frame(loop.ring, loop.header, n, n + 1, 0.1 * n, 0.0, ts, n,
                                  np.full(3, float(n)), np.full((1, 5), -1.0), lay_arr)
            assert not pending
        rows, cursor = server.read_frames(0)
        assert cursor == 11 and list(rows[:, 1]) == list(range(5, 12))  # oldest dropped
        assert rows[-1, lay.ts0:lay.nsum].tolist() == ts[10].tolist()
        assert rows[-1, lay.sig0:lay.bench0].tolist() == [-1.0, -1.0]
        seq = server.post_change({"kind": "command", "axis": "elevation", "value": 2.0})
        assert write_frame(loop.ring, loop.header, 11, 12, 1.1, 0.0, ts, 12, np.zeros(3),
                           np.zeros((1, 2)), lay_arr)
        got = loop.take_changes()
        assert got == [(seq, {"kind": "command", "axis": "elevation", "value": 2.0})]
        loop.ack(seq, 12, 1.2)
        acks, _ = server.read_acks(0)
        assert acks == [(seq, 12, 1.2)]
        for _ in range(handoff.MAIL_SLOTS):
            server.post_change({"kind": "x"})
        assert server.post_change({"kind": "x"}) is None  # full: refused, never blocks
        loop.write_status({"status": "completed"})
        assert server.read_status() == {"status": "completed"}
        server.close()
    finally:
        loop.close()


def test_history_keeps_cursors_across_dropping():
    h = History(["time", "x"], max_rows=10)
    for i in range(5):
        t = np.arange(i * 4, i * 4 + 4, dtype=float)
        h.append(np.column_stack([t, 2 * t]))
    assert h.total == 20 and h.n <= 10
    rows, cur = h.since(15, None, 100)
    assert rows[:, 0].tolist() == [15.0, 16.0, 17.0, 18.0, 19.0] and cur == 20
    rows, _ = h.since(0, 17.5, 100)
    assert rows[:, 0].tolist() == [18.0, 19.0]
    rows, _ = h.since(0, None, 3)
    assert len(rows) <= 3 and rows[-1, 0] == 19.0  # thinned, the newest kept


def test_period_stats():
    s = PeriodStats(1000.0)
    s.add(np.array([1000.0] * 98 + [1200.0, 3000.0]), np.array([0.0] * 99 + [1.0]))
    d = s.as_dict()
    assert d["periods"] == 100 and d["overruns"] == 1
    assert d["jitter_p50_us"] < 2 and 150 < d["jitter_p99_us"] < 250
    assert d["jitter_max_us"] == pytest.approx(2000.0)
    json.dumps(d)
