"""Where the page's data comes from: a live run (the shared ring) or a run directory.

A source keeps a :class:`cosim.live.history.History` of raw columns named as in the run
directory, a :class:`cosim.live.display.DisplayModel` of what to plot, and the run's state.
:class:`LiveSource` also takes the page's changes; :class:`RunDirSource` only reads (a finished
run, or one that another process is still writing: it follows the growing time series).
"""

from __future__ import annotations

import json
import math
import time
import tomllib
from pathlib import Path

import numpy as np

from cosim.live import handoff
from cosim.live.display import DisplayModel, tap
from cosim.live.history import History, PeriodStats, RateMeter
from cosim.live.replay import read_live_events, write_live_events
from cosim.recording import CONFIG_FILE, DATA_FILE, HEADER_FILE, SUMMARY_FILE, read_header

__all__ = ["Source", "LiveSource", "RunDirSource"]

STATES = {handoff.STATE_PREPARING: "preparing", handoff.STATE_WAITING: "waiting for start",
          handoff.STATE_RUNNING: "running", handoff.STATE_FINISHED: "finished"}


class Source:
    """What the server needs of a source; subclasses fill :attr:`history` and :attr:`model`."""

    writable = False
    kind = "run"

    def __init__(self, title: str = "", bench: bool = False):
        self.title = title
        self.bench = bench
        self.history: History | None = None
        self.model: DisplayModel | None = None
        self.cfg: dict = {}
        self.dt = 1e-3
        self.events: list[dict] = []  # live changes applied so far
        self.config_events: list[dict] = []

    @property
    def ready(self) -> bool:
        return self.model is not None

    @property
    def finished(self) -> bool:
        return False

    def meta(self) -> dict:
        out = {"title": self.title, "source": self.kind, "writable": self.writable,
               "bench": self.bench, "ready": self.ready}
        if self.model is not None:
            out.update(self.model.meta())
            sim = self.cfg.get("simulation") or {}
            out.update({"rate_hz": 1.0 / self.dt, "stop_time_s": sim.get("stop_time_s"),
                        "start_time_s": sim.get("start_time_s", 0.0)})
        return out

    def poll(self) -> list[dict]:
        """Read what is new; the live changes applied since the last call."""
        return []

    def last_values(self) -> dict[str, float]:
        row = self.history.last() if self.history is not None else None
        if row is None:
            return {}
        return {n: float(row[i]) for i, n in enumerate(self.history.names)}

    def options_now(self, t: float) -> dict[str, dict]:
        """Option values at simulated time ``t``: the run's parameters, the config's events
        that fired by then, and the live changes."""
        if self.model is None:
            return {}
        out = {a: {r["name"]: r["value"] for r in rows}
               for a, rows in self.model.options().items()}
        for e in sorted([*self.config_events, *self.events], key=lambda e: e["time_s"]):
            if e["kind"] == "controller" and e["time_s"] <= t + 1e-12:
                axis, _, opt = e["target"].partition(".")
                if axis in out and opt in out[axis]:
                    out[axis][opt] = e["value"]
        return out

    def readiness(self, last: dict[str, float], options: dict) -> dict:
        out = {}
        for a in self.model.axes if self.model else []:
            opts = options.get(a, {})
            ready = last.get(f"{a}.ident_ready", 0.0) > 0.5
            if not opts.get("friction_enabled", False):
                comp = "off"
            elif not ready:
                comp = "waiting for the identifier"
            elif last.get(f"{a}.friction_training", 0.0) > 0.5:
                comp = "on, learning"
            else:
                comp = "on"
            out[a] = {"identifier": "ready" if ready else (
                "learning" if opts.get("ident_enabled", True) else "off"),
                "compensator": comp,
                "tuner": "learning" if last.get(f"{a}.tuner_training", 0.0) > 0.5 else (
                    "on" if opts.get("tuner_enabled", False) else "off")}
        return out

    def state(self) -> dict:
        return {"loop": "preparing"}

    def safety(self, st: dict) -> str | None:
        """The bench's safety state in words (None for a simulated plant)."""
        if not self.bench:
            return None
        status = st.get("status") or {}
        if status.get("error"):
            return f"safe state: {status['error']}"
        if st.get("loop") == "finished":
            return "outputs safe (run ended)"
        if st.get("stop_requested"):
            return "safe stop requested"
        if st.get("loop") in ("preparing", "waiting for start"):
            return "outputs safe (loop not started)"
        fc = ((self.cfg.get("hil") or {}).get("safety") or {}).get("fault_check")
        return "armed: output limits, slew limits" + (", fault check" if fc else "")

    # writes: only a live source takes them
    def submit(self, change: dict) -> int | None:
        raise PermissionError("this page only shows a recorded run")

    def control(self, what: str) -> None:
        raise PermissionError("this page only shows a recorded run")


