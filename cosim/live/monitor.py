"""The loop's side of the live page: a :class:`cosim.master.Monitor` that never waits.

The page's server runs in its own process (:mod:`cosim.live.serve`), so it shares no
interpreter lock with the loop. At a period boundary :meth:`LiveMonitor.exchange` copies one
frame row into the shared ring (:mod:`cosim.live.handoff`), looks at two counters for changes or
a stop request, and returns; a slow or absent client costs the loop nothing more.
"""

from __future__ import annotations

import json
import secrets
import subprocess
import sys
import time
import weakref
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from cosim.live import handoff, kernel
from cosim.live.replay import write_live_events
from cosim.master import Event

__all__ = ["LiveMonitor", "FRAME_HZ"]

#: frames per simulated second handed to the page (decimated from the controller rate)
FRAME_HZ = 50.0
#: most bench periods carried by one frame (the rest of a long gap is dropped)
MAX_BENCH = 256


def _stop_child(proc: subprocess.Popen, timeout: float = 3.0) -> None:
    if proc.poll() is not None:
        return
    try:
        proc.stdin.close()  # the server exits on end of input
    except OSError:
        pass
    try:
        proc.wait(timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def _params_of(ctrl) -> dict:
    """The running controller's parameters per axis, for the page's checks and display."""
    import dataclasses

    out = {}
    for a, p in (getattr(ctrl, "params", None) or {}).items():
        if dataclasses.is_dataclass(p):
            out[a] = {k: (list(v) if isinstance(v, tuple) else v)
                      for k, v in dataclasses.asdict(p).items()}
    return out


class LiveMonitor:
    """Serve the live page of one run; pass it to :func:`cosim.scenario.run` as ``monitor``.

    Parameters
    ----------
    scenario : cosim.scenario_spec.Scenario
        The run's scenario (title, axes, plant kind).
    host, port : str, int
        Where the page is served (port 0: a free port).
    public : bool
        Allow a non-loopback ``host`` (the caller has warned the user).
    wait_start : bool
        Hold the loop before its first period (outputs safe) until the page's start button.
    stream : file, optional
        Where the URL and notices are printed (default stderr).
    frame_hz : float
        Frames per simulated second sent to the page.
    """

    def __init__(self, scenario, *, host: str = "127.0.0.1", port: int = 0,
                 public: bool = False, wait_start: bool = False, stream: TextIO | None = None,
                 frame_hz: float = FRAME_HZ):
        self.scenario = scenario
        self.wait_start = wait_start
        self.stream = stream if stream is not None else sys.stderr
        self.frame_hz = float(frame_hz)
        self.every = 1
        self.token = secrets.token_urlsafe(24)
        self.bench = scenario.plant.kind != "fmu"
        self.handoff: handoff.Handoff | None = None
        self.run_dir: Path | None = None
        self.applied: list[Event] = []
        self.loop_cpu_s = 0.0
        init = {"token": self.token, "host": host, "port": int(port), "public": bool(public),
                "title": scenario.title or scenario.source.stem, "bench": self.bench,
                "wait_start": bool(wait_start), "axes": list(scenario.axis_names)}
        self._proc = subprocess.Popen(
            [sys.executable, "-m", "cosim.live.serve"], stdin=subprocess.PIPE,
            stdout=subprocess.PIPE, text=True, bufsize=1, start_new_session=True)
        self._finalizer = weakref.finalize(self, _stop_child, self._proc)
        reply = self._request(init, "port")
        self.host, self.port = host, int(reply["port"])
        shown = f"[{host}]" if ":" in host else host
        if host in ("0.0.0.0", "::"):
            shown = "127.0.0.1"
        self.url = f"http://{shown}:{self.port}/?token={self.token}"
        print(f"live page: {self.url}", file=self.stream, flush=True)

    def _request(self, msg: dict, key: str, timeout: float = 60.0) -> dict:
        """Send one line to the server process and wait for its reply line holding ``key``."""
        self._proc.stdin.write(json.dumps(msg) + "\n")
        self._proc.stdin.flush()
        t_end = time.monotonic() + timeout
        while time.monotonic() < t_end:
            line = self._proc.stdout.readline()
            if not line:
                break
            try:
                reply = json.loads(line)
            except ValueError:
                continue
            if "error" in reply:
                raise RuntimeError(f"live page server: {reply['error']}")
            if key in reply:
                return reply
        self.close()
        raise RuntimeError("the live page server did not start")

    # -- Monitor protocol -----------------------------------------------------------------

    def start(self, master) -> None:
        """Lay out the handoff, hand it to the server, and wait for the start button."""
        naxes = len(master.axes)
        self.every = max(1, int(round(master.rate_hz / self.frame_hz)))
        nsig = max(len(s) for s in master.signal_names)
        nbench = min(self.every, MAX_BENCH) if self.bench else 0
        layout = handoff.Layout(naxes=naxes, nframe=len(master.column_names), nsig=nsig,
                          nbench=nbench)
        self.handoff = h = handoff.Handoff.create(layout)
        self._release = weakref.finalize(self, h.close)  # also if close() is never called
        rec = master.recorder
        self.run_dir = Path(rec.run_dir) if rec is not None else None
        self._master = master
        self._hdr = h.header
        self._ring = h.ring
        self._lay = np.array([layout.ts0, layout.nsum, layout.frame0, layout.sig0, nsig],
                             dtype=np.int64)
        self._b0, self._nb = layout.bench0, nbench
        self._n = 0
        self._k_last = 0
        self._mail_r = 0
        self._stop_sent = False
        self._ts = master.ts
        self._log = master.plant.timing_log if self.bench else None
        self._log_n = 0
        self._perf = time.perf_counter
        kernel.warm_up(layout.width, naxes, layout.nframe, nsig)
        events = [{"time_s": e.time_s, "kind": e.kind, "target": e.target, "value": e.value}
                  for e in master.events if e.kind in ("controller", "command")]
        self._request({"attach": h.name, "layout": layout.as_dict(),
                       "columns": list(master.column_names),
                       "signals": [list(s) for s in master.signal_names],
                       "axes": list(master.axes), "rate_hz": master.rate_hz,
                       "start_time_s": master.t0, "n_steps": master.n_steps,
                       "every": self.every, "run_dir": str(self.run_dir or ""),
                       "events": events, "rate_limits": list(master.rate_limits),
                       "params": _params_of(master.controller)},
                      "attached")
        if self.wait_start:
            self._hdr[handoff.H_STATE] = handoff.STATE_WAITING
            print("live page: waiting for its start button (outputs safe; Ctrl-C aborts)",
                  file=self.stream, flush=True)
            while int(self._hdr[handoff.H_START]) == 0:
                if int(self._hdr[handoff.H_STOP]) or master.stop_requested:  # plant stays off
                    if not master.stop_requested:
                        master.request_stop("stopped from the live page before the start")
                    raise KeyboardInterrupt
                if self._proc.poll() is not None:
                    raise RuntimeError("the live page server ended before the start")
                time.sleep(0.02)
        self._hdr[handoff.H_STATE] = handoff.STATE_RUNNING
        self.loop_cpu_s = -time.thread_time()  # the loop thread's CPU time, for benchmarks

    def exchange(self, k: int, t: float, frame: np.ndarray, signals: np.ndarray):
        """One frame into the ring (never waits); the page's changes, if any."""
        n = self._n
        if self._log is not None:
            self._bench_tail(self._ring[n % self._ring.shape[0]])
        pending = kernel.write_frame(self._ring, self._hdr, n, k, t, self._perf(), self._ts,
                                     self._k_last, frame, signals, self._lay)
        self._n = n + 1
        self._k_last = k
        if pending:
            return self._changes(k, t)
        return ()

    def _changes(self, k: int, t: float) -> list:
        out: list[Any] = []
        h = self.handoff
        for seq, ch in h.take_changes():
            kind = ch.get("kind")
            if kind == "controller":
                ev = Event(step=k, time_s=t, kind="controller",
                           target=f"{ch['axis']}.{ch['option']}", value=ch["value"],
                           name="live", axis=ch["axis"], option=ch["option"], origin="live")
            elif kind == "command":
                ev = Event(step=k, time_s=t, kind="command", target=ch["axis"],
                           value=float(ch["value"]), name="live", axis=ch["axis"],
                           origin="live")
            else:
                continue
            out.append(ev)
            self.applied.append(ev)
            h.ack(seq, k, t)
        self._mail_r = int(self._hdr[handoff.H_MAIL_R])
        if self._hdr[handoff.H_STOP] and not self._stop_sent:
            self._stop_sent = True
            out.append("stop")
        return out

    def _bench_tail(self, row: np.ndarray) -> None:
        """Periods and overrun flags the bench's timing log gained since the last frame."""
        m = self._nb
        b = row[self._b0:self._b0 + 1 + 2 * m]
        log = self._log
        try:
            total = len(log)
            rows = log.tail(self._log_n, m)
            n = rows.shape[0]
            b[1:1 + n] = rows[:, 2]  # period_us
            b[1 + m:1 + m + n] = rows[:, 5]  # overrun
            b[0] = n
            self._log_n = total
        except (AttributeError, IndexError, TypeError, ValueError):
            b[0] = 0  # another timing log: the page shows the run's figures at its end

    def finish(self, result) -> None:
        """Final status to the page; the live events into the run directory."""
        self.loop_cpu_s += time.thread_time()
        h = self.handoff
        if h is None:
            return
        live = [e for e in result.events if e.origin == "live" and e.fired_at_s is not None]
        status = {"status": result.status, "steps": result.steps,
                  "simulated_s": result.simulated_s, "wall_s": result.wall_s,
                  "error": str(result.error) if result.error is not None else None,
                  "interrupted_by": result.interrupt, "live_events": len(live)}
        h.write_status(status)
        self._hdr[handoff.H_STATE] = handoff.STATE_FINISHED
        t_end = time.monotonic() + 1.0
        while int(self._hdr[handoff.H_SEEN]) < self._n and time.monotonic() < t_end:
            if self._proc.poll() is not None:
                break
            time.sleep(0.01)
        if self.run_dir is not None:
            write_live_events(self.run_dir, [
                {"time_s": e.fired_at_s, "kind": e.kind, "target": e.target, "value": e.value}
                for e in live])

    def close(self, linger_s: float = 0.3) -> None:
        """Stop the server process (after ``linger_s`` for the last messages to go out)."""
        if self._proc.poll() is None and linger_s > 0 and self.handoff is not None:
            time.sleep(linger_s)
        self._finalizer()
        if self.handoff is not None:
            self._hdr = self._ring = None
            self.handoff = None
            self._release()
