"""The live page on a bench (the virtual board): held start, period statistics, safe stop."""

from __future__ import annotations

from functools import partial
from pathlib import Path

import pytest
from support_live import held_run, wait_for

from cosim import config
from cosim.live.probe import api_call as _call

ROOT = Path(__file__).resolve().parents[1]
_wait = partial(wait_for, timeout=120.0, poll=0.1)
SETS = ["recording.plots=false", "recording.csv=false", "recording.mat=false",
        "hil.realtime.sched_fifo_priority=0", "hil.virtual.sched_fifo_priority=0"]


@pytest.mark.slow
def test_bench_page_holds_the_start_and_stops_safely(tmp_path):
    sc = config.load(ROOT / "examples" / "bench_traverse_sinus30.toml", SETS, 120.0)
    with held_run(sc, tmp_path / "run") as (mon, th, out):
        st = _wait(lambda: (s := _call(mon, "/api/state"))["loop"] == "waiting for start" and s,
                   "the held start")
        assert st["safety"] == "outputs safe (loop not started)"
        assert _call(mon, "/api/meta")["bench"]
        _call(mon, "/api/change", {"type": "start"})
        st = _wait(lambda: (s := _call(mon, "/api/state"))["t"] > 2.0 and s, "two seconds")
        assert st["safety"].startswith("armed")
        b = st["bench"]
        assert b["periods"] > 1000 and b["jitter_p99_us"] is not None
        assert b["periods"] == pytest.approx(st["t"] * 1000, rel=0.2)  # every period counted
        _call(mon, "/api/change", {"type": "command", "axis": "traverse", "value": 5.0})
        _wait(lambda: _call(mon, "/api/state")["events"], "the command")
        _call(mon, "/api/change", {"type": "stop"})
        th.join(60)
        st = _wait(lambda: (s := _call(mon, "/api/state")).get("status") and s, "the end")
        assert st["safety"] == "outputs safe (run ended)"
    s = out["o"].summary
    assert s["status"] == "interrupted" and s["interrupted_by"] == "safe stop from the live page"
    assert s["simulated_s"] < 120.0
    assert [e["target"] for e in s["events"] if e["origin"] == "live"] == ["traverse"]