def _ierr(cmd: np.ndarray, gyro: np.ndarray, dt: float, carry: float) -> np.ndarray:
    return carry + np.cumsum(cmd - gyro) * dt


class LiveSource(Source):
    """A run in this machine's loop process, through the shared ring."""

    writable = True
    kind = "live"

    def __init__(self, title: str = "", bench: bool = False, wait_start: bool = False):
        super().__init__(title, bench)
        self.wait_start = wait_start
        self.handoff: handoff.Handoff | None = None
        self.posted: dict[int, dict] = {}
        self._cursor = 0
        self._acks = 0
        self.dropped = 0
        self.rate = RateMeter()
        self.stats: PeriodStats | None = None
        self.t = None
        self.run_dir: Path | None = None

    @property
    def finished(self) -> bool:
        h = self.handoff
        return h is not None and int(h.header[handoff.H_STATE]) == handoff.STATE_FINISHED

    def attach(self, info: dict) -> None:
        lay = handoff.Layout(**info["layout"])
        self.handoff = handoff.Handoff.attach(info["attach"], lay)
        self.lay = lay
        self.dt = 1.0 / float(info["rate_hz"])
        self.run_dir = Path(info["run_dir"]) if info.get("run_dir") else None
        self.config_events = list(info.get("events", []))
        axes = info["axes"]
        cols = info["columns"]
        sig_pos = {f"{a}.{s}": lay.sig0 + i * lay.nsig + j
                   for i, (a, names) in enumerate(zip(axes, info["signals"], strict=True))
                   for j, s in enumerate(names)}
        names, pos = ["time"], [2]
        for i, c in enumerate(cols):
            if c == "time" or c.startswith(("const.", "meas.")):
                continue
            names.append(c)
            pos.append(sig_pos.get(c, lay.frame0 + i))
        self._pos = np.asarray(pos, dtype=np.intp)
        self.naxes = len(axes)
        self._ierr_carry = np.zeros(self.naxes)
        names += [f"ierr.{a}" for a in axes]
        cfg_path = self.run_dir / CONFIG_FILE if self.run_dir else None
        self.cfg = tomllib.loads(cfg_path.read_text()) if cfg_path and cfg_path.exists() \
            else {"axes": axes}
        self.history = History(names)
        self.model = DisplayModel(self.cfg, names, info.get("params"))
        if self.bench:
            self.stats = PeriodStats(1e6 * self.dt)

    def poll(self) -> list[dict]:
        h = self.handoff
        if h is None:
            return []
        rows, n = h.read_frames(self._cursor)
        lost = n - self._cursor - rows.shape[0]
        self.dropped += max(0, lost)
        self._cursor = n
        h.header[handoff.H_SEEN] = n
        if rows.shape[0]:
            block = rows[:, self._pos]
            na, lay = self.naxes, self.lay
            sums = rows[:, lay.ts0:lay.nsum]
            inc = (sums[:, :na] - sums[:, na:]) * self.dt  # command - gyro, integrated
            ierr = self._ierr_carry + np.cumsum(inc, axis=0)
            self._ierr_carry = ierr[-1].copy()
            self.history.append(np.hstack([block, ierr]))
            for w, t in rows[:, [3, 2]]:
                self.rate.add(float(w), float(t))
            self.t = float(rows[-1, 2])
            if self.stats is not None and lay.nbench:
                b = rows[:, lay.bench0:lay.bench0 + 1 + 2 * lay.nbench]
                for r in b:
                    m = int(r[0])
                    self.stats.add(r[1:1 + m], r[1 + lay.nbench:1 + lay.nbench + m])
        new = []
        acks, self._acks = h.read_acks(self._acks)
        for seq, _k, t in acks:
            ch = self.posted.pop(seq, None)
            if ch is None:
                continue
            target = ch["axis"] if ch["kind"] == "command" else f"{ch['axis']}.{ch['option']}"
            ev = {"time_s": t, "kind": ch["kind"], "target": target, "value": ch["value"],
                  "id": seq}
            self.events.append(ev)
            new.append(ev)
            # the loop has reached the step that applied it, even if that step's frame is not
            # drained yet: the options shown must already include the change
            self.t = t if self.t is None else max(self.t, t)
        finished = int(h.header[handoff.H_STATE]) == handoff.STATE_FINISHED
        if new and self.run_dir is not None and not finished:
            write_live_events(self.run_dir, self.events)
        return new

    def state(self) -> dict:
        h = self.handoff
        if h is None:
            return {"loop": "preparing", "wait_start": self.wait_start}
        code = int(h.header[handoff.H_STATE])
        t = self.t if self.t is not None else 0.0
        opts = self.options_now(t)
        out = {"loop": STATES.get(code, "?"), "t": t, "rtf": self.rate.value(),
               "frames": self._cursor, "dropped": self.dropped, "options": opts,
               "axes": self.readiness(self.last_values(), opts), "events": self.events,
               "wait_start": self.wait_start, "pending": len(self.posted),
               "stop_requested": bool(h.header[handoff.H_STOP])}
        if self.stats is not None:
            out["bench"] = self.stats.as_dict()
        if code == handoff.STATE_FINISHED:
            out["status"] = h.read_status()
        return out

    def submit(self, change: dict) -> int | None:
        if self.handoff is None:
            raise RuntimeError("the run has not started yet")
        if int(self.handoff.header[handoff.H_STATE]) == handoff.STATE_FINISHED:
            raise RuntimeError("the run has ended")
        seq = self.handoff.post_change(change)
        if seq is not None:
            self.posted[seq] = change
        return seq

    def control(self, what: str) -> None:
        if self.handoff is None:
            raise RuntimeError("the run has not started yet")
        self.handoff.header[handoff.H_START if what == "start" else handoff.H_STOP] = 1

    def close(self) -> None:
        if self.handoff is not None:
            self.handoff.close()
            self.handoff = None


