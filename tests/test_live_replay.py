"""Changes made on the live page replay: ``config.replay.toml`` repeats the run bit for bit."""

from __future__ import annotations

import tomllib
from functools import partial
from pathlib import Path

from support_live import held_run, wait_for

from cosim import config, scenario
from cosim.live.probe import api_call as _call
from cosim.live.replay import REPLAY_FILE
from cosim.recording import read_data

ROOT = Path(__file__).resolve().parents[1]
_wait = partial(wait_for, timeout=60.0, poll=0.02)
QUIET = ["recording.plots=false", "recording.csv=false", "recording.mat=false"]


def test_live_changes_replay_bit_for_bit(tmp_path):
    sc = config.load(ROOT / "examples" / "elevation_apg_tuner.toml", QUIET, 2000.0)
    with held_run(sc, tmp_path / "live") as (mon, th, out):
        _wait(lambda: _call(mon, "/api/state")["loop"] == "waiting for start", "the wait")
        _call(mon, "/api/change", {"type": "start"})
        _wait(lambda: _call(mon, "/api/state")["t"] > 2.0, "two simulated seconds")
        _call(mon, "/api/change", {"type": "set", "target": "elevation.tuner_eta",
                                   "value": 0.05})
        _call(mon, "/api/change", {"type": "command", "axis": "elevation", "value": 3.0})
        _call(mon, "/api/change", {"type": "set", "target": "elevation.friction_enabled",
                                   "value": True})
        _wait(lambda: len(_call(mon, "/api/state")["events"]) == 3, "the changes")
        t_last = _call(mon, "/api/state")["events"][-1]["time_s"]
        _wait(lambda: _call(mon, "/api/state")["t"] > t_last + 1.0, "a second after them")
        _call(mon, "/api/change", {"type": "stop"})
        th.join(60)
    live = out["o"]
    assert live.result.status == "interrupted"
    fired = [e for e in live.summary["events"] if e["origin"] == "live"]
    assert [e["target"] for e in fired] == ["elevation.tuner_eta", "elevation",
                                            "elevation.friction_enabled"]
    cfg = tomllib.loads((tmp_path / "live" / REPLAY_FILE).read_text())
    assert [e.get("controller") or e.get("command") for e in cfg["events"]] == [
        e["target"] for e in fired]
    replay = config.load(tmp_path / "live" / REPLAY_FILE, QUIET, live.summary["simulated_s"])
    again = scenario.run(replay, tmp_path / "replay", progress=False)
    assert again.result.status == "completed" and again.result.steps == live.result.steps
    a, b = read_data(tmp_path / "live"), read_data(tmp_path / "replay")
    assert a.shape == b.shape and a.shape[0] > 100
    assert a.tobytes() == b.tobytes()  # bit for bit, changes and all
    assert [(e["time_s"], e["target"], e["value"]) for e in again.summary["events"]] == [
        (e["time_s"], e["target"], e["value"]) for e in fired]
