"""The live changes of a run as ``[[events]]``, so the run can be repeated without the page.

Two files in the run directory, rewritten whenever a change is applied (the page's server) and
once more at the end of the run (the loop's process, from the run's own event list):

* ``events.live.toml``: the changes alone, one ``[[events]]`` table each, at the time of the
  period boundary where the loop applied them;
* ``config.replay.toml``: ``config.resolved.toml`` with these events added to its own, so that
  ``cosim run RUN_DIR/config.replay.toml`` repeats the run (bit for bit on a simulated plant).
"""

from __future__ import annotations

import os
import tomllib
from pathlib import Path

from cosim.recording import CONFIG_FILE
from cosim.tomlio import dumps_toml

__all__ = ["EVENTS_FILE", "REPLAY_FILE", "event_tables", "write_live_events",
           "read_live_events"]

EVENTS_FILE = "events.live.toml"
REPLAY_FILE = "config.replay.toml"


def event_tables(events: list[dict]) -> list[dict]:
    """``[[events]]`` tables of live changes (``time_s``, ``kind``, ``target``, ``value``)."""
    out = []
    for e in events:
        key = "command" if e["kind"] == "command" else "controller"
        out.append({"time_s": float(e["time_s"]), key: e["target"], "value": e["value"],
                    "name": "live"})
    return out


def _write(path: Path, text: str) -> None:
    """Under a temporary name, flushed, then renamed: under its own name a file is complete."""
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    with open(tmp, "w") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    tmp.replace(path)


def write_live_events(run_dir: Path, events: list[dict]) -> None:
    """Write ``events.live.toml`` and ``config.replay.toml`` (nothing when no change was made
    and none was written before)."""
    run_dir = Path(run_dir)
    target = run_dir / EVENTS_FILE
    if not events and not target.exists():
        return
    tables = event_tables(events)
    head = ("# Changes made on the live page, applied at these period boundaries.\n"
            f"# Replay: cosim run {REPLAY_FILE} (the resolved config plus these events).\n")
    _write(target, head + (dumps_toml({"events": tables}) if tables else "events = []\n"))
    resolved = run_dir / CONFIG_FILE
    if resolved.exists():
        cfg = tomllib.loads(resolved.read_text())
        cfg["events"] = [*cfg.get("events", []), *tables]
        _write(run_dir / REPLAY_FILE, dumps_toml(cfg))


def read_live_events(run_dir: Path) -> list[dict]:
    """The live changes recorded in a run directory (``time_s``, ``kind``, ``target``,
    ``value``), oldest first; empty when there are none or the file is being replaced."""
    p = Path(run_dir) / EVENTS_FILE
    try:
        tables = tomllib.loads(p.read_text()).get("events", [])
    except (OSError, tomllib.TOMLDecodeError):
        return []
    out = []
    for e in tables:
        kind = "command" if "command" in e else "controller"
        out.append({"time_s": e.get("time_s"), "kind": kind, "target": e.get(kind),
                    "value": e.get("value")})
    return out