class RunDirSource(Source):
    """A run directory, finished or still growing (read only)."""

    kind = "run directory"

    def __init__(self, run_dir: Path):
        run_dir = Path(run_dir)
        if not (run_dir / HEADER_FILE).exists():
            raise FileNotFoundError(f"{run_dir} holds no time series ({HEADER_FILE})")
        self.run_dir = run_dir
        self.header = read_header(run_dir)
        cp = run_dir / CONFIG_FILE
        cfg = tomllib.loads(cp.read_text()) if cp.exists() else {}
        plant = cfg.get("plant") or {}
        super().__init__(cfg.get("title") or run_dir.name,
                         bench=plant.get("kind", "fmu") != "fmu")
        self.cfg = cfg
        rate = float(self.header.get("rate_hz", (self.cfg.get("simulation") or {}).get(
            "rate_hz", 1000.0)))
        self.dt = 1.0 / rate
        self.sample_dt = float(self.header.get("sample_dt", self.dt))
        self.cols = list(self.header["columns"])
        self.cfg.setdefault("axes", self.header.get("axes") or [])
        axes = list(self.cfg["axes"])
        mapping = plant.get("mapping") or {}
        self._err = []
        for a in axes:
            g, gg, go = tap((mapping.get(a) or {}).get("gyro"))
            if f"{a}.command" in self.cols and g and f"plant.{g}" in self.cols:
                self._err.append((self.cols.index(f"{a}.command"),
                                  self.cols.index(f"plant.{g}"), gg, go))
            else:
                self._err.append(None)
        self._carry = np.zeros(len(axes))
        names = self.cols + [f"ierr.{a}" for a in axes]
        self.history = History(names)
        self.model = DisplayModel(self.cfg, names)
        self.rate = RateMeter(span_s=5.0)
        self._rows = 0
        self._summary_mtime = None
        self.summary: dict | None = None
        self.stats = PeriodStats(1e6 * self.dt) if "plant.hil.period_us" in self.cols else None

    @property
    def finished(self) -> bool:
        return self.summary is not None

    def poll(self) -> list[dict]:
        ncols = len(self.cols)
        path = self.run_dir / DATA_FILE
        size = path.stat().st_size if path.exists() else 0
        n = size // (8 * ncols)
        if n > self._rows:
            with open(path, "rb") as f:
                f.seek(self._rows * 8 * ncols)
                block = np.fromfile(f, dtype="<f8", count=(n - self._rows) * ncols)
            block = block.reshape(-1, ncols)
            ierr = np.zeros((block.shape[0], len(self._err)))
            for i, e in enumerate(self._err):
                if e is not None:
                    ci, gi, gg, go = e
                    ierr[:, i] = _ierr(block[:, ci], gg * block[:, gi] + go, self.sample_dt,
                                       self._carry[i])
                    self._carry[i] = ierr[-1, i]
            self.history.append(np.hstack([block, ierr]))
            self._rows = n
            self.rate.add(time.perf_counter(), float(block[-1, 0]))
            if self.stats is not None:
                i = self.cols.index("plant.hil.period_us")
                p = block[:, i]
                p = p[np.isfinite(p)]
                ov = block[:, self.cols.index("plant.hil.overrun")] \
                    if "plant.hil.overrun" in self.cols else np.zeros(0)
                self.stats.add(p, ov[np.isfinite(ov)])
        sp = self.run_dir / SUMMARY_FILE
        mt = sp.stat().st_mtime if sp.exists() else None
        if mt != self._summary_mtime:
            self._summary_mtime = mt
            try:
                self.summary = json.loads(sp.read_text()) if mt is not None else None
            except (OSError, ValueError):
                self.summary = None
        before = len(self.events)
        if self.summary is not None:
            self.events = [e for e in self.summary.get("events", [])
                           if e.get("origin") == "live"]
            self.config_events = [e for e in self.summary.get("events", [])
                                  if e.get("origin") != "live"]
        else:
            self.events = read_live_events(self.run_dir)
        return self.events[before:] if len(self.events) > before else []

    def state(self) -> dict:
        last = self.history.last()
        t = float(last[0]) if last is not None else 0.0
        opts = self.options_now(t)
        s = self.summary
        out = {"loop": "finished" if s else "following", "t": t,
               "rtf": s.get("real_time_factor") if s else self.rate.value(),
               "frames": self.history.total, "dropped": 0, "options": opts,
               "axes": self.readiness(self.last_values(), opts), "events": self.events,
               "pending": 0}
        if s:
            out["status"] = {k: s.get(k) for k in ("status", "error", "interrupted_by",
                                                   "simulated_s", "wall_s")}
            hil = (s.get("plant") or {}).get("hil") or {}
            tm = hil.get("timing") or {}
            if tm:
                out["bench"] = {"periods": tm.get("periods"), "overruns": tm.get("overruns"),
                                "jitter_p50_us": tm.get("period_jitter_p50_us"),
                                "jitter_p99_us": tm.get("period_jitter_p99_us"),
                                "jitter_max_us": tm.get("period_jitter_max_us"),
                                "fault": hil.get("fault")}
        if "bench" not in out and self.stats is not None:
            out["bench"] = {**self.stats.as_dict(), "sampled": True}
        for v in (out.get("rtf"),):
            if isinstance(v, float) and not math.isfinite(v):
                out["rtf"] = None
        return out
